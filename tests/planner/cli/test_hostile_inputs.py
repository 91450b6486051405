"""Hostile inputs of issue 23 (section 2): one ``paintplan: error:`` line, exit 2, nothing
written. Each test failed on the code before the fix it guards (noted per test).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main
from planner.pipeline import demo_input
from strokes.types import Drawing, Stroke
from tests.planner.cli.test_cli_plan import small_strokes

CELL = (Path(__file__).parents[3] / "robot" / "data" / "cell.toml").read_text()


def one_line_error(err: str) -> bool:
    return err.startswith("paintplan: error:") and err.count("\n") == 1 and "Traceback" not in err


@pytest.fixture(autouse=True)
def no_hang() -> Iterator[None]:
    """A read that blocks (a FIFO opened for reading) fails the test instead of hanging it."""

    old = signal.signal(signal.SIGALRM, _blocked)
    # 60 s: far beyond any of these commands (4-6 s alone, 10+ s on a loaded 2-core machine),
    # far short of a hang; again every second: a catch-all may eat one
    signal.setitimer(signal.ITIMER_REAL, 60, 1)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


class Blocked(Exception):
    """A read blocked (not an OSError: the readers' ``except OSError`` must not eat it)."""


def _blocked(signum: int, frame: object) -> None:
    raise Blocked("the command blocked")


def refused(code: int, err: str, *words: str) -> bool:
    return code == 2 and one_line_error(err) and all(w in err for w in words)


# ---------------------------------------------------------------------------------------------
# Brush geometry (main: segfault in python-fcl, exit 139; brush.mass = -2: exit 4)


@pytest.mark.parametrize(
    ("brush", "words"),
    [
        ("bristle_length = 0.12", "must be shorter than length 0.12 m"),
        ("holder_length = 0.2", "holder_length 0.2 m"),
        ("mass = -2", "brush.mass: must not be negative"),
        ("com_fraction = 2", "brush.com_fraction"),
    ],
)
def test_a_brush_of_no_capsule_or_negative_mass_is_one_line(
    tmp_path: Path, brush: str, words: str
) -> None:
    cfg = tmp_path / "b.toml"
    cfg.write_text(f"[brush]\n{brush}\n")
    # a subprocess: the bug this guards crashed the interpreter
    proc = subprocess.run(
        [sys.executable, "-m", "planner.cli.main", "robot", "info", "--config", str(cfg)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert refused(proc.returncode, proc.stderr, words), (proc.returncode, proc.stderr)


def test_a_capsule_of_no_length_is_a_sphere_not_a_nan_rotation() -> None:
    from robot.collision import _z_to

    assert np.array_equal(_z_to(np.zeros(3)), np.eye(3))
    with pytest.raises(ValueError, match="not finite"):
        _z_to(np.array([np.nan, 0.0, 1.0]))


# ---------------------------------------------------------------------------------------------
# Inputs that never end (main: /dev/zero grows past 8 GB; a FIFO blocks for ever)


def _non_regular(tmp_path: Path, kind: str, name: str) -> Path:
    path = tmp_path / name
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "zero":
        path.symlink_to("/dev/zero")
    elif kind == "dir":
        path.mkdir()
    return path


def _argv(what: str, path: Path, tmp_path: Path) -> list[str]:
    out = str(tmp_path / "out")
    if what == "picture":
        return ["plan", str(path), "-o", out]
    if what == "strokes-picture":
        return ["strokes", str(path), "-o", str(tmp_path / "s.json")]
    if what == "svg":
        return ["plan", str(path), "-o", out]
    if what == "strokes.json":
        return ["plan", str(path), "-o", out]
    if what == "config":
        return ["plan", str(small_strokes(tmp_path / "ok.json")), "--config", str(path), "-o", out]
    if what == "robot-config":
        return ["robot", "info", "--config", str(path)]
    raise AssertionError(what)


NAMES = {
    "picture": "in.png",
    "strokes-picture": "in.jpg",
    "svg": "in.svg",
    "strokes.json": "in.json",
    "config": "cell.toml",
    "robot-config": "cell.toml",
}


@pytest.mark.parametrize("kind", ["fifo", "zero"])
@pytest.mark.parametrize("what", sorted(NAMES))
def test_an_input_that_is_no_regular_file_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], what: str, kind: str
) -> None:
    path = _non_regular(tmp_path, kind, NAMES[what])
    code = main(["-q", *_argv(what, path, tmp_path)])
    err = capsys.readouterr().err
    expected = "a FIFO" if kind == "fifo" else "a character device (a symlink to /dev/zero)"
    assert refused(code, err, str(path), expected, "not a regular file"), err
    assert not (tmp_path / "out").exists() and not (tmp_path / "s.json").exists()


def test_a_plan_folder_whose_plan_json_is_a_fifo_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "P"
    plan.mkdir()
    os.mkfifo(plan / "plan.json")
    (plan / "trajectory.csv").write_text("t\n")
    out, photo = str(tmp_path / "out"), str(tmp_path / "photo.png")
    resume = ["resume", str(plan), "--from-stroke", "0", "-o", out]
    for argv in (
        ["check", str(plan)],
        ["render", str(plan)],
        resume,
        ["touchup", str(plan), photo, "-o", out],
    ):
        code = main(argv)
        err = capsys.readouterr().err
        assert refused(code, err, "plan.json", "a FIFO"), (argv, err)
    # --force onto it neither blocks nor takes it for a plan folder
    code = main(["-q", "plan", str(small_strokes(tmp_path / "s.json")), "-o", str(plan), "--force"])
    assert refused(code, capsys.readouterr().err, str(plan))


def test_a_file_beyond_its_limit_is_refused_before_it_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import robot.cell_file

    monkeypatch.setattr(robot.cell_file, "MAX_CELL_BYTES", 100)
    cfg = tmp_path / "cell.toml"
    cfg.write_text(CELL)
    code = main(["-q", "robot", "info", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert refused(code, err, "cell file too large", "(at most 100)"), err


def test_a_proc_file_of_size_zero_is_read_only_up_to_the_limit() -> None:
    import safeio

    assert os.stat("/proc/self/status").st_size == 0
    assert b"Name:" in safeio.read_bytes("/proc/self/status", 100_000)
    with pytest.raises(safeio.RefusedFileError, match="too large"):
        safeio.read_bytes("/proc/self/status", 10)


def test_a_batch_with_a_fifo_plans_the_other_inputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = _non_regular(tmp_path, "fifo", "pipe.png")
    good = small_strokes(tmp_path / "good.json")
    code = main(["-q", "batch", str(fifo), str(good), "-o", str(tmp_path / "B")])
    doc = json.loads((tmp_path / "B" / "batch.json").read_text())
    assert code == 2
    assert doc["inputs"][str(fifo)]["status"] == "error"
    assert "a FIFO" in doc["inputs"][str(fifo)]["error"]
    assert doc["inputs"][str(good)]["status"] == "ok"


# ---------------------------------------------------------------------------------------------
# Documents Python's parsers choke on (main: RecursionError / ValueError, exit 4)

DEEP_JSON = "[" * 100_000 + "]" * 100_000
DIGITS = "9" * 5000


def _strokes_doc(layer: str = "0") -> str:
    doc = json.loads(small_strokes_text())
    text = json.dumps(doc)
    return text.replace('"layer": 0', f'"layer": {layer}', 1)


def small_strokes_text() -> str:
    stroke = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.002)
    return Drawing(0.297, 0.21, (stroke,)).to_json()


@pytest.mark.parametrize(
    ("name", "text", "words"),
    [
        ("deep.json", DEEP_JSON, "nested too deeply"),
        ("digits.json", None, "more digits"),
    ],
)
def test_a_strokes_json_that_python_cannot_parse_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, text: str | None, words: str
) -> None:
    src = tmp_path / name
    src.write_text(text if text is not None else _strokes_doc(DIGITS))
    code = main(["-q", "plan", str(src), "-o", str(tmp_path / "out")])
    assert refused(code, capsys.readouterr().err, name, words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("x = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
        (f"payload_mass = {DIGITS}\n", "more digits"),
    ],
)
def test_a_cell_file_that_python_cannot_parse_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, words: str
) -> None:
    cfg = tmp_path / "cell.toml"
    cfg.write_text(text)
    code = main(["-q", "robot", "info", "--config", str(cfg)])
    assert refused(code, capsys.readouterr().err, "cell.toml", words)


