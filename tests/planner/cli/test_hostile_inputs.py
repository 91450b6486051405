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

    def timeout(signum: int, frame: object) -> None:
        raise TimeoutError("the command blocked")

    old = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(10)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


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
    for argv in (["check", str(plan)], ["render", str(plan)]):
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
    for argv in (["check", str(plan)], ["render", str(plan)]):
        code = main(argv)
        assert refused(code, capsys.readouterr().err, "plan.json", "not valid JSON"), argv


def test_the_demo_still_reads(tmp_path: Path) -> None:
    """The readers' checks leave ordinary files alone (the bundled picture)."""
    assert main(["-q", "strokes", str(demo_input()), "-o", str(tmp_path / "s.json")]) == 0
