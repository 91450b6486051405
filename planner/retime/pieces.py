"""Pieces: where the arm must rest. The plan's waypoints are cut into runs that are each one
rest-to-rest TOPP-RA problem.

A piece ends where the arm must stop (:func:`hard_cuts`: true stroke corners, joint
reversals, touch-down and lift-off with ``touchdown="rest"``) and where a spline through
the waypoints would stray from the geometry the planner checked (the blend check,
:func:`blend_cuts`): beside such a turn the waypoint intervals are halved first, and a turn
still too sharp once they are short is cut (:func:`plan_pieces`). The blend check runs over
all pieces at once; :func:`screen` is the same check with a margin on splines solved all at
once, which clears most pieces before the exact check sees them (the same pieces result).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from planner.geometry import segment_distance
from planner.retime.dynamics import Chain, tcp_positions
from planner.retime.settings import RetimeSettings, kernels_compiled
from planner.retime.spline import (
    DUPLICATE_STEP,
    Spline,
    SplineTable,
    cubic_coefficients,
    evaluate_ppoly,
    horner,
    joint_path,
    not_a_knot_slopes,
)
from planner.retime.zones import STROKE_KINDS, PlanZones
from planner.types import JointPlan
from robot.model import RobotModel

__all__ = [
    "MIN_AIR_CHORD",
    "MIN_CHORD",
    "SCREEN_MARGIN",
    "TCP_LEVER",
    "Piece",
    "blend_cuts",
    "concat",
    "hard_cuts",
    "plan_pieces",
    "screen",
    "split",
    "subdivide",
    "turns",
]

#: Upper bound on ``||dp/dq||`` [m/rad] of the IRB120 TCP (reach plus brush): a joint-space
#: deviation ``e`` moves the TCP by at most ``TCP_LEVER e``; only waypoints past
#: ``blend_tolerance / TCP_LEVER`` are checked with forward kinematics.
TCP_LEVER = 0.8
#: Waypoint steps [rad] merged before the cutting.
MERGE_STEP = 1e-5
#: Shortest TCP step [m] (painted) or joint step [rad] (air) that is halved near a turn.
MIN_CHORD = 2.5e-4
MIN_AIR_CHORD = 2e-3
#: Relative margin below each tolerance within which :func:`screen` leaves a piece to the
#: exact check (its arithmetic differs from the exact check's by round-off).
SCREEN_MARGIN = 1e-6
#: Halvings of a piece's intervals beside its turns before they are cut; depth of cutting
#: (pieces cut, their parts checked again) before the blend check stops.
_HALVINGS = 16
_DEPTH = 8


@dataclass(frozen=True)
class Piece:
    """Consecutive waypoints of the plan, maybe over several segments, timed rest to rest.

    ``owner[i]`` is the plan segment that waypoint interval ``i`` (from waypoint ``i`` to
    ``i + 1``) belongs to; ``q`` (n, 6) [rad], ``tcp`` (n, 3) [m], ``press`` (n,) as in
    :class:`~planner.types.PathSegment`; ``spline`` is :func:`joint_path` of ``q`` once
    computed (kept for the retiming).
    """

    q: np.ndarray
    tcp: np.ndarray
    press: np.ndarray
    owner: np.ndarray
    spline: tuple[Spline | None, np.ndarray, np.ndarray] | None = None


def concat(plan: JointPlan) -> Piece:
    """The whole plan as one waypoint sequence (junction waypoints shared), with steps
    below :data:`MERGE_STEP` merged (a leg of a few microradians makes a knot interval so
    short that the spline's ``q''`` spikes in it; the chord error stays below one step per
    merged waypoint, micrometres at the TCP)."""
    q, tcp, press, owner = [], [], [], []
    for k, seg in enumerate(plan.segments):
        lo = 0 if k == 0 else 1
        q.append(seg.q[lo:])
        tcp.append(seg.tcp[lo:])
        press.append(seg.press[lo:])
        owner.append(np.full(len(seg.q) - 1, k))
    whole = Piece(np.concatenate(q), np.concatenate(tcp), np.concatenate(press),
                  np.concatenate(owner))  # fmt: skip
    tiny = np.flatnonzero(np.linalg.norm(np.diff(whole.q, axis=0), axis=1) < MERGE_STEP)
    if len(tiny) == 0:
        return whole
    n = len(whole.q)
    drop = np.where(tiny + 1 < n - 1, tiny + 1, tiny)
    keep = np.ones(n, dtype=bool)
    keep[drop[drop > 0]] = False
    keep_iv = np.ones(n - 1, dtype=bool)
    keep_iv[tiny[drop > 0]] = False
    return Piece(whole.q[keep], whole.tcp[keep], whole.press[keep], whole.owner[keep_iv])


def turns(x: np.ndarray) -> np.ndarray:
    """Turn angle [rad] of the polyline ``x`` (n, d) at each waypoint (0 at the ends and
    where a neighbouring step is a duplicate)."""
    d = np.diff(x, axis=0)
    n = np.linalg.norm(d, axis=1)
    out = np.zeros(len(x))
    ok = (n[:-1] > DUPLICATE_STEP) & (n[1:] > DUPLICATE_STEP)
    u = d / np.maximum(n, 1e-300)[:, None]
    cos = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
    out[1:-1] = np.where(ok, np.arccos(cos), 0.0)
    return out


def hard_cuts(whole: Piece, zones: PlanZones, settings: RetimeSettings) -> np.ndarray:
    """Waypoints where the arm must rest: the ends, true stroke corners (TCP turn above
    ``stop_angle`` on painted waypoints), joint-space reversals (turn above ``stop_angle``
    and 90 deg: a dip's bottom), and touch-down / lift-off (the waypoints where paint
    starts and ends) when ``touchdown == "rest"``; with "moving" those are left to the
    blend check, which rounds the landing within the tracking budget."""
    paint = zones.kinds[whole.owner] == "paint"
    landing = np.zeros(len(whole.q), dtype=bool)
    landing[np.flatnonzero(paint[1:] != paint[:-1]) + 1] = True
    cut = (turns(whole.tcp) > settings.stop_angle) & whole.press & ~landing
    cut |= turns(whole.q) > max(settings.stop_angle, math.radians(90.0))
    if settings.touchdown == "rest":
        cut |= landing
    cut[[0, -1]] = True
    return np.flatnonzero(cut)


def split(whole: Piece, cuts: np.ndarray) -> list[Piece]:
    """``whole`` cut at the waypoints ``cuts`` (increasing, its ends included), each cut
    waypoint shared by the pieces on its two sides."""
    return [
        Piece(whole.q[a : b + 1], whole.tcp[a : b + 1], whole.press[a : b + 1], whole.owner[a:b])
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
        if b > a
    ]


def subdivide(piece: Piece, intervals: np.ndarray, zones: PlanZones) -> Piece:
    """``piece`` with a waypoint inserted in the middle of each of ``intervals`` (linear in
    joint space: the interpolation the planner's tracking tolerance is stated for); it is
    pressed when a neighbour is and its reference is at or below the canvas surface."""
    at = intervals + 1
    q = np.insert(piece.q, at, 0.5 * (piece.q[intervals] + piece.q[at]), axis=0)
    mid = 0.5 * (piece.tcp[intervals] + piece.tcp[at])
    tcp = np.insert(piece.tcp, at, mid, axis=0)
    low = zones.canvas_heights(mid) <= 1e-9
    press = np.insert(piece.press, at, (piece.press[intervals] | piece.press[at]) & low)
    owner = np.insert(piece.owner, at, piece.owner[intervals])
    return Piece(q, tcp, press, owner)


# -- the blend check -------------------------------------------------------------------


@dataclass(frozen=True)
class _Kept:
    """The waypoints :func:`joint_path` keeps of several pieces, concatenated (a piece's
    first, then each after a step above :data:`DUPLICATE_STEP`), and their intervals.

    ``rows``: their rows in the pieces' concatenated waypoints (piece ``p``'s from
    ``first[p]``); ``piece``: the piece of each; ``start``: each piece's first kept row
    (and the total); ``iv``: the knot intervals (kept row ``g`` to ``g + 1`` of one piece);
    ``owner``, ``near``: the plan segment of each interval and whether its kind has the
    brush on or near the paper; ``q``, ``tcp``, ``press``: the kept waypoints' own;
    ``steps``: the length of every step of the concatenated waypoints [rad].
    """

    rows: np.ndarray
    first: np.ndarray
    piece: np.ndarray
    start: np.ndarray
    iv: np.ndarray
    owner: np.ndarray
    near: np.ndarray
    q: np.ndarray
    tcp: np.ndarray
    press: np.ndarray
    steps: np.ndarray
    whole_q: np.ndarray

    @classmethod
    def of(cls, pieces: list[Piece], zones: PlanZones) -> _Kept:
        sizes = np.array([len(p.q) for p in pieces])
        first = np.concatenate(([0], np.cumsum(sizes)))
        Q = np.concatenate([p.q for p in pieces])
        steps = np.linalg.norm(np.diff(Q, axis=0), axis=1)  # (row norms: as per piece)
        keep = np.concatenate(([True], steps > DUPLICATE_STEP))
        keep[first[:-1]] = True
        rows = np.flatnonzero(keep)
        piece = np.repeat(np.arange(len(pieces)), sizes)[rows]
        start = np.concatenate(([0], np.cumsum(np.bincount(piece, minlength=len(pieces)))))
        valid = np.ones(len(rows) - 1, dtype=bool)
        valid[start[1:-1] - 1] = False  # (from a piece's last kept waypoint to the next's first)
        iv = np.flatnonzero(valid)
        # (per piece: the owner of the waypoint interval ending at each later kept row)
        owner = np.concatenate([p.owner for p in pieces])[(rows[1:] - 1 - piece[1:])[iv]]
        near = np.isin(zones.kinds[owner], STROKE_KINDS)
        tcp = np.concatenate([p.tcp for p in pieces])[rows]
        press = np.concatenate([p.press for p in pieces])[rows]
        return cls(rows, first, piece, start, iv, owner, near, Q[rows], tcp, press, steps, Q)


def _stray(
    kept: _Kept,
    dev: np.ndarray,
    q_at: object,
    chain: Chain,
    settings: RetimeSettings,
    scale: float,
    compiled: bool,
) -> np.ndarray:
    """Which knot intervals of ``kept`` a spline strays on: off the paper, joint distance
    ``dev`` of its midpoint from the chord's above ``air_tolerance``; on or near it (kind,
    or a pressed end), TCP distance above ``blend_tolerance`` from the chord of the TCP
    waypoints at one of the interval's quarter points (``q_at(f, rows)``: the spline at
    fraction ``f`` of those intervals; only where ``TCP_LEVER dev`` could reach a fifth of
    the tolerance; ``compiled``: the forward kinematics' kernel). Tolerances times
    ``scale``."""
    iv = kept.iv
    painted = kept.near | kept.press[iv] | kept.press[iv + 1]
    bad = ~painted & (dev > scale * settings.air_tolerance)
    check = np.flatnonzero(painted & (TCP_LEVER * dev > 0.2 * scale * settings.blend_tolerance))
    if len(check):
        a, b = kept.tcp[iv][check], kept.tcp[iv + 1][check]
        worst = np.zeros(len(check))
        for f in (0.25, 0.5, 0.75):
            x = tcp_positions(chain, q_at(f, check), compiled=compiled)  # type: ignore[operator]
            worst = np.maximum(worst, segment_distance(x, a, b))
        bad[check[worst > scale * settings.blend_tolerance]] = True
    return bad


def blend_cuts(
    pieces: list[Piece],
    zones: PlanZones,
    chain: Chain,
    settings: RetimeSettings,
    compiled: bool = False,
) -> list[np.ndarray]:
    """Per piece (its ``spline`` set), the interior waypoints where its spline strays from
    the geometry the planner checked (:func:`_stray`, the spline as scipy evaluates it):
    each failing interval cuts at its end waypoint that turns most (joint space).
    ``compiled``: the forward kinematics' kernel compiled (the same cuts)."""
    out = [np.zeros(0, dtype=int) for _ in pieces]
    sel = [
        i for i, p in enumerate(pieces)
        if p.spline is not None and p.spline[0] is not None and len(p.spline[1]) >= 3
    ]  # fmt: skip
    if not sel:
        return out
    kept = _Kept.of([pieces[i] for i in sel], zones)
    table = SplineTable.of([pieces[i].spline[0] for i in sel])  # type: ignore[index,misc]
    K, iv = table.knots, kept.iv
    pid = kept.piece[iv].astype(np.int64)
    mid = 0.5 * (K[iv] + K[iv + 1])
    lin = 0.5 * (kept.q[iv] + kept.q[iv + 1])
    dev = np.linalg.norm(evaluate_ppoly(table, pid, mid) - lin, axis=1)
    k0, dk = K[iv], K[iv + 1] - K[iv]

    def q_at(f: float, c: np.ndarray) -> np.ndarray:
        return evaluate_ppoly(table, pid[c], k0[c] + f * dk[c])

    bad = _stray(kept, dev, q_at, chain, settings, 1.0, compiled)
    turn = turns(kept.q)  # of each piece's kept waypoints (0 at its ends:)
    start = kept.start
    turn[start[:-1]] = 0.0
    turn[start[1:] - 1] = 0.0
    g = iv[np.flatnonzero(bad)]  # failing intervals (from kept row g to g + 1)
    j = np.where(turn[g] >= turn[g + 1], g, g + 1)
    pj = kept.piece[j]
    inner = (j > start[pj]) & (j < start[pj + 1] - 1)
    j, pj = j[inner], pj[inner]
    local = kept.rows[j] - kept.first[pj]
    parts = np.split(local, np.searchsorted(pj, np.arange(1, len(sel))))
    for k, cuts in zip(sel, parts, strict=True):
        out[k] = np.unique(cuts).astype(int)
    return out


