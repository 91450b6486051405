"""Sampling: the profiles of a plan, one after the other, at the controller period.

The samples are ``t_k = k dt`` plus the final instant; ``q``, ``qd``, ``qdd`` come from the
profiles (:func:`planner.retime.profile.evaluate`), ``tau`` from inverse dynamics of the
chain (:func:`planner.retime.dynamics.inverse_dynamics`), the ``stroke`` label from the
waypoints' press flags and, where the brush touches down or lifts off, the tip's height
(pinocchio). A sample at a junction belongs to the profile that starts there. Each
kernel numpy or compiled (the same values).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from planner.errors import InputTooLargeError, RetimingError
from planner.retime.dynamics import Chain, inverse_dynamics
from planner.retime.profile import ProfileTable, SegmentProfile, evaluate, press_flags, time_at
from planner.retime.zones import STROKE_KINDS
from planner.settings import MAX_SAMPLES
from planner.types import JointPlan, SegmentTiming, Trajectory
from robot.cell import Cell
from robot.model import RobotModel
from robot.surface import heights_above

__all__ = ["sample_profiles"]

_Span = tuple[int, float, float]  # (plan segment, t_start, t_end)


def _sample_times(total: float, dt: float, speed_scale: float = 1.0) -> np.ndarray:
    """``t_k = k dt`` up to ``total`` [s], plus ``total`` itself unless it is one of them.

    Raises:
        InputTooLargeError: more than :data:`planner.settings.MAX_SAMPLES` samples (before
            anything is allocated).
    """
    if not total / dt < MAX_SAMPLES:  # (NaN fails too)
        raise InputTooLargeError(
            f"the timed trajectory takes {total / 3600:.3g} h, {total / dt:.4g} samples at "
            f"{dt * 1e3:g} ms, more than the {MAX_SAMPLES:,} a plan supports "
            f"({MAX_SAMPLES * dt / 3600:.3g} h); paint fewer or shorter strokes"
            + (f" or at a speed scale above {speed_scale:g}" if speed_scale < 1 else "")
        )
    n = int(math.floor(total / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    if total - t[-1] > 1e-9:
        t = np.append(t, total)
    else:
        t[-1] = total
    return t


def _spans(
    mv: list[SegmentProfile],
    table: ProfileTable,
    t_start: np.ndarray,
    t_end: np.ndarray,
    compiled: bool,
) -> list[_Span]:
    """The ``(segment, start, end)`` span of each run of equal owners of the moving
    profiles ``mv`` (starting at ``t_start``, ending at ``t_end``): from the time at its
    first knot to the time at its last (:func:`planner.retime.profile.time_at`), the
    profile's own start and end at its ends."""
    owners = [p.owner for p in mv]
    n_own = np.array([len(o) for o in owners])
    ooff = np.concatenate(([0], np.cumsum(n_own))).astype(np.int64)
    owner = np.concatenate(owners)
    knots = table.splines.knots
    pk = np.repeat(np.arange(len(mv)), n_own)
    start = np.ones(len(owner), dtype=bool)
    start[1:] = (owner[1:] != owner[:-1]) | (pk[1:] != pk[:-1])
    firsts = np.flatnonzero(start)
    lasts = np.append(firsts[1:], len(owner))  # the next run's first, or the profile end
    pr = pk[firsts]
    lasts = np.minimum(lasts, ooff[pr + 1])
    at = np.concatenate((firsts, lasts)) + np.concatenate((pr, pr))  # (knot rows)
    tt = time_at(table, np.concatenate((pr, pr)), knots[at], compiled)
    tt = tt + t_start[np.concatenate((pr, pr))]
    ta, tb = tt[: len(firsts)], tt[len(firsts) :]
    head = np.ones(len(firsts), dtype=bool)
    head[1:] = pr[1:] != pr[:-1]
    tail = np.append(head[1:], True)
    ta[head] = t_start[pr[head]]
    tb[tail] = t_end[pr[tail]]
    return list(zip(owner[firsts].tolist(), ta.tolist(), tb.tolist(), strict=True))


def _labels(
    mv: list[SegmentProfile],
    table: ProfileTable,
    pid: np.ndarray,
    s: np.ndarray,
    q: np.ndarray,
    robot: RobotModel,
    cell: Cell,
    labels: np.ndarray,
    compiled: bool,
) -> np.ndarray:
    """The stroke label of samples at path positions ``s`` (joint positions ``q``) of the
    moving profiles ``pid``: the stroke of the knot interval's segment where the waypoints
    are pressed on both sides (:func:`planner.retime.profile.press_flags`), and in or next
    to a touch-down or lift-off interval where the tip is at or below the painted surface
    (:func:`robot.surface.heights_above`);
    -1 elsewhere."""
    sp = table.splines
    press = np.concatenate([p.press for p in mv]).astype(float)
    out, near, iv = press_flags(sp.knot_off, sp.knots, press, pid, s, compiled)
    base_T_canvas = cell.base_T_canvas  # once: the cell computes it on every access
    for i in np.flatnonzero(near & ~out).tolist():
        pin.forwardKinematics(robot.model, robot.data, q[i])
        p = pin.updateFramePlacement(robot.model, robot.data, robot.tcp_id).translation
        out[i] = float(heights_above(base_T_canvas, cell.surface, p)) <= 0.0
    ooff = np.concatenate(([0], np.cumsum([len(p.owner) for p in mv]))).astype(np.int64)
    owner = np.concatenate([p.owner for p in mv])
    return np.where(out, labels[owner[ooff[pid] + iv]], -1)


