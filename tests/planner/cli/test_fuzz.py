"""Fuzz the CLI with mutated inputs (issue 15): exit 0, 2 or 3 only, nothing written on 2.

Every example is a small valid file (an SVG of one line, an 8 x 8 PNG, a strokes.json of one
stroke, the bundled cell file) with one hostile mutation: flipped or cut bytes, a huge or
non-finite number, an entity, a wrong type, a missing key. The CLI runs in-process
(``planner.cli.main.main``); the suite's hypothesis profile derandomises the draws, so a run
is a function of the code, and the few examples are kept small so the file runs in seconds.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import struct
import zlib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from PIL import Image

from planner.cli.main import main

FUZZ = settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

SVG = (
    b'<?xml version="1.0" encoding="UTF-8"?>\n'
    b'<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="70mm" viewBox="0 0 100 70">'
    b'<path d="M 10 10 L 40 20" stroke="black" stroke-width="2" fill="none"/>'
    b'<circle cx="60" cy="40" r="5" stroke="black" stroke-width="1" fill="none"/>'
    b"</svg>\n"
)

STROKES: dict[str, Any] = {
    "format": "paintplan.strokes/1",
    "canvas": {"width": 0.297, "height": 0.21},
    "palette": ["#000000"],
    "strokes": [
        {
            "index": 0,
            "points": [[0.05, 0.05], [0.08, 0.06]],
            "width": 0.002,
            "color": "#000000",
            "layer": 0,
        }
    ],
}

CELL = (Path(__file__).parents[3] / "robot" / "data" / "cell.toml").read_bytes()

HOSTILE_NUMBERS = ["1e308", "-1e308", "1e309", "nan", "inf", "-0", "0", "1e-320", "99999999999"]
HOSTILE_TEXT = [
    b'<!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>',
    b'<!DOCTYPE svg [<!ENTITY x SYSTEM "file:///etc/passwd">]>',
    b"&b;",
    b'<path d="M 0 0 Q 1e308 1e308 5 5" stroke="black"/>',
    b'<circle r="1e308" stroke="black"/>',
    b'<path d="M nan nan L inf 0" stroke="black"/>',
    b"\xff\xfe\x00",
    b"<",
]


def _png(width: int = 8, height: int = 8) -> bytes:
    image = Image.new("L", (width, height), 255)
    for i in range(min(width, height)):
        image.putpixel((i, i), 0)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


PNG = _png()


def _with_ihdr_size(png: bytes, width: int, height: int, fix_crc: bool) -> bytes:
    """The PNG with its IHDR width and height replaced (CRC recomputed when ``fix_crc``)."""
    ihdr = bytearray(png[8:33])  # length(4) type(4) data(13) crc(4)
    ihdr[8:16] = struct.pack(">II", width, height)
    if fix_crc:
        ihdr[21:25] = struct.pack(">I", zlib.crc32(bytes(ihdr[4:21])))
    return png[:8] + bytes(ihdr) + png[33:]


def _run(tmp_path: Path, argv: list[str], out: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Run ``paintplan ARGV`` and assert the issue's contract for hostile input."""
    before = set(tmp_path.iterdir())
    code = main(["-q", *argv])
    captured = capsys.readouterr()
    text = captured.out + captured.err
    assert "Traceback" not in text, text
    assert code in (0, 2, 3), (code, captured.err)
    if code == 2:
        lines = captured.err.splitlines()
        errors = [line for line in lines if line.startswith("paintplan: error:")]
        assert len(errors) == 1 and lines[-1] == errors[0], captured.err
        assert not out.exists(), "output written on a refused input"
        assert set(tmp_path.iterdir()) == before, "something written on a refused input"
    else:
        assert out.exists()


def _fresh(tmp_path: Path) -> Path:
    """An empty per-example folder inside pytest's tmp_path (hypothesis reuses the fixture)."""
    work = tmp_path / "ex"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    return work


# ---------------------------------------------------------------------------------------------
# Byte-level mutations (SVG, PNG, TOML)


@st.composite
def mutated_bytes(draw: st.DrawFn, data: bytes, inserts: list[bytes]) -> bytes:
    kind = draw(st.sampled_from(["flip", "truncate", "insert", "number", "delete"]))
    at = draw(st.integers(0, len(data) - 1))
    if kind == "flip":
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1 :]
    if kind == "truncate":
        return data[:at]
    if kind == "delete":
        return data[:at] + data[at + draw(st.integers(1, 40)) :]
    if kind == "insert":
        return data[:at] + draw(st.sampled_from(inserts)) + data[at:]
    # replace the number that starts at or after `at` with a hostile one
    text = data.decode("latin-1")
    for i in range(at, len(text)):
        if text[i].isdigit() and (i == 0 or not text[i - 1].isalnum()):
            j = i
            while j < len(text) and (text[j].isdigit() or text[j] in ".e-"):
                j += 1
            number = draw(st.sampled_from(HOSTILE_NUMBERS))
            return (text[:i] + number + text[j:]).encode("latin-1")
    return data


