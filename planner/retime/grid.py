"""The first TOPP-RA grid of each path (the grid rule of :class:`GridPolicy`).

A path's gridpoint density per knot interval comes from the policy's rule (time-based: one
gridpoint per ``interval`` of motion at the speed the limits and the zones allow; or length
and chord error), at least ``per_waypoint`` per interval; the intervals are spread evenly
over its running sum, every waypoint joins the grid (a spread point within
:data:`GRID_MIN_GAP` of one gives way to it), and so do the zones' ends (``extra``). All
paths at once (:func:`first_grids`), the spreading a kernel run per path, numpy or compiled
(:mod:`planner.retime.kernels`: the same grids); :func:`gridpoints` is one path's grid.
"""

from __future__ import annotations

import math

import numpy as np

from planner.retime import kernels
from planner.retime.settings import GridPolicy
from planner.retime.spline import Spline, SplineTable, knot_derivatives

__all__ = ["EXTRA_GAP", "GRID_MIN_GAP", "first_grids", "gridpoints", "knot_speed", "spread_grids"]

#: Closest a first grid's spread point may be to a waypoint knot [rad of path]: nearer, it
#: gives way to the knot (toppra's interval constraints lose their feasible set over a
#: sliver; the refinement never splits below 2e-6).
GRID_MIN_GAP = 1e-7
#: An extra gridpoint (a zone end) closer than this fraction of the path to the grid is
#: left out.
EXTRA_GAP = 1e-6


