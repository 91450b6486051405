"""The compiled solver: TOPP-RA (Pham & Pham 2018) of many problems in one call.

Over ``x = sd^2`` and ``u = sdd``, the constraints of stage ``i`` are the rows
``alpha u + beta x <= c`` of :class:`~planner.retime.problem.Rows` (joint acceleration, torque
and, on painted gridpoints, TCP acceleration) at gridpoint ``i`` and, interpolation
discretisation, at ``i + 1`` with ``x_{i+1} = x + 2 ds u``, and ``0 <= x <= x_max(s_i)``
(joint velocity, TCP speed). Backward: the controllable sets
``K_i = {x : exists u, rows hold, x + 2 ds u in K_{i+1}}``, ``K_N = {0}``, each an interval
found exactly: eliminating ``u``, the set is ``{x : L(x) <= U(x)}`` with ``L`` the largest
lower bound on ``u`` (convex, piecewise linear) and ``U`` the smallest upper one (concave),
and its ends are found by Newton steps on ``h = L - U`` from the ends of ``[0, x_max]``
(each step lands on the root of the active linear piece, on the near side of the true end
because ``h`` is convex, so the steps stop exactly after a few pieces). Forward:
``x_0 = 0``, ``u_i = U(x_i)`` (the greedy largest path acceleration),
``x_{i+1} = x_i + 2 ds u_i`` kept in ``K_{i+1}``. Compiled by numba
(:mod:`planner.retime.kernels`).
"""

from __future__ import annotations

import math

import numpy as np

from planner.retime import kernels
from planner.retime.problem import Problem, Rows

__all__ = ["solve"]

#: Most rows of one stage's LP: 2 sides x (6 joint accelerations + 6 torques + 3 TCP axes)
#: x 2 gridpoints, plus the two rows of the next controllable set.
_ROWS = 2 * 15 * 2 + 2
#: Feasibility tolerance of ``h = L - U`` relative to the size of the bounds on ``u``.
_TOL = 1e-10


def _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc):
    """Rows ``ra u + rb x <= rc`` of stage ``g`` (gridpoints g, g + 1); returns their count."""
    n = 0
    for side in range(2):
        h = g + side
        f = 2.0 * ds if side == 1 else 0.0  # x_{g+1} = x + 2 ds u
        for j in range(6):
            al = qs[h, j] + f * qss[h, j]
            be = qss[h, j]
            ra[n], rb[n], rc[n] = al, be, a_lim[j]
            ra[n + 1], rb[n + 1], rc[n + 1] = -al, -be, a_lim[j]
            al = ta[h, j] + f * tb[h, j]
            be = tb[h, j]
            ra[n + 2], rb[n + 2], rc[n + 2] = al, be, tau_lim[j] - tc[h, j]
            ra[n + 3], rb[n + 3], rc[n + 3] = -al, -be, tau_lim[j] + tc[h, j]
            n += 4
        for j in range(3):
            be = pss[h, j]
            al = ps[h, j] + f * be
            if al == 0.0 and be == 0.0:
                continue  # no TCP acceleration limit at this gridpoint
            ra[n], rb[n], rc[n] = al, be, a_tcp
            ra[n + 1], rb[n + 1], rc[n + 1] = -al, -be, a_tcp
            n += 2
    return n


def _bounds(n, ra, rb, rc, x):
    """``(L, dL/dx, U, dU/dx)``: the largest lower and smallest upper bound on ``u`` at ``x``
    over rows with ``ra != 0`` (``-inf``/``inf`` when there is none)."""
    lo = -np.inf
    up = np.inf
    dlo = 0.0
    dup = 0.0
    for r in range(n):
        a = ra[r]
        if a > 0.0:
            v = (rc[r] - rb[r] * x) / a
            if v < up:
                up = v
                dup = -rb[r] / a
        elif a < 0.0:
            v = (rc[r] - rb[r] * x) / a
            if v > lo:
                lo = v
                dlo = -rb[r] / a
    return lo, dlo, up, dup


def _edge(n, ra, rb, rc, x, xmin, xmax, upward):
    """The end of ``{x in [xmin, xmax] : L(x) <= U(x)}`` nearest ``x`` (``xmax`` when
    ``upward`` is False, i.e. moving down from the top; ``xmin`` when True), by Newton steps
    on the convex ``h = L - U``; NaN when the set is empty."""
    for _ in range(200):
        lo, dlo, up, dup = _bounds(n, ra, rb, rc, x)
        h = lo - up
        if h <= _TOL * (1.0 + abs(lo) + abs(up)) or not math.isfinite(h):
            return x
        slope = dlo - dup
        if upward:
            if slope >= 0.0:
                return np.nan
        elif slope <= 0.0:
            return np.nan
        x_new = x - h / slope
        if x_new == x:
            return x
        x = x_new
        if x < xmin - 1e-12 * (1.0 + abs(xmin)) or x > xmax + 1e-12 * (1.0 + abs(xmax)):
            return np.nan
    return x


