"""The first grids: the batched spread (numpy and compiled) against the per-path rule,
the density following the speed and the curvature, no sliver beside a knot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.retime import GridPolicy, RetimeSettings, gridpoints, joint_path
from planner.retime.grid import EXTRA_GAP, GRID_MIN_GAP, first_grids, spread_grids
from planner.retime.spline import Spline, SplineTable
from planner.types import JointPlan


def _spread(
    policy: GridPolicy, knots: np.ndarray, rho: np.ndarray, extra: np.ndarray
) -> np.ndarray:
    """The per-path rule (the batched kernel's reference): ``rho`` per knot interval at
    least ``per_waypoint / ds``, its running sum spread evenly over the rounded-up count,
    the waypoints joined (a point within GRID_MIN_GAP of one gives way to it), then the
    extra points farther than EXTRA_GAP of the length from the grid."""
    ds = np.diff(knots)
    s_end = float(knots[-1])
    rho = np.maximum(rho, policy.per_waypoint / ds)
    cum = np.concatenate(([0.0], np.cumsum(rho * ds)))
    n = int(np.clip(math.ceil(cum[-1] - 1e-9), policy.min_intervals, policy.max_intervals))
    grid = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, knots)
    if policy.per_waypoint > 0:
        j = np.clip(np.searchsorted(knots, grid), 1, len(knots) - 1)
        near = np.minimum(grid - knots[j - 1], knots[j] - grid) <= GRID_MIN_GAP
        grid = np.union1d(grid[~near], knots)
        grid = grid[np.concatenate(([True], np.diff(grid) > 1e-9 * max(s_end, 1e-9)))]
    grid[0], grid[-1] = 0.0, s_end
    extra = extra[(extra > 0.0) & (extra < grid[-1])]
    if len(extra):
        j = np.clip(np.searchsorted(grid, extra), 1, len(grid) - 1)
        gap = np.minimum(extra - grid[j - 1], grid[j] - extra)
        grid = np.union1d(grid, extra[gap > EXTRA_GAP * grid[-1]])
    return grid


def _cases(seed: int) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    knots, rhos, extras = [], [], []
    for n in (2, 3, 9, 60, 200, 5):
        kn = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-4, 0.05, n - 1))))
        knots.append(kn)
        rhos.append(rng.uniform(1.0, 3e3, n - 1))
        e = rng.uniform(-0.01, kn[-1] + 0.01, rng.integers(0, 4))
        if n == 60:  # one right on a knot, one within the gap tolerance of another
            e = np.concatenate((e, [kn[7], kn[20] + 1e-9]))
        extras.append(e)
    knots.append(np.array([0.0, 1e-3, 1.0]))  # a spread point 5e-9 before the knot 1e-3
    rhos.append(np.array([1e3, (3.0 - 2e-5) / (1.0 - 1e-3)]))
    extras.append(np.zeros(0))
    return knots, rhos, extras


@pytest.mark.parametrize("per_waypoint", [1.0, 0.0])
@pytest.mark.parametrize("compiled", [False, True])
def test_batched_grids_equal_the_per_path_rule(per_waypoint: float, compiled: bool) -> None:
    policy = GridPolicy(per_waypoint=per_waypoint)
    knots, rhos, extras = _cases(11)
    knot_off = np.concatenate(([0], np.cumsum([len(k) for k in knots])))
    extra_off = np.concatenate(([0], np.cumsum([len(e) for e in extras])))
    grids, off = spread_grids(policy, np.concatenate(knots), knot_off, np.concatenate(rhos),
                              np.concatenate(extras), extra_off, compiled)  # fmt: skip
    for j, (kn, rho, e) in enumerate(zip(knots, rhos, extras, strict=True)):
        np.testing.assert_array_equal(grids[off[j] : off[j + 1]], _spread(policy, kn, rho, e))


def test_the_length_rule_of_many_paths_equals_each_alone() -> None:
    rng = np.random.default_rng(5)
    paths = []
    for n in (2, 7, 40):
        knots = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-3, 0.05, n - 1))))
        paths.append(Spline(knots, np.cumsum(rng.normal(size=(n, 6)) * 0.01, axis=0)))
    policy = GridPolicy(interval=None)
    grids, off = first_grids(policy, SplineTable.of(paths), None, None, np.zeros(0),
                             np.zeros(len(paths) + 1, dtype=int), False)  # fmt: skip
    for j, p in enumerate(paths):
        curv = np.linalg.norm(p(p.knots, 2), axis=1)
        rho_k = np.maximum(1.0 / policy.max_step, np.sqrt(curv / (2.0 * policy.chord_tol)))
        ref = _spread(policy, p.knots, np.maximum(rho_k[:-1], rho_k[1:]), np.zeros(0))
        np.testing.assert_array_equal(grids[off[j] : off[j + 1]], ref)
        np.testing.assert_array_equal(gridpoints(policy, p), ref)


def test_the_time_rule_spaces_by_the_speed_the_limits_allow(wave: tuple[JointPlan, object]) -> None:
    # One gridpoint per `interval` of motion at the speed the limits allow: a slow path
    # (a cap of 0.1 / s) gets evenly more gridpoints than the joint limits alone give.
    plan, robot = wave
    policy = GridPolicy(interval=0.01, per_waypoint=0.0)
    v, a, _ = RetimeSettings().limits(robot)  # type: ignore[arg-type]
    travel = next(s for s in plan.segments if s.kind == "travel")
    path, knots, _ = joint_path(travel.q)
    assert path is not None
    g = gridpoints(policy, path, (v, a))
    capped = gridpoints(policy, path, (v, a), np.full(len(knots) - 1, 0.1))
    with np.errstate(divide="ignore"):
        sd_v = np.min(v / np.abs(path(knots, 1)), axis=1)  # velocity-limited sd per knot
    assert np.max(np.diff(g)) <= 0.01 * sd_v.max() * (1 + 1e-9)
    np.testing.assert_allclose(np.diff(capped), knots[-1] / (len(capped) - 1), rtol=1e-6)
    assert len(capped) - 1 == int(np.ceil(knots[-1] / (0.01 * 0.1) - 1e-9))


def test_the_length_rule_follows_length_and_curvature(wave: tuple[JointPlan, object]) -> None:
    plan, _ = wave
    policy = GridPolicy(per_waypoint=0.0, interval=None)
    travel = next(s for s in plan.segments if s.kind == "travel")
    line, _, _ = joint_path(travel.q[[0, -1]])  # a joint-space line
    assert line is not None
    g = gridpoints(policy, line)
    assert len(g) - 1 == max(policy.min_intervals, int(np.ceil(g[-1] / policy.max_step)))
    paint = next(s for s in plan.segments if s.kind == "paint")
    path, knots, _ = joint_path(paint.q)
    assert path is not None
    g2 = gridpoints(policy, path)
    assert np.all(np.diff(g2) > 0) and g2[0] == 0.0 and g2[-1] == knots[-1]
    # denser where the path bends: the smallest interval sits near the most curved knot
    curv = np.linalg.norm(path(knots, 2), axis=1)
    i = int(np.argmin(np.diff(g2)))
    assert curv[np.clip(np.searchsorted(knots, g2[i]), 0, len(knots) - 1)] > np.median(curv)
    assert len(gridpoints(GridPolicy(fixed=57), path)) == 57


def test_a_first_grid_has_no_sliver_next_to_a_knot() -> None:
    # A spread point 5e-9 rad before a waypoint knot left toppra an interval whose
    # constraints had no feasible set ("not controllable"); such points give way.
    kn = np.array([0.0, 1e-3, 1.0])
    rho = np.array([1e3, (3.0 - 2e-5) / (1.0 - 1e-3)])
    grid, _ = spread_grids(GridPolicy(per_waypoint=1.0), kn, np.array([0, 3]), rho, np.zeros(0),
                           np.zeros(2, dtype=int), False)  # fmt: skip
    assert np.diff(grid).min() > GRID_MIN_GAP
    assert 1e-3 in grid and grid[0] == 0.0 and grid[-1] == 1.0


def test_bad_grid_settings() -> None:
    from planner.errors import SettingsError

    for kw in ({"max_step": 0.0}, {"fixed": 1}, {"interval": 0.0}, {"min_intervals": 0}):
        with pytest.raises(SettingsError):
            GridPolicy(**kw)  # type: ignore[arg-type]
