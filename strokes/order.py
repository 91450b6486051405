r"""Stroke ordering: minimise pen-up travel, strokes may be painted either way.

The travel of a sequence with first vertices :math:`a_k` and last vertices :math:`b_k` is

.. math::  T = \|a_0 - s\| + \sum_{k=0}^{n-2} \|a_{k+1} - b_k\|

(the first term only when a start point s is given). Strokes are grouped by layer
(kept in increasing order) and, within a layer, by colour (kept in order of first
appearance), so that no colour change is added. Widths are not grouped: the brush paints
every width in its range by how deep it presses, each stroke at its own touch-down, so a
width change costs nothing (grouping a paint mode's line screen by its many widths once
made the pen-up travel of a portrait 83 m instead of 4 m). Each group is solved as an
open travelling-salesman path with free orientation:

1. greedy nearest neighbour over both ends of every stroke (KD-tree, rebuilt as it
   empties); small groups try a few first strokes and keep the best result, and the
   given order is kept when nothing beats it;
2. 2-opt with reversal: reversing the run i..j (each stroke in it flipped) changes T by
   :math:`\|b_{i-1} - b_j\| + \|a_i - a_{j+1}\| - \|b_{i-1} - a_i\| - \|b_j - a_{j+1}\|`.
   In terms of the pen-up edges e (from :math:`L_e = b_{e-1}` to :math:`R_e = a_e`, length
   :math:`c_e`) a move swaps edges e, f for :math:`L_eL_f` and :math:`R_eR_f`, so it can
   only gain if :math:`\|L_e - L_f\| < \max(c_e, c_f)` or
   :math:`\|R_e - R_f\| < \max(c_e, c_f)`: partners are found by KD-tree radius
   searches, exactly, without scanning all pairs. A work list holds the edges made by
   moves; a batched sweep refills it until no move improves (a 2-opt local optimum);
3. or-opt: moving a run of 1 to 3 strokes elsewhere, possibly flipped;
4. closed strokes start at the vertex nearest their neighbours.

Every step only accepts strictly improving moves and the given order (grouped as above)
is a candidate, so T never exceeds that of the given order when the given order already
has its layers and colours grouped; otherwise grouping comes first.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .types import Drawing, Stroke

__all__ = ["OrderReport", "order"]

log = logging.getLogger(__name__)

FArray = NDArray[np.float64]
_EPS = 1e-12
#: or-opt tries runs saving more than this share of the mean hop
_OR_FLOOR = 1.0


@dataclass(frozen=True)
class OrderReport:
    """What :func:`order` achieved.

    Attributes:
        travel_before: pen-up travel of the given order [m].
        travel_after: pen-up travel of the returned order [m].
        strokes: number of strokes (unchanged by ordering).
        reversed: strokes painted the other way than given.
        groups: (layer, colour) groups solved separately.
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