def _solve_one(
    g0, g1, s, qs, qss, ta, tb, tc, ps, pss, x_tcp, v_lim, a_lim, tau_lim, a_tcp, x, klo, khi
):
    """TOPP-RA of the problem on gridpoints ``g0 .. g1`` (inclusive), rest to rest. Writes
    ``x``; returns -1, or the first stage whose controllable set is empty (``g1 - g0`` when
    the start at rest is not controllable). The bound on ``x`` at a gridpoint: the zones'
    ``x_tcp`` and every joint's ``(v_lim / |q'|)^2``."""
    ra = np.empty(_ROWS)
    rb = np.empty(_ROWS)
    rc = np.empty(_ROWS)
    klo[g1] = 0.0
    khi[g1] = 0.0
    for g in range(g1 - 1, g0 - 1, -1):
        ds = s[g + 1] - s[g]
        n = _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc)
        ra[n], rb[n], rc[n] = 2.0 * ds, 1.0, khi[g + 1]
        ra[n + 1], rb[n + 1], rc[n + 1] = -2.0 * ds, -1.0, -klo[g + 1]
        n += 2
        xl, xh = 0.0, x_tcp[g]
        for j in range(6):
            xh = min(xh, (v_lim[j] / abs(qs[g, j])) ** 2)  # (q' = 0: no bound, inf)
        # rows without u bound x directly
        for r in range(n):
            if ra[r] == 0.0:
                if rb[r] > 0.0:
                    xh = min(xh, rc[r] / rb[r])
                elif rb[r] < 0.0:
                    xl = max(xl, rc[r] / rb[r])
        if xl > xh:
            return g - g0
        hi = _edge(n, ra, rb, rc, xh, xl, xh, False)
        lo = _edge(n, ra, rb, rc, xl, xl, xh, True)
        if math.isnan(hi) or math.isnan(lo):
            return g - g0
        klo[g] = lo
        khi[g] = max(hi, lo)
    if klo[g0] > 1e-9 * (1.0 + khi[g0]):
        return g1 - g0
    x[g0] = 0.0
    for g in range(g0, g1):
        ds = s[g + 1] - s[g]
        n = _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc)
        ra[n], rb[n], rc[n] = 2.0 * ds, 1.0, khi[g + 1]
        n += 1
        _, _, up, _ = _bounds(n, ra, rb, rc, x[g])
        xn = x[g] + 2.0 * ds * up
        x[g + 1] = min(max(xn, klo[g + 1], 0.0), khi[g + 1])
    x[g1] = 0.0
    return -1


def _topp_batch(off, s, qs, qss, ta, tb, tc, ps, pss, x_tcp, v_lim, a_lim, tau_lim, a_tcp):
    G = len(s)
    x = np.zeros(G)
    klo = np.zeros(G)
    khi = np.zeros(G)
    P = len(off) - 1
    status = np.full(P, -1, dtype=np.int64)
    for k in range(P):
        status[k] = _solve_one(
            off[k], off[k + 1] - 1, s, qs, qss, ta, tb, tc, ps, pss, x_tcp, v_lim, a_lim,
            tau_lim, a_tcp, x, klo, khi,
        )  # fmt: skip
    return x, status


def solve(
    problem: Problem, active: np.ndarray, s: np.ndarray, off: np.ndarray, rows: Rows
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, str]]]:
    """Rest-to-rest TOPP-RA of problems ``active`` (gridpoints ``s[off[j] : off[j + 1]]``,
    increasing, and their ``rows``) in one call: ``(x, sd, failures)``, ``x = sd^2`` and
    ``sd`` [1/s] at every gridpoint, and ``(j, reason)`` for each problem with an empty
    controllable set (the stage where it is empty)."""
    settings = problem.settings
    v_lim, a_lim, tau_lim = settings.limits(problem.robot)
    f = np.ascontiguousarray
    loop = kernels.compiled(_topp_batch, (_stage_rows, _bounds, _edge, _solve_one))
    x, status = loop(
        f(off, dtype=np.int64), f(s, dtype=float), f(rows.qs), f(rows.qss), f(rows.ta),
        f(rows.tb), f(rows.tc), f(rows.tcp_ps), f(rows.tcp_pss), f(rows.x_tcp),
        f(v_lim, dtype=float), f(a_lim, dtype=float), f(tau_lim, dtype=float),
        float(settings.tcp_acceleration),
    )  # fmt: skip
    lens = np.diff(off)
    failures = []
    for j in np.flatnonzero(status >= 0).tolist():
        length = problem.paths[int(active[j])].knots[-1]
        failures.append((j, (
            f"TOPP-RA found no feasible parametrisation (stage {status[j]} of {lens[j] - 1}) "
            f"over {lens[j]} gridpoints, path length {length:.4g} rad"
        )))  # fmt: skip
    sd = np.sqrt(np.maximum(x, 0.0))
    sd[off[:-1]] = 0.0  # rest to rest
    sd[off[1:] - 1] = 0.0
    return x, sd, failures
