"""One tiny case through the benchmark suite's machinery, so the benchmark code cannot rot.

No timing is asserted: only that every stage runs, the figures are sane and the outputs
(JSON, Markdown, plots) are written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmarks.__main__ import quality_failures
from benchmarks.micro.scaling import fit_exponent, serpentine_drawing
from benchmarks.suite.baselines import has_pink
from benchmarks.suite.cases import CASES, QUICK, Case, case_by_name
from benchmarks.suite.metrics import as_painted, jerk_integral
from benchmarks.suite.report import machine, markdown, plot_cycle_times, write_json
from planner.settings import PlanSettings
from planner.types import SegmentTiming, Trajectory
from robot.cell import default_cell
from strokes.types import Drawing, Stroke


def _tiny(folder: Path) -> tuple[Drawing, Path | None]:
    del folder
    strokes = (
        Stroke(np.array([[0.12, 0.10], [0.16, 0.10]]), 0.002),
        Stroke(np.array([[0.16, 0.12], [0.14, 0.13], [0.12, 0.12]]), 0.002),
    )
    return Drawing(0.297, 0.21, strokes), None


@pytest.fixture(scope="module")
def result() -> dict:
    from benchmarks.suite.run import run_case

    case = Case("tiny", "test", _tiny)
    baselines = ("dls", "cvxpy", "closed_form") + (("pink",) if has_pink() else ())
    res = run_case(case, baselines, repeats=1)
    res["clearance"] = case.cell.clearance
    return res


def test_paintplan_succeeds_and_measures(result: dict) -> None:
    p = result["paintplan"]
    assert p["success"] and p["valid"] and p["skipped_parts"] == 0
    assert 0 <= p["max_tracking_error"] <= 1e-4
    assert p["rms_tracking_error"] <= p["max_tracking_error"]
    assert p["min_clearance"] >= result["clearance"]
    assert 0 < p["paint_time"] < p["cycle_time"]
    assert p["paint_time"] + p["travel_time"] == pytest.approx(p["cycle_time"])
    assert p["pen_up_travel"] > 0 and p["joint_path_length"] > 0
    # A timed motion has jerk (rest-to-rest segments ramp their accelerations); 0 or inf
    # would be a metric computed on nothing or on a broken time column.
    assert 0 < p["jerk_integral"] < math.inf
    assert 0 < p["similarity"]["painted"] <= 1
    assert set(p["timings"]) == {"strokes", "plan", "retime", "validate"}
    assert p["waypoints"] > 0 and p["qp_steps"] > 0
    assert quality_failures([result]) == []


def test_baselines_run_through_the_validator(result: dict) -> None:
    b = result["baselines"]
    assert "error" not in b["cvxpy"] and "error" not in b["closed_form"], b
    # The same QP by another backend paints the same strokes.
    assert b["cvxpy"]["success"]
    assert b["cvxpy"]["cycle_time"] == pytest.approx(result["paintplan"]["cycle_time"], rel=0.02)
    # The constant-speed baseline jumps to speed: the validator must see it.
    assert not b["dls"]["valid"]
    assert "velocity_jump" in b["dls"]["violation_kinds"]
    for entry in b.values():
        if "ratios" in entry:
            assert set(entry["ratios"]) == {
                "max_tracking_error", "min_clearance", "cycle_time", "planning_time",
            }  # fmt: skip


def test_report_outputs(result: dict, tmp_path: Path) -> None:
    data = {
        "quick": True,
        "started": "now",
        "wall_time": 1.0,
        "machine": machine(),
        "cases": [result],
        "scaling": {
            "waypoints": {"n": [1e3, 1e4], "time": [1.0, 9.0], "exponent": 0.95},
        },
        "failures": [],
    }
    path = write_json(data, tmp_path / "latest.json")
    assert json.loads(path.read_text())["cases"][0]["case"] == "tiny"
    md = markdown(data)
    assert "| tiny |" in md and "dls" in md and "p = 0.95" in md
    plot_cycle_times([result], tmp_path / "cycle_time.png")
    with Image.open(tmp_path / "cycle_time.png") as im:
        assert im.format == "PNG" and im.size == (720, 504)  # figsize (6, 4.2) at 120 dpi
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3)
    # Not a blank canvas: paintplan's bar is drawn in matplotlib's first colour (C0).
    assert np.any(np.all(rgb == (0x1F, 0x77, 0xB4), axis=1))


def test_jerk_integral_of_a_smooth_ramp_is_zero() -> None:
    t = np.arange(0.0, 1.0, 0.004)
    qdd = np.full((len(t), 6), 0.5)
    q = 0.25 * t[:, None] ** 2 * np.ones(6)
    zeros = np.zeros(len(t))
    traj = Trajectory(t, q, 0.5 * t[:, None] * np.ones(6), qdd, 0 * q, zeros - 1, ())
    assert jerk_integral(traj) == 0.0
    qdd[len(t) // 2 :] = -0.5  # one jump of 1 rad/s^2 per joint: 6 * (1/dt)^2 * dt
    assert jerk_integral(traj) == pytest.approx(6 / 0.004)


def test_as_painted_of_an_unlabelled_trajectory_is_empty() -> None:
    cell, brush = default_cell(), PlanSettings().brush
    drawing, _ = _tiny(Path("."))
    # A trajectory resting at the rest pose, unlabelled: nothing painted.
    q = np.zeros((3, 6))
    traj = Trajectory(
        np.array([0.0, 0.004, 0.008]), q, q, q, q, np.array([-1, -1, -1]),
        (SegmentTiming("travel", None, 0.0, 0.008),),
    )  # fmt: skip
    assert as_painted(traj, drawing, cell, brush).strokes == ()


def test_cases_and_helpers() -> None:
    assert {c.name for c in QUICK} <= {c.name for c in CASES}
    assert case_by_name("line_art").quick
    with pytest.raises(ValueError, match="unknown case"):
        case_by_name("nope")
    p, _ = fit_exponent([10, 100, 1000], [1.0, 10.0, 100.0])
    assert p == pytest.approx(1.0)
    d = serpentine_drawing(3, 0.6)
    lengths = [float(np.sum(np.linalg.norm(np.diff(s.points, axis=0), axis=1))) for s in d.strokes]
    assert lengths == pytest.approx([0.6] * 3, abs=0.005)  # plus the rises between rows
