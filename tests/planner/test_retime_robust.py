"""Retiming never stalls inside a piece, and a degenerate timing is an error, not a sample count.

The fixture ``data/stalled_paint_piece.npz`` is a 12-waypoint piece of a stroke of the cat
photo in paint mode (``skimage.data.chelsea()``, default settings), on which both solvers
stopped the brush at an interior gridpoint: TOPP-RA's greedy forward pass ran at the top of a
controllable set whose one-step reachable set shrinks as the speed grows (the TCP
acceleration rows where ``p''`` is large beside a small ``p'``), and the next gridpoint had to
be passed at rest.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import planner.retime as rt
from planner.errors import InputTooLargeError, TimingDefectError
from planner.retime import RetimeSettings, check_durations, plan_pieces, retime, retime_pieces
from planner.types import JointPlan, PathSegment
from robot.cell import default_cell
from robot.model import RobotModel
from strokes.types import Drawing

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def stalled() -> tuple[JointPlan, RobotModel]:
    cell = default_cell()
    d = np.load(DATA / "stalled_paint_piece.npz")
    seg = PathSegment("paint", 0, d["q"], d["tcp"], d["press"])
    drawing = Drawing(cell.canvas.width, cell.canvas.height, ())
    return JointPlan(drawing, cell, (seg,)), RobotModel.for_cell(cell)


def _interior_stalls(sd: np.ndarray) -> np.ndarray:
    inner = sd[1:-1]
    return np.flatnonzero(inner < 0.05 * np.maximum(sd[:-2], sd[2:])) + 1


@pytest.mark.parametrize("solver", ["compiled", "seidel"])
def test_no_stop_inside_a_piece(stalled: tuple[JointPlan, RobotModel], solver: str) -> None:
    plan, robot = stalled
    settings = RetimeSettings(solver=solver)
    pieces = plan_pieces(plan, robot, settings)
    assert len(pieces) == 1
    if solver == "compiled":
        prof = retime_pieces(pieces, plan, robot, settings)[0]
    else:
        common, _, _ = rt.segment_constraints(robot, settings)
        prof = rt.retime_piece(pieces[0], plan, robot, settings, common)
    assert len(_interior_stalls(prof.sd)) == 0, prof.sd
    # and the sampled timing: the arm does not brake to a near stop mid-piece (it fell to
    # 0.010 rad/s at the samples beside the stall, 0.028 rad/s at least without it)
    traj = retime(plan, robot, settings)
    speed = np.linalg.norm(traj.qd, axis=1)
    assert speed[1:-1].min() > 0.02


def test_both_solvers_agree_on_the_unstalled_piece(stalled: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = stalled
    a = retime(plan, robot, RetimeSettings(solver="compiled")).duration
    b = retime(plan, robot, RetimeSettings(solver="seidel")).duration
    assert a == pytest.approx(b, rel=1e-3)


def test_a_degenerate_profile_is_a_timing_defect(stalled: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = stalled
    settings = RetimeSettings(solver="compiled")
    prof = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)[0]
    check_durations([prof], robot, settings)  # the real one is fine
    sd = prof.sd.copy()
    sd[-2] = 1e-9  # the collapse the issue found: the last interval takes ~1e6 s
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(prof.grid))
    bad = replace(prof, sd=sd, sdd=sdd, ts=rt._times(prof.grid, sd))
    assert bad.duration > 1e5
    with pytest.raises(TimingDefectError) as err:
        check_durations([prof, bad], robot, settings)
    e = err.value
    assert (e.segment, e.kind, e.stroke) == (0, "paint", 0)
    assert e.duration == pytest.approx(bad.duration) and 0 < e.reference < 1.0
    assert "segment 0 (paint, stroke 0)" in str(e)


def test_sampling_refuses_a_trajectory_beyond_the_limit(
    stalled: tuple[JointPlan, RobotModel], monkeypatch: pytest.MonkeyPatch
) -> None:
    plan, robot = stalled
    settings = RetimeSettings(solver="compiled")
    prof = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)[0]
    n = int(prof.duration / settings.dt)
    monkeypatch.setattr(rt, "MAX_SAMPLES", n - 1)
    with pytest.raises(InputTooLargeError, match="more than the"):
        rt.sample_profiles([prof], robot, settings.dt, plan.cell.base_T_canvas, plan=plan)
    monkeypatch.setattr(rt, "MAX_SAMPLES", n + 2)
    assert len(rt.sample_profiles([prof], robot, settings.dt, plan.cell.base_T_canvas, plan=plan).t)


def test_a_painting_longer_than_a_plan_supports_is_refused_before_planning(
    tmp_path: Path,
) -> None:
    """300 strokes across A4 (89 m of paint) at 8 mm/s: 3.1 h of painting alone, more than
    the 2.8 h (MAX_SAMPLES at 4 ms) a trajectory may hold; refused at once, nothing written."""
    import strokes
    from planner.cli.main import main
    from strokes.types import Stroke

    cell = default_cell()
    y = np.linspace(0.01, 0.2, 300)
    rows = [Stroke(np.array([[0.005, v], [0.292, v]]), 0.002) for v in y]
    src = strokes.write_strokes_json(
        Drawing(cell.canvas.width, cell.canvas.height, tuple(rows)), tmp_path / "long.json"
    )
    out = tmp_path / "out"
    assert main(["-q", "plan", str(src), "-o", str(out), "--paint-speed", "8mm/s"]) == 2
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [src]
