"""A path's velocity profile: constant path acceleration per grid interval.

Within grid interval ``i`` of a profile: ``sdd = sdd_i``, ``sd(t) = sd_i + sdd_i tau``,
``s(t) = s_i + sd_i tau + sdd_i tau^2 / 2`` with ``tau = t - t_i``, and
``t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sd_i + sd_{i+1})`` (toppra's ``ParametrizeConstAccel``;
a test compares them). :class:`SegmentProfile` is one profile; :class:`ProfileTable` holds
many for the batched kernels: the times (:func:`times`), positions and joint motion at given
times (:func:`evaluate`), times at given path positions (:func:`time_at`) and the waypoint
press flags at path positions (:func:`press_flags`), each numpy or compiled
(:mod:`planner.retime.kernels`: the same values).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.retime import kernels
from planner.retime.kernels import maximum, minimum, select
from planner.retime.spline import Spline, SplineTable, horner, interval, locate
from planner.types import PathSegment

__all__ = [
    "ProfileTable",
    "SegmentProfile",
    "evaluate",
    "press_flags",
    "static_profile",
    "time_at",
    "times",
]


@dataclass(frozen=True)
class SegmentProfile:
    """A path and its velocity profile (module docstring).

    Attributes:
        segment: the plan's segment (the first one the profile spans), its waypoints.
        path: its spline ``q(s)``, ``None`` when it does not move.
        knots: ``s`` of the kept waypoints [rad]; ``press``: their press flags.
        grid: (N+1,) gridpoints [rad]; ``sd``: (N+1,) path velocity [1/s]; ``sdd``: (N,)
            path acceleration [1/s^2]; ``ts``: (N+1,) times from the profile's start [s].
        owner: the plan segment of each knot interval; empty when the path does not move.
    """

    segment: PathSegment
    path: Spline | None
    knots: np.ndarray
    press: np.ndarray
    grid: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    ts: np.ndarray
    owner: np.ndarray

    @property
    def duration(self) -> float:
        """The profile's duration [s]."""
        return float(self.ts[-1])

    def slowed(self, k: float) -> SegmentProfile:
        """This profile run ``k`` times as fast, ``0 < k <= 1``: ``s_k(t) = s(k t)``, so
        ``sd -> k sd``, ``sdd -> k^2 sdd``, ``ts -> ts / k`` (the same path, exactly)."""
        if k == 1.0 or self.path is None:
            return self
        return replace(self, sd=self.sd * k, sdd=self.sdd * (k * k), ts=self.ts / k)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(s, q, qd, qdd)`` at local times ``t`` [s] (clipped to the profile), the spline
        evaluated by scipy: ``qd = q'(s) sd``, ``qdd = q'(s) sdd + q''(s) sd^2``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        n = len(t)
        if self.path is None:
            q = np.broadcast_to(self.segment.q[-1], (n, 6)).copy()
            return np.zeros(n), q, np.zeros((n, 6)), np.zeros((n, 6))
        i = np.clip(np.searchsorted(self.ts, t, side="right") - 1, 0, len(self.sdd) - 1)
        tau = t - self.ts[i]
        s = self.grid[i] + self.sd[i] * tau + 0.5 * self.sdd[i] * tau**2
        s = np.clip(s, self.grid[i], self.grid[i + 1])  # round-off past the interval end
        sd = np.maximum(self.sd[i] + self.sdd[i] * tau, 0.0)
        sdd = self.sdd[i]
        q = self.path(s)
        qs = self.path(s, 1)
        qd = qs * sd[:, None]
        qdd = qs * sdd[:, None] + self.path(s, 2) * (sd**2)[:, None]
        return s, q, qd, qdd


def static_profile(
    seg: PathSegment, knots: np.ndarray, press: np.ndarray, owner: int
) -> SegmentProfile:
    """The profile of waypoints that do not move (plan segment ``owner``): no time."""
    z = np.zeros(1)
    return SegmentProfile(seg, None, knots, press, z, z, np.zeros(0), z, np.full(0, owner))


@dataclass(frozen=True)
class ProfileTable:
    """Moving profiles as arrays: profile ``p``'s ``grid``, ``sd``, ``ts`` at
    ``goff[p] : goff[p + 1]`` and its ``sdd`` at rows ``goff[p] - p`` on (one fewer);
    its spline in ``splines`` (spline ``p``)."""

    grid: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    ts: np.ndarray
    goff: np.ndarray
    splines: SplineTable

    @classmethod
    def of(cls, profiles: list[SegmentProfile]) -> ProfileTable:
        """The table of ``profiles`` (each with a path), in order."""
        goff = np.concatenate(([0], np.cumsum([len(p.grid) for p in profiles]))).astype(np.int64)
        grid, sd, ts, sdd = (
            np.ascontiguousarray(np.concatenate([getattr(p, f) for p in profiles]))
            for f in ("grid", "sd", "ts", "sdd")
        )
        paths = [p.path for p in profiles]
        assert all(p is not None for p in paths)
        return cls(grid, sd, sdd, ts, goff, SplineTable.of(paths))  # type: ignore[arg-type]


