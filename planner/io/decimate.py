"""Thinning of sampled paths within a tolerance: Douglas-Peucker on every interval at once.

:func:`split_keep` keeps the samples a piecewise-linear reconstruction needs so that every
dropped sample lies within the tolerance of the chord of the kept samples around it (the
test the RAPID targets and the replay page rely on). :func:`chord_distance2` and
:func:`lerp_distance2` are its two distance measures.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.geometry import segment_distance

__all__ = ["split_keep", "chord_distance2", "lerp_distance2"]

#: ``deviation(i, a, b)``: squared deviation of samples ``i`` from the chords ``a -> b``
#: (three index arrays of one length, ``a < i < b``).
Deviation = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def split_keep(
    starts: np.ndarray,
    ends: np.ndarray,
    deviation: Deviation,
    tol: float,
    too_long: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """Sorted sample indices kept in the intervals ``[starts[k], ends[k]]`` (ends kept).

    Douglas-Peucker, vectorised over intervals: every open interval ``(a, b)`` whose worst
    interior sample deviates more than ``tol`` from the chord (``deviation > tol**2``), or
    for which ``too_long(a, b)`` is True, is split at its worst sample (at its middle when
    only too long), until none is. So every sample between two consecutive kept ones is
    within ``tol`` of their chord, and no kept pair is too long unless adjacent. Each round
    is a handful of numpy passes over the samples still in open intervals.
    """
    a = np.asarray(starts, dtype=np.int64).ravel()
    b = np.asarray(ends, dtype=np.int64).ravel()
    if np.any(b < a):
        raise ValueError("interval ends must not precede their starts")
    kept = [a, b]
    tol2 = tol * tol
    while True:
        open_ = b - a >= 2
        a, b = a[open_], b[open_]
        if len(a) == 0:
            break
        inner = b - a - 1
        first = np.cumsum(inner) - inner  # offset of each interval's first interior sample
        owner = np.repeat(np.arange(len(a)), inner)
        i = np.arange(int(inner.sum())) - first[owner] + a[owner] + 1
        d = deviation(i, a[owner], b[owner])
        worst = np.maximum.reduceat(d, first)
        at = np.flatnonzero(d == worst[owner])  # the worst samples (ties: the first one)
        at = at[np.r_[True, owner[at][1:] != owner[at][:-1]]]
        split = i[at]
        bad = worst > tol2
        if too_long is not None:
            long_ = too_long(a, b) & ~bad
            split = np.where(long_, (a + b) // 2, split)
            bad |= long_
        a, b, split = a[bad], b[bad], split[bad]
        kept.append(split)
        a, b = np.concatenate([a, split]), np.concatenate([split, b])
    return np.unique(np.concatenate(kept))


def chord_distance2(p: np.ndarray) -> Deviation:
    """Squared Euclidean distance of ``p[i]`` (N, D) to the segment ``p[a]``-``p[b]`` (the
    path a linear move interpolates, in Cartesian or joint space)."""

    def deviation(i: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return segment_distance(p[i], p[a], p[b]) ** 2

    return deviation


def lerp_distance2(t: np.ndarray, pts: np.ndarray, chunk: int = 8192) -> Deviation:
    """Largest squared distance over the points ``pts[i, k]`` (N, K, D) of sample ``i`` to
    their linear interpolation in time ``t`` between samples ``a`` and ``b`` (what a player
    interpolating the kept samples shows at ``t[i]``). Evaluated ``chunk`` samples at a time
    (temporaries of ``chunk * K * D`` floats)."""
    n, K, D = pts.shape
    flat = np.ascontiguousarray(pts.reshape(n, K * D))

    def deviation(i: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.empty(len(i))
        for c in range(0, len(i), chunk):
            ic, ac, bc = i[c : c + chunk], a[c : c + chunk], b[c : c + chunk]
            span = t[bc] - t[ac]
            u = ((t[ic] - t[ac]) / np.where(span > 0.0, span, 1.0))[:, None]
            pa = flat[ac]
            r = flat[ic] - pa
            r -= u * (flat[bc] - pa)
            r *= r
            d2 = r[:, 0::D].copy()  # strided sums over the D coordinates: faster than a
            for j in range(1, D):  # reduction over a short axis
                d2 += r[:, j::D]
            out[c : c + chunk] = np.maximum.reduce(d2, axis=1)
        return out

    return deviation
