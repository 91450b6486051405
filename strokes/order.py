r"""Stroke ordering: minimise pen-up travel, strokes may be painted either way.

The travel of a sequence with first vertices :math:`a_k` and last vertices :math:`b_k` is

.. math::  T = \|a_0 - s\| + \sum_{k=0}^{n-2} \|a_{k+1} - b_k\|

(the first term only when a start point s is given). Strokes are grouped by layer
(kept in increasing order) and, within a layer, by colour and brush width (kept in order
of first appearance), so that no colour or brush change is added. Each group is solved as
an open travelling-salesman path with free orientation:

1. greedy nearest neighbour over both ends of every stroke (KD-tree, rebuilt as it
   empties), or the given order when that is already shorter;
2. 2-opt with reversal: reversing the run i..j (each stroke in it flipped) changes T by
   :math:`\|b_{i-1} - b_j\| + \|a_i - a_{j+1}\| - \|b_{i-1} - a_i\| - \|b_j - a_{j+1}\|`,
   evaluated for all j at once;
3. or-opt: moving a run of 1 to 3 strokes elsewhere, possibly flipped;
4. closed strokes start at the vertex nearest their neighbours.

Every step only accepts strictly improving moves, so T never increases.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .types import Drawing, Stroke

__all__ = ["OrderReport", "order", "path_travel"]

log = logging.getLogger(__name__)

FArray = NDArray[np.float64]
_EPS = 1e-12


@dataclass(frozen=True)
class OrderReport:
    """What :func:`order` achieved.

    Attributes:
        travel_before: pen-up travel of the given order [m].
        travel_after: pen-up travel of the returned order [m].
        strokes: number of strokes (unchanged by ordering).
        reversed: strokes painted the other way than given.
        groups: (layer, colour, width) groups solved separately.
        seconds: wall time spent.
    """

    travel_before: float
    travel_after: float
    strokes: int
    reversed: int
    groups: int
    seconds: float

    @property
    def ratio(self) -> float:
        """travel_after / travel_before (1 when there was no travel)."""
        return self.travel_after / self.travel_before if self.travel_before > 0 else 1.0


def path_travel(a: FArray, b: FArray, start: FArray | None = None) -> float:
    """Pen-up travel of a sequence with first vertices ``a`` and last vertices ``b``."""
    if len(a) == 0:
        return 0.0
    t = float(np.sum(np.hypot(*(a[1:] - b[:-1]).T)))
    if start is not None:
        t += float(np.hypot(*(a[0] - start)))
    return t


def _greedy(
    a: FArray, b: FArray, start: FArray | None, reverse: bool
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Nearest-neighbour sequence: returns (stroke ids, flipped flags)."""
    n = len(a)
    ends = np.vstack([a, b]) if reverse else a.copy()
    owner = np.concatenate([np.arange(n), np.arange(n)]) if reverse else np.arange(n)
    is_end = np.concatenate([np.zeros(n, bool), np.ones(n, bool)]) if reverse else np.zeros(n, bool)
    used = np.zeros(n, dtype=bool)
    ids = np.empty(n, dtype=np.int64)
    flips = np.zeros(n, dtype=bool)
    alive = np.arange(len(ends))
    tree = cKDTree(ends)
    removed = 0
    pos = start if start is not None else a[0]
    for step in range(n):
        if step == 0 and start is None:
            k, flip = 0, False
        else:
            k = -1
            kq = 8
            while k < 0:
                kq = min(kq, len(alive))
                _, hits = tree.query(pos, k=kq)
                hits = np.atleast_1d(hits)
                for h in hits:
                    if h < len(alive) and not used[owner[alive[h]]]:
                        k = int(owner[alive[h]])
                        flip = bool(is_end[alive[h]])
                        break
                if kq >= len(alive):
                    break
                kq *= 4
        used[k] = True
        ids[step], flips[step] = k, flip
        pos = a[k] if flip else b[k]
        removed += 2 if reverse else 1
        if removed > len(alive) // 2 and step < n - 1:
            alive = alive[~used[owner[alive]]]
            tree = cKDTree(ends[alive])
            removed = 0
    return ids, flips


