"""The refinement: its grid step against the per-problem rule, the check between gridpoints
against a dense evaluation, rows kept across rounds, the limits held between gridpoints."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from planner.retime import (
    GridPolicy,
    RetimeSettings,
    build_problem,
    plan_pieces,
    refine,
    retime,
    retime_pieces,
)
from planner.retime.refine import LIMIT_SLACK, MIN_STEP, overshoot, refined_grids, solve, stalls
from planner.retime.solvers import solver
from planner.types import JointPlan
from robot.model import RobotModel


def test_refined_grids_equal_the_per_problem_rule() -> None:
    # Per problem: the intervals above the limit and their neighbours, if longer than
    # MIN_STEP, quartered; the new grid np.union1d of the old one and those points; old
    # points keep their index.
    rng = np.random.default_rng(5)
    grids = [np.sort(rng.uniform(0.0, 1.0, n)) for n in (2, 5, 40, 3, 17, 9)]
    grids[4][5] = grids[4][4] + 1e-7  # an interval too short to split
    off = np.concatenate(([0], np.cumsum([len(g) for g in grids])))
    s = np.concatenate(grids)
    pid = np.repeat(np.arange(len(grids)), [len(g) for g in grids])
    ratio = np.where(rng.uniform(size=len(s)) < 0.2, 1.5, 0.5)
    ratio[off[1:] - 1] = 0.0  # (a problem's last entry)
    ratio[off[4] + 4] = 2.0
    ratio[off[3] : off[4]] = 0.5  # a problem that needs nothing
    refined = refined_grids(s, pid, off, ratio)
    assert refined is not None
    s_new, pid_new, src = refined
    f = np.array([0.25, 0.5, 0.75])
    for j, grid in enumerate(grids):
        r = ratio[off[j] : off[j + 1] - 1]
        bad = np.flatnonzero(r > 1.0 + LIMIT_SLACK)
        bad = np.unique(np.clip(np.concatenate((bad - 1, bad, bad + 1)), 0, len(grid) - 2))
        bad = bad[np.diff(grid)[bad] > MIN_STEP]
        mine = s_new[pid_new == j]
        if len(bad) == 0:
            assert len(mine) == 0
            continue
        ref = np.union1d(grid, (grid[bad, None] + f * np.diff(grid)[bad, None]).ravel())
        np.testing.assert_array_equal(mine, ref)
        k = src[pid_new == j]
        old = k >= 0
        np.testing.assert_array_equal(s[k[old]], mine[old])
        assert old.sum() == len(grid)
    assert refined_grids(s, pid, off, np.zeros(len(s))) is None


def test_stalls_flag_both_intervals_of_an_interior_collapse() -> None:
    sd = np.array([0.0, 1.0, 0.01, 1.0, 0.0, 0.0, 2.0, 0.0])
    np.testing.assert_array_equal(
        stalls(sd, np.array([0, 5, 8])), [False, True, True, False, False, False, False, False]
    )


@pytest.mark.parametrize("compiled", [False, True])
def test_overshoot_finds_the_acceleration_peak_between_gridpoints(
    wave: tuple[JointPlan, RobotModel], compiled: bool
) -> None:
    # Independent check of the exact (quadratic) peak: qdd densely in s, ends included,
    # with each interval's own sdd.
    plan, robot = wave
    settings = RetimeSettings(grid=GridPolicy(interval=0.03))  # coarse on purpose
    _, a, _ = settings.limits(robot)
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, compiled)
    peak = 0.0
    fs = np.linspace(0.0, 1.0, 1001)
    for k, prof in enumerate(solve(problem, solver("seidel"), rounds=0)):
        off = np.array([0, len(prof.grid)])
        ratio = overshoot(problem, prof.grid, np.full(len(prof.grid), k), off, prof.sd**2, prof.sd)
        assert ratio[-1] == 0.0
        ds = np.diff(prof.grid)
        sv = (prof.grid[:-1, None] + fs * ds[:, None]).ravel()
        u = np.repeat(prof.sdd, len(fs))
        x = np.repeat(prof.sd[:-1] ** 2, len(fs)) + 2.0 * u * (
            sv - np.repeat(prof.grid[:-1], len(fs))
        )
        assert prof.path is not None
        q2 = prof.path(sv, 1) * u[:, None] + prof.path(sv, 2) * x[:, None]
        brute = (np.abs(q2) / a).max(axis=1).reshape(-1, len(fs)).max(axis=1)
        assert np.all(ratio[:-1] >= brute - 1e-6)  # never below the dense evaluation
        peak = max(peak, float(brute.max()))
    assert peak > 0.9  # the air moves do use their acceleration limits


def test_the_two_checks_between_gridpoints_agree(wave: tuple[JointPlan, RobotModel]) -> None:
    # The compiled kernel (Horner's rule on x) and the profile's (scipy's spline on sd).
    plan, robot = wave
    settings = RetimeSettings(grid=GridPolicy(interval=0.03))
    pieces = plan_pieces(plan, robot, settings)
    a, b = (build_problem(pieces, plan, robot, settings, c) for c in (False, True))
    for k, prof in enumerate(solve(a, solver("seidel"), rounds=0)):
        off, pid = np.array([0, len(prof.grid)]), np.full(len(prof.grid), k)
        r0 = overshoot(a, prof.grid, pid, off, prof.sd**2, prof.sd)
        r1 = overshoot(b, prof.grid, pid, off, prof.sd**2, prof.sd)
        np.testing.assert_allclose(r0, r1, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("compiled", [False, True])
def test_reusing_rows_equals_recomputing_them(
    wave: tuple[JointPlan, RobotModel], compiled: bool
) -> None:
    # A refined grid computes only its new gridpoints' rows: the same profiles, bit for bit,
    # as computing every gridpoint again; and all problems at once as one at a time.
    plan, robot = wave
    settings = RetimeSettings(workers=1)
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, compiled)
    stats: dict[str, float] = {}
    reused = solve(problem, solver("compiled"), stats=stats)
    assert stats["rounds"] > 1 and stats["solves"] > stats["problems"]
    again = solve(problem, solver("compiled"), reuse=False)
    single = [solve(problem, solver("compiled"), np.array([k]))[0] for k in range(len(problem))]
    for a, b, c in zip(reused, again, single, strict=True):
        for name in ("grid", "sd", "sdd", "ts"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            np.testing.assert_array_equal(getattr(a, name), getattr(c, name))


@pytest.mark.parametrize("speed", [0.5])
def test_limits_hold_between_gridpoints_when_fast(speed: float) -> None:
    # Tolerance: 1e-4 relative (the refinement stops within ~1e-6); the validator allows 1e-3.
    from tests.planner.retime.conftest import wave_plan

    plan, robot = wave_plan()
    settings = RetimeSettings(tcp_speed=speed, tcp_acceleration=20.0)
    v, a, _ = settings.limits(robot)
    traj = retime(plan, robot, settings)
    assert np.max(np.abs(traj.qd) / v) <= 1 + 1e-4
    assert np.max(np.abs(traj.qdd) / a) <= 1 + 1e-4
    for prof in retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings):
        if prof.path is None:
            continue
        t = np.linspace(0.0, prof.duration, 20 * len(prof.grid))
        _, _, qd, qdd = prof.evaluate(t)
        assert np.max(np.abs(qd) / v) <= 1 + 1e-4
        assert np.max(np.abs(qdd) / a) <= 1 + 1e-4


def test_a_coarse_grid_keeps_the_limits_between_gridpoints(
    wave: tuple[JointPlan, RobotModel],
) -> None:
    # Tolerance 1e-4 relative, as for the fine grid; checked 40 times per grid interval.
    plan, robot = wave
    fine = RetimeSettings(grid=GridPolicy(interval=None), tcp_speed=0.2)
    coarse = RetimeSettings(grid=GridPolicy(interval=0.02), tcp_speed=0.2)
    v, a, _ = fine.limits(robot)
    counts = {}
    for label, settings in (("fine", fine), ("coarse", coarse)):
        counts[label] = 0
        for prof in retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings):
            if prof.path is None:
                continue
            counts[label] += len(prof.grid)
            _, _, qd, qdd = prof.evaluate(np.linspace(0.0, prof.duration, 40 * len(prof.grid)))
            assert np.max(np.abs(qd) / v) <= 1 + 1e-4
            assert np.max(np.abs(qdd) / a) <= 1 + 1e-4
    assert counts["coarse"] < counts["fine"]


@pytest.mark.parametrize(("excess", "level"), [(5e-4, "INFO"), (2e-3, "WARNING")])
def test_an_excess_left_warns_only_beyond_the_validator_tolerance(
    wave: tuple[JointPlan, RobotModel],
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    excess: float,
    level: str,
) -> None:
    """An excess the refinement cannot remove is logged; a warning only above the
    validator's default limit tolerance (1e-3), below it a note."""
    plan, robot = wave
    settings = RetimeSettings()
    problem = build_problem(plan_pieces(plan, robot, settings), plan, robot, settings, False)
    monkeypatch.setattr(refine, "overshoot", lambda problem, s, *a: np.full(len(s), 1 + excess))
    with caplog.at_level(logging.INFO, logger="planner.retime"):
        solve(problem, solver("seidel"), np.array([1]), rounds=0)
    records = [r for r in caplog.records if "between TOPP-RA gridpoints" in r.getMessage()]
    assert [r.levelname for r in records] == [level]
    assert "segment" in records[0].getMessage()