def _segment_timings(spans: list[_Span], plan: JointPlan) -> tuple[SegmentTiming, ...]:
    """One timing per plan segment from the (segment, start, end) spans; a segment with no
    span (it does not move) gets an empty one where it lies."""
    n = len(plan.segments)
    # (Python floats and lists: the same values as numpy scalars, far fewer calls)
    start: list[float | None] = [None] * n
    end: list[float | None] = [None] * n
    for k, a, b in spans:
        a, b = float(a), float(b)
        sk, ek = start[k], end[k]
        start[k] = a if sk is None or math.isnan(sk) else min(sk, a)
        end[k] = b if ek is None or math.isnan(ek) else max(ek, b)
    last = 0.0
    for k in range(n):
        sk = start[k]
        if sk is None or math.isnan(sk):
            start[k] = end[k] = last
        last = end[k]  # type: ignore[assignment]
    return tuple(
        SegmentTiming(s.kind, s.stroke, a, b)  # type: ignore[arg-type]
        for s, a, b in zip(plan.segments, start, end, strict=True)
    )


def sample_profiles(
    profiles: list[SegmentProfile],
    plan: JointPlan,
    robot: RobotModel,
    dt: float,
    compiled: bool = False,
    speed_scale: float = 1.0,
) -> Trajectory:
    """The profiles of ``plan`` (in order, each with its ``owner`` per knot interval),
    each :meth:`~planner.retime.profile.SegmentProfile.slowed` by ``speed_scale`` first,
    concatenated and sampled at ``t_k = k dt`` [s] plus the final instant; the
    trajectory's ``segments`` has one :class:`~planner.types.SegmentTiming` per plan
    segment. ``compiled``: the kernels compiled.

    Raises:
        RetimingError: no profiles.
        InputTooLargeError: more than :data:`planner.settings.MAX_SAMPLES` samples.
    """
    if not profiles:
        raise RetimingError("the plan has no segments")
    profiles = [p.slowed(speed_scale) for p in profiles]
    durations = np.array([p.duration for p in profiles])
    t_end = np.cumsum(durations)
    t_start = t_end - durations
    t = _sample_times(float(t_end[-1]), dt, speed_scale)
    which = np.minimum(np.searchsorted(t_end, t, side="right"), len(profiles) - 1)
    bounds = np.searchsorted(which, np.arange(len(profiles) + 1))
    N = len(t)
    q, qd, qdd = np.zeros((N, 6)), np.zeros((N, 6)), np.zeros((N, 6))
    stroke = np.full(N, -1, dtype=int)
    labels = np.array(
        [-1 if g.stroke is None or g.kind not in STROKE_KINDS else g.stroke for g in plan.segments]
    )
    moving = [k for k, p in enumerate(profiles) if p.path is not None]
    spans: list[_Span] = []
    if moving:
        mv = [profiles[k] for k in moving]
        table = ProfileTable.of(mv)
        m_idx = np.array(moving)
        spans = _spans(mv, table, t_start[m_idx], t_end[m_idx], compiled)
        pos = np.full(len(profiles), -1)
        pos[m_idx] = np.arange(len(mv))
        rows = np.flatnonzero(pos[which] >= 0)
        pid = pos[which[rows]]
        s, q[rows], qd[rows], qdd[rows] = evaluate(
            table, pid, t[rows] - t_start[which[rows]], compiled
        )
        stroke[rows] = _labels(mv, table, pid, s, q[rows], robot, plan.cell, labels, compiled)
    for k, prof in enumerate(profiles):  # the profiles that do not move
        if prof.path is not None or bounds[k] == bounds[k + 1]:
            continue
        lo, hi = int(bounds[k]), int(bounds[k + 1])
        q[lo:hi] = prof.segment.q[-1]
        seg = prof.segment
        if seg.stroke is not None and seg.kind in STROKE_KINDS and bool(prof.press[-1]):
            stroke[lo:hi] = seg.stroke
    tau = inverse_dynamics(Chain.of(robot), q, qd, qdd, compiled=compiled)
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, tau=tau, stroke=stroke,
                      segments=_segment_timings(spans, plan))  # fmt: skip
