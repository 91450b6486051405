"""Joint paths: the not-a-knot cubic spline ``q(s)`` through a path's waypoints over its
joint-space chord length ``s`` [rad], one spline or many at once.

:func:`joint_path` builds one path (:class:`Spline`); :func:`cubic_coefficients` solves the
not-a-knot systems of many paths as one block-diagonal tridiagonal system (the same rows, so
one path alone gets the same coefficients); a :class:`SplineTable` holds many splines as
arrays for the batched kernels, which evaluate them as scipy's ``PPoly`` does
(:func:`evaluate_ppoly`, :func:`knot_derivatives`) or by Horner's rule (:func:`horner`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.retime import kernels

__all__ = [
    "DUPLICATE_STEP",
    "Spline",
    "SplineTable",
    "cubic_coefficients",
    "evaluate_ppoly",
    "horner",
    "interval",
    "joint_path",
    "knot_derivatives",
    "locate",
    "not_a_knot_slopes",
]

#: Waypoint steps shorter than this [rad] are merged (duplicate waypoints make the spline
#: ill-conditioned, toppra issue #150).
DUPLICATE_STEP = 1e-9


@functools.cache
def _piecewise_polynomial() -> Any:
    """``scipy.interpolate.PPoly``, imported on first use (a ``from`` import inside the
    constructor costs an import-system lookup on every spline)."""
    from scipy.interpolate import PPoly

    return PPoly


@functools.cache
def _dgtsv() -> Any:
    """LAPACK's tridiagonal solver ``scipy.linalg.lapack.dgtsv``, imported on first use."""
    from scipy.linalg.lapack import dgtsv

    return dgtsv


class Spline:
    """The not-a-knot cubic through waypoints ``q`` (n, 6) at ``knots`` (n,) [rad]: the
    spline ``scipy.interpolate.CubicSpline(knots, q)`` builds (to round-off; a test compares
    them), from :func:`cubic_coefficients` (``coef`` when already computed, (4, n - 1, 6),
    highest power first). Callable as ``path(s, order)`` (order 0, 1, 2) like toppra's
    ``SplineInterpolator``, whose algorithms it is handed to.
    """

    def __init__(self, knots: np.ndarray, q: np.ndarray, coef: np.ndarray | None = None) -> None:
        x = np.asarray(knots, dtype=float)
        self.ss_waypoints = x
        self._q_waypoints = np.asarray(q, dtype=float)
        if coef is None:
            coef = cubic_coefficients(x, self._q_waypoints)
        # (the arrays themselves: PPoly.c and .x check the array API on every access)
        self.coef, self.knots = coef, x
        self.cspl = _piecewise_polynomial().construct_fast(coef, x)

    # The derivative splines when first asked for (most paths are only ever evaluated
    # through their coefficients, by the batched kernels).
    @functools.cached_property
    def cspld(self) -> Any:
        c = self.coef
        return _piecewise_polynomial().construct_fast(
            c[:-1] * np.array([3.0, 2.0, 1.0])[:, None, None], self.knots
        )

    @functools.cached_property
    def cspldd(self) -> Any:
        c = self.coef
        return _piecewise_polynomial().construct_fast(
            c[:-2] * np.array([6.0, 2.0])[:, None, None], self.knots
        )

    def __call__(self, s: np.ndarray | float, order: int = 0) -> np.ndarray:
        """``q(s)``, ``q'(s)`` or ``q''(s)`` (``order`` 0, 1, 2) at path positions ``s``."""
        if order == 0:
            return self.cspl(s)
        if order == 1:
            return self.cspld(s)
        if order == 2:
            return self.cspldd(s)
        raise ValueError(f"Spline: order 0, 1 or 2, got {order}")

    def eval(self, s: np.ndarray) -> np.ndarray:
        """``q(s)`` (toppra's path interface)."""
        return self(s, 0)

    def evald(self, s: np.ndarray) -> np.ndarray:
        """``q'(s)`` (toppra's path interface)."""
        return self(s, 1)

    def evaldd(self, s: np.ndarray) -> np.ndarray:
        """``q''(s)`` (toppra's path interface)."""
        return self(s, 2)

    @property
    def waypoints(self) -> tuple[np.ndarray, np.ndarray]:
        """``(knots, q)``: the waypoints the spline passes through (toppra's path interface)."""
        return self.ss_waypoints, self._q_waypoints

    @property
    def path_interval(self) -> np.ndarray:
        """``[s_0, s_end]`` [rad] (toppra's path interface)."""
        return np.array([self.knots[0], self.knots[-1]])

    @property
    def duration(self) -> float:
        """Path length ``s_end - s_0`` [rad] (toppra's path interface)."""
        return float(self.knots[-1] - self.knots[0])

    @property
    def dof(self) -> int:
        """Joints (6)."""
        return int(self._q_waypoints.shape[1])