# -- times -------------------------------------------------------------------------------


def _running_sums(x, off):
    """Per profile ``p`` (entries ``off[p] : off[p + 1]``, one more than of its steps
    ``x[off[p] : off[p + 1] - 1]``; ``x[off[p + 1] - 1]`` lies between two profiles),
    ``[0, cumsum(steps)]``: left-to-right sums as ``np.cumsum``'s."""
    out = np.empty(off[-1])
    for p in range(len(off) - 1):
        a, b = off[p], off[p + 1]
        out[a] = 0.0
        acc = 0.0
        for i in range(a, b - 1):
            acc = x[i] if i == a else acc + x[i]
            out[i + 1] = acc
    return out


def times(
    grid: np.ndarray, sd: np.ndarray, off: np.ndarray | None = None, compiled: bool = False
) -> np.ndarray:
    """Times [s] of the gridpoints of profiles ``grid``, ``sd`` concatenated (profile ``p``
    at ``off[p] : off[p + 1]``; default: one): ``t_0 = 0``,
    ``t_{i+1} = t_i + 2 ds_i / (sd_i + sd_{i+1})`` (``inf`` where both speeds vanish)."""
    off = np.array([0, len(grid)], dtype=np.int64) if off is None else off
    ds = np.diff(grid)
    denom = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        dts = np.where(denom > 0, 2.0 * ds / denom, np.inf)
    if compiled:
        return kernels.compiled(_running_sums)(dts, off)
    out = np.empty(len(grid))
    for a, b in zip(off[:-1].tolist(), off[1:].tolist(), strict=True):
        out[a] = 0.0
        out[a + 1 : b] = np.cumsum(dts[a : b - 1])
    return out


# -- kernels: positions, times and press flags of many profiles ---------------------------


def _motion(tau, i, iv, grid, sd, sdd):
    """Path position and velocity ``(s, sd)`` at ``tau`` after gridpoint ``i`` (interval
    row ``iv``), clipped to the interval (round-off past its end) and to ``sd >= 0``."""
    x = grid[i] + sd[i] * tau + 0.5 * sdd[iv] * tau * tau
    x = minimum(maximum(x, grid[i]), grid[i + 1])
    return x, maximum(sd[i] + sdd[iv] * tau, 0.0)


def _joint(coef, row, d, j, v, u):
    """``(q, qd, qdd)`` of joint ``j`` at spline row ``row``, local ``d``, path velocity
    ``v`` and acceleration ``u``: ``qd = q' v``, ``qdd = q' u + q'' v^2``."""
    q, qs, qss = horner(coef, row, d, j)
    return q, qs * v, qs * u + qss * v * v


def _elapsed(s, i, ip, grid, sd, sdd, ts):
    """The time the profile reaches ``s`` in grid interval ``i`` (interval row ``ip``):
    ``t_i + 2 ds / (sd_i + sqrt(sd_i^2 + 2 sdd ds))``, at most ``t_{i+1}``."""
    ds = maximum(s - grid[i], 0.0)
    v = sd[i]
    root = np.sqrt(maximum(v * v + 2.0 * sdd[ip] * ds, 0.0))
    tau = select(v + root > 0, 2.0 * ds / (v + root), 0.0)
    return minimum(ts[i] + tau, ts[i + 1])


def _flags(x, lo, m, r, knots, press):
    """``(pressed, near)`` at ``x`` in knot interval ``r`` of the profile whose knots and
    0/1 press flags are at ``lo : lo + m``: the flags' interpolant (``np.interp``'s
    arithmetic) ``>= 1 - 1e-12``, and ``> 1e-12`` or a pressed knot one before or two
    after the interval (more than two knots)."""
    k0, k1 = knots[lo + r], knots[lo + r + 1]
    p0, p1 = press[lo + r], press[lo + r + 1]
    slope = (p1 - p0) / (k1 - k0)
    value = select(x == k0, p0, slope * (x - k0) + p0)
    value = select(x >= knots[lo + m - 1], press[lo + m - 1], value)
    value = select(x < knots[lo], press[lo], value)
    before = press[lo + maximum(r - 1, 0)] > 0.5
    after = press[lo + minimum(r + 2, m - 1)] > 0.5
    near = (value > 1e-12) | ((m > 2) & (((r >= 1) & before) | ((r + 2 <= m - 1) & after)))
    return value >= 1.0 - 1e-12, near