def knot_speed(
    qs: np.ndarray, qss: np.ndarray, limits: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """The time-based rule's speed estimate ``sd_est`` [1/s] at knots with path derivatives
    ``qs``, ``qss`` (rows), under joint velocity and acceleration ``limits``:
    ``min(min_j v_j / |q_j'|, min_j sqrt(a_j / |q_j''|))``."""
    v_lim, a_lim = limits
    with np.errstate(divide="ignore"):
        sd_v = np.min(v_lim / np.abs(qs), axis=1)
        sd_a = np.min(np.sqrt(a_lim / np.abs(qss)), axis=1)
    return np.minimum(sd_v, sd_a)


def _interp(x, xp, fp):
    """``np.interp(x, xp, fp)`` for ``x`` within ``[xp[0], xp[-1]]`` and increasing ``xp``,
    with numpy's arithmetic (``slope (x - xp_j) + fp_j``, exact at the knots)."""
    n = len(xp)
    j = np.searchsorted(xp, x, side="right") - 1  # last j with xp[j] <= x
    jc = np.minimum(np.maximum(j, 0), n - 2)
    slope = (fp[jc + 1] - fp[jc]) / (xp[jc + 1] - xp[jc])
    out = np.where(xp[jc] == x, fp[jc], slope * (x - xp[jc]) + fp[jc])
    out = np.where(j >= n - 1, fp[n - 1], out)
    return np.where(j < 0, fp[0], out)


def _sorted_unique(a):
    """``np.unique`` of a float array without NaN (sorted, exact duplicates once)."""
    a = np.sort(a)
    keep = np.ones(len(a), dtype=np.bool_)
    keep[1:] = a[1:] != a[:-1]
    return a[keep]


def _spread(kn, w, union, min_iv, max_iv, e, extra_tol):
    """One path's grid: knots ``kn``, gridpoints wanted per knot interval ``w`` (the
    density times the interval), ``n`` intervals (their sum rounded up, clipped to
    ``[min_iv, max_iv]``) spread evenly over the running sum; with ``union`` the knots join
    (a spread point within :data:`GRID_MIN_GAP` of one gives way to it) and a point within
    ``1e-9`` of the length after the previous one is dropped; the ends exactly 0 and the
    length; then the ``e`` points inside the path farther than ``extra_tol`` times its
    length from the grid."""
    cum = np.concatenate((np.zeros(1), np.cumsum(w)))
    s_end = kn[-1]
    n = min(max(int(math.ceil(cum[-1] - 1e-9)), min_iv), max_iv)
    x = np.arange(n + 1) * (cum[-1] / n) + 0.0
    x[n] = cum[-1]
    grid = _interp(x, cum, kn)
    if union:
        j = np.minimum(np.maximum(np.searchsorted(kn, grid), 1), len(kn) - 1)
        far = np.minimum(grid - kn[j - 1], kn[j] - grid) > GRID_MIN_GAP
        u = _sorted_unique(np.concatenate((grid[far], kn)))
        keep = np.ones(len(u), dtype=np.bool_)
        keep[1:] = u[1:] - u[:-1] > 1e-9 * max(s_end, 1e-9)
        grid = u[keep]
    grid[0] = 0.0
    grid[-1] = s_end
    e = e[(e > 0.0) & (e < grid[-1])]
    if len(e):
        j = np.minimum(np.maximum(np.searchsorted(grid, e), 1), len(grid) - 1)
        gap = np.minimum(e - grid[j - 1], grid[j] - e)
        grid = _sorted_unique(np.concatenate((grid, e[gap > extra_tol * grid[-1]])))
    return grid


def _spread_loop(knots, knot_off, weight, union, min_iv, max_iv, extra, extra_off, extra_tol):
    """:func:`_spread` of every path (path ``p``: knots ``knot_off[p] : knot_off[p + 1]``,
    weights one fewer from ``knot_off[p] - p``, extra points ``extra_off[p] :
    extra_off[p + 1]``), concatenated: ``(grid, grid_off)``."""
    P = len(knot_off) - 1
    parts = []
    for p in range(P):
        lo, hi = knot_off[p], knot_off[p + 1]
        parts.append(_spread(knots[lo:hi], weight[lo - p : hi - p - 1], union, min_iv, max_iv,
                             extra[extra_off[p] : extra_off[p + 1]], extra_tol))  # fmt: skip
    off = np.zeros(P + 1, dtype=np.int64)
    for p in range(P):
        off[p + 1] = off[p] + len(parts[p])
    out = np.empty(off[P])
    for p in range(P):
        out[off[p] : off[p + 1]] = parts[p]
    return out, off


def first_grids(
    policy: GridPolicy,
    table: SplineTable,
    limits: tuple[np.ndarray, np.ndarray] | None,
    sd_cap: np.ndarray | None,
    extra: np.ndarray,
    extra_off: np.ndarray,
    compiled: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The first grids of the splines of ``table``: ``(grid, grid_off)``, spline ``p``'s at
    ``grid_off[p] : grid_off[p + 1]``, increasing from 0 to its length [rad].

    ``limits`` (joint velocity, acceleration) and ``sd_cap`` (per knot interval, rows as
    the table's coefficients: the zones' speed cap) feed the time-based rule; without
    ``limits``, or with ``policy.interval`` None, the length and chord-error rule.
    ``extra`` (``extra_off`` per spline): points that join each grid (the zones' ends).
    ``policy.fixed``: that many gridpoints, uniform, and no extra points.
    """
    knots, knot_off = table.knots, table.knot_off
    n_iv = np.diff(knot_off) - 1
    if policy.fixed is not None:
        grids = [np.linspace(0.0, knots[b - 1], policy.fixed) for b in knot_off[1:].tolist()]
        lens = [len(g) for g in grids]
        return np.concatenate(grids), np.concatenate(([0], np.cumsum(lens))).astype(np.int64)
    lo = np.arange(int(n_iv.sum())) + np.repeat(np.arange(len(n_iv)), n_iv)  # row -> 1st knot
    qs, qss = knot_derivatives(table)
    if policy.interval is not None and limits is not None:
        sd_knot = knot_speed(qs, qss, limits)
        sd = np.minimum(sd_knot[lo], sd_knot[lo + 1])
        if sd_cap is not None:
            sd = np.minimum(sd, sd_cap)
        rho = 1.0 / (policy.interval * np.maximum(sd, 1e-9))
    else:
        # q'' of a cubic spline is linear between knots, so its norm peaks at a knot.
        curv = np.linalg.norm(qss, axis=1)
        rho_knot = np.maximum(1.0 / policy.max_step, np.sqrt(curv / (2.0 * policy.chord_tol)))
        rho = np.maximum(rho_knot[lo], rho_knot[lo + 1])
    return spread_grids(policy, table.knots, table.knot_off, rho, extra, extra_off, compiled)


def spread_grids(
    policy: GridPolicy,
    knots: np.ndarray,
    knot_off: np.ndarray,
    rho: np.ndarray,
    extra: np.ndarray,
    extra_off: np.ndarray,
    compiled: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The grids of paths with knots ``knots[knot_off[p] : knot_off[p + 1]]`` and gridpoint
    densities ``rho`` [1/rad] per knot interval (rows ``knot_off[p] - p`` on), at least
    ``policy.per_waypoint`` per interval, spread (module docstring), with the points
    ``extra[extra_off[p] : extra_off[p + 1]]``: ``(grid, grid_off)``."""
    n_iv = np.diff(knot_off) - 1
    lo = np.arange(int(n_iv.sum())) + np.repeat(np.arange(len(n_iv)), n_iv)
    dk = knots[lo + 1] - knots[lo]
    weight = np.maximum(rho, policy.per_waypoint / dk) * dk
    args = (
        knots, knot_off, np.ascontiguousarray(weight), policy.per_waypoint > 0,
        policy.min_intervals, policy.max_intervals, np.ascontiguousarray(extra, dtype=float),
        np.ascontiguousarray(extra_off, dtype=np.int64), EXTRA_GAP,
    )  # fmt: skip
    if compiled:
        loop = kernels.compiled(_spread_loop, (_spread,), (_interp, _sorted_unique))
        return loop(*args)
    return _spread_loop(*args)


def gridpoints(
    policy: GridPolicy,
    path: Spline,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
    sd_cap: np.ndarray | None = None,
    extra: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`first_grids` of one path (``sd_cap`` per knot interval, ``extra`` points)."""
    e = np.zeros(0) if extra is None else np.asarray(extra, dtype=float)
    grid, _ = first_grids(
        policy, SplineTable.of([path]), limits, sd_cap, e, np.array([0, len(e)]), False
    )
    return grid
