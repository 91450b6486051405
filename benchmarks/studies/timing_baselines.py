"""Reference timings the continuous timing (:func:`planner.retime.retime`) is compared with.

* :func:`rest_to_rest`: the oldest timing. Every segment of the plan, cut where its
  joint-space chord turns by more than ``RetimeSettings.corner_angle`` (and, painting, where
  the TCP path turns by more than :data:`TCP_CORNER_ANGLE`), is one rest-to-rest TOPP-RA
  problem with toppra's own constraints: joint velocity, acceleration and torque, and a
  first-order TCP speed limit (``tcp_speed`` painting, ``contact_speed`` on the moves into
  and out of paint, none in air); the grid refined where the profile exceeds a joint limit
  between gridpoints, as the continuous timing does.
* :func:`constant_speed`: one constant path speed per segment, the slowest axis at its
  velocity limit at the path's worst point (a first attempt; ``ramps=False``: the speed
  jumps at the segment ends), or a feasible trapezoid in it (``ramps=True``: TOPP-RA can
  only be faster).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm as talgo
import toppra.constraint as tcon

from planner.errors import SegmentRetimingError
from planner.retime import (
    RetimeSettings,
    SegmentProfile,
    gridpoints,
    joint_path,
    sample_profiles,
    times,
)
from planner.retime.checks import check_durations, check_junctions
from planner.retime.refine import LIMIT_SLACK, MIN_STEP, REFINE_ROUNDS, profile_overshoot, stalls
from planner.retime.spline import Spline
from planner.types import JointPlan, PathSegment, Trajectory
from robot.dynamics import rnea
from robot.model import RobotModel

__all__ = [
    "CONTACT_KINDS",
    "TCP_CORNER_ANGLE",
    "TcpSpeedConstraint",
    "constant_speed",
    "constant_speed_profile",
    "corner_indices",
    "rest_to_rest",
    "rest_to_rest_profile",
    "segment_constraints",
    "split_at_corners",
]

log = logging.getLogger(__name__)

#: Turn of the TCP path [rad] above which a paint segment is split and the arm stops.
TCP_CORNER_ANGLE = math.radians(8.0)
#: Segments that move the brush into or out of paint (canvas or pot): ``contact_speed``.
CONTACT_KINDS = ("approach", "retreat", "dip")
#: Speed bound [m/s] standing for "no TCP limit" in the grid's speed estimate.
_FREE = 1e3


class TcpSpeedConstraint(tcon.LinearConstraint):
    """First-order TCP speed limit ``||J_v(q(s)) q'(s)||^2 sd^2 <= v_max^2`` (an ``x`` bound),
    ``dp/ds = J_v q'`` from the frame Jacobian (base axes)."""

    def __init__(self, robot: RobotModel, v_max: float) -> None:
        super().__init__()
        self.robot = robot
        self.v_max = float(v_max)
        self.dof = robot.nq
        self._format_string = f"    TCP speed limit: {self.v_max} m/s\n"

    def tcp_rate(self, q: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """``||dp/ds||`` [m/rad] at path points ``q`` with tangents ``qs`` (rows)."""
        model, data, fid = self.robot.model, self.robot.data, self.robot.tcp_id
        rate = np.empty(len(q))
        for i in range(len(q)):
            J = pin.computeFrameJacobian(model, data, q[i], fid, pin.LOCAL_WORLD_ALIGNED)
            rate[i] = np.linalg.norm(J[:3] @ qs[i])
        return rate

    def compute_constraint_params(
        self, path: Spline, gridpoints: np.ndarray, *args: object, **kw: object
    ) -> tuple[None, None, None, None, None, None, np.ndarray]:
        rate = self.tcp_rate(path(gridpoints), path(gridpoints, 1))
        xbound = np.zeros((len(gridpoints), 2))
        xbound[:, 1] = self.v_max**2 / np.maximum(rate**2, 1e-300)
        return None, None, None, None, None, None, xbound


def segment_constraints(
    robot: RobotModel, settings: RetimeSettings
) -> tuple[list[object], list[object], list[object]]:
    """toppra's constraints of (travel, paint, contact) segments, built once per plan."""
    v_lim, a_lim, tau_lim = settings.limits(robot)
    interp = tcon.DiscretizationType.Interpolation  # collocation misses violations (#198)
    common: list[object] = [
        tcon.JointVelocityConstraint(np.column_stack([-v_lim, v_lim])),
        tcon.JointAccelerationConstraint(np.column_stack([-a_lim, a_lim]), interp),
        tcon.JointTorqueConstraint(
            lambda q, qd, qdd: rnea(robot, q, qd, qdd),
            np.column_stack([-tau_lim, tau_lim]),
            np.zeros(6),
            interp,
        ),
    ]
    return (
        common,
        [*common, TcpSpeedConstraint(robot, settings.tcp_speed)],
        [*common, TcpSpeedConstraint(robot, settings.contact_speed)],
    )


def corner_indices(q: np.ndarray, angle: float) -> np.ndarray:
    """Interior waypoints where the chord direction of ``q`` (n, d) turns by more than
    ``angle`` [rad] (duplicate waypoints skipped)."""
    d = np.diff(q, axis=0)
    n = np.linalg.norm(d, axis=1)
    idx = np.flatnonzero(n > 1e-9)
    if len(idx) < 2:
        return np.zeros(0, dtype=int)
    u = d[idx] / n[idx, None]
    cos = np.einsum("ij,ij->i", u[:-1], u[1:])
    turn = np.flatnonzero(cos < math.cos(angle))
    return idx[turn + 1]  # the waypoint at the start of the chord after the turn


def split_at_corners(seg: PathSegment, angle: float | None) -> list[PathSegment]:
    """``seg`` cut at its corners (:func:`corner_indices` of the joint path and, painting,
    of the TCP path at :data:`TCP_CORNER_ANGLE`), the pieces sharing the corner waypoints."""
    if angle is None or len(seg.q) < 3:
        return [seg]
    corners = set(corner_indices(seg.q, angle).tolist())
    if seg.kind == "paint":
        corners |= set(corner_indices(seg.tcp, TCP_CORNER_ANGLE).tolist())
    cuts = [0, *sorted(corners), len(seg.q) - 1]
    return [
        PathSegment(
            seg.kind, seg.stroke, seg.q[a : b + 1], seg.tcp[a : b + 1], seg.press[a : b + 1]
        )
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
        if b > a
    ]


def _pieces(plan: JointPlan, settings: RetimeSettings) -> tuple[list[PathSegment], list[int]]:
    pieces: list[PathSegment] = []
    owners: list[int] = []
    for k, seg in enumerate(plan.segments):
        split = split_at_corners(seg, settings.corner_angle)
        pieces.extend(split)
        owners.extend([k] * len(split))
    return pieces, owners


def _set_up(
    seg: PathSegment, owner: int
) -> tuple[Spline | None, np.ndarray, np.ndarray, SegmentProfile | None]:
    """``(path, knots, press at the knots, static profile)`` of a segment."""
    path, knots, group = joint_path(seg.q)
    press = np.zeros(len(knots), dtype=bool)
    np.logical_or.at(press, group, seg.press)
    if path is not None:
        return path, knots, press, None
    z = np.zeros(1)
    return (
        None,
        knots,
        press,
        SegmentProfile(seg, None, knots, press, z, z, np.zeros(0), z, np.full(0, owner)),
    )


def _speed_cap(
    seg: PathSegment, knots: np.ndarray, group: np.ndarray, settings: RetimeSettings
) -> np.ndarray:
    """The grid's speed cap per knot interval: the segment's TCP speed limit over the TCP
    chord per unit ``s``."""
    limited = seg.kind == "paint" or seg.kind in CONTACT_KINDS
    v_tcp = settings.tcp_speed if seg.kind == "paint" else settings.contact_speed
    v = np.full(len(knots) - 1, v_tcp if limited else _FREE)
    tcp = seg.tcp[np.flatnonzero(np.concatenate(([True], np.diff(group) > 0)))]
    rate = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.maximum(np.diff(knots), 1e-300)
    return v / np.maximum(rate, 1e-12)


def _solve(
    constraints: list[object],
    seg: PathSegment,
    path: Spline,
    knots: np.ndarray,
    press: np.ndarray,
    robot: RobotModel,
    settings: RetimeSettings,
    index: int,
    sd_cap: np.ndarray,
) -> SegmentProfile:
    """Rest-to-rest TOPP-RA over ``path`` with toppra's ``constraints``, its grid refined
    where the profile exceeds a joint limit between gridpoints or stalls."""
    v_lim, a_lim, _ = settings.limits(robot)
    grid = gridpoints(settings.grid, path, (v_lim, a_lim), sd_cap)
    wrapper = "seidel" if settings.solver in ("compiled", "auto") else settings.solver
    owner = np.full(len(knots) - 1, index)
    best: tuple[SegmentProfile, float, float] | None = None  # (profile, worst, score)
    for _ in range(REFINE_ROUNDS + 1):
        try:
            algo = talgo.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper=wrapper)
            sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
        except (toppra.exceptions.ToppraError, ValueError) as exc:
            raise SegmentRetimingError(index, seg.kind, str(exc)) from exc
        if sd is None or np.isnan(sd).any() or np.isnan(sdd).any():
            raise SegmentRetimingError(
                index, seg.kind,
                f"TOPP-RA found no feasible parametrisation ({algo.problem_data.return_code}) "
                f"over {len(grid)} gridpoints, path length {knots[-1]:.4g} rad",
            )  # fmt: skip
        sd = np.asarray(sd, dtype=float).copy()
        sd[0] = sd[-1] = 0.0
        sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(grid))
        ts = times(grid, sd)
        prof = SegmentProfile(seg, path, knots, press, grid, sd, sdd, ts, owner)
        stall = stalls(sd, np.array([0, len(sd)]))[:-1]
        finite = bool(np.isfinite(ts[-1]))
        ratio = profile_overshoot(prof, v_lim, a_lim) if finite else np.full(len(sd) - 1, np.inf)
        worst = float(ratio.max(initial=0.0))
        score = np.inf if stall.any() or not finite else worst
        if best is None or score < best[2]:
            best = (prof, worst, score)
        bad = np.flatnonzero((ratio > 1.0 + LIMIT_SLACK) | stall)
        bad = np.unique(np.clip(np.concatenate((bad - 1, bad, bad + 1)), 0, len(grid) - 2))
        bad = bad[np.diff(grid)[bad] > MIN_STEP]
        if len(bad) == 0:
            break
        f = np.array([0.25, 0.5, 0.75])
        grid = np.union1d(grid, (grid[bad, None] + f * np.diff(grid)[bad, None]).ravel())
    assert best is not None
    if not np.isfinite(best[0].duration):
        raise SegmentRetimingError(index, seg.kind, "path velocity vanishes inside the segment")
    return best[0]