def _greedy(
    a: FArray, b: FArray, start: FArray | None, reverse: bool, first: int = 0
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Nearest-neighbour sequence: returns (stroke ids, flipped flags). Without a start
    point the sequence begins with stroke ``first`` as given."""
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
    pos = start if start is not None else a[first]
    for step in range(n):
        if step == 0 and start is None:
            k, flip = first, False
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
    """A sequence of strokes with orientations, seen as its n + 1 pen-up edges.

    Edge e joins position e - 1 to position e: it runs from ``L[e]`` (the last vertex
    of stroke e - 1, or the start point for e = 0) to ``R[e]`` (the first vertex of
    stroke e; none for e = n). Missing points make zero-length terms.
    """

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
        n = len(ids)
        self.L = np.zeros((n + 1, 2))
        self.R = np.zeros((n + 1, 2))
        self.c = np.zeros(n + 1)
        self._refresh(0, n)
        self.pos = np.empty(n, dtype=np.int64)
        self.pos[self.ids] = np.arange(n)
        # KD-tree over the static endpoints: endpoint 2s (2s + 1) is the first (last)
        # vertex of stroke s as given; flips only change which role each one plays
        ends = np.empty((2 * n, 2))
        ends[0::2], ends[1::2] = a, b
        self.tree = cKDTree(ends)
        self._pairs: NDArray[np.int64] | None = None
        self._r0 = 0.0
        extent = np.ptp(ends, axis=0) if n else np.ones(2)
        # endpoints per unit area, for the expected size of a ball query
        area = max(float(extent[0] * extent[1]), 1e-3 * float(extent.max()) ** 2, 1e-12)
        self.density = 2 * np.pi * 2 * n / area

    @property
    def n(self) -> int:
        return len(self.ids)

    def _refresh(self, lo: int, hi: int) -> None:
        """Recompute edges lo..hi (inclusive) from A and B."""
        n = self.n
        lo, hi = max(lo, 0), min(hi, n)
        a0 = max(lo, 1)
        self.L[a0 : hi + 1] = self.B[a0 - 1 : hi]
        b1 = min(hi, n - 1)
        self.R[lo : b1 + 1] = self.A[lo : b1 + 1]
        if lo == 0:
            self.L[0] = self.start if self.start is not None else 0.0
        if hi == n:
            self.R[n] = 0.0
        diff = self.R[lo : hi + 1] - self.L[lo : hi + 1]
        d = np.hypot(diff[:, 0], diff[:, 1])
        if lo == 0 and self.start is None:
            d[0] = 0.0
        if hi == n:
            d[-1] = 0.0
        self.c[lo : hi + 1] = d

    def travel(self) -> float:
        return float(self.c.sum())

    def _gains(self, e: int, lo: int, hi: int) -> FArray:
        r"""2-opt gains of edge e against edges lo..hi-1:
        :math:`c_e + c_f - \|L_e - L_f\| - \|R_e - R_f\|`."""
        n = self.n
        L, R = self.L, self.R
        dll = np.hypot(L[lo:hi, 0] - L[e, 0], L[lo:hi, 1] - L[e, 1])
        drr = np.hypot(R[lo:hi, 0] - R[e, 0], R[lo:hi, 1] - R[e, 1])
        if self.start is None:
            if e == 0:
                dll[:] = 0.0
            elif lo == 0:
                dll[0] = 0.0
        if e == n:
            drr[:] = 0.0
        elif hi == n + 1:
            drr[-1] = 0.0
        gain = self.c[e] + self.c[lo:hi] - dll - drr
        if lo <= e < hi:
            gain[e - lo] = 0.0
        return gain

    def _reverse(self, e1: int, e2: int) -> None:
        """Reverse positions e1..e2-1 (flipping each stroke): swaps edges e1 and e2."""
        i, j = e1, e2 - 1
        seg_a = self.A[i : j + 1][::-1].copy()
        self.A[i : j + 1] = self.B[i : j + 1][::-1]
        self.B[i : j + 1] = seg_a
        self.ids[i : j + 1] = self.ids[i : j + 1][::-1].copy()
        self.flips[i : j + 1] = ~self.flips[i : j + 1][::-1]
        self.pos[self.ids[i : j + 1]] = np.arange(i, j + 1)
        self._refresh(e1, e2)

    def _ball_gains(self, e: int) -> tuple[FArray, NDArray[np.int64]]:
        r"""2-opt gains of edge e against every edge f that can improve with it from e's
        side: a move gains only if :math:`c_e > \|L_e - L_f\|` or
        :math:`c_f > \|R_e - R_f\|`, so scanning, for each e, the endpoints within
        :math:`c_e` of :math:`L_e` and of :math:`R_e` finds every improving pair."""
        n = self.n
        if e == 0 or e == n:
            return self._gains(e, 0, n + 1), np.arange(n + 1)
        radius = float(self.c[e])
        if radius <= _EPS:
            return np.zeros(0), np.zeros(0, dtype=np.int64)
        if radius * radius * self.density > 0.05 * n:  # big ball: scanning all is cheaper
            return self._gains(e, 0, n + 1), np.arange(n + 1)
        hits = self.tree.query_ball_point(
            np.vstack([self.L[e], self.R[e]]), radius * (1 + 1e-9), return_sorted=False
        )
        q = np.asarray(hits[0] + hits[1], dtype=np.int64)
        if q.size == 0:
            return np.zeros(0), q
        t = q >> 1
        k = self.pos[t]
        f = k + (q == 2 * t + 1 - self.flips[k])
        L, R = self.L, self.R
        dll = np.hypot(L[f, 0] - L[e, 0], L[f, 1] - L[e, 1])
        drr = np.hypot(R[f, 0] - R[e, 0], R[f, 1] - R[e, 1])
        if self.start is None:
            dll[f == 0] = 0.0
        drr[f == n] = 0.0
        gain = self.c[e] + self.c[f] - dll - drr
        gain[f == e] = 0.0
        return gain, f

    def _sweep(self) -> list[int]:
        """Edges that have an improving 2-opt partner now; best gains last.

        Candidate pairs come from the static pairs of endpoints closer than a radius
        r0 (one :meth:`cKDTree.query_pairs`, mapped to the current edges, L with L and R
        with R) and, for the edges longer than r0, from ball queries as in
        :meth:`_ball_gains`; so every improving pair is seen."""
        n = self.n
        c = self.c
        if self._pairs is None:
            inner = c[1:n]
            self._r0 = float(np.quantile(inner, 0.8)) if inner.size else 0.0
            self._pairs = self.tree.query_pairs(self._r0, output_type="ndarray")
        t = np.arange(2 * n) >> 1
        k = self.pos[t]
        is_b = np.arange(2 * n) == 2 * t + 1 - self.flips[k]
        edge = k + is_b
        p, q = self._pairs[:, 0], self._pairs[:, 1]
        same = is_b[p] == is_b[q]
        ee, ff = [edge[p[same]]], [edge[q[same]]]
        e = np.arange(1, n)
        e = e[c[e] > max(self._r0, _EPS)]
        big = c[e] ** 2 * self.density > 0.05 * n
        found: list[int] = [
            x for x in [0, n] + e[big].tolist() if float(self._gains(x, 0, n + 1).max()) > _EPS
        ]
        e = e[~big]
        if e.size:
            radii = np.concatenate([c[e], c[e]]) * (1 + 1e-9)
            hits = self.tree.query_ball_point(
                np.vstack([self.L[e], self.R[e]]), radii, return_sorted=False
            )
            lens = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
            flat = np.fromiter(
                itertools.chain.from_iterable(hits), dtype=np.int64, count=int(lens.sum())
            )
            ee.append(np.repeat(np.concatenate([e, e]), lens))
            ff.append(edge[flat])
        e1, e2 = np.concatenate(ee), np.concatenate(ff)
        L, R = self.L, self.R
        dll = np.hypot(*(L[e2] - L[e1]).T)
        drr = np.hypot(*(R[e2] - R[e1]).T)
        if self.start is None:
            dll[(e1 == 0) | (e2 == 0)] = 0.0
        drr[(e1 == n) | (e2 == n)] = 0.0
        gain = c[e1] + c[e2] - dll - drr
        gain[e1 == e2] = 0.0
        good = gain > _EPS
        if good.any():
            best = np.zeros(n + 1)
            np.maximum.at(best, e1[good], gain[good])
            np.maximum.at(best, e2[good], gain[good])
            cand = np.flatnonzero(best > 0)
            found += cand[np.argsort(best[cand])].tolist()
        return found

    def two_opt(self, deadline: float) -> float:
        """2-opt with reversal to a local optimum (or the deadline); returns the gain [m].

        Edges are scanned from a work list against their improving candidates (see
        :meth:`_ball_gains`); a move puts its two new edges back on the list, and when
        the list runs dry every edge is scanned once more, since a reversal also turns
        the edges inside it around."""
        total = 0.0
        dirty = self._sweep()
        while dirty:
            count = 0
            while dirty:
                count += 1
                if (count & 63) == 0 and time.perf_counter() > deadline:
                    return total
                e = dirty.pop()
                if e < 0 or e > self.n:
                    continue
                gain, f = self._ball_gains(e)
                if gain.size == 0:
                    continue
                k = int(np.argmax(gain))
                if gain[k] > _EPS:
                    e1, e2 = sorted((e, int(f[k])))
                    self._reverse(e1, e2)
                    total += float(gain[k])
                    dirty += [e1 - 1, e1 + 1, e2 - 1, e2 + 1, e1, e2]
            if time.perf_counter() > deadline:
                break
            dirty = self._sweep()
        return total

    def or_opt(self, deadline: float, reverse: bool, max_run: int = 3) -> float:
        r"""Move runs of 1..max_run strokes into another edge, possibly flipped.

        Removing run p..q saves :math:`c_p + c_{q+1} - \|L_p - R_{q+1}\|`; inserting it
        into edge g costs :math:`\|L_g - a\| + \|b - R_g\| - c_g` (a, b its ends). Runs are
        tried by decreasing saving."""
        total = 0.0
        for run in range(1, max_run + 1):
            n = self.n
            if n - run < 1:
                break
            p = np.arange(0, n - run + 1)
            q = p + run - 1
            saving = self.c[p] + self.c[q + 1] - self._dist_lr(p, q + 1)
            # a run saving less than a fraction of the mean hop rarely finds a cheaper
            # place; skipping those keeps a sweep fast
            floor = max(_EPS, _OR_FLOOR * float(self.c.mean()))
            order = np.argsort(-saving)
            for t, pi in enumerate(order):
                if (t & 31) == 0 and time.perf_counter() > deadline:
                    return total
                if saving[pi] <= floor:
                    break
                total += self._move_run(int(pi), int(pi) + run - 1, reverse)
        return total

    def _dist_lr(self, e1: NDArray[np.int64], e2: NDArray[np.int64]) -> FArray:
        """\\|L[e1] - R[e2]\\| with missing points counting zero."""
        d = np.hypot(*(self.L[e1] - self.R[e2]).T)
        if self.start is None:
            d[e1 == 0] = 0.0
        d[e2 == self.n] = 0.0
        return d

    def _move_run(self, p: int, q: int, reverse: bool) -> float:
        n = self.n
        saving = float(
            self.c[p] + self.c[q + 1] - self._dist_lr(np.array([p]), np.array([q + 1]))[0]
        )
        if saving <= _EPS:
            return 0.0
        L, R = self.L, self.R
        best_gain, best = 0.0, None
        options = [(self.A[p], self.B[q], False)]
        if reverse:
            options.append((self.B[q], self.A[p], True))
        for first, last, flip in options:
            cost = np.hypot(L[:, 0] - first[0], L[:, 1] - first[1]) + np.hypot(
                R[:, 0] - last[0], R[:, 1] - last[1]
            )
            if self.start is None:
                cost[0] = np.hypot(*(R[0] - last))
            cost[n] = np.hypot(*(L[n] - first))
            if self.start is None and n == 0:
                cost[0] = 0.0
            cost -= self.c
            cost[p : q + 2] = np.inf  # edges touching the run
            g = int(np.argmin(cost))
            gain = saving - float(cost[g])
            if gain > best_gain + _EPS:
                best_gain, best = gain, (g, flip)
        if best is None:
            return 0.0
        g, flip = best
        run_ids = self.ids[p : q + 1].copy()
        run_flips = self.flips[p : q + 1].copy()
        run_a, run_b = self.A[p : q + 1].copy(), self.B[p : q + 1].copy()
        if flip:
            run_ids, run_flips = run_ids[::-1], ~run_flips[::-1]
            run_a, run_b = run_b[::-1], run_a[::-1]
        keep = np.r_[0:p, q + 1 : n]
        # edge g sits before position g; in the kept sequence that is index g' below
        at = g if g < p else g - (q - p + 1)
        self.ids = np.concatenate([self.ids[keep[:at]], run_ids, self.ids[keep[at:]]])
        self.flips = np.concatenate([self.flips[keep[:at]], run_flips, self.flips[keep[at:]]])
        self.A = np.concatenate([self.A[keep[:at]], run_a, self.A[keep[at:]]])
        self.B = np.concatenate([self.B[keep[:at]], run_b, self.B[keep[at:]]])
        self.pos[self.ids] = np.arange(n)
        self._refresh(0, n)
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


def _first_strokes(a: FArray, b: FArray, start: FArray | None, restarts: int) -> list[int]:
    """Strokes to start greedy sequences from: the given first one, then the strokes
    with an end nearest each canvas-box corner (only without a start point)."""
    n = len(a)
    if start is not None or restarts <= 1 or n < 3:
        return [0]
    ends = np.vstack([a, b])
    lo, hi = ends.min(axis=0), ends.max(axis=0)
    out = [0]
    for corner in ([lo[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]], [hi[0], lo[1]]):
        k = int(np.argmin(np.hypot(*(ends - corner).T))) % n
        if k not in out:
            out.append(k)
        if len(out) >= restarts:
            break
    return out


def _groups(strokes: tuple[Stroke, ...]) -> list[list[int]]:
    """Stroke indices grouped by layer, then by colour in first-appearance order."""
    keys: dict[tuple[int, str], list[int]] = {}
    for i, s in enumerate(strokes):
        keys.setdefault((s.layer, s.color), []).append(i)
    firsts = sorted(keys.items(), key=lambda item: (item[0][0], item[1][0]))
    return [members for _, members in firsts]


def order(
    drawing: Drawing,
    *,
    start: ArrayLike | None = None,
    reverse: bool = True,
    time_budget: float | None = None,
    max_passes: int = 100,
    restart_work: int = 3000,
) -> tuple[Drawing, OrderReport]:
    """Reorder (and flip, if ``reverse``) strokes to shorten pen-up travel.

    Args:
        drawing: strokes to order.
        start: canvas point (x, y) [m] where the brush starts, or ``None``.
        reverse: allow painting a stroke from its last vertex.
        time_budget: wall-time allowance for local search over all groups [s], or
            ``None`` to search until no move improves (deterministic: the same drawing
            always gives the same order). The greedy start is always completed.
        max_passes: cap on 2-opt / or-opt sweeps per group.
        restart_work: groups of n strokes are searched from
            min(5, ceil(restart_work / n)) greedy starts (the
            given first stroke, then strokes nearest the corners), best kept.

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
    deadline_total = t0 + (math.inf if time_budget is None else time_budget)
    result: list[Stroke] = []
    flipped = 0
    pos = s0
    for gi, members in enumerate(groups):
        restarts = min(5, max(1, math.ceil(restart_work / max(len(members), 1))))
        strokes = [drawing.strokes[i] for i in members]
        a = np.array([s.points[0] for s in strokes])
        b = np.array([s.points[-1] for s in strokes])
        tour = _Tour(a, b, np.arange(len(a)), np.zeros(len(a), bool), pos)  # as given
        now = time.perf_counter()
        share = weights[gi] / max(weights[gi:].sum(), 1.0)
        deadline = now + max(0.0, deadline_total - now) * share
        # small groups are cheap: local search from a few greedy starts, keep the best
        for first in _first_strokes(a, b, pos, restarts):
            ids, flips = _greedy(a, b, pos, reverse, first)
            candidate = _Tour(a, b, ids, flips, pos)
            for _ in range(max_passes):
                gain = candidate.two_opt(deadline) if reverse else 0.0
                gain += candidate.or_opt(deadline, reverse)
                if gain <= 1e-9 or time.perf_counter() > deadline:
                    break
            if candidate.travel() < tour.travel():
                tour = candidate
            if time.perf_counter() > deadline:
                break
        for k, f in zip(tour.ids, tour.flips, strict=True):
            result.append(strokes[k].reversed() if f else strokes[k])
            flipped += int(f)
        pos = result[-1].points[-1]
    result = _rotate_loops(result, s0)
    out = drawing.with_strokes(result)
    after = out.travel_length(s0)
    grouped = drawing.with_strokes(drawing.strokes[i] for members in groups for i in members)
    if after > grouped.travel_length(s0):  # the given order was a candidate; stay safe
        out, flipped = grouped, 0
        after = out.travel_length(s0)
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