def _evaluate_loop(pid, t, goff, ts, grid, sd, sdd, knot_off, knots, coef):
    """:func:`evaluate`, compiled."""
    n = len(t)
    s_out, q, qd, qdd = np.empty(n), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    for k in range(n):
        p = pid[k]
        g0, m = goff[p], goff[p + 1] - goff[p]
        tk = min(max(t[k], 0.0), ts[g0 + m - 1])
        i = g0 + interval(ts, g0, m, tk, False)
        x, v = _motion(tk - ts[i], i, i - p, grid, sd, sdd)
        s_out[k] = x
        lo = knot_off[p]
        r = interval(knots, lo, knot_off[p + 1] - lo, x, False)
        for j in range(6):
            q[k, j], qd[k, j], qdd[k, j] = _joint(
                coef, lo - p + r, x - knots[lo + r], j, v, sdd[i - p]
            )
    return s_out, q, qd, qdd


def _time_at_loop(pid, s, goff, grid, sd, sdd, ts):
    """:func:`time_at`, compiled."""
    out = np.empty(len(s))
    for k in range(len(s)):
        p = pid[k]
        i = goff[p] + interval(grid, goff[p], goff[p + 1] - goff[p], s[k], False)
        out[k] = _elapsed(s[k], i, i - p, grid, sd, sdd, ts)
    return out


def _flags_loop(pid, s, koff, knots, press):
    """:func:`press_flags`, compiled."""
    n = len(s)
    out, near, iv = (
        np.empty(n, dtype=np.bool_),
        np.empty(n, dtype=np.bool_),
        np.empty(n, dtype=np.int64),
    )
    for k in range(n):
        lo, m = koff[pid[k]], koff[pid[k] + 1] - koff[pid[k]]
        r = interval(knots, lo, m, s[k], False)
        iv[k] = r
        out[k], near[k] = _flags(s[k], lo, m, r, knots, press)
    return out, near, iv


_HELPERS = (interval,)
_INLINE = (horner, _motion, _joint, _elapsed, _flags)


def evaluate(
    table: ProfileTable, pid: np.ndarray, t: np.ndarray, compiled: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(s, q, qd, qdd)`` (n,), (n, 6) x 3 at local times ``t[k]`` [s] of profile ``pid[k]``
    (clipped to it; the spline by Horner's rule, equal to scipy's to round-off)."""
    pid = np.ascontiguousarray(pid, dtype=np.int64)
    t = np.ascontiguousarray(t, dtype=float)
    g, sp = table, table.splines
    if compiled:
        loop = kernels.compiled(_evaluate_loop, _HELPERS, _INLINE)
        return loop(pid, t, g.goff, g.ts, g.grid, g.sd, g.sdd, sp.knot_off, sp.knots, sp.coef)
    tk = minimum(maximum(t, 0.0), g.ts[g.goff[pid + 1] - 1])
    i = g.goff[pid] + locate(g.ts, g.goff, pid, tk, False)
    iv = i - pid
    x, v = _motion(tk - g.ts[i], i, iv, g.grid, g.sd, g.sdd)
    lo = sp.knot_off[pid]
    r = locate(sp.knots, sp.knot_off, pid, x, False)
    row, d = lo - pid + r, x - sp.knots[lo + r]
    q, qd, qdd = np.empty((len(t), 6)), np.empty((len(t), 6)), np.empty((len(t), 6))
    for j in range(6):
        q[:, j], qd[:, j], qdd[:, j] = _joint(sp.coef, row, d, j, v, g.sdd[iv])
    return x, q, qd, qdd


def time_at(table: ProfileTable, pid: np.ndarray, s: np.ndarray, compiled: bool) -> np.ndarray:
    """Times [s] at which profile ``pid[k]`` reaches path position ``s[k]`` (the inverse of
    ``s(t)`` within its grid interval)."""
    pid = np.ascontiguousarray(pid, dtype=np.int64)
    s = np.ascontiguousarray(s, dtype=float)
    g = table
    if compiled:
        loop = kernels.compiled(_time_at_loop, _HELPERS, _INLINE)
        return loop(pid, s, g.goff, g.grid, g.sd, g.sdd, g.ts)
    i = g.goff[pid] + locate(g.grid, g.goff, pid, s, False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _elapsed(s, i, i - pid, g.grid, g.sd, g.sdd, g.ts)


def press_flags(
    koff: np.ndarray,
    knots: np.ndarray,
    press: np.ndarray,
    pid: np.ndarray,
    s: np.ndarray,
    compiled: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The waypoint part of the stroke labels of many profiles (profile ``p``'s knots and
    0/1 press flags at ``koff[p] : koff[p + 1]``, at least two) at path positions
    ``s[k]`` of profile ``pid[k]``: ``(pressed, near, iv)``, pressed outright (both
    neighbouring knots pressed), in or next to a touch-down or lift-off interval (where the
    tip's height decides), and the knot interval of ``s``."""
    pid = np.ascontiguousarray(pid, dtype=np.int64)
    s = np.ascontiguousarray(s, dtype=float)
    if compiled:
        return kernels.compiled(_flags_loop, _HELPERS, _INLINE)(pid, s, koff, knots, press)
    r = locate(knots, koff, pid, s, False)
    with np.errstate(divide="ignore", invalid="ignore"):
        out, near = _flags(s, koff[pid], koff[pid + 1] - koff[pid], r, knots, press)
    return out, near, r