def joint_path(q: np.ndarray) -> tuple[Spline | None, np.ndarray, np.ndarray]:
    """Cubic spline through the waypoints ``q`` (n, 6) over the chord length
    ``s_k = sum ||q_{i+1} - q_i||``.

    Returns ``(path, knots, group)``: the spline (``None`` if the waypoints do not move),
    the parameter values of the kept waypoints [rad], and the index of each input waypoint
    among the kept ones (steps below :data:`DUPLICATE_STEP` merged into the previous one).
    """
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    moving = steps > DUPLICATE_STEP
    keep = np.concatenate(([True], moving))
    group = np.cumsum(keep) - 1
    knots = np.concatenate(([0.0], np.cumsum(steps[moving])))
    if len(knots) < 2:
        return None, knots, group
    qk = q[keep].copy()
    qk[-1] = q[-1]  # the path must end exactly where the next one starts
    return Spline(knots, qk), knots, group


def _as_is(v: Any) -> Any:
    return v


def _column(v: Any) -> np.ndarray:
    return np.asarray(v)[..., None]


def not_a_knot_slopes(x: np.ndarray, y: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """Knot slopes ``s_i = q'(x_i)`` (n, d) of the C2 cubics through ``(x_i, y_i)`` with
    not-a-knot ends, the splines ``scipy.interpolate.CubicSpline`` builds by default.

    ``start``: first knot of each spline in the concatenated ``x`` (knots increasing within
    a spline; default: one spline); each spline is a block of one tridiagonal system, for
    ``0 < i < n - 1``

    .. math::

        h_i s_{i-1} + 2 (h_{i-1} + h_i) s_i + h_{i-1} s_{i+1}
        = 3 (h_i m_{i-1} + h_{i-1} m_i),

    ``h_i = x_{i+1} - x_i``, chord slopes ``m_i``, and the not-a-knot end rows
    ``h_1 s_0 + (h_0 + h_1) s_1 = ((h_0 + 2 (h_0 + h_1)) h_1 m_0 + h_0^2 m_1) / (h_0 + h_1)``
    (mirrored at the end), solved by LAPACK's ``dgtsv`` (partial pivoting; the blocks do not
    couple, so a spline gets the slopes of its own solve to round-off). One spline of two
    knots: the chord; of three: the parabola through them.

    Raises:
        ValueError: a singular system; several splines and one has fewer than 4 knots.
    """
    dgtsv = _dgtsv()
    n = len(x)
    h = np.diff(x)
    if start is None:  # one spline: the rows by slices (the same elements and operations)
        m = np.diff(y, axis=0) / h[:, None]
        if n == 2:
            return np.vstack([m[0], m[0]])
        if n == 3:
            mid = (h[1] * m[0] + h[0] * m[1]) / (h[0] + h[1])
            return np.vstack([2.0 * m[0] - mid, mid, 2.0 * m[1] - mid])
        i: slice | np.ndarray = slice(1, n - 1)
        im: slice | np.ndarray = slice(0, n - 2)
        s0: int | np.ndarray = 0
        e0: int | np.ndarray = n - 1
    else:
        m = np.diff(y, axis=0) / np.where(h == 0.0, 1.0, h)[:, None]
        s0 = np.asarray(start)
        e0 = np.append(s0[1:], n) - 1
        if np.any(e0 - s0 < 3):
            raise ValueError("not_a_knot_slopes: a spline of several needs at least 4 knots")
        inner = np.ones(n, dtype=bool)
        inner[s0] = inner[e0] = False
        i = np.flatnonzero(inner)
        im = i - 1
    diag = np.empty(n)
    lower = np.zeros(n - 1)
    upper = np.zeros(n - 1)
    b = np.empty_like(y)
    diag[i] = 2.0 * (h[im] + h[i])
    upper[i] = h[im]
    lower[im] = h[i]
    b[i] = 3.0 * (h[i, None] * m[im] + h[im, None] * m[i])

    # (several splines: the end rows' factors as columns; one: the scalars as they are)
    col = _as_is if start is None else _column
    d = x[s0 + 2] - x[s0]
    h0, h1 = h[s0], h[s0 + 1]
    diag[s0], upper[s0] = h1, d
    b[s0] = (col(h0 + 2.0 * d) * col(h1) * m[s0] + col(h0**2) * m[s0 + 1]) / col(d)
    d = x[e0] - x[e0 - 2]
    hl, hp = h[e0 - 1], h[e0 - 2]
    diag[e0], lower[e0 - 1] = hp, d
    b[e0] = (col(hl**2) * m[e0 - 2] + col(2.0 * d + hl) * col(hp) * m[e0 - 1]) / col(d)
    *_, slopes, info = dgtsv(lower, diag, upper, b, 1, 1, 1, 1)
    if info != 0:
        raise ValueError(f"not_a_knot_slopes: singular system (LAPACK info {info})")
    return np.asarray(slopes)


def cubic_coefficients(
    x: np.ndarray,
    y: np.ndarray,
    slopes: np.ndarray | None = None,
    intervals: np.ndarray | None = None,
) -> np.ndarray:
    """Piecewise-cubic (Hermite) coefficients (4, k, d) of the knot ``intervals`` (from knot
    ``i`` to ``i + 1``; default: all), highest power first, local variable ``s - x_i``:
    ``c_3 = y_i``, ``c_2 = s_i``, ``c_1 = (m_i - s_i) / h_i - t_i``, ``c_0 = t_i / h_i`` with
    ``t_i = (s_i + s_{i+1} - 2 m_i) / h_i``; ``slopes`` default :func:`not_a_knot_slopes`
    of one spline."""
    if slopes is None:
        slopes = not_a_knot_slopes(x, y)
    h = np.diff(x)
    if intervals is None:  # (all of one spline: slices)
        hv = h[:, None]
        m = np.diff(y, axis=0) / hv
        t = (slopes[:-1] + slopes[1:] - 2.0 * m) / hv
        return np.stack([t / hv, (m - slopes[:-1]) / hv - t, slopes[:-1], y[:-1]])
    iv = intervals
    m = np.diff(y, axis=0) / np.where(h == 0.0, 1.0, h)[:, None]
    hv = h[iv][:, None]
    t = (slopes[iv] + slopes[iv + 1] - 2.0 * m[iv]) / hv
    return np.stack([t / hv, (m[iv] - slopes[iv]) / hv - t, slopes[iv], y[iv]])


@dataclass(frozen=True)
class SplineTable:
    """Many splines as arrays for the batched kernels.

    Spline ``p``'s knots are ``knots[knot_off[p] : knot_off[p + 1]]`` and its interval
    ``r``'s coefficients ``coef[knot_off[p] - p + r]`` (one interval fewer than knots per
    spline), each (4, 6), highest power first.
    """

    knots: np.ndarray
    knot_off: np.ndarray
    coef: np.ndarray

    @classmethod
    def of(cls, paths: list[Spline]) -> SplineTable:
        """The table of ``paths``, in order."""
        knot_off = np.concatenate(([0], np.cumsum([len(p.knots) for p in paths])))
        knots = np.concatenate([p.knots for p in paths])
        coef = np.concatenate([np.transpose(p.coef, (1, 0, 2)) for p in paths])
        return cls(knots, knot_off.astype(np.int64), np.ascontiguousarray(coef))


def knot_derivatives(table: SplineTable) -> tuple[np.ndarray, np.ndarray]:
    """``(q', q'')`` at every knot of the table (rows as ``table.knots``), with the values
    ``path(knots, 1)``, ``path(knots, 2)`` of scipy's ``PPoly`` (its derivative polynomials at
    ``s - x_i = 0`` of the interval right of the knot, at a spline's end its last interval
    at its length)."""
    knots, knot_off, coef = table.knots, table.knot_off, table.coef
    n_iv = np.diff(knot_off) - 1
    pk = np.repeat(np.arange(len(n_iv)), n_iv + 1)
    end = np.zeros(len(knots), dtype=bool)
    end[knot_off[1:] - 1] = True
    row = np.arange(len(knots)) - pk - end
    c0, c1, c2 = coef[row, 0], coef[row, 1], coef[row, 2]
    qs, qss = c2.copy(), 2.0 * c1
    e = np.flatnonzero(end)
    h = (knots[e] - knots[e - 1])[:, None]
    qs[e] = (c2[e] + 2.0 * c1[e] * h) + 3.0 * c0[e] * (h * h)
    qss[e] = 2.0 * c1[e] + 6.0 * c0[e] * h
    return qs, qss


# -- kernels (kernels.py: numpy on arrays, or per item in compiled loops) ----------------


def interval(v: np.ndarray, lo: int, m: int, x: float, strict: bool) -> int:
    """The interval of ``x`` among the ``m`` sorted values ``v[lo : lo + m]``: the last
    ``j`` with ``v[lo + j] <= x`` (``< x`` if ``strict``), clamped to ``[0, m - 2]``
    (``np.searchsorted`` right, or left if ``strict``, minus one). Scalar (compiled loops)."""
    a, b = 0, m
    while a < b:
        h = (a + b) // 2
        if v[lo + h] < x or (not strict and v[lo + h] == x):
            a = h + 1
        else:
            b = h
    return min(max(a - 1, 0), m - 2)


def horner(coef: np.ndarray, row: Any, d: Any, j: Any) -> tuple[Any, Any, Any]:
    """``(q, q', q'')`` of joint ``j`` of coefficient row ``row`` at local ``d = s - x_i``,
    by Horner's rule."""
    c0, c1, c2, c3 = coef[row, 0, j], coef[row, 1, j], coef[row, 2, j], coef[row, 3, j]
    return (
        ((c0 * d + c1) * d + c2) * d + c3,
        (3.0 * c0 * d + 2.0 * c1) * d + c2,
        6.0 * c0 * d + 2.0 * c1,
    )


def _ppoly(coef: np.ndarray, row: Any, d: Any, j: int) -> Any:
    """``q`` of joint ``j`` of coefficient row ``row`` at ``d`` as scipy's ``PPoly`` sums it:
    the powers of ``d`` term by term from the constant up."""
    K = coef.shape[1]
    res = 0.0
    z = 1.0
    for kp in range(K):
        res = res + coef[row, K - kp - 1, j] * z * 1.0
        if kp < K - 1:
            z = z * d
    return res


def locate(
    v: np.ndarray, off: np.ndarray, pid: np.ndarray, x: np.ndarray, strict: bool
) -> np.ndarray:
    """:func:`interval` of every ``x[k]`` among the values ``v[off[p] : off[p + 1]]`` of
    ``p = pid[k]`` (the numpy side of the kernels): ``np.searchsorted`` per ``p`` (right,
    or left if ``strict``) minus one, clamped, as a bisection over all points at once (a
    search per ``p`` costs a pass over all points for each one)."""
    pid = np.asarray(pid, dtype=np.int64)
    x = np.asarray(x, dtype=float)
    lo = off[pid]
    m = off[pid + 1] - lo
    a = np.zeros(len(x), dtype=np.int64)
    b = m.copy()
    top = np.maximum(m - 1, 0)
    while True:
        act = a < b
        if not act.any():
            break
        h = (a + b) // 2
        vh = v[lo + np.minimum(h, top)]
        # (searchsorted's order: a NaN ``x`` sorts after every value)
        go = ~(vh >= x) if strict else ~(x < vh)
        a = np.where(act & go, h + 1, a)
        b = np.where(act & ~go, h, b)
    return np.clip(a - 1, 0, m - 2)


def evaluate_ppoly(table: SplineTable, pid: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``q(s[k])`` (n, 6) of spline ``pid[k]`` with scipy ``PPoly``'s arithmetic (its
    interval search, ends extrapolated), so the values equal the splines' own ``path(s)``
    bit for bit (a test)."""
    pid = np.asarray(pid, dtype=np.int64)
    r = locate(table.knots, table.knot_off, pid, s, False)
    lo = table.knot_off[pid]
    row, d = lo - pid + r, s - table.knots[lo + r]
    q = np.empty((len(s), table.coef.shape[2]))
    for j in range(table.coef.shape[2]):
        q[:, j] = _ppoly(table.coef, row, d, j)
    return q


def _evaluate_loop(pid, s, knot_off, knots, coef):
    """:func:`evaluate`, compiled."""
    n = len(s)
    q, qs, qss = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    right, left = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    for k in range(n):
        lo = knot_off[pid[k]]
        m = knot_off[pid[k] + 1] - lo
        r = interval(knots, lo, m, s[k], False)
        right[k] = r
        left[k] = interval(knots, lo, m, s[k], True)
        d = s[k] - knots[lo + r]
        for j in range(6):
            q[k, j], qs[k, j], qss[k, j] = horner(coef, lo - pid[k] + r, d, j)
    return q, qs, qss, right, left


def evaluate(
    table: SplineTable, pid: np.ndarray, s: np.ndarray, compiled: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(q, q', q'', right, left)`` of spline ``pid[k]`` at ``s[k]`` by Horner's rule
    ((n, 6) each), and the knot interval of each point counting a point on a knot to the
    right one (``right``) and to the left one (``left``)."""
    pid = np.ascontiguousarray(pid, dtype=np.int64)
    s = np.ascontiguousarray(s, dtype=float)
    if compiled:
        loop = kernels.compiled(_evaluate_loop, (interval,), (horner,))
        return loop(pid, s, table.knot_off, table.knots, table.coef)
    right = locate(table.knots, table.knot_off, pid, s, False)
    left = locate(table.knots, table.knot_off, pid, s, True)
    lo = table.knot_off[pid]
    row, d = lo - pid + right, s - table.knots[lo + right]
    out = np.empty((3, len(s), 6))
    for j in range(6):
        out[0, :, j], out[1, :, j], out[2, :, j] = horner(table.coef, row, d, j)
    return out[0], out[1], out[2], right, left