@FUZZ
@given(svg=mutated_bytes(SVG, HOSTILE_TEXT))
@example(svg=SVG.replace(b'r="5"', b'r="1e308"'))
@example(svg=SVG.replace(b"L 40 20", b"Q 1e308 1e308 40 20"))
@example(svg=SVG.replace(b"<svg ", HOSTILE_TEXT[0] + b"<svg ").replace(b"</svg>", b"&b;</svg>"))
@example(svg=SVG.replace(b"<svg ", HOSTILE_TEXT[1] + b"<svg "))
@example(svg=SVG.decode().replace("UTF-8", "UTF-16").encode("utf-16"))
@example(svg=SVG[:50])
@example(svg=SVG.replace(b"UTF-8", b"TTF-8"))  # found by this test: LookupError, exit 4
@example(svg=SVG.replace(b"http://www.w3", b"ittp://www.w3"))  # found: AttributeError, exit 4
def test_fuzz_svg(tmp_path: Path, capsys: pytest.CaptureFixture[str], svg: bytes) -> None:
    work = _fresh(tmp_path)
    (work / "in.svg").write_bytes(svg)
    _run(
        work, ["strokes", str(work / "in.svg"), "-o", str(work / "s.json")], work / "s.json", capsys
    )
    _run(work, ["plan", str(work / "in.svg"), "-o", str(work / "out")], work / "out", capsys)


@st.composite
def mutated_png(draw: st.DrawFn) -> bytes:
    kind = draw(st.sampled_from(["bytes", "size"]))
    if kind == "size":
        width = draw(st.sampled_from([0, 1, 2**31 - 1, 2**32 - 1, 100_000]))
        height = draw(st.sampled_from([0, 1, 2**31 - 1, 2**32 - 1, 100_000]))
        return _with_ihdr_size(PNG, width, height, fix_crc=draw(st.booleans()))
    return draw(mutated_bytes(PNG, [b"\x00" * 16, b"\xff" * 16, b"IEND"]))


@FUZZ
@given(png=mutated_png())
@example(png=_with_ihdr_size(PNG, 100_000, 100_000, fix_crc=True))
@example(png=_with_ihdr_size(PNG, 0, 0, fix_crc=True))
@example(png=PNG[:20])
@example(png=PNG[:-12])  # IEND cut off
def test_fuzz_png(tmp_path: Path, capsys: pytest.CaptureFixture[str], png: bytes) -> None:
    work = _fresh(tmp_path)
    (work / "in.png").write_bytes(png)
    _run(
        work, ["strokes", str(work / "in.png"), "-o", str(work / "s.json")], work / "s.json", capsys
    )


@FUZZ
@given(cell=mutated_bytes(CELL, [b"\xff\xfe", b"[canvas]\n", b"= nan\n", b"pots = 3\n", b'"']))
@example(cell=CELL.replace(b"width = 0.297", b"width = nan"))
@example(cell=CELL.replace(b"radius = 0.012", b"radius = -1e308"))
@example(cell=CELL.replace(b"payload_mass = 0.0", b"payload_mass = inf"))
@example(cell=CELL.replace(b"[0.25, 0.0, -0.02]", b"[0.25, 0.0]"))
@example(cell="é".encode("latin-1") + CELL)
def test_fuzz_cell(tmp_path: Path, capsys: pytest.CaptureFixture[str], cell: bytes) -> None:
    work = _fresh(tmp_path)
    (work / "cell.toml").write_bytes(cell)
    (work / "s.json").write_text(json.dumps(STROKES))
    argv = ["plan", str(work / "s.json"), "--config", str(work / "cell.toml")]
    _run(work, [*argv, "-o", str(work / "out")], work / "out", capsys)


# ---------------------------------------------------------------------------------------------
# strokes.json: structural mutations of the parsed document

