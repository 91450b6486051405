"""Douglas-Peucker thinning (planner.io.decimate) against a per-sample brute-force check."""

from __future__ import annotations

import numpy as np
import pytest

from planner.io.decimate import chord_distance2, lerp_distance2, split_keep


def _walk(n: int, dim: int, seed: int) -> np.ndarray:
    """A smooth random path with corners (cumulative sums of a random walk's velocity)."""
    rng = np.random.default_rng(seed)
    v = np.cumsum(rng.normal(size=(n, dim)), axis=0) * 1e-4
    v[rng.integers(0, n, 5)] *= -3.0  # a few kinks
    return np.cumsum(v, axis=0)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    u = 0.0 if not d.any() else min(max(float((p - a) @ d / (d @ d)), 0.0), 1.0)
    return float(np.linalg.norm(p - a - u * d))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_dropped_sample_is_within_the_tolerance_of_its_chord(seed: int) -> None:
    p = _walk(3000, 3, seed)
    tol = 2e-3
    bounds = np.array([0, 700, 701, 1800, 2999])  # a one-sample interval too
    keep = split_keep(bounds[:-1], bounds[1:], chord_distance2(p), tol)
    assert set(bounds) <= set(keep.tolist())
    assert np.all(np.diff(keep) > 0)
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        for i in range(a + 1, b):
            assert _segment_distance(p[i], p[a], p[b]) <= tol + 1e-15
    # Thinned, and not more than a brute-force greedy (farthest next sample that fits) would
    # keep by much: Douglas-Peucker is not optimal, but close.
    greedy = [0]
    while greedy[-1] < len(p) - 1:
        a = greedy[-1]
        limit = next(int(x) for x in bounds if x > a)
        b = a + 1
        while b + 1 <= limit and all(
            _segment_distance(p[i], p[a], p[b + 1]) <= tol for i in range(a + 1, b + 1)
        ):
            b += 1
        greedy.append(b)
    assert len(keep) < len(p) / 5
    assert len(keep) <= 1.6 * len(greedy)


def test_time_interpolation_and_the_longest_gap() -> None:
    t = np.arange(2001) * 0.004
    pts = np.stack([_walk(2001, 3, 5), _walk(2001, 3, 6)], axis=1)  # (N, 2, 3)
    tol, gap = 1e-3, 0.5
    keep = split_keep(
        np.array([0]), np.array([2000]), lerp_distance2(t, pts, chunk=100), tol,
        too_long=lambda a, b: t[b] - t[a] > gap,
    )  # fmt: skip
    assert np.all(np.diff(t[keep]) <= gap + 1e-12)
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        for i in range(a + 1, b):
            u = (t[i] - t[a]) / (t[b] - t[a])
            lin = pts[a] + u * (pts[b] - pts[a])
            assert np.max(np.linalg.norm(pts[i] - lin, axis=1)) <= tol + 1e-15
    # A straight line at constant speed needs only the gap splits.
    line = np.stack([t, -t, 0 * t], axis=1)[:, None, :]
    keep = split_keep(np.array([0]), np.array([2000]), lerp_distance2(t, line), 1e-9,
                      too_long=lambda a, b: t[b] - t[a] > 2.0)  # fmt: skip
    assert keep.tolist() == [0, 500, 1000, 1500, 2000]


def test_bad_intervals_are_refused() -> None:
    p = np.zeros((5, 2))
    with pytest.raises(ValueError, match="precede"):
        split_keep(np.array([3]), np.array([1]), chord_distance2(p), 1.0)
    assert split_keep(np.array([0]), np.array([4]), chord_distance2(p), 1.0).tolist() == [0, 4]