class _Tour:
    """A sequence of strokes with orientations and cached first/last vertices."""

    def __init__(
        self,
        a: FArray,
        b: FArray,
        ids: NDArray[np.int64],
        flips: NDArray[np.bool_],
        start: FArray | None,
    ):
        self.ids = ids.copy()
        self.flips = flips.copy()
        self.A = np.where(flips[:, None], b[ids], a[ids])
        self.B = np.where(flips[:, None], a[ids], b[ids])
        self.start = start

    def travel(self) -> float:
        return path_travel(self.A, self.B, self.start)

    def two_opt_pass(self, deadline: float) -> float:
        """One sweep of best-improvement 2-opt moves; returns the total gain [m]."""
        A, B = self.A, self.B
        n = len(A)
        total = 0.0
        dnext = np.zeros(n)
        dnext[:-1] = np.hypot(*(A[1:] - B[:-1]).T)
        for i in range(n):
            if (i & 63) == 0 and time.perf_counter() > deadline:
                break
            if i > 0:
                p = B[i - 1]
            elif self.start is not None:
                p = self.start
            else:
                p = None
            j = np.arange(i, n)
            bj = B[i:]
            # next starts a_{j+1}; for j = n-1 there is none (distance 0)
            anext = A[i + 1 :]
            d_new2 = np.zeros(n - i)
            d_new2[:-1] = np.hypot(anext[:, 0] - A[i, 0], anext[:, 1] - A[i, 1])
            gain = dnext[i:] - d_new2
            if p is not None:
                dprev = np.hypot(*(A[i] - p))
                gain += dprev - np.hypot(bj[:, 0] - p[0], bj[:, 1] - p[1])
            k = int(np.argmax(gain))
            g = float(gain[k])
            if g > _EPS:
                self._reverse(i, int(j[k]), dnext)
                total += g
        return total

    def _reverse(self, i: int, j: int, dnext: FArray) -> None:
        A, B = self.A, self.B
        seg_a = A[i : j + 1][::-1].copy()
        A[i : j + 1] = B[i : j + 1][::-1]
        B[i : j + 1] = seg_a
        self.ids[i : j + 1] = self.ids[i : j + 1][::-1].copy()
        self.flips[i : j + 1] = ~self.flips[i : j + 1][::-1]
        dnext[i:j] = dnext[i:j][::-1].copy()
        n = len(A)
        if i > 0:
            dnext[i - 1] = np.hypot(*(A[i] - B[i - 1]))
        if j < n - 1:
            dnext[j] = np.hypot(*(A[j + 1] - B[j]))

    def or_opt_pass(self, deadline: float, reverse: bool, max_run: int = 3) -> float:
        """Sweep of run moves (runs of 1..max_run strokes, optionally flipped)."""
        total = 0.0
        for run in range(1, max_run + 1):
            i = 0
            while i + run <= len(self.A):
                if (i & 31) == 0 and time.perf_counter() > deadline:
                    return total
                g = self._best_move(i, run, reverse)
                total += g
                i += 1
        return total

    def _best_move(self, i: int, run: int, reverse: bool) -> float:
        A, B, s = self.A, self.B, self.start
        n = len(A)
        e = i + run - 1
        if n - run < 1:
            return 0.0

        def dist(p: FArray | None, q: FArray | None) -> float:
            return 0.0 if p is None or q is None else float(np.hypot(*(p - q)))

        prev = B[i - 1] if i > 0 else s
        nxt = A[e + 1] if e + 1 < n else None
        removed = dist(prev, A[i]) + dist(B[e], nxt) - dist(prev, nxt)
        if removed <= _EPS:
            return 0.0
        # insertion between k and k+1 in the sequence without the run; k = -1 is the front
        keep = np.concatenate([np.arange(0, i), np.arange(e + 1, n)])
        ka, kb = A[keep], B[keep]
        m = len(keep)
        # candidate gaps: before keep[0] (front), between keep[t] and keep[t+1], after last
        left = np.vstack([s[None] if s is not None else np.full((1, 2), np.nan), kb])
        right = np.vstack([ka, np.full((1, 2), np.nan)])
        base = np.hypot(*(right - left).T)
        base = np.nan_to_num(base, nan=0.0)
        best_gain, best = 0.0, None
        options = [(A[i], B[e], False)]
        if reverse:
            options.append((B[e], A[i], True))
        same_gap = i  # the gap the run came from, in the reduced sequence
        for first, last, flip in options:
            c = (
                np.nan_to_num(np.hypot(*(left - first).T), nan=0.0)
                + np.nan_to_num(np.hypot(*(right - last).T), nan=0.0)
                - base
            )
            c[same_gap] = np.inf
            t = int(np.argmin(c))
            gain = removed - float(c[t])
            if gain > best_gain + _EPS:
                best_gain, best = gain, (t, flip)
        if best is None:
            return 0.0
        t, flip = best
        seg = np.arange(i, e + 1)
        seg_a, seg_b = A[seg].copy(), B[seg].copy()
        seg_ids, seg_flips = self.ids[seg].copy(), self.flips[seg].copy()
        if flip:
            seg_a, seg_b = seg_b[::-1], seg_a[::-1]
            seg_ids, seg_flips = seg_ids[::-1], ~seg_flips[::-1]
        order = np.concatenate([keep[:t], seg, keep[t:]])
        newA = np.concatenate([ka[:t], seg_a, ka[t:]])
        newB = np.concatenate([kb[:t], seg_b, kb[t:]])
        self.ids = np.concatenate([self.ids[keep[:t]], seg_ids, self.ids[keep[t:]]])
        self.flips = np.concatenate([self.flips[keep[:t]], seg_flips, self.flips[keep[t:]]])
        self.A, self.B = newA, newB
        del order, m
        return best_gain


