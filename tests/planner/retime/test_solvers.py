"""The two solvers on the same rows: a closed-form profile, each other on a plan's problems,
and a problem without a solution named."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.errors import SegmentRetimingError
from planner.retime import RetimeSettings, build_problem, plan_pieces, retime
from planner.retime.problem import Rows, point_data
from planner.retime.refine import solve
from planner.retime.solvers import solver
from planner.types import JointPlan
from robot.model import RobotModel

SOLVERS = ("compiled", "seidel")


@pytest.mark.parametrize("name", SOLVERS)
def test_a_known_profile(wave: tuple[JointPlan, RobotModel], name: str) -> None:
    # Independent check on problems with a closed-form answer: q(s) = s e_1 (|q'| = 1,
    # q'' = 0), only |sdd| <= a_1 and sd <= v: the bang-coast-bang profile
    # x(s) = min(2 a s, v^2, 2 a (L - s)), three lengths solved in one call.
    plan, robot = wave
    settings = RetimeSettings()
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, False)
    v_lim, a_lim, _ = settings.limits(robot)
    a, v = float(a_lim[0]), 0.5 * float(v_lim[0])
    grids = [np.linspace(0.0, L, n) for L, n in ((0.3, 31), (2.0, 201), (5.0, 101))]
    off = np.concatenate(([0], np.cumsum([len(g) for g in grids])))
    s = np.concatenate(grids)
    G = len(s)
    qs = np.zeros((G, 6))
    qs[:, 0] = 1.0
    z6, z3 = np.zeros((G, 6)), np.zeros((G, 3))
    rows = Rows(qs, z6, z6, z6, z6, z3, z3, np.full(G, v**2), np.zeros(G, dtype=bool))
    x, sd, failures = solver(name)(problem, np.arange(3), s, off, rows)
    assert failures == []
    for k, g in enumerate(grids):
        exact = np.minimum(np.minimum(2 * a * g, v**2), 2 * a * (g[-1] - g))
        np.testing.assert_allclose(x[off[k] : off[k + 1]], exact, atol=1e-6 * v**2)
        np.testing.assert_allclose(sd[off[k] : off[k + 1]] ** 2, exact, atol=1e-6 * v**2)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("torque_scale", [1.0, 0.3])
def test_both_solvers_give_the_same_path_velocity(
    wave: tuple[JointPlan, RobotModel], compiled: bool, torque_scale: float
) -> None:
    # Every problem of a plan (paint, lift-off, travel, touch-down; TCP speed, TCP and joint
    # acceleration, torque), the same rows on the same first grid: sd within 1e-6 of the
    # problem's largest in the median (toppra's seidel LP and the exact interval ends
    # differ by round-off; at a pinched controllable set a tie-break may move one
    # gridpoint by more, bounded by 1e-3).
    plan, robot = wave
    settings = RetimeSettings(torque_scale=torque_scale, workers=1)
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, compiled)
    ours = solve(problem, solver("compiled"), rounds=0)
    ref = solve(problem, solver("seidel"), rounds=0)
    _, _, tau_lim = settings.limits(robot)
    worst_torque = 0.0
    for k, (a, b) in enumerate(zip(ours, ref, strict=True)):
        np.testing.assert_array_equal(a.grid, b.grid)
        err = np.abs(a.sd - b.sd) / float(b.sd.max())
        assert np.median(err) < 1e-6 and err.max() < 1e-3
        r = point_data(problem, np.full(len(b.grid), k), b.grid)
        u = np.append(b.sdd, 0.0)
        tau = r.ta * u[:, None] + r.tb * (b.sd**2)[:, None] + r.tc
        worst_torque = max(worst_torque, float((np.abs(tau) / tau_lim).max()))
    if torque_scale < 1.0:
        assert worst_torque > 0.99  # the torque rows bind: they were compared too
    np.testing.assert_allclose(
        sum(p.duration for p in ours), sum(p.duration for p in ref), rtol=1e-6
    )


def test_both_solvers_time_a_plan_alike(wave: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = wave
    ours = retime(plan, robot, RetimeSettings(solver="compiled"))
    ref = retime(plan, robot, RetimeSettings(workers=1, solver="seidel"))
    assert abs(ours.t[-1] - ref.t[-1]) <= 1e-6 * ref.t[-1]
    assert len(ours.t) == len(ref.t)
    np.testing.assert_allclose(ours.q, ref.q, atol=1e-5)  # rad: the same motion


@pytest.mark.parametrize("name", SOLVERS)
def test_an_infeasible_piece_is_named(wave: tuple[JointPlan, RobotModel], name: str) -> None:
    # Gravity alone exceeds the torque limits: no parametrisation, the first piece named.
    plan, robot = wave
    with pytest.raises(SegmentRetimingError, match=r"segment 0 \(.*\): TOPP-RA found no"):
        retime(plan, robot, RetimeSettings(torque_scale=0.01, solver=name, workers=1))


def test_auto_picks_the_solver_by_plan_size(wave: tuple[JointPlan, RobotModel]) -> None:
    # "auto": toppra below COMPILED_MIN_PIECES pieces (no compile wait on small plans), the
    # compiled solver from there on; an explicit solver at any size.
    from planner.retime import COMPILED_MIN_PIECES, solver_for

    plan, robot = wave
    auto = RetimeSettings(workers=1)
    assert solver_for(auto, COMPILED_MIN_PIECES - 1) == "seidel"
    assert solver_for(auto, COMPILED_MIN_PIECES) == "compiled"
    assert solver_for(replace(auto, solver="compiled"), 1) == "compiled"
    assert solver_for(replace(auto, solver="seidel"), 10**6) == "seidel"
    ours = retime(plan, robot, auto)
    np.testing.assert_array_equal(ours.q, retime(plan, robot, replace(auto, solver="seidel")).q)