def screen(
    pieces: list[Piece],
    zones: PlanZones,
    chain: Chain,
    settings: RetimeSettings,
    compiled: bool = False,
) -> list[tuple[Spline, np.ndarray, np.ndarray] | None]:
    """Per piece, :func:`joint_path` of its waypoints when the blend check certainly finds
    nothing to cut in it, else None: the splines of all pieces of at least 4 knots as one
    block-diagonal system (:func:`not_a_knot_slopes`; the blocks do not couple, so each
    gets its own solve's coefficients to round-off), evaluated by Horner's rule, checked
    by :func:`_stray` with every tolerance :data:`SCREEN_MARGIN` tighter (``compiled``: its
    forward kinematics' kernel compiled)."""
    out: list[tuple[Spline, np.ndarray, np.ndarray] | None] = [None] * len(pieces)
    sizes = np.array([len(p.q) for p in pieces])
    first = np.concatenate(([0], np.cumsum(sizes)))
    steps = np.linalg.norm(np.diff(np.concatenate([p.q for p in pieces]), axis=0), axis=1)
    keep = np.concatenate(([True], steps > DUPLICATE_STEP))
    keep[first[:-1]] = True
    counts = np.bincount(np.repeat(np.arange(len(pieces)), sizes)[keep], minlength=len(pieces))
    big = np.flatnonzero(counts >= 4)  # (short pieces: the exact check, cheap)
    if not len(big):
        return out
    kept = _Kept.of([pieces[k] for k in big.tolist()], zones)
    start, n_k = kept.start[:-1], np.diff(kept.start)
    # knots: per piece 0, then the running sum of its kept steps (one cumsum each, as
    # joint_path: a cumsum over all pieces would round differently)
    x = np.zeros(len(kept.rows))
    for a, b in zip(start.tolist(), (start + n_k).tolist(), strict=True):
        x[a + 1 : b] = np.cumsum(kept.steps[kept.rows[a + 1 : b] - 1])
    y = kept.q.copy()
    y[start + n_k - 1] = kept.whole_q[kept.first[1:] - 1]  # (a piece ends on its last row)
    try:
        slopes = not_a_knot_slopes(x, y, start)
    except ValueError:
        return out  # (a singular block: leave every piece to the exact check)
    iv = kept.iv
    coef = cubic_coefficients(x, y, slopes, iv)
    rows = np.transpose(coef, (1, 0, 2))
    h = np.diff(x)[iv]

    def q_at(f: float, c: np.ndarray) -> np.ndarray:
        return horner(rows, c, (f * h[c])[:, None], slice(None))[0]

    mid = horner(rows, np.arange(len(iv)), (0.5 * h)[:, None], slice(None))[0]
    dev = np.linalg.norm(mid - 0.5 * (kept.q[iv] + kept.q[iv + 1]), axis=1)
    bad = _stray(kept, dev, q_at, chain, settings, 1.0 - SCREEN_MARGIN, compiled)
    first_iv = start - np.arange(len(big))  # (piece j's intervals: iv rows from here, n_k - 1)
    n_bad = np.add.reduceat(bad.astype(np.int64), first_iv)
    group_of = np.cumsum(np.concatenate(([True], kept.steps > DUPLICATE_STEP)))
    for j, k in enumerate(big.tolist()):
        if n_bad[j] == 0:
            a, m = int(start[j]), int(n_k[j])
            ivs = slice(int(first_iv[j]), int(first_iv[j]) + m - 1)
            f0 = int(kept.first[j])
            group = group_of[f0 : int(kept.first[j + 1])] - group_of[f0]
            spline = Spline(
                x[a : a + m].copy(), y[a : a + m].copy(), np.ascontiguousarray(coef[:, ivs])
            )
            out[k] = (spline, spline.ss_waypoints, group)
    return out


