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

from planner.errors import TimingDefectError
from planner.retime import (
    RetimeSettings,
    check_durations,
    plan_pieces,
    retime,
    retime_pieces,
    times,
)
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
    (prof,) = retime_pieces(pieces, plan, robot, settings)
    assert len(_interior_stalls(prof.sd)) == 0, prof.sd
    # and the sampled timing: the arm does not brake to a near stop mid-piece (it fell to
    # 0.010 rad/s at the samples beside the stall, 0.028 rad/s at least without it)
    speed = np.linalg.norm(retime(plan, robot, settings).qd, axis=1)
    assert speed[1:-1].min() > 0.02


def test_both_solvers_agree_on_the_unstalled_piece(stalled: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = stalled
    a = retime(plan, robot, RetimeSettings(solver="compiled")).duration
    b = retime(plan, robot, RetimeSettings(solver="seidel")).duration
    assert a == pytest.approx(b, rel=1e-3)


def test_a_degenerate_profile_is_a_timing_defect(stalled: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = stalled
    settings = RetimeSettings(solver="compiled")
    (prof,) = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)
    check_durations([prof], robot, settings)  # the real one is fine
    sd = prof.sd.copy()
    sd[-2] = 1e-9  # the collapse the issue found: the last interval takes ~1e6 s
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(prof.grid))
    bad = replace(prof, sd=sd, sdd=sdd, ts=times(prof.grid, sd))
    assert bad.duration > 1e5
    with pytest.raises(TimingDefectError) as err:
        check_durations([prof, bad], robot, settings)
    e = err.value
    assert (e.segment, e.kind, e.stroke) == (0, "paint", 0)
    assert e.duration == pytest.approx(bad.duration) and 0 < e.reference < 1.0
    assert "segment 0 (paint, stroke 0)" in str(e)