def rest_to_rest_profile(
    seg: PathSegment,
    robot: RobotModel,
    settings: RetimeSettings,
    index: int = 0,
    constraints: tuple[list[object], list[object], list[object]] | None = None,
) -> SegmentProfile:
    """TOPP-RA of one segment rest to rest (module docstring); ``constraints``:
    :func:`segment_constraints`, built here when not given.

    Raises:
        SegmentRetimingError: TOPP-RA found no parametrisation.
    """
    path, knots, press, static = _set_up(seg, index)
    if path is None:
        assert static is not None
        return static
    common, paint, contact = constraints or segment_constraints(robot, settings)
    used = paint if seg.kind == "paint" else contact if seg.kind in CONTACT_KINDS else common
    _, _, group = joint_path(seg.q)
    cap = _speed_cap(seg, knots, group, settings)
    return _solve(used, seg, path, knots, press, robot, settings, index, cap)


def rest_to_rest(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings | None = None
) -> Trajectory:
    """The rest-to-rest timing of ``plan``, sampled like :func:`planner.retime.retime`."""
    settings = settings or RetimeSettings()
    check_junctions(plan, settings.junction_tol)
    cons = segment_constraints(robot, settings)
    pieces, owners = _pieces(plan, settings)
    profiles = [
        rest_to_rest_profile(seg, robot, settings, k, cons)
        for seg, k in zip(pieces, owners, strict=True)
    ]
    check_durations(profiles, robot, settings)
    return sample_profiles(profiles, plan, robot, settings.dt, speed_scale=settings.speed_scale)