JSON_VALUES = st.sampled_from(
    [None, True, "x", "", [], {}, [[]], [1], [[1, 2, 3]], 0, -1, 1e308, -1e308, math.nan, math.inf]
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key/index path into a JSON document, the root excluded."""
    out: list[tuple[Any, ...]] = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


PATHS = _paths(STROKES)


@st.composite
def mutated_strokes(draw: st.DrawFn) -> str:
    doc = json.loads(json.dumps(STROKES))
    path = draw(st.sampled_from(PATHS))
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    kind = draw(st.sampled_from(["replace", "delete", "many"]))
    if kind == "delete":
        del parent[path[-1]]
    elif kind == "many":  # a plausible value repeated: many strokes / many points
        value = parent[path[-1]]
        parent[path[-1]] = (
            (value * draw(st.sampled_from([0, 2, 50]))) if isinstance(value, list) else value
        )
    else:
        parent[path[-1]] = draw(JSON_VALUES)
    return json.dumps(doc)  # NaN / Infinity as Python's json writes them


@FUZZ
@given(text=mutated_strokes())
@example(text=json.dumps(STROKES).replace("0.08", "NaN"))
@example(text=json.dumps(STROKES).replace("0.08", "1e308"))
@example(text=json.dumps(STROKES).replace('"width": 0.002', '"width": -1'))
@example(text=json.dumps(STROKES).replace('"width": 0.297', '"width": 1e308'))
@example(text=json.dumps(STROKES).replace('"#000000", "layer"', '"#zzzzzz", "layer"'))
@example(text=json.dumps(STROKES)[:40])
@example(text="[]")
@example(text=json.dumps({**STROKES, "palette": [None]}))  # found: AttributeError, exit 4
@example(text=json.dumps({**STROKES, "strokes": [1]}))
def test_fuzz_strokes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> None:
    work = _fresh(tmp_path)
    (work / "s.json").write_text(text)
    _run(work, ["plan", str(work / "s.json"), "-o", str(work / "out")], work / "out", capsys)


# ---------------------------------------------------------------------------------------------
# Issue 23: inputs that are no regular file, <use> expansion, deep documents, option bounds


@FUZZ
@given(
    what=st.sampled_from(["in.png", "in.svg", "s.json", "cell.toml"]),
    kind=st.sampled_from(["fifo", "zero", "null", "dir"]),
)
def test_fuzz_inputs_that_are_no_regular_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], what: str, kind: str
) -> None:
    """Every input the tool reads is refused at once when it is no regular file (main: a
    FIFO blocked for ever, /dev/zero grew past 8 GB)."""
    import os
    import signal

    work = _fresh(tmp_path)
    path = work / what
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dir":
        path.mkdir()
    else:
        path.symlink_to(f"/dev/{kind}")
    (work / "ok.json").write_text(json.dumps(STROKES))
    if what == "cell.toml":
        argv = ["plan", str(work / "ok.json"), "--config", str(path), "-o", str(work / "out")]
    else:
        argv = ["plan", str(path), "-o", str(work / "out")]
    from tests.planner.cli.test_hostile_inputs import _blocked

    old = signal.signal(signal.SIGALRM, _blocked)  # a read that blocks fails, never hangs
    signal.setitimer(signal.ITIMER_REAL, 10, 1)
    try:
        _run(work, argv, work / "out", capsys)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@FUZZ
@given(depth=st.integers(1, 40), fan=st.integers(1, 4), shapes=st.integers(1, 3))
def test_fuzz_svg_use_expansion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], depth: int, fan: int, shapes: int
) -> None:
    """Nested <use> of <use>: planned when the expansion is small, refused at once when it
    passes the 20,000-shape limit (main: exponential expansion, 8 GB)."""
    from strokes.svg import MAX_SVG_SHAPES

    body = ["<defs>", '<g id="u0">']
    body += [f'<path d="M {i} 1 L {i + 5} 6" stroke="black"/>' for i in range(shapes)]
    body.append("</g>")
    for i in range(1, depth + 1):
        uses = "".join(f'<use xlink:href="#u{i - 1}" x="{k * 0.01}"/>' for k in range(fan))
        body.append(f'<g id="u{i}">{uses}</g>')
    body.append(f'</defs><use xlink:href="#u{depth}"/>')
    svg = SVG.replace(b"<path", b"".join(b.encode() for b in body) + b"<path", 1).replace(
        b"<svg ", b'<svg xmlns:xlink="http://www.w3.org/1999/xlink" ', 1
    )
    work = _fresh(tmp_path)
    (work / "in.svg").write_bytes(svg)
    code = main(["-q", "strokes", str(work / "in.svg"), "-o", str(work / "s.json")])
    err = capsys.readouterr().err
    if shapes * fan**depth + 2 > MAX_SVG_SHAPES:
        assert code == 2 and "with every <use> expanded" in err, err
        assert not (work / "s.json").exists()
    else:
        assert code in (0, 3), err


DEEP = st.integers(900, 120_000)


@FUZZ
@given(depth=DEEP, where=st.sampled_from(["strokes.json", "plan.json", "cell.toml"]))
@example(depth=100_000, where="strokes.json")
@example(depth=100_000, where="cell.toml")
def test_fuzz_deep_documents(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], depth: int, where: str
) -> None:
    """Nesting beyond the parsers' recursion, in every document the tool parses (main:
    RecursionError, exit 4)."""
    work = _fresh(tmp_path)
    deep = "[" * depth + "]" * depth
    if where == "cell.toml":
        (work / "cell.toml").write_text(f"x = {deep}\n")
        (work / "s.json").write_text(json.dumps(STROKES))
        argv = ["plan", str(work / "s.json"), "--config", str(work / "cell.toml")]
        _run(work, [*argv, "-o", str(work / "out")], work / "out", capsys)
    elif where == "strokes.json":
        (work / "s.json").write_text(json.dumps({**STROKES, "strokes": json.loads("[]")})[:-1]
                                     + f", \"x\": {deep}}}")  # fmt: skip
        _run(work, ["plan", str(work / "s.json"), "-o", str(work / "out")], work / "out", capsys)
    else:
        plan = work / "P"
        plan.mkdir()
        (plan / "plan.json").write_text(f'{{"format": "paintplan.plan/1", "x": {deep}}}')
        code = main(["-q", "check", str(plan)])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("paintplan: error:") and err.count("\n") == 1, err


#: (option, a value beyond its range) for plan's, strokes' and check's numeric options
BEYOND = {
    "plan": [
        ("--paint-speed", ["1um/s", "100m/s", "0mm/s", "-5mm/s", "1e300m/s"]),
        ("--tolerance", ["1m", "0.001mm", "0mm", "-1mm"]),
        ("--tilt", ["0deg", "31deg", "-5deg", "1e6deg"]),
        ("--contact-speed", ["1um/s", "10m/s"]),
        ("--contact-zone", ["0mm", "1m", "-3mm"]),
        ("--tcp-accel", ["0m/s^2", "1e6m/s^2"]),
        ("--stop-angle", ["0deg", "200deg"]),
        ("--margin", ["1m", "-1mm"]),
        ("--width", ["0.1mm", "1m"]),
        ("--angle", ["1e9deg"]),
        ("--spacing", ["1m"]),
        ("--colors", ["0", "100000", "-3"]),
        ("--budget", ["0", "100000"]),
    ],
    "strokes": [
        ("--step", ["0.00001mm", "1m", "-1mm"]),
        ("--max-length", ["0.001mm", "0mm", "1e9m"]),
        ("--canvas", ["100000x100000m", "1x1mm"]),
        ("--colors", ["0", "1000000"]),
        ("--seed", ["-1", "99999999999"]),
        ("--suggest-pots", ["0", "1000000"]),
        ("--spacing", ["1m"]),
        ("--width", ["100mm"]),
        ("--budget", ["0", "-5", "100000"]),
    ],
    "check": [
        ("--clearance", ["-1m", "1m"]),
        ("--tolerance", ["1m", "0mm"]),
        ("--tilt", ["90deg", "0deg"]),
        ("--max-violations", ["-1", "99999999"]),
    ],
    "batch": [("--jobs", ["0", "100000"])],
}
CASES = [(cmd, opt, v) for cmd, opts in BEYOND.items() for opt, values in opts for v in values]


@pytest.mark.parametrize("case", CASES, ids=["{} {}={}".format(*c) for c in CASES])
def test_fuzz_option_bounds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: tuple[str, str, str]
) -> None:
    """A value beyond an option's range is one line naming the option, exit 2, before any
    work (main: ``--paint-speed 100m/s`` wrote ``vPaint := [100000,...]``, ``--step
    0.00001mm`` never ended, ``check --clearance=-1m`` passed; every case, not a sample)."""
    from planner.pipeline import demo_input

    command, option, value = case
    work = _fresh(tmp_path)
    (work / "s.json").write_text(json.dumps(STROKES))
    argv = {
        "plan": ["plan", str(work / "s.json"), "-o", str(work / "out")],
        "batch": ["batch", str(work / "s.json"), "-o", str(work / "out")],
        "strokes": ["strokes", str(demo_input()), "-o", str(work / "out")],
        "check": ["check", str(work / "no-such-plan")],
    }[command]
    code = main(["-q", *argv, f"{option}={value}"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"paintplan: error: {option}: must be"), err
    assert err.count("\n") == 1 and not (work / "out").exists()
    assert option in (a.split("=")[0] for a in _help(command))


def _help(command: str) -> list[str]:
    """The options whose help states a range ("... to ...") in ``paintplan COMMAND -h``."""
    import contextlib
    import io as _io

    buffer = _io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.suppress(SystemExit):
        main([command, "-h"])
    text = " ".join(buffer.getvalue().split())
    found = []
    for chunk in text.split(" --")[1:]:
        name, _, rest = chunk.partition(" ")
        if " to " in rest.split(" --")[0]:
            found.append("--" + name.split("=")[0])
    return found