@pytest.mark.parametrize("text", [DEEP_JSON, '{"format": ' + DIGITS + "}"])
def test_a_plan_json_that_python_cannot_parse_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str
) -> None:
    plan = tmp_path / "P"
    plan.mkdir()
    (plan / "plan.json").write_text(text)
    out, photo = str(tmp_path / "out"), str(tmp_path / "photo.png")
    resume = ["resume", str(plan), "--from-stroke", "0", "-o", out]
    for argv in (
        ["check", str(plan)],
        ["render", str(plan)],
        resume,
        ["touchup", str(plan), photo, "-o", out],
    ):
        code = main(argv)
        assert refused(code, capsys.readouterr().err, "plan.json", "not valid JSON"), argv


def test_the_demo_still_reads(tmp_path: Path) -> None:
    """The readers' checks leave ordinary files alone (the bundled picture)."""
    assert main(["-q", "strokes", str(demo_input()), "-o", str(tmp_path / "s.json")]) == 0


# ---------------------------------------------------------------------------------------------
# Pictures misread (main: the grey 30 square dropped; the inf TIFF painted inverted; a PNG
# with "<svg" in a text chunk refused as a broken SVG)


def _greys(path: Path, bits: int) -> Path:
    from PIL import Image

    top, scale = (255, 1) if bits == 8 else (65535, 257)
    a = np.full((200, 300), top, np.uint8 if bits == 8 else np.uint16)
    a[50:150, 40:130] = 30 * scale
    a[50:150, 170:260] = 10 * scale
    Image.fromarray(a).save(path)
    return path


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("mode", ["outline", "centerline"])
def test_a_grey_of_30_beside_a_grey_of_10_is_ink(tmp_path: Path, mode: str, bits: int) -> None:
    import strokes

    drawing = strokes.load(_greys(tmp_path / "g.png", bits), mode)
    xs = np.concatenate([s.points[:, 0] for s in drawing.strokes])
    # the canvas is 297 mm wide; the squares' columns 40-130 and 170-260 of 300 px
    assert xs.min() < 0.297 * 0.45 < 0.297 * 0.55 < xs.max(), (xs.min(), xs.max())