def _rotate_loops(strokes: list[Stroke], start: FArray | None) -> list[Stroke]:
    """Start each closed stroke at the vertex minimising travel to and from it."""
    out = list(strokes)
    for k, stroke in enumerate(out):
        if not stroke.closed or len(stroke.points) < 3:
            continue
        ring = stroke.points[:-1]
        prev = out[k - 1].points[-1] if k > 0 else start
        nxt = out[k + 1].points[0] if k + 1 < len(out) else None
        cost = np.zeros(len(ring))
        if prev is not None:
            cost += np.hypot(*(ring - prev).T)
        if nxt is not None:
            cost += np.hypot(*(ring - nxt).T)
        v = int(np.argmin(cost))
        if cost[v] < cost[0] - _EPS:
            pts = np.vstack([ring[v:], ring[:v], ring[v : v + 1]])
            out[k] = stroke.with_points(pts)
    return out


def _groups(strokes: tuple[Stroke, ...]) -> list[list[int]]:
    """Stroke indices grouped by layer, then by (colour, width) in first-appearance order."""
    keys: dict[tuple[int, str, float], list[int]] = {}
    for i, s in enumerate(strokes):
        keys.setdefault((s.layer, s.color, s.width), []).append(i)
    firsts = sorted(keys.items(), key=lambda item: (item[0][0], item[1][0]))
    return [members for _, members in firsts]


def order(
    drawing: Drawing,
    *,
    start: ArrayLike | None = None,
    reverse: bool = True,
    time_budget: float = 1.5,
    max_passes: int = 100,
) -> tuple[Drawing, OrderReport]:
    """Reorder (and flip, if ``reverse``) strokes to shorten pen-up travel.

    Args:
        drawing: strokes to order.
        start: canvas point (x, y) [m] where the brush starts, or ``None``.
        reverse: allow painting a stroke from its last vertex.
        time_budget: wall-time allowance for local search over all groups [s]; the
            greedy start is always completed.
        max_passes: cap on 2-opt / or-opt sweeps per group.

    Returns:
        The reordered drawing (same strokes, same canvas) and an :class:`OrderReport`.
    """
    t0 = time.perf_counter()
    s0 = None if start is None else np.asarray(start, dtype=np.float64)
    before = drawing.travel_length(s0)
    if len(drawing) < 2:
        report = OrderReport(before, before, len(drawing), 0, 1, time.perf_counter() - t0)
        return drawing, report
    groups = _groups(drawing.strokes)
    weights = np.array([len(g) for g in groups], dtype=float)
    deadline_total = t0 + time_budget
    result: list[Stroke] = []
    flipped = 0
    pos = s0
    for gi, members in enumerate(groups):
        strokes = [drawing.strokes[i] for i in members]
        a = np.array([s.points[0] for s in strokes])
        b = np.array([s.points[-1] for s in strokes])
        ids, flips = _greedy(a, b, pos, reverse)
        tour = _Tour(a, b, ids, flips, pos)
        given = _Tour(a, b, np.arange(len(a)), np.zeros(len(a), bool), pos)
        if given.travel() < tour.travel():
            tour = given
        now = time.perf_counter()
        share = weights[gi] / max(weights[gi:].sum(), 1.0)
        deadline = now + max(0.0, deadline_total - now) * share
        for _ in range(max_passes):
            gain = tour.two_opt_pass(deadline) if reverse else 0.0
            gain += tour.or_opt_pass(deadline, reverse)
            if gain <= 1e-9 or time.perf_counter() > deadline:
                break
        for k, f in zip(tour.ids, tour.flips, strict=True):
            result.append(strokes[k].reversed() if f else strokes[k])
            flipped += int(f)
        pos = result[-1].points[-1]
    result = _rotate_loops(result, s0)
    out = drawing.with_strokes(result)
    after = out.travel_length(s0)
    if after > before:  # cannot happen with the given order as a candidate; keep it safe
        out, after, flipped = drawing, before, 0
    report = OrderReport(before, after, len(out), flipped, len(groups), time.perf_counter() - t0)
    log.info(
        "order: %d strokes, travel %.3f m -> %.3f m (%.0f%%) in %.2f s",
        report.strokes,
        before,
        after,
        100 * report.ratio,
        report.seconds,
    )
    return out, report