def constant_speed_profile(
    seg: PathSegment,
    robot: RobotModel,
    settings: RetimeSettings,
    ramps: bool = False,
    index: int = 0,
) -> SegmentProfile:
    """One constant path speed along ``seg``: ``sd_c = min_s min_j v_j / |q_j'(s)|`` (the
    slowest axis at its velocity limit at the path's worst point), on paint and contact
    segments also ``<= v_tcp / ||dp/ds||``.

    ``ramps=False``: the speed jumps at the segment ends (unbounded acceleration there).
    ``ramps=True``: a feasible trapezoid in ``sd``, ramps at one constant ``|sdd| <= A`` with,
    at every gridpoint and joint, ``|q_j'| A + |q_j''| sd_c^2 <= a_j`` and
    ``|a_j| A + |b_j| sd_c^2 + |c_j| <= tau_j`` (``sd_c`` lowered to leave half of each
    budget to the ramps where needed).

    Raises:
        SegmentRetimingError: gravity alone exceeds a torque limit on the path.
    """
    path, knots, press, static = _set_up(seg, index)
    if path is None:
        assert static is not None
        return static
    v_lim, a_lim, tau_lim = settings.limits(robot)
    _, _, group = joint_path(seg.q)
    grid = gridpoints(settings.grid, path, (v_lim, a_lim), _speed_cap(seg, knots, group, settings))
    q, qs = path(grid), path(grid, 1)
    owner = np.full(len(knots) - 1, index)
    x_c = float(np.min(v_lim / np.maximum(np.abs(qs), 1e-300))) ** 2
    if seg.kind == "paint" or seg.kind in CONTACT_KINDS:
        v_tcp = settings.tcp_speed if seg.kind == "paint" else settings.contact_speed
        rate = TcpSpeedConstraint(robot, v_tcp).tcp_rate(q, qs)
        x_c = min(x_c, v_tcp**2 / float(np.max(rate)) ** 2)
    if not ramps:
        sd = np.full(len(grid), math.sqrt(x_c))
        return SegmentProfile(
            seg, path, knots, press, grid, sd, np.zeros(len(grid) - 1), times(grid, sd), owner
        )
    qss = np.abs(path(grid, 2))
    zero = np.zeros(6)
    c = np.array([rnea(robot, qi, zero, zero) for qi in q])
    a = np.abs(np.array([rnea(robot, qi, zero, si) for qi, si in zip(q, qs, strict=True)]) - c)
    qss_signed = path(grid, 2)
    b = np.abs(
        np.array([rnea(robot, qi, si, ssi) for qi, si, ssi in zip(q, qs, qss_signed, strict=True)])
        - c
    )
    c = np.abs(c)
    if np.any(c >= tau_lim):
        raise SegmentRetimingError(index, seg.kind, "gravity exceeds a torque limit on the path")
    with np.errstate(divide="ignore"):
        x_c = min(x_c, 0.5 * float(np.min(a_lim / qss)), 0.5 * float(np.min((tau_lim - c) / b)))
        acc = float(min(
            np.min((a_lim - qss * x_c) / np.maximum(np.abs(qs), 1e-300)),
            np.min((tau_lim - c - b * x_c) / np.maximum(a, 1e-300)),
        ))  # fmt: skip
    x = np.minimum(x_c, 2.0 * acc * np.minimum(grid, grid[-1] - grid))
    sd = np.sqrt(np.maximum(x, 0.0))
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(grid))
    return SegmentProfile(seg, path, knots, press, grid, sd, sdd, times(grid, sd), owner)


def constant_speed(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings | None = None, ramps: bool = False
) -> Trajectory:
    """:func:`constant_speed_profile` of every segment, sampled like
    :func:`planner.retime.retime`. Without ramps one speed along each segment's spline
    (corners not split; ``qdd = q'' sd^2``, the speed jumps at segment ends are not
    represented); with ramps split at corners like :func:`rest_to_rest`."""
    settings = settings or RetimeSettings()
    if ramps:  # the same pieces as rest_to_rest: a feasible reference on the same geometry
        pieces, owners = _pieces(plan, settings)
    else:  # a first attempt knows no corners: one speed along each segment's spline
        pieces, owners = list(plan.segments), list(range(len(plan.segments)))
    profiles = [
        constant_speed_profile(seg, robot, settings, ramps, k)
        for seg, k in zip(pieces, owners, strict=True)
    ]
    return sample_profiles(profiles, plan, robot, settings.dt, speed_scale=settings.speed_scale)
