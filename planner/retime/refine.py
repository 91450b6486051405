"""The refinement: solve every problem, check its profile between gridpoints, refine the
grid where it fails, solve again; the best profile of each problem is its timing.

TOPP-RA enforces the limits at gridpoints. Where a profile exceeds a joint velocity or
acceleration limit between them (:func:`overshoot`), or stalls at an interior gridpoint
(:func:`stalls`: no constraint forces a rest inside a piece, so such a stop is the grid's
artefact, ``docs/retime.md``), those grid intervals and their neighbours are quartered
(:func:`refined_grids`) and only those problems are solved again, all of a round in one
call of the solver; a refined grid keeps the rows of its old gridpoints. At most
``rounds`` rounds; a problem keeps its best round (no stall, least excess).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from planner.errors import SegmentRetimingError
from planner.retime import kernels
from planner.retime.problem import Problem, Rows, point_data
from planner.retime.profile import SegmentProfile, times
from planner.retime.spline import horner, interval

__all__ = [
    "CHECKS",
    "LIMIT_SLACK",
    "MIN_STEP",
    "REFINE_ROUNDS",
    "STALL",
    "WARN_EXCESS",
    "Solve",
    "overshoot",
    "profile_overshoot",
    "refined_grids",
    "solve",
    "stalls",
]

log = logging.getLogger("planner.retime")

#: Refinement rounds of the grid where limits fail between gridpoints.
REFINE_ROUNDS = 6
#: Instants per grid interval where the velocity is checked after solving.
CHECKS = 4
#: Relative excess between gridpoints taken as round-off, far below the validator's 1e-3.
LIMIT_SLACK = 1e-4
#: Relative excess between gridpoints above which the retimer warns (the validator's
#: default ``limit_tolerance``, checked at every controller sample).
WARN_EXCESS = 1e-3
#: Smallest grid interval [rad] the refinement still splits.
MIN_STEP = 2e-6
#: An interior gridpoint whose path speed is below this fraction of its faster
#: neighbour's has stalled (:func:`stalls`).
STALL = 0.05

#: A solver: ``solve(problem, active, s, off, rows) -> (x, sd, failures)``: for problems
#: ``active`` (positions in ``problem``) with gridpoints ``s[off[j] : off[j + 1]]`` and
#: their :class:`~planner.retime.problem.Rows`, ``x = sd^2`` and the path velocity ``sd``
#: at every gridpoint (rest to rest), and ``(j, reason)`` of problems it could not solve.
Solve = Callable[[Problem, np.ndarray, np.ndarray, np.ndarray, Rows],
                 tuple[np.ndarray, np.ndarray, list[tuple[int, str]]]]  # fmt: skip


def stalls(sd: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Per gridpoint of the profiles concatenated in ``sd`` (profile ``k`` at
    ``off[k] : off[k + 1]``), whether its grid interval has an end that is an interior
    gridpoint where the path speed collapsed, ``sd_i < STALL max(sd_{i-1}, sd_{i+1})``
    (the last entry of each profile, no interval, is False)."""
    n = len(sd)
    out = np.zeros(n, dtype=bool)
    if n < 3:
        return out
    inner = np.ones(n, dtype=bool)
    inner[off[:-1]] = False
    inner[off[1:] - 1] = False
    i = np.flatnonzero(inner)
    stalled = i[sd[i] < STALL * np.maximum(sd[i - 1], sd[i + 1])]
    out[stalled - 1] = True
    out[stalled] = True
    return out


