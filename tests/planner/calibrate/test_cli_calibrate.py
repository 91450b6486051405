"""``paintplan calibrate``: the cell file written, kept, or left untouched on bad data."""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmarks.studies.calibration import (
    TRUE_BRUSH,
    bowed,
    grid,
    model_error,
    points_csv,
    render_sheet,
    touch,
    true_pose,
)
from planner.calibrate.sheet import brush_sheet
from planner.cli.main import main
from planner.cli.plan import add_job_options, job_from_args
from robot.cell_file import default_cell_toml, load_cell

W, H = 0.297, 0.210
T = true_pose()


def _write_points(path: Path, xy: np.ndarray, base: np.ndarray) -> Path:
    path.write_text(points_csv(xy, base))
    return path


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_canvas_writes_a_cell_that_loads_with_the_fitted_pose(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = tmp_path / "base.toml"
    base.write_text(default_cell_toml().replace("clearance = 0.008", "clearance = 0.009"))
    xy = grid(W, H, 4, 4)
    pts = _write_points(tmp_path / "points.csv", xy, touch(T, xy, bowed(W, H)))
    out = tmp_path / "cell.toml"
    code, stdout, err = _run(
        ["calibrate", "canvas", str(pts), "-o", str(out), "--config", str(base)], capsys
    )
    assert code == 0, err
    assert "surface: degree 2" in stdout and "residuals" in stdout
    cell = load_cell(out)
    assert not cell.surface.flat
    # The pose written is the fitted pose (to the file's 0.1 um / 1e-6 deg).
    from planner.calibrate.canvas import fit_canvas, read_points

    fit = fit_canvas(read_points(pts), W, H)
    np.testing.assert_allclose(cell.base_T_canvas, fit.base_T_canvas, atol=1e-6)
    assert cell.surface == fit.surface
    # Every other key and every comment of the base file kept.
    old, new = tomllib.loads(base.read_text()), tomllib.loads(out.read_text())
    assert new["clearance"] == 0.009 and new["name"] == "table-calibrated"
    for key in ("table", "brush", "pots", "preset", "payload_mass"):
        assert new[key] == old[key]
    assert {k: v for k, v in new["canvas"].items() if k not in ("origin", "rpy_deg")} == {
        k: v for k, v in old["canvas"].items() if k not in ("origin", "rpy_deg")
    }
    comments = [line for line in base.read_text().splitlines() if line.lstrip().startswith("#")]
    text = out.read_text()
    assert all(c in text for c in comments)
    assert "# bottom-left corner as the painter sees it" in text  # the origin's own comment
    rec = new["calibration"]["canvas"]
    assert rec["source"] == "points.csv" and rec["points"] == 16 and len(rec["sha256"]) == 64


def test_canvas_again_in_place_replaces_the_surface(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    xy = grid(W, H, 4, 4)
    out = tmp_path / "cell.toml"
    bow = _write_points(tmp_path / "bow.csv", xy, touch(T, xy, bowed(W, H)))
    assert _run(["calibrate", "canvas", str(bow), "-o", str(out)], capsys)[0] == 0
    assert "[surface]" in out.read_text()
    four = _write_points(tmp_path / "four.csv", xy[[0, 3, 12, 15]], touch(T, xy[[0, 3, 12, 15]]))
    code, _, err = _run(
        ["calibrate", "canvas", str(four), "-o", str(out), "--config", str(out)], capsys
    )
    assert code == 0, err
    text = out.read_text()
    assert "[surface]" not in text  # it belonged to the old pose
    assert text.count("[calibration.canvas]") == 1 and 'source = "four.csv"' in text
    assert load_cell(out).surface.flat


def _bad_cases(tmp_path: Path) -> dict[str, tuple[str, str]]:
    """name -> (points file content, what the error says)."""
    xy = grid(W, H, 3, 3)
    good = touch(T, xy)
    typo = good.copy()
    typo[4, 1] += 0.003
    far = touch(true_pose(origin=(1.2, 0.0, 0.0)), xy)
    line = xy[:, :1] @ np.array([[1.0, 0.0]])
    return {
        "mistyped": (points_csv(xy, typo), "off the fitted canvas"),
        "collinear": (points_csv(line, touch(T, line)), "collinear"),
        "unreachable": (points_csv(xy, far), "out of reach"),
        "mirrored": (points_csv(xy[:, ::-1], good), "facing away"),
        "two rows": ("\n".join(points_csv(xy, good).splitlines()[:3]), "at least three"),
        "not a number": (points_csv(xy, good).replace("10.000,", "ten,", 1), "not a number"),
        "header": ("x,y,z\n1,2,3\n", "header must be"),
    }


@pytest.mark.parametrize(
    "case",
    ["mistyped", "collinear", "unreachable", "mirrored", "two rows", "not a number", "header"],
)
def test_bad_points_one_line_exit_2_cell_untouched(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    content, says = _bad_cases(tmp_path)[case]
    pts = tmp_path / "points.csv"
    pts.write_text(content)
    cell = tmp_path / "cell.toml"
    cell.write_text(default_cell_toml())
    before = cell.read_bytes()
    code, stdout, err = _run(
        ["calibrate", "canvas", str(pts), "-o", str(cell), "--config", str(cell)], capsys
    )
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("paintplan: error: "), err
    assert says in lines[0]
    assert cell.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cell.toml", "points.csv"]


def test_an_existing_other_file_is_not_replaced_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    xy = grid(W, H, 2, 2)
    pts = _write_points(tmp_path / "p.csv", xy, touch(T, xy))
    out = tmp_path / "other.toml"
    out.write_text("# mine\n")
    code, _, err = _run(["calibrate", "canvas", str(pts), "-o", str(out)], capsys)
    assert code == 2 and "--force" in err and out.read_text() == "# mine\n"
    assert _run(["calibrate", "canvas", str(pts), "-o", str(out), "--force"], capsys)[0] == 0
    assert load_cell(out).name == "table-calibrated"


def test_the_help_says_what_to_touch(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["calibrate", "canvas", "--help"])
    text = capsys.readouterr().out
    for words in ("What to touch", "How many", "residuals", "canvas_x_mm,canvas_y_mm"):
        assert words in text


def test_brush_from_a_scan_and_every_plan_uses_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sheet = brush_sheet(W, H, 0.006)
    scan = tmp_path / "scan.png"
    grey = render_sheet(sheet, missing=(4,), smudged=(9,), seed=3)
    Image.fromarray(np.round(grey * 255).astype(np.uint8)).save(scan)
    out = tmp_path / "cell.toml"
    code, stdout, err = _run(["calibrate", "brush", str(scan), "-o", str(out)], capsys)
    assert code == 0, err
    warnings = [line for line in err.splitlines() if "left out" in line]
    assert len(warnings) == 2 and "stroke 5 " in warnings[0] and "stroke 10 " in warnings[1]
    assert "not found" in warnings[0] and "smudged" in warnings[1]
    doc = tomllib.loads(out.read_text())
    assert doc["calibration"]["brush"]["left_out_strokes"] == "5, 10"
    cell = load_cell(out)
    assert cell.brush_model is not None
    from planner.settings import BrushModel

    fitted = BrushModel.for_cell(cell)
    assert model_error(fitted, TRUE_BRUSH) < 0.1e-3
    # `plan` and `batch` build their job here: the fitted brush is the one planned with.
    p = argparse.ArgumentParser()
    add_job_options(p)
    job = job_from_args(p.parse_args(["--config", str(out)]), None, tmp_path / "plan")
    assert job.plan.brush == fitted
    assert job.record(scan)["calibration"]["brush"]["source"] == "scan.png"


def test_bad_scans_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blank = tmp_path / "blank.png"
    Image.fromarray(np.full((600, 800), 230, np.uint8)).save(blank)
    noise = tmp_path / "noise.png"
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (600, 800)).astype(np.uint8)).save(noise)
    text = tmp_path / "text.png"
    text.write_text("not a picture")
    out = tmp_path / "cell.toml"
    for scan in (blank, noise, text, tmp_path / "missing.png"):
        code, _, err = _run(["calibrate", "brush", str(scan), "-o", str(out)], capsys)
        assert code == 2, err
        assert len(err.strip().splitlines()) == 1 and err.startswith("paintplan: error: ")
        assert not out.exists()


def test_the_sheet_is_a_plan_folder_and_check_names_the_calibration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    xy = np.array([[0.0, 0.0], [W, 0.0], [W, H], [0.0, H]])
    pts = _write_points(tmp_path / "points.csv", xy, touch(T, xy))
    cell = tmp_path / "cell.toml"
    assert _run(["calibrate", "canvas", str(pts), "-o", str(cell)], capsys)[0] == 0
    sheet = tmp_path / "sheet"
    code, stdout, err = _run(
        ["calibrate", "brush", "-o", str(sheet), "--config", str(cell)], capsys
    )
    assert code == 0, err
    doc = json.loads((sheet / "plan.json").read_text())
    assert doc["settings"]["input"] == "brush-sheet.strokes.json"
    assert len(doc["strokes"]) == 27
    assert doc["settings"]["calibration"]["canvas"]["source"] == "points.csv"
    code, stdout, err = _run(["check", str(sheet)], capsys)
    assert code == 0, stdout
    first = stdout.splitlines()[0]
    assert first.startswith("calibration") and "canvas from points.csv" in first
    assert "brush not calibrated" in first