# -- the cutting -------------------------------------------------------------------------


def _refine(
    pieces: list[Piece],
    depth: int,
    zones: PlanZones,
    chain: Chain,
    settings: RetimeSettings,
    compiled: bool,
) -> list[tuple[Piece | None, list[Piece]]]:
    """Per piece ``(piece, [])`` when it needs no cut (maybe subdivided), else
    ``(None, parts)``, the parts to check at ``depth + 1``. All pieces step by step
    together (the blend check over all of them at once); each piece's steps depend on it
    alone."""
    out: list[tuple[Piece | None, list[Piece]] | None] = [None] * len(pieces)
    work = list(pieces)
    last_cuts: list[np.ndarray] = [np.zeros(0, dtype=int)] * len(pieces)
    active = list(range(len(pieces)))
    for _ in range(_HALVINGS):
        for i in active:
            work[i] = replace(work[i], spline=joint_path(work[i].q))
        found = (
            blend_cuts([work[i] for i in active], zones, chain, settings, compiled)
            if depth < _DEPTH else [np.zeros(0, dtype=int)] * len(active)
        )  # fmt: skip
        again = []
        for i, cuts in zip(active, found, strict=True):
            piece = work[i]
            if len(cuts) == 0:
                out[i] = (piece, [])
                continue
            last_cuts[i] = cuts
            tcp_chord = np.linalg.norm(np.diff(piece.tcp, axis=0), axis=1)
            q_chord = np.linalg.norm(np.diff(piece.q, axis=0), axis=1)
            long = np.where(piece.press[1:] | piece.press[:-1], tcp_chord > MIN_CHORD,
                            q_chord > MIN_AIR_CHORD)  # fmt: skip
            # Halve the long intervals beside each turn (one side may already be short:
            # a touch-down's steps below the paper are, the stroke's are not).
            before, after = long[cuts - 1], long[cuts]
            if not (before | after).any():
                ends = np.concatenate(([0], cuts, [len(piece.q) - 1]))
                out[i] = (None, split(piece, ends))
                continue
            at = np.unique(np.concatenate((cuts[before] - 1, cuts[after])))
            work[i] = subdivide(piece, at, zones)
            again.append(i)
        active = again
        if not active:
            break
    for i in active:  # (halved _HALVINGS times and still cut: the last cuts, as they were)
        ends = np.concatenate(([0], last_cuts[i], [len(work[i].q) - 1]))
        out[i] = (None, split(work[i], ends))
    assert all(o is not None for o in out)
    return out  # type: ignore[return-value]