def refined_grids(
    s: np.ndarray, pid: np.ndarray, off: np.ndarray, ratio: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The next round's grids of the problems whose profiles fail.

    ``s``: the gridpoints of this round, problem ``pid[g]``, problem ``j``'s at
    ``off[j] : off[j + 1]``; ``ratio``: the excess per grid interval (at its first
    gridpoint). Every interval with ``ratio > 1 + LIMIT_SLACK`` and its neighbours (within
    the problem), when longer than :data:`MIN_STEP`, gets gridpoints at its quarters; a
    problem's new grid is ``np.union1d`` of its grid and those. Returns ``(s, pid, src)``
    over the refined problems only (same order), ``src`` the index in this round's arrays
    of an old gridpoint, -1 for a new one; None when nothing is refined.
    """
    lens = np.diff(off)
    bad = np.flatnonzero(ratio > 1.0 + LIMIT_SLACK)
    j = np.searchsorted(off, bad, side="right") - 1
    local = np.clip(bad[:, None] - off[j, None] + np.array([-1, 0, 1]), 0, lens[j, None] - 2)
    bad = np.unique((local + off[j, None]).ravel())
    bad = bad[s[bad + 1] - s[bad] > MIN_STEP]  # (bad + 1: the same problem's next gridpoint)
    if len(bad) == 0:
        return None
    new_s = (s[bad, None] + np.array([0.25, 0.5, 0.75]) * (s[bad + 1] - s[bad])[:, None]).ravel()
    old = np.flatnonzero(np.isin(pid, np.unique(pid[bad])))
    all_s = np.concatenate((s[old], new_s))
    all_pid = np.concatenate((pid[old], np.repeat(pid[bad], 3)))
    order = np.lexsort((all_s, all_pid))  # (stable: an old point before an equal new one)
    all_s, all_pid = all_s[order], all_pid[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (all_s[1:] != all_s[:-1]) | (all_pid[1:] != all_pid[:-1])
    order = order[first]
    src = np.where(order < len(old), old[np.minimum(order, len(old) - 1)], -1)
    return all_s[first], all_pid[first], src


# -- the check between gridpoints ---------------------------------------------------------


def _derivatives(lo, m, cbase, knots, coef, x, qs, qss):
    """``q'``, ``q''`` at ``x`` of the spline whose knots are ``knots[lo : lo + m]`` and
    whose coefficient rows start at ``cbase`` (into ``qs``, ``qss``, (6,) each)."""
    r = interval(knots, lo, m, x, False)
    for j in range(6):
        _, qs[j], qss[j] = horner(coef, cbase + r, x - knots[lo + r], j)


def _overshoot_loop(off, pid, s, x, knot_off, knots, coef, v_lim, a_lim):
    """:func:`overshoot`, compiled (the velocity at :data:`CHECKS` instants, the
    acceleration's exact peak per interval)."""
    ratio = np.zeros(len(s))
    for k in range(len(off) - 1):
        p = pid[off[k]]
        lo, m = knot_off[p], knot_off[p + 1] - knot_off[p]
        cbase = lo - p
        qs, qss, q0, q00, q1, q11 = (
            np.empty(6),
            np.empty(6),
            np.empty(6),
            np.empty(6),
            np.empty(6),
            np.empty(6),
        )
        for g in range(off[k], off[k + 1] - 1):
            ds = s[g + 1] - s[g]
            x0, x1 = max(x[g], 0.0), max(x[g + 1], 0.0)
            sd0, sd1 = math.sqrt(x0), math.sqrt(x1)
            u = (x1 - x0) / (2.0 * ds)
            if sd0 + sd1 <= 0.0:
                ratio[g] = np.inf  # stalled at rest: refine it
                continue
            dt = 2.0 * ds / (sd0 + sd1)
            worst = 0.0
            for c in range(CHECKS):
                tau = (c + 0.5) / CHECKS * dt
                sc = min(max(s[g] + sd0 * tau + 0.5 * u * tau * tau, s[g]), s[g + 1])
                sd = max(sd0 + u * tau, 0.0)
                _derivatives(lo, m, cbase, knots, coef, sc, qs, qss)
                for j in range(6):
                    worst = max(worst, abs(qs[j] * sd) / v_lim[j])
                    worst = max(worst, abs(qs[j] * u + qss[j] * sd * sd) / a_lim[j])
            _derivatives(lo, m, cbase, knots, coef, s[g], q0, q00)
            _derivatives(lo, m, cbase, knots, coef, s[g + 1], q1, q11)
            _derivatives(lo, m, cbase, knots, coef, s[g] + 0.5 * ds, qs, qss)
            xm = x0 + u * ds
            for j in range(6):
                f0 = q0[j] * u + q00[j] * x0
                f1 = q1[j] * u + q11[j] * x1
                fm = qs[j] * u + qss[j] * xm
                b = 4.0 * fm - 3.0 * f0 - f1
                c2 = 2.0 * (f0 + f1) - 4.0 * fm
                t = 0.0
                if c2 != 0.0:
                    t = min(max(-b / (2.0 * c2), 0.0), 1.0)
                fv = f0 + b * t + c2 * t * t
                worst = max(worst, max(abs(f0), abs(f1), abs(fv)) / a_lim[j])
            ratio[g] = worst
    return ratio


def profile_overshoot(prof: SegmentProfile, v_lim: np.ndarray, a_lim: np.ndarray) -> np.ndarray:
    """:func:`overshoot` of one profile (per grid interval) with its spline's scipy arithmetic."""
    dt = np.diff(prof.ts)
    f = (np.arange(CHECKS) + 0.5) / CHECKS
    t = (prof.ts[:-1, None] + f[None, :] * dt[:, None]).ravel()
    _, _, qd, qdd = prof.evaluate(t)
    ratio = np.maximum(np.abs(qd) / v_lim, np.abs(qdd) / a_lim).max(axis=1)
    sampled = ratio.reshape(-1, CHECKS).max(axis=1)
    path, g, u = prof.path, prof.grid, prof.sdd
    assert path is not None
    x = prof.sd**2
    ds = np.diff(g)

    def qdd_at(s: np.ndarray, xs: np.ndarray) -> np.ndarray:
        return path(s, 1) * u[:, None] + path(s, 2) * xs[:, None]

    f0 = qdd_at(g[:-1], x[:-1])
    fm = qdd_at(g[:-1] + 0.5 * ds, x[:-1] + u * ds)
    f1 = qdd_at(g[1:], x[1:])
    b = 4.0 * fm - 3.0 * f0 - f1
    c = 2.0 * (f0 + f1) - 4.0 * fm
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.clip(np.where(c != 0.0, -b / (2.0 * c), 0.0), 0.0, 1.0)
    fv = f0 + b * tau + c * tau**2
    peak = np.maximum(np.maximum(np.abs(f0), np.abs(f1)), np.abs(fv)) / a_lim
    return np.maximum(sampled, peak.max(axis=1))


def overshoot(
    problem: Problem, s: np.ndarray, pid: np.ndarray, off: np.ndarray, x: np.ndarray, sd: np.ndarray
) -> np.ndarray:
    """Per gridpoint (its grid interval; a problem's last gridpoint gets 0), the largest
    ratio of a joint velocity or acceleration to its limit inside the interval, for the
    profiles ``x = sd^2`` at gridpoints ``s`` of problems ``pid`` (problem ``j``'s at
    ``off[j] : off[j + 1]``).

    Velocity: at :data:`CHECKS` interior instants. Acceleration: exactly, where no spline
    knot lies inside the interval: there ``q'`` is quadratic and ``q''`` linear in ``s``
    and ``x`` linear (constant ``sdd = u``), so ``qdd_j = q_j' u + q_j'' x`` is a quadratic
    whose extremum is at an end or at its vertex. ``problem.compiled``: the compiled kernel
    on ``x`` (an interval at rest at both ends: ``inf``); else each profile with scipy's
    spline arithmetic on ``sd`` (a profile that never ends: ``inf`` everywhere).
    """
    v_lim, a_lim, _ = problem.settings.limits(problem.robot)
    if problem.compiled:
        t = problem.table
        loop = kernels.compiled(_overshoot_loop, (_derivatives, interval), (horner,))
        return loop(off, pid, s, x, t.knot_off, t.knots, t.coef, v_lim, a_lim)
    ratio = np.zeros(len(s))
    for j in range(len(off) - 1):
        a, b = int(off[j]), int(off[j + 1])
        p, grid, v = int(pid[a]), s[a:b], sd[a:b]
        sdd = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * np.diff(grid))
        ts = times(grid, v)
        if not np.isfinite(ts[-1]):
            ratio[a : b - 1] = np.inf
            continue
        prof = SegmentProfile(problem.segments[p], problem.paths[p], problem.paths[p].knots,
                              problem.press[p], grid, v, sdd, ts, problem.owners(p))  # fmt: skip
        ratio[a : b - 1] = profile_overshoot(prof, v_lim, a_lim)
    return ratio


# -- the loop ---------------------------------------------------------------------------


def _owner(problem: Problem, p: int) -> int:
    """The plan segment problem ``p`` starts in (its piece's first)."""
    return int(problem.pieces[int(problem.index[p])].owner[0])


def _report_excess(segment: int, worst: float) -> None:
    """Log a joint limit still exceeded between gridpoints after the refinement (ratio
    ``worst`` to the limit): a warning above :data:`WARN_EXCESS` (the validator checks
    every controller sample; below it a user cannot act on it), else a note."""
    if worst > 1.0 + LIMIT_SLACK:
        level = logging.WARNING if worst > 1.0 + WARN_EXCESS else logging.INFO
        log.log(
            level,
            "segment %d: a joint limit exceeded by %.2g (relative) between TOPP-RA gridpoints",
            segment,
            worst - 1,
        )


def solve(
    problem: Problem,
    solver: Solve,
    which: np.ndarray | None = None,
    rounds: int = REFINE_ROUNDS,
    stats: dict[str, float] | None = None,
    reuse: bool = True,
) -> list[SegmentProfile]:
    """The profiles of problems ``which`` (positions, increasing; default all), in order:
    solved by ``solver``, refined (module docstring) for at most ``rounds`` rounds.

    ``stats``, when given, receives ``problems``, ``rounds``, ``solves`` (problems solved
    over all rounds), ``solved_gridpoints`` and ``gridpoints`` (final). ``reuse``: a
    refined grid keeps the rows of its old gridpoints (False: all computed again; the same
    numbers).

    Raises:
        SegmentRetimingError: the solver found no parametrisation of a problem (the first
            one of the first round where one fails), or a profile never ends.
    """
    which = np.arange(len(problem)) if which is None else np.asarray(which, dtype=np.int64)
    if len(which) == 0:
        return []
    g, goff = problem.grid, problem.grid_off
    lens = np.diff(goff)[which]
    s = np.concatenate([g[goff[p] : goff[p + 1]] for p in which.tolist()])
    pid = np.repeat(which, lens)
    rows = point_data(problem, pid, s)
    best: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
    best_score: dict[int, float] = {}
    counts = {"problems": len(which), "rounds": 0, "solves": 0, "solved_gridpoints": 0}
    active = which
    for rnd in range(rounds + 1):
        counts["rounds"] += 1
        counts["solves"] += len(active)
        counts["solved_gridpoints"] += int(lens.sum())
        off = np.concatenate(([0], np.cumsum(lens))).astype(np.int64)
        x, sd, failures = solver(problem, active, s, off, rows)
        if failures:
            j, reason = failures[0]
            p = int(active[j])
            raise SegmentRetimingError(_owner(problem, p), problem.segments[p].kind, reason)
        ratio = overshoot(problem, s, pid, off, x, sd)
        worst = np.maximum.reduceat(ratio, off[:-1])  # (a problem's last entry is 0)
        stall = stalls(sd, off)
        # A stalled profile is the worst of all; its intervals at the stall are refined.
        score = np.where(np.add.reduceat(stall, off[:-1]) > 0, np.inf, worst)
        for j, p in enumerate(active.tolist()):
            if p not in best or score[j] < best_score[p]:
                a, b = int(off[j]), int(off[j + 1])
                best[p] = (s[a:b], sd[a:b], float(worst[j]))
                best_score[p] = float(score[j])
        if rnd == rounds:
            break
        refined = refined_grids(s, pid, off, np.where(stall, np.inf, ratio))
        if refined is None:
            break
        s, pid, src = refined
        if reuse:
            new = src < 0
            rows = rows.take(src, point_data(problem, pid[new], s[new]), problem.compiled)
        else:
            rows = point_data(problem, pid, s)
        active = np.unique(pid)
        lens = np.bincount(np.searchsorted(active, pid), minlength=len(active))
    if stats is not None:
        stats.update({k: float(v) for k, v in counts.items()})
        stats["gridpoints"] = float(sum(len(best[p][0]) for p in which.tolist()))
    return _profiles(problem, which, best)


def _profiles(
    problem: Problem, which: np.ndarray, best: dict[int, tuple[np.ndarray, np.ndarray, float]]
) -> list[SegmentProfile]:
    """Every problem's best profile at once: constant path acceleration per interval,
    exactly consistent with ``sd``, and the times (:func:`planner.retime.profile.times`)."""
    grid = np.concatenate([best[p][0] for p in which.tolist()])
    sd = np.concatenate([best[p][1] for p in which.tolist()])
    goff = np.concatenate(([0], np.cumsum([len(best[p][0]) for p in which.tolist()])))
    goff = goff.astype(np.int64)
    ds = np.diff(grid)
    with np.errstate(divide="ignore", invalid="ignore"):
        sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)  # (entries across two: unused)
    ts = times(grid, sd, goff, problem.compiled)
    out = []
    for j, p in enumerate(which.tolist()):
        a, b = int(goff[j]), int(goff[j + 1])
        if not np.isfinite(ts[b - 1]):
            raise SegmentRetimingError(
                _owner(problem, p),
                problem.segments[p].kind,
                "path velocity vanishes inside the segment",
            )
        _report_excess(_owner(problem, p), best[p][2])
        out.append(SegmentProfile(
            problem.segments[p], problem.paths[p], problem.paths[p].knots, problem.press[p],
            grid[a:b], sd[a:b], sdd[a : b - 1], ts[a:b], problem.owners(p),
        ))  # fmt: skip
    return out