def test_the_otsu_split_lies_between_the_classes() -> None:
    from strokes.modes._raster import ink_threshold
    from strokes.picture import picture_from_array

    a = np.full((40, 60), 255, np.uint8)
    a[:, :20], a[:, 20:30] = 30, 10
    t = ink_threshold(picture_from_array(a), None)
    assert 30 / 255 < t < 1.0


def test_a_float_tiff_with_an_inf_pixel_is_not_inverted(tmp_path: Path) -> None:
    from PIL import Image

    import strokes

    d = np.ones((200, 300), np.float32)
    d[50:150, 100:200] = 0.0
    d[0, 0] = np.inf
    Image.fromarray(d, mode="F").save(tmp_path / "f.tif")
    drawing = strokes.load(tmp_path / "f.tif", "outline")
    pts = np.concatenate([s.points for s in drawing.strokes])
    # the square's outline (the middle third), not the picture's border
    assert pts[:, 0].min() > 0.297 * 0.25 and pts[:, 0].max() < 0.297 * 0.75


def test_a_png_whose_text_chunk_holds_svg_is_a_picture(tmp_path: Path) -> None:
    from PIL import Image, PngImagePlugin

    info = PngImagePlugin.PngInfo()
    info.add_text("Comment", "<svg xmlns='http://www.w3.org/2000/svg'/>")
    a = np.full((200, 300), 255, np.uint8)
    a[50:150, 100:200] = 0
    src = tmp_path / "p.png"
    Image.fromarray(a).save(src, pnginfo=info)
    assert main(["-q", "strokes", str(src), "-o", str(tmp_path / "s.json")]) == 0


# ---------------------------------------------------------------------------------------------
# SVG drawn as the specification draws it, or a word said (main: symbol, switch and dashes
# painted wrongly, clip-path ignored, text and images dropped with an INFO line)

SVG_HEAD = (
    '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
    'width="100" height="100" viewBox="0 0 100 100">'
)


def _svg(body: str) -> bytes:
    return (SVG_HEAD + body + "</svg>").encode()


def _paths(body: str) -> list[np.ndarray]:
    from strokes.svg import parse_svg

    return [p.points for p in parse_svg(_svg(body)).paths]


LINE = '<path d="M 10 20 L 90 20" stroke="black" fill="none"/>'


def test_a_symbol_is_painted_only_where_used() -> None:
    symbol = '<symbol id="s"><path d="M 10 80 L 90 80" stroke="red" fill="none"/></symbol>'
    assert [p[0, 1] for p in _paths(symbol + LINE)] == [20]
    used = _paths(symbol + LINE + '<use href="#s" y="-10"/>')
    assert sorted(p[0, 1] for p in used) == [20, 70]


