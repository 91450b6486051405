"""Joint paths: the not-a-knot spline against scipy's and toppra's, one spline against many
solved at once, and the table's evaluations against the splines' own (bit for bit where the
arithmetic is the same)."""

from __future__ import annotations

import numpy as np
import pytest
import toppra
from scipy.interpolate import CubicSpline

from planner.retime.spline import (
    Spline,
    SplineTable,
    cubic_coefficients,
    evaluate,
    evaluate_ppoly,
    joint_path,
    knot_derivatives,
    locate,
    not_a_knot_slopes,
)


def _splines(seed: int, sizes: tuple[int, ...]) -> list[Spline]:
    rng = np.random.default_rng(seed)
    out = []
    for n in sizes:
        x = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-4, 0.1, n - 1))))  # uneven knots
        out.append(Spline(x, rng.normal(size=(n, 6))))
    return out


@pytest.mark.parametrize("n", [2, 3, 4, 7, 300])
def test_spline_equals_scipys_and_toppras(n: int) -> None:
    (ours,) = _splines(n, (n,))
    x, y = ours.waypoints
    s = np.linspace(0.0, x[-1], 777)
    ref = toppra.SplineInterpolator(x, y)
    for order in (0, 1, 2):
        scale = max(float(np.abs(ref(s, order)).max()), 1.0)
        np.testing.assert_allclose(ours(s, order), ref(s, order), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(ours(s), CubicSpline(x, y)(s), rtol=0, atol=1e-12 * scale)


def test_many_splines_solved_at_once_equal_each_alone() -> None:
    # One block-diagonal system: the same rows, so each spline's slopes are its own solve's
    # (to round-off: the solver pivots per block).
    paths = _splines(1, (4, 9, 60, 5))
    x = np.concatenate([p.knots for p in paths])
    y = np.concatenate([p.waypoints[1] for p in paths])
    start = np.concatenate(([0], np.cumsum([len(p.knots) for p in paths])[:-1]))
    slopes = not_a_knot_slopes(x, y, start)
    for p, a in zip(paths, start.tolist(), strict=True):
        alone = not_a_knot_slopes(*p.waypoints)
        np.testing.assert_allclose(slopes[a : a + len(p.knots)], alone, rtol=1e-12, atol=1e-12)
    iv = np.flatnonzero(np.diff(x) > 0)
    coef = cubic_coefficients(x, y, slopes, iv)
    assert coef.shape == (4, len(iv), 6)
    with pytest.raises(ValueError, match="at least 4 knots"):
        not_a_knot_slopes(x[:7], y[:7], np.array([0, 4]))


def test_joint_path_merges_duplicates_and_ends_on_the_last_waypoint() -> None:
    rng = np.random.default_rng(4)
    q = np.cumsum(rng.normal(size=(8, 6)) * 0.05, axis=0)
    dup = np.concatenate([q[:1], q[:1], q, q[-1:] + 1e-12])
    path, knots, group = joint_path(dup)
    assert path is not None and len(knots) == len(q)
    np.testing.assert_array_equal(group, [0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 7])
    np.testing.assert_array_equal(path.waypoints[1][-1], dup[-1])  # it ends exactly there
    still, knots, _ = joint_path(np.repeat(q[:1], 3, axis=0))
    assert still is None and len(knots) == 1


def test_table_evaluations_equal_the_splines() -> None:
    paths = _splines(2, (2, 3, 4, 40))
    table = SplineTable.of(paths)
    qs, qss = knot_derivatives(table)
    np.testing.assert_array_equal(qs, np.concatenate([p(p.knots, 1) for p in paths]))
    np.testing.assert_array_equal(qss, np.concatenate([p(p.knots, 2) for p in paths]))
    rng = np.random.default_rng(0)
    pid = rng.integers(0, len(paths), 500)
    s = np.array([rng.uniform(0.0, paths[k].knots[-1]) for k in pid])
    s[:4] = [paths[k].knots[1] for k in pid[:4]]  # on knots
    ref = np.array([paths[k](s[i]) for i, k in enumerate(pid)])
    np.testing.assert_array_equal(evaluate_ppoly(table, pid, s), ref)  # scipy's arithmetic
    ours = evaluate(table, pid, s, compiled=False)
    for order in (0, 1, 2):
        ref = np.array([paths[k](s[i], order) for i, k in enumerate(pid)])
        np.testing.assert_allclose(ours[order], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    for a, b in zip(ours, evaluate(table, pid, s, compiled=True), strict=True):
        np.testing.assert_array_equal(a, b)  # numpy and compiled: the same bits
    right, left = ours[3], ours[4]
    for i, k in enumerate(pid):
        kn = paths[k].knots
        assert right[i] == min(np.searchsorted(kn, s[i], side="right") - 1, len(kn) - 2)
        assert left[i] == max(min(np.searchsorted(kn, s[i], side="left") - 1, len(kn) - 2), 0)


def test_locate_is_searchsorted_per_spline() -> None:
    rng = np.random.default_rng(5)
    sizes = rng.integers(2, 40, 25)
    v = np.concatenate([np.sort(np.round(rng.uniform(0.0, 5.0, n), 1)) for n in sizes])  # ties
    off = np.concatenate(([0], np.cumsum(sizes)))
    pid = rng.integers(0, len(sizes), 2000)
    x = np.round(rng.uniform(-1.0, 6.0, len(pid)), 1)  # on knots, and beyond both ends
    x[:3] = [np.nan, np.inf, -np.inf]
    for strict, side in ((False, "right"), (True, "left")):
        ref = [
            np.clip(np.searchsorted(v[off[p] : off[p + 1]], x[k], side=side) - 1, 0, sizes[p] - 2)
            for k, p in enumerate(pid)
        ]
        np.testing.assert_array_equal(locate(v, off, pid, x, strict), ref)
    assert len(locate(v, off, pid[:0], x[:0], False)) == 0
