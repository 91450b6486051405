"""``paintplan strokes`` through a tiny argparse harness, as planner/cli.py wires it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from PIL import Image

from planner.cli.strokes import add_parser


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="paintplan")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_writes_strokes_and_preview(square_outline: Path, tmp_path: Path) -> None:
    out, preview = tmp_path / "strokes.json", tmp_path / "preview.png"
    code = run_cli(
        [
            "strokes",
            str(square_outline),
            "-o",
            str(out),
            "--canvas",
            "A5",
            "--margin",
            "1cm",
            "--width",
            "1.5mm",
            "--preview",
            str(preview),
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert data["format"] == "paintplan.strokes/1"
    assert data["canvas"] == {"width": pytest.approx(0.21), "height": pytest.approx(0.148)}
    assert data["strokes"] and all(s["width"] == pytest.approx(0.0015) for s in data["strokes"])
    assert Image.open(preview).size == (840, 592)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "preview.png",
        "square.png",
        "strokes.json",
    ]


@pytest.mark.parametrize("mode", ["outline", "centerline", "hatch", "sketch", "paint"])
def test_every_mode_runs(mode: str, thick_line: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    args = [
        "strokes",
        str(thick_line),
        "-o",
        str(out),
        "--mode",
        mode,
        "--canvas",
        "200x150mm",
        "--spacing",
        "1mm",
        "--angle",
        "30deg",
        "--colors",
        "2",
    ]
    assert run_cli(args) == 0
    assert json.loads(out.read_text())["strokes"]


def test_svg_default_mode(tmp_path: Path) -> None:
    svg = tmp_path / "a.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm">'
        '<circle cx="5" cy="5" r="4" stroke="#123456" fill="none"/></svg>'
    )
    out = tmp_path / "s.json"
    assert run_cli(["strokes", str(svg), "-o", str(out), "--no-fit"]) == 0
    strokes_ = json.loads(out.read_text())["strokes"]
    assert {s["color"] for s in strokes_} == {"#123456"}


def _bad_inputs(tmp: Path, png_of_zeros) -> dict[str, list[str]]:
    truncated = tmp / "cut.png"
    Image.effect_noise((200, 200), 80).save(tmp / "whole.png")
    truncated.write_bytes((tmp / "whole.png").read_bytes()[:3000])
    blank = tmp / "blank.png"
    Image.new("L", (50, 50), 255).save(blank)
    huge = tmp / "huge.png"
    png_of_zeros(huge, 20000, 20000)
    empty_svg = tmp / "empty.svg"
    empty_svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><text>hi</text></svg>')
    evil = tmp / "evil.svg"
    evil.write_text('<!DOCTYPE svg [<!ENTITY e SYSTEM "http://example.com/x">]><svg>&e;</svg>')
    garbage = tmp / "garbage.jpg"
    garbage.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    ok2 = tmp / "ok2.png"
    img = Image.new("L", (50, 50), 255)
    img.paste(0, (10, 10, 40, 40))
    img.save(ok2)
    return {
        "missing file": [str(tmp / "nope.png")],
        "truncated": [str(truncated)],
        "blank": [str(blank)],
        "huge": [str(huge)],
        "svg with nothing drawable": [str(empty_svg)],
        "svg with entities": [str(evil)],
        "not a picture": [str(garbage)],
        "unknown length unit": [str(ok2), "--margin", "10furlongs"],
        "length without unit": [str(ok2), "--width", "2"],
        "bad canvas": [str(ok2), "--canvas", "A9"],
        "bad angle": [str(ok2), "--angle", "45grad"],
        "margin too big": [str(ok2), "--margin", "20cm"],
        "colours": [str(ok2), "--mode", "paint", "--colors", "0"],
        "svg mode on a picture": [str(ok2), "--mode", "svg"],
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing file",
        "truncated",
        "blank",
        "huge",
        "svg with nothing drawable",
        "svg with entities",
        "not a picture",
        "unknown length unit",
        "length without unit",
        "bad canvas",
        "bad angle",
        "margin too big",
        "colours",
        "svg mode on a picture",
    ],
)
def test_bad_input_is_one_line_exit_2_nothing_written(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], png_of_zeros
) -> None:
    inputs = tmp_path / "in"
    inputs.mkdir()
    argv = _bad_inputs(inputs, png_of_zeros)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "strokes.json"
    code = run_cli(
        ["strokes", argv[0], "-o", str(out), "--preview", str(out_dir / "p.png"), *argv[1:]]
    )
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("paintplan: error: ")
    assert "Traceback" not in captured.err and captured.out == ""
    assert list(out_dir.iterdir()) == []


def test_missing_output_folder(
    square_outline: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_cli(["strokes", str(square_outline), "-o", str(tmp_path / "no" / "s.json")])
    assert code == 2
    assert capsys.readouterr().err.startswith("paintplan: error: output folder does not exist")


@pytest.mark.parametrize(
    "extra",
    [
        ["--width", "9mm"],
        ["--width", "6.8mm"],
        ["--palette", "#12345"],
        ["--palette", ""],
        ["--colors", "0"],
        ["--budget", "0"],
        ["--budget", "2"],
    ],
    ids=[
        "width-beyond-brush",
        "width-beyond-screen",
        "bad-colour",
        "empty-palette",
        "no-colours",
        "no-budget",
        "budget-below-coarsest",
    ],
)
def test_options_the_brush_or_palette_cannot_do_are_one_line_exit_2(
    extra: list[str], thick_line: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.json"
    assert run_cli(["strokes", str(thick_line), "-o", str(out), "--mode", "paint", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("paintplan: error:")
    assert not out.exists()


def test_a_stroke_budget_is_for_paint_mode_only(
    thick_line: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.json"
    assert run_cli(["strokes", str(thick_line), "-o", str(out), "--mode", "hatch",
                    "--budget", "50"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["paintplan: error: --budget is for paint mode only (--mode paint)"]
    assert not out.exists()
    assert run_cli(["strokes", str(thick_line), "-o", str(out), "--mode", "paint",
                    "--budget", "40"]) == 0  # fmt: skip
    assert 1 <= len(json.loads(out.read_text())["strokes"]) <= 40


def test_palette_restricts_the_pots(thick_line: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    assert run_cli(["strokes", str(thick_line), "-o", str(out), "--mode", "paint",
                    "--palette", "#1f77b4"]) == 0  # fmt: skip
    colours = {s["color"] for s in json.loads(out.read_text())["strokes"]}
    assert colours == {"#1f77b4"}


def test_suggest_pots_prints_cell_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import tomllib

    from strokes.palette import delta_e, hex_to_rgb, to_lab

    img = Image.new("RGB", (60, 40), "white")
    img.paste((20, 20, 200), (0, 0, 30, 40))
    img.paste((230, 190, 0), (30, 0, 60, 40))
    img.save(tmp_path / "two.png")
    assert run_cli(["strokes", str(tmp_path / "two.png"), "--suggest-pots", "2"]) == 0
    doc = tomllib.loads(capsys.readouterr().out)
    assert len(doc["pots"]) == 2 and all(len(p["base"]) == 3 for p in doc["pots"])
    got = to_lab(hex_to_rgb([p["color"] for p in doc["pots"]]))
    want = to_lab(hex_to_rgb(["#1414c8", "#e6be00"]))
    assert all(min(float(delta_e(w, g)) for g in got) < 1.0 for w in want)