def test_a_switch_paints_its_first_child_that_applies() -> None:
    body = (
        '<switch><path d="M 10 50 L 90 50" stroke="black" requiredExtensions="http://x"/>'
        '<path d="M 10 60 L 90 60" stroke="black" systemLanguage="fr"/>'
        '<path d="M 10 70 L 90 70" stroke="black"/>'
        '<path d="M 10 80 L 90 80" stroke="black"/></switch>'
    )
    assert [p[0, 1] for p in _paths(body)] == [70]


def test_a_dash_pattern_paints_its_dashes() -> None:
    dashed = _paths('<path d="M 10 50 L 90 50" stroke="black" stroke-dasharray="10 10"/>')
    assert len(dashed) == 4
    assert [round(float(np.ptp(p[:, 0]))) for p in dashed] == [10, 10, 10, 10]
    # under a transform the pattern scales with the path
    scaled = _paths(
        '<g transform="scale(0.5)"><path d="M 20 100 L 180 100" stroke="black" '
        'stroke-dasharray="20 20" stroke-dashoffset="10"/></g>'
    )
    assert [round(float(np.ptp(p[:, 0]))) for p in scaled] == [5, 10, 10, 10, 5]


def test_a_clip_path_clips_the_strokes_in_the_user_space_of_its_referrer() -> None:
    clip = '<defs><clipPath id="c"><rect x="0" y="0" width="50" height="100"/></clipPath></defs>'
    inside = _paths(clip + '<path d="M 10 50 L 90 50" stroke="black" clip-path="url(#c)"/>')
    assert len(inside) == 1 and inside[0][:, 0].max() == pytest.approx(50)
    moved = _paths(
        clip + '<g transform="translate(20,0)" clip-path="url(#c)">'
        '<path d="M 0 50 L 80 50" stroke="black"/></g>'
    )
    assert moved[0][:, 0].min() == pytest.approx(20) and moved[0][:, 0].max() == pytest.approx(70)


def test_what_is_not_painted_is_said_per_kind_with_a_count(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    from strokes.svg import parse_svg

    body = (
        LINE + '<text x="10" y="40">a</text><text x="10" y="60">b</text>'
        '<image x="0" y="0" width="10" height="10" href="data:image/png;base64,iVBORw0KGgo="/>'
        '<rect x="20" y="60" width="30" height="30" fill="blue"/>'
    )
    with caplog.at_level("WARNING", logger="strokes"):
        parse_svg(_svg(body))
    said = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert "SVG: 2 <text> element(s) not painted (convert text to paths)" in said, said
    assert any(m.startswith("SVG: 1 <image> element(s) not painted") for m in said)
    assert any(m.startswith("SVG: 1 filled shape(s) painted as their outlines") for m in said)
    caplog.clear()
    # an open path's default black fill encloses nothing: no word about it
    with caplog.at_level("WARNING", logger="strokes"):
        parse_svg(_svg(LINE.replace(' fill="none"', "")))
    assert not caplog.records
    # the CLI shows them as its own warnings
    src = tmp_path / "t.svg"
    src.write_bytes(_svg(body))
    proc = subprocess.run(
        [sys.executable, "-m", "planner.cli.main", "strokes", str(src), "-o", str(tmp_path / "s")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "paintplan: warning: SVG: 2 <text> element(s) not painted" in proc.stderr


def test_a_use_bomb_is_refused_before_it_is_expanded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """main: 16 levels of two <use> (1.5 kB, 65,536 paths) passed 8 GB."""
    levels = ['<path id="l0" d="M 1 1 L 2 2" stroke="black"/>']
    for i in range(1, 17):
        levels.append(f'<g id="l{i}"><use href="#l{i - 1}"/><use href="#l{i - 1}" x="1"/></g>')
    src = tmp_path / "bomb.svg"
    src.write_bytes(_svg("<defs>" + "".join(levels) + '</defs><use href="#l16"/>'))
    assert len(src.read_bytes()) < 2000
    code = main(["-q", "strokes", str(src), "-o", str(tmp_path / "s.json")])
    assert refused(code, capsys.readouterr().err, "20001 shapes or more with every <use> expanded")


def test_a_use_of_its_own_ancestor_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from strokes.errors import InputError
    from strokes.svg import parse_svg

    with pytest.raises(InputError, match="refers to an element holding it"):
        parse_svg(_svg('<g id="a"><path d="M 1 1 L 9 9" stroke="black"/><use href="#a"/></g>'))