def plan_pieces(
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    use_screen: bool = True,
) -> list[Piece]:
    """The plan cut into the pieces that are each one TOPP-RA problem, rest to rest, in
    path order, each with its ``spline``.

    Cut at :func:`hard_cuts`. Where a spline through a waypoint would stray from the
    checked geometry (:func:`blend_cuts`), the two intervals beside it are halved first (the
    spline's overshoot at a turn shrinks with its knot spacing, while the turn's sharper
    curvature lowers the speed through it, ``v^2 k <= a_tcp``); a turn still too sharp
    once they are shorter than :data:`MIN_CHORD` (TCP) or :data:`MIN_AIR_CHORD` (joint
    space, in air) is cut, and the arm stops on it. Level by level: the parts of every
    piece cut at one depth are checked together at the next (each piece's cutting depends
    on it alone, so the pieces are those of cutting one piece after the other).
    ``use_screen``: clear most pieces first with :func:`screen` (the same pieces). The
    forward kinematics run compiled where :func:`~planner.retime.settings.kernels_compiled`
    says so for the pieces of the hard cuts (the same values).
    """
    whole = concat(plan)
    zones = PlanZones.of(plan)
    chain = Chain.of(robot)
    first = split(whole, hard_cuts(whole, zones, settings))
    compiled = kernels_compiled(settings, len(first))

    def cut(parts: list[Piece], depth: int) -> list[list[Piece]]:
        """Per part, the pieces it ends as."""
        cleared = (
            screen(parts, zones, chain, settings, compiled) if use_screen else [None] * len(parts)
        )
        todo = [i for i, spline in enumerate(cleared) if spline is None]
        checked = dict(zip(todo, _refine([parts[i] for i in todo], depth, zones, chain,
                                         settings, compiled), strict=True))  # fmt: skip
        out: list[list[Piece]] = []
        children: list[Piece] = []
        spans: dict[int, tuple[int, int]] = {}  # part -> its children
        for i, (piece, spline) in enumerate(zip(parts, cleared, strict=True)):
            if spline is not None:
                out.append([replace(piece, spline=spline)])
                continue
            kept, sub = checked[i]
            out.append([] if kept is None else [kept])
            if kept is None:
                spans[i] = (len(children), len(children) + len(sub))
                children.extend(sub)
        if children:
            below = cut(children, depth + 1)
            for i, (a, b) in spans.items():
                out[i] = [p for c in below[a:b] for p in c]
        return out

    parts = cut(first, 0)
    return [p for part in parts for p in part]
