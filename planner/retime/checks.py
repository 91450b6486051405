"""The retiming's own checks of what it is given and what it makes: segments that meet, and
profiles no slower than their limits imply (a far slower one is a defect of the timing, not
a plan to sample: ``docs/retime.md``)."""

from __future__ import annotations

import numpy as np

from planner.errors import SegmentRetimingError, TimingDefectError
from planner.retime.dynamics import tcp_kinematics
from planner.retime.profile import SegmentProfile
from planner.retime.settings import RetimeSettings
from planner.retime.spline import Spline
from planner.types import JointPlan
from robot.model import RobotModel

__all__ = [
    "REFERENCE_FACTOR",
    "REFERENCE_SLACK",
    "SUSPECT_DURATION",
    "SUSPECT_INTERVAL",
    "check_durations",
    "check_junctions",
    "reference_time",
]

#: A profile longer than ``REFERENCE_FACTOR`` times its :func:`reference_time` plus
#: ``REFERENCE_SLACK`` [s] is a defect of the retiming (:func:`check_durations`).
REFERENCE_FACTOR = 10.0
REFERENCE_SLACK = 0.1
#: Profiles with a grid interval longer than this [s], or longer than ``SUSPECT_DURATION``
#: [s] in all, are compared with their reference time (the others are bounded already).
SUSPECT_INTERVAL = 0.05
SUSPECT_DURATION = 2.0


def check_junctions(plan: JointPlan, tol: float) -> None:
    """Every segment starts where the one before ends, within ``tol`` [rad] per joint.

    Raises:
        SegmentRetimingError: naming the first segment that does not.
    """
    segs = plan.segments
    if len(segs) < 2:
        return
    starts = np.array([g.q[0] for g in segs[1:]])
    ends = np.array([g.q[-1] for g in segs[:-1]])
    gaps = np.max(np.abs(starts - ends), axis=1)
    bad = np.flatnonzero(gaps > tol)
    if len(bad):
        k, gap = int(bad[0]) + 1, float(gaps[bad[0]])
        raise SegmentRetimingError(
            k, segs[k].kind, f"starts {gap:.3g} rad away from where segment {k - 1} ends"
        )


def reference_time(
    path: Spline, grid: np.ndarray, robot: RobotModel, settings: RetimeSettings
) -> float:
    """The time [s] the limits imply for a rest-to-rest move along ``path`` over ``grid``
    [rad]: ``sum_i ds_i / sd_ref(s_i + ds_i / 2)`` with

    .. math::

        \\dot s_{ref} = \\min\\Big(\\min_j \\frac{\\dot q_{j,max}}{|q_j'|},
        \\sqrt{\\min_j \\frac{\\ddot q_{j,max}}{|q_j''|}},
        \\frac{v_{min}}{\\|p'\\|}, \\sqrt{\\frac{a_{tcp}}{\\|p''\\|}},
        \\sqrt{2 A\\, \\min(s, L - s)}\\Big),\\qquad
        A = \\min\\Big(\\min_j \\frac{\\ddot q_{j,max}}{|q_j'|}, \\frac{a_{tcp}}{\\|p'\\|}\\Big)

    (joint speeds, the acceleration a curve needs at constant speed, the slowest TCP speed
    limit of the settings and the TCP acceleration everywhere, a ramp from and to rest).
    Torques are left out and the TCP limits applied everywhere: an estimate of the optimum,
    not a bound either way.
    """
    v_lim, a_lim, _ = settings.limits(robot)
    v_tcp = min(settings.tcp_speed, settings.contact_speed, settings.press_speed)
    a_tcp = settings.tcp_acceleration
    mid = 0.5 * (grid[:-1] + grid[1:])
    q, qs, qss = path(mid), path(mid, 1), path(mid, 2)
    _, ps, pss = tcp_kinematics(robot, q, qs, qss)
    with np.errstate(divide="ignore"):
        rate, curve = np.linalg.norm(ps, axis=1), np.linalg.norm(pss, axis=1)
        joint_a = np.min(a_lim / np.abs(qs), axis=1)
        sd = np.minimum.reduce([
            np.min(v_lim / np.abs(qs), axis=1),
            np.sqrt(np.min(a_lim / np.abs(qss), axis=1)),
            v_tcp / rate,
            np.sqrt(a_tcp / curve),
            np.sqrt(2.0 * np.minimum(joint_a, a_tcp / rate) * np.minimum(mid, grid[-1] - mid)),
        ])  # fmt: skip
    return float(np.sum(np.diff(grid) / sd))


def check_durations(
    profiles: list[SegmentProfile], robot: RobotModel, settings: RetimeSettings
) -> None:
    """Refuse a profile far slower than its limits imply: longer than
    :data:`REFERENCE_FACTOR` times its :func:`reference_time` plus :data:`REFERENCE_SLACK`.
    Only profiles with a grid interval over :data:`SUSPECT_INTERVAL` or a duration over
    :data:`SUSPECT_DURATION` are compared (the others take at most that long).

    Raises:
        TimingDefectError: naming the plan segment the first such profile starts in.
    """
    for k, prof in enumerate(profiles):
        if prof.path is None or len(prof.grid) < 2:
            continue
        dur = prof.duration
        if dur <= SUSPECT_DURATION and float(np.max(np.diff(prof.ts))) <= SUSPECT_INTERVAL:
            continue
        ref = reference_time(prof.path, prof.grid, robot, settings)
        if not dur <= REFERENCE_FACTOR * ref + REFERENCE_SLACK:  # (NaN and inf fail too)
            seg = prof.segment
            at = int(prof.owner[0]) if len(prof.owner) else k
            raise TimingDefectError(at, seg.kind, seg.stroke, dur, ref)
