"""Time-optimal retiming of a :class:`JointPlan` with TOPP-RA, sampled at the controller period.

Each :class:`PathSegment` is a rest-to-rest geometric path. Its waypoints are joined by a
cubic spline ``q(s)`` over the joint-space chord length ``s`` [rad] (so ``|q'(s)| ~ 1``) and
TOPP-RA (Pham & Pham 2018, ``toppra``) finds the fastest path velocity ``sd(s)`` under

.. math::

    |q'(s)\\,\\dot s| \\le \\dot q_{max}, \\qquad
    |q'(s)\\,\\ddot s + q''(s)\\,\\dot s^2| \\le \\ddot q_{max}, \\qquad
    |a(s)\\,\\ddot s + b(s)\\,\\dot s^2 + c(s)| \\le \\tau_{max},

with ``a = M q'``, ``b = M q'' + C(q, q') q'``, ``c = g`` from RNEA (brush and payload in the
model), and on paint segments the first-order TCP speed limit

.. math::

    \\|J_v(q)\\,q'(s)\\|^2\\,\\dot s^2 \\le v_{tcp}^2 .

Every segment starts and ends at rest (``sd = 0``), so strokes ramp in and out within the
acceleration limits. A segment whose joint-space waypoint chords turn by more than
``RetimeSettings.corner_angle`` is cut there and the arm stops on the corner: a C2 spline
through a sharp corner overshoots it (0.09 mm at a 70 deg stroke corner with 1 mm waypoints,
0.2 mm with 2 mm ones; 1e-11 m when split), and a true corner cannot be passed at speed.

The profile is exact under constant path acceleration per grid interval (toppra's
``ParametrizeConstAccel``), evaluated here vectorised for all controller samples of a
segment at once; a test checks the two agree.

Grid rule (:class:`GridPolicy`): the gridpoint density along ``s`` is

.. math::

    \\rho(s) = \\max\\Big(\\frac{1}{\\Delta s_{max}},\\;
    \\sqrt{\\frac{\\|q''(s)\\|}{2\\,e_{tol}}},\\;
    \\frac{k_{wp}}{\\Delta s_{waypoint}}\\Big)

(length, the chord-error criterion of toppra's ``propose_gridpoints`` ``0.5 |q''| ds^2 <=
e_tol``, and a minimum per waypoint interval so the path's knots are resolved), and the
``ceil(int rho ds)`` intervals are equidistributed in it. The cost is linear in the number of
gridpoints (see ``benchmarks/bench_retime.py``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm as talgo
import toppra.constraint as tcon

from planner.errors import RetimingError, SettingsError
from planner.types import JointPlan, PathSegment, SegmentTiming, Trajectory
from robot import irb120
from robot.dynamics import rnea
from robot.model import RobotModel

__all__ = [
    "GridPolicy",
    "RetimeSettings",
    "SegmentProfile",
    "SegmentRetimingError",
    "TcpSpeedConstraint",
    "constant_speed_profile",
    "constant_speed_timing",
    "corner_indices",
    "joint_path",
    "retime",
    "retime_segment",
    "sample_profiles",
    "segment_constraints",
    "split_at_corners",
]

logger = logging.getLogger(__name__)

#: Waypoint steps shorter than this [rad] are merged (duplicate waypoints make the spline
#: ill-conditioned, toppra issue #150).
_DUPLICATE_STEP = 1e-9
#: Kinds whose samples may carry a stroke index.
_STROKE_KINDS = ("paint", "approach", "retreat")
#: Turn of the TCP path [rad] above which a paint segment is split and the arm stops.
TCP_CORNER_ANGLE = math.radians(8.0)
#: Segments that move the brush into or out of paint (canvas or pot): ``contact_speed``.
CONTACT_KINDS = ("approach", "retreat", "dip")


class SegmentRetimingError(RetimingError):
    """TOPP-RA failed on one segment; ``segment`` is its index in the plan, ``kind`` its kind."""

    def __init__(self, segment: int, kind: str, reason: str) -> None:
        super().__init__(f"segment {segment} ({kind}): {reason}")
        self.segment = segment
        self.kind = kind
        self.reason = reason


@dataclass(frozen=True)
class GridPolicy:
    """How many TOPP-RA gridpoints a segment gets, and where (see the module docstring).

    Attributes:
        max_step: largest interval of joint-space arc length [rad].
        chord_tol: chord-error bound ``0.5 |q''| ds^2`` [rad].
        per_waypoint: minimum intervals per waypoint interval; when positive, every
            waypoint is also a gridpoint (0 disables both).
        min_intervals: fewest intervals of any segment.
        max_intervals: most intervals of any segment (caps pathological inputs).
        fixed: if set, exactly this many gridpoints, uniform in ``s`` (benchmarks, tests).
    """

    max_step: float = 0.02
    chord_tol: float = 2e-5
    per_waypoint: float = 1.0
    min_intervals: int = 4
    max_intervals: int = 20000
    fixed: int | None = None

    def __post_init__(self) -> None:
        if not (self.max_step > 0 and self.chord_tol > 0 and self.per_waypoint >= 0):
            raise SettingsError("retime.grid: max_step and chord_tol must be positive")
        if not 1 <= self.min_intervals <= self.max_intervals:
            raise SettingsError("retime.grid: need 1 <= min_intervals <= max_intervals")
        if self.fixed is not None and self.fixed < 2:
            raise SettingsError("retime.grid.fixed: at least 2 gridpoints")

    def gridpoints(self, path: toppra.SplineInterpolator, knots: np.ndarray) -> np.ndarray:
        """Gridpoints ``0 = s_0 < ... < s_N = s_end`` for a path with waypoints at ``knots``."""
        s_end = float(knots[-1])
        if self.fixed is not None:
            return np.linspace(0.0, s_end, self.fixed)
        # q'' of a cubic spline is linear between knots, so its norm peaks at a knot.
        curv = np.linalg.norm(path(knots, 2), axis=1)
        rho_knot = np.maximum(1.0 / self.max_step, np.sqrt(curv / (2.0 * self.chord_tol)))
        ds = np.diff(knots)
        rho = np.maximum(np.maximum(rho_knot[:-1], rho_knot[1:]), self.per_waypoint / ds)
        cum = np.concatenate(([0.0], np.cumsum(rho * ds)))
        n = int(np.clip(math.ceil(cum[-1] - 1e-9), self.min_intervals, self.max_intervals))
        grid = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, knots)
        # Every waypoint is a gridpoint too: then no interval straddles a spline knot, where
        # q'' peaks, so the limits checked at gridpoints hold between them (uneven waypoint
        # steps otherwise let joint accelerations overshoot by a few per cent mid-interval).
        # (With ``per_waypoint = 0`` the grid ignores the waypoints altogether.)
        if self.per_waypoint > 0:
            grid = np.union1d(grid, knots)
            grid = grid[np.concatenate(([True], np.diff(grid) > 1e-9 * max(s_end, 1e-9)))]
        grid[0], grid[-1] = 0.0, s_end
        return grid


@dataclass(frozen=True)
class RetimeSettings:
    """Limits and sampling of the retiming stage.

    Attributes:
        dt: controller period [s]; the trajectory is sampled at ``k dt`` plus the final instant.
        tcp_speed: TCP speed limit on paint segments [m/s].
        contact_speed: TCP speed limit on approach, retreat and dip segments [m/s].
        velocity_scale, acceleration_scale, torque_scale: fractions (0, 1] of the IRB120
            limits (``robot.irb120`` velocity/acceleration, the model's torque limits).
        grid: the gridpoint policy.
        junction_tol: largest allowed jump [rad] between one segment's end and the next
            one's start.
        solver: toppra solver wrapper ("seidel": exact 2-D LP, the fastest).
        corner_angle: a waypoint where the joint-space chord turns by more than this [rad]
            is a corner: the segment's path is split there and the arm stops on it (a cubic
            spline through a corner overshoots, 0.2 mm at a 70 deg stroke corner with 2 mm
            waypoints). ``None`` keeps one spline per segment.
    """

    dt: float = 0.004
    tcp_speed: float = 0.05
    contact_speed: float = 0.1
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    torque_scale: float = 1.0
    grid: GridPolicy = field(default_factory=GridPolicy)
    junction_tol: float = 1e-6
    solver: str = "seidel"
    corner_angle: float | None = math.radians(20.0)

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise SettingsError(f"retime.dt: must be positive, got {self.dt!r}")
        for name in ("tcp_speed", "contact_speed"):
            if not getattr(self, name) > 0:
                raise SettingsError(f"retime.{name}: must be positive, got {getattr(self, name)!r}")
        for name in ("velocity_scale", "acceleration_scale", "torque_scale"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise SettingsError(f"retime.{name}: must be in (0, 1], got {v!r}")

    def limits(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scaled (velocity [rad/s], acceleration [rad/s^2], torque [N m]) limits, (6,) each."""
        v = irb120.VELOCITY_LIMITS * self.velocity_scale
        a = irb120.ACCELERATION_LIMITS * self.acceleration_scale
        tau = np.asarray(robot.model.effortLimit, dtype=float) * self.torque_scale
        return v, a, tau


class TcpSpeedConstraint(tcon.LinearConstraint):
    """First-order TCP speed limit ``||J_v(q(s)) q'(s)||^2 sd^2 <= v_max^2`` (an ``x`` bound).

    ``dp/ds = J_v q'`` is the exact derivative of the TCP position along the path (the
    frame Jacobian, base axes), so no finite differences are involved.
    """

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
        self, path: toppra.SplineInterpolator, gridpoints: np.ndarray, *args: object, **kw: object
    ) -> tuple[None, None, None, None, None, None, np.ndarray]:
        rate = self.tcp_rate(path(gridpoints), path(gridpoints, 1))
        xbound = np.zeros((len(gridpoints), 2))
        xbound[:, 1] = self.v_max**2 / np.maximum(rate**2, 1e-300)
        return None, None, None, None, None, None, xbound


def joint_path(q: np.ndarray) -> tuple[toppra.SplineInterpolator | None, np.ndarray, np.ndarray]:
    """Cubic spline through the waypoints over chord length ``s_k = sum ||q_{i+1} - q_i||``.

    Returns ``(path, knots, keep)``: the spline (``None`` if the segment does not move), the
    parameter values of the kept waypoints [rad], and the index group of each input
    waypoint among the kept ones (duplicates merged into the previous waypoint).
    """
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    moving = steps > _DUPLICATE_STEP
    keep = np.concatenate(([True], moving))
    group = np.cumsum(keep) - 1
    knots = np.concatenate(([0.0], np.cumsum(steps[moving])))
    if len(knots) < 2:
        return None, knots, group
    qk = q[keep].copy()
    qk[-1] = q[-1]  # the segment must end exactly where the next one starts
    return toppra.SplineInterpolator(knots, qk), knots, group


@dataclass(frozen=True)
class SegmentProfile:
    """A segment's path and its velocity profile, constant path acceleration per interval.

    Within interval ``i``: ``sdd = sdd[i]``, ``sd(t) = sd[i] + sdd[i] tau``,
    ``s(t) = grid[i] + sd[i] tau + sdd[i] tau^2 / 2`` with ``tau = t - ts[i]``, and
    ``ts[i+1] - ts[i] = 2 (grid[i+1] - grid[i]) / (sd[i] + sd[i+1])``.

    Attributes:
        segment: the plan's segment.
        path: its spline ``q(s)``, ``None`` when it does not move.
        knots: ``s`` of the kept waypoints [rad]; ``press``: their press flags.
        grid: (N+1,) gridpoints [rad]; ``sd``: (N+1,) path velocity [1/s]; ``sdd``: (N,)
            path acceleration [1/s^2]; ``ts``: (N+1,) times from the segment start [s].
    """

    segment: PathSegment
    path: toppra.SplineInterpolator | None
    knots: np.ndarray
    press: np.ndarray
    grid: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    ts: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.ts[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(s, q, qd, qdd)`` at local times ``t`` [s] (clipped to the segment).

        ``qd = q'(s) sd``, ``qdd = q'(s) sdd + q''(s) sd^2``.
        """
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

    def pressed(
        self,
        s: np.ndarray,
        q: np.ndarray | None = None,
        robot: RobotModel | None = None,
        base_T_canvas: np.ndarray | None = None,
    ) -> np.ndarray:
        """Press flags at path positions ``s`` from the waypoint flags, linearly interpolated
        in ``s``: 1 (both neighbouring waypoints pressed) is pressed, 0 is clear. In between
        (the interval where the brush touches down or lifts off) the brush tip's canvas
        height decides, ``z_canvas(fk(q)) <= 0``, when ``q``, ``robot`` and ``base_T_canvas``
        are given; otherwise the nearer waypoint's flag (interpolant >= 0.5)."""
        if len(self.knots) < 2:
            return np.full(len(s), bool(self.press[-1]))
        value = np.interp(s, self.knots, self.press.astype(float))
        out = value >= 1.0 - 1e-12
        mixed = np.flatnonzero((value > 1e-12) & ~out)
        if len(mixed) == 0:
            return out
        if q is None or robot is None or base_T_canvas is None:
            out[mixed] = value[mixed] >= 0.5
            return out
        R, p0 = base_T_canvas[:3, :3], base_T_canvas[:3, 3]
        for i in mixed:
            pin.forwardKinematics(robot.model, robot.data, q[i])
            p = pin.updateFramePlacement(robot.model, robot.data, robot.tcp_id).translation
            out[i] = float(R[:, 2] @ (p - p0)) <= 0.0
        return out


def _times(grid: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """``t_{i+1} = t_i + 2 ds_i / (sd_i + sd_{i+1})`` (constant acceleration per interval)."""
    denom = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        dts = np.where(denom > 0, 2.0 * np.diff(grid) / denom, np.inf)
    return np.concatenate(([0.0], np.cumsum(dts)))


def _press_at_knots(seg: PathSegment, group: np.ndarray, n_knots: int) -> np.ndarray:
    press = np.zeros(n_knots, dtype=bool)
    np.logical_or.at(press, group, seg.press)
    return press


def _static_profile(seg: PathSegment, knots: np.ndarray, press: np.ndarray) -> SegmentProfile:
    z = np.zeros(1)
    return SegmentProfile(seg, None, knots, press, z, z, np.zeros(0), z)


def segment_constraints(
    robot: RobotModel, settings: RetimeSettings
) -> tuple[list[object], list[object], list[object]]:
    """The TOPP-RA constraints of (travel, paint, contact) segments; built once per plan,
    since toppra's constructors are slow (they format their limits) and hold no path state.
    Contact segments (approach, retreat, dip) move the brush into or out of paint: they get
    the ``contact_speed`` TCP limit, so the bristles touch down gently."""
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


def retime_segment(
    seg: PathSegment,
    robot: RobotModel,
    settings: RetimeSettings,
    index: int = 0,
    constraints: tuple[list[object], list[object], list[object]] | None = None,
) -> SegmentProfile:
    """TOPP-RA on one rest-to-rest segment (see the module docstring for the constraints).

    ``constraints`` is :func:`segment_constraints` (built here when not given).

    Raises:
        SegmentRetimingError: TOPP-RA found no parametrisation (uncontrollable or
            numerically failed), e.g. gravity alone exceeds a torque limit on the path.
    """
    path, knots, group = joint_path(seg.q)
    press = _press_at_knots(seg, group, len(knots))
    if path is None:
        return _static_profile(seg, knots, press)
    grid = settings.grid.gridpoints(path, knots)
    common, paint, contact = constraints or segment_constraints(robot, settings)
    used = paint if seg.kind == "paint" else contact if seg.kind in CONTACT_KINDS else common
    try:
        algo = talgo.TOPPRA(used, path, gridpoints=grid, solver_wrapper=settings.solver)
        sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
    except (toppra.exceptions.ToppraError, ValueError) as exc:  # bad input to toppra
        raise SegmentRetimingError(index, seg.kind, str(exc)) from exc
    if sd is None or np.isnan(sd).any() or np.isnan(sdd).any():
        raise SegmentRetimingError(
            index,
            seg.kind,
            f"TOPP-RA found no feasible parametrisation ({algo.problem_data.return_code}) "
            f"over {len(grid)} gridpoints, path length {knots[-1]:.4g} rad",
        )
    sd = np.asarray(sd, dtype=float).copy()
    sd[0] = sd[-1] = 0.0
    # Keep the profile exactly consistent: sdd_i = (sd_{i+1}^2 - sd_i^2) / (2 ds_i).
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(grid))
    ts = _times(grid, sd)
    if not np.isfinite(ts[-1]):
        raise SegmentRetimingError(index, seg.kind, "path velocity vanishes inside the segment")
    return SegmentProfile(seg, path, knots, press, grid, sd, sdd, ts)


def _check_junctions(plan: JointPlan, tol: float) -> None:
    segs = plan.segments
    for k in range(1, len(segs)):
        gap = float(np.max(np.abs(segs[k].q[0] - segs[k - 1].q[-1])))
        if gap > tol:
            raise SegmentRetimingError(
                k, segs[k].kind, f"starts {gap:.3g} rad away from where segment {k - 1} ends"
            )


def sample_profiles(
    profiles: list[SegmentProfile],
    robot: RobotModel,
    dt: float,
    base_T_canvas: np.ndarray | None = None,
    owners: list[int] | None = None,
) -> Trajectory:
    """Concatenate profiles and sample at ``t_k = k dt`` plus the final instant.

    ``owners[i]`` is the plan segment profile ``i`` is a piece of (default: one each); the
    trajectory's ``segments`` has one :class:`SegmentTiming` per owner.

    ``tau = rnea(q, qd, qdd)`` at every sample; ``stroke`` is the segment's stroke index where
    :meth:`SegmentProfile.pressed` holds (paint, approach, retreat; with ``base_T_canvas``
    the touch-down and lift-off intervals are decided by the tip's canvas height), -1
    elsewhere. A sample at a junction belongs to the segment that starts there.
    """
    if not profiles:
        raise RetimingError("the plan has no segments")
    durations = np.array([p.duration for p in profiles])
    t_end = np.cumsum(durations)
    t_start = t_end - durations
    total = float(t_end[-1])
    n = int(math.floor(total / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    if total - t[-1] > 1e-9:
        t = np.append(t, total)
    else:
        t[-1] = total
    which = np.minimum(np.searchsorted(t_end, t, side="right"), len(profiles) - 1)
    bounds = np.searchsorted(which, np.arange(len(profiles) + 1))
    N = len(t)
    q = np.empty((N, 6))
    qd = np.empty((N, 6))
    qdd = np.empty((N, 6))
    stroke = np.full(N, -1, dtype=int)
    for k, prof in enumerate(profiles):
        lo, hi = int(bounds[k]), int(bounds[k + 1])
        if lo == hi:
            continue
        s, q[lo:hi], qd[lo:hi], qdd[lo:hi] = prof.evaluate(t[lo:hi] - t_start[k])
        seg = prof.segment
        if seg.stroke is not None and seg.kind in _STROKE_KINDS:
            pressed = prof.pressed(s, q[lo:hi], robot, base_T_canvas)
            stroke[lo:hi] = np.where(pressed, seg.stroke, -1)
    tau = np.empty((N, 6))
    for i in range(N):
        tau[i] = rnea(robot, q[i], qd[i], qdd[i])
    owner = np.arange(len(profiles)) if owners is None else np.asarray(owners)
    first = np.flatnonzero(np.concatenate(([True], owner[1:] != owner[:-1])))
    last = np.concatenate((first[1:], [len(profiles)])) - 1
    segments = tuple(
        SegmentTiming(
            profiles[i].segment.kind, profiles[i].segment.stroke, float(t_start[i]), float(t_end[j])
        )
        for i, j in zip(first, last, strict=True)
    )
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, tau=tau, stroke=stroke, segments=segments)


def retime(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings | None = None
) -> Trajectory:
    """Time-optimal, rest-to-rest timing of every segment, sampled at ``settings.dt``.

    Raises:
        SegmentRetimingError: (a :class:`RetimingError`) naming the first segment that
            TOPP-RA cannot parametrise, or two segments that do not meet.
    """
    settings = settings or RetimeSettings()
    _check_junctions(plan, settings.junction_tol)
    cons = segment_constraints(robot, settings)
    pieces, owners = _pieces(plan, settings)
    profiles = [
        retime_segment(seg, robot, settings, k, cons) for seg, k in zip(pieces, owners, strict=True)
    ]
    logger.debug(
        "retimed %d segments (%d pieces) over %d gridpoints",
        len(plan.segments),
        len(profiles),
        sum(len(p.grid) for p in profiles),
    )
    return sample_profiles(profiles, robot, settings.dt, plan.cell.base_T_canvas, owners)


def corner_indices(q: np.ndarray, angle: float) -> np.ndarray:
    """Interior waypoints where the joint-space chord direction turns by more than
    ``angle`` [rad] (duplicate waypoints skipped)."""
    d = np.diff(q, axis=0)
    n = np.linalg.norm(d, axis=1)
    idx = np.flatnonzero(n > _DUPLICATE_STEP)
    if len(idx) < 2:
        return np.zeros(0, dtype=int)
    u = d[idx] / n[idx, None]
    cos = np.einsum("ij,ij->i", u[:-1], u[1:])
    turn = np.flatnonzero(cos < math.cos(angle))
    return idx[turn + 1]  # the waypoint at the start of the chord after the turn


def split_at_corners(seg: PathSegment, angle: float | None) -> list[PathSegment]:
    """``seg`` cut at its corners (:func:`corner_indices`) into pieces sharing the corner
    waypoints; each piece is retimed rest to rest."""
    if angle is None or len(seg.q) < 3:
        return [seg]
    corners = set(corner_indices(seg.q, angle).tolist())
    if seg.kind == "paint":
        # Stroke corners in the TCP path too: a spline through a kink overshoots (0.14 mm
        # at an 18 deg turn after a 1.8 mm edge), even where the joint path turns less.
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


def constant_speed_profile(
    seg: PathSegment,
    robot: RobotModel,
    settings: RetimeSettings,
    ramps: bool = False,
    index: int = 0,
) -> SegmentProfile:
    """Baseline profile: one constant path speed per segment.

    ``sd_c = min_s min_j v_j / |q_j'(s)|`` (the slowest axis at its velocity limit at the
    path's worst point), on paint segments also ``<= v_tcp / ||dp/ds||``.

    ``ramps=False``: the speed jumps at the segment ends (unbounded acceleration there),
    what a first attempt does; faster than feasible on short moves.

    ``ramps=True``: a feasible trapezoid in ``sd``: ramps at one constant ``|sdd| <= A``
    with, at every gridpoint and joint, ``|q_j'| A + |q_j''| sd_c^2 <= a_j`` and
    ``|a_j| A + |b_j| sd_c^2 + |c_j| <= tau_j`` (``sd_c`` lowered to leave half of each
    budget to the ramps where needed). It satisfies TOPP-RA's discretised constraints, so
    TOPP-RA can only be faster.
    """
    path, knots, group = joint_path(seg.q)
    press = _press_at_knots(seg, group, len(knots))
    if path is None:
        return _static_profile(seg, knots, press)
    grid = settings.grid.gridpoints(path, knots)
    v_lim, a_lim, tau_lim = settings.limits(robot)
    q, qs = path(grid), path(grid, 1)
    x_c = float(np.min(v_lim / np.maximum(np.abs(qs), 1e-300))) ** 2
    if seg.kind == "paint" or seg.kind in CONTACT_KINDS:
        v_tcp = settings.tcp_speed if seg.kind == "paint" else settings.contact_speed
        rate = TcpSpeedConstraint(robot, v_tcp).tcp_rate(q, qs)
        x_c = min(x_c, v_tcp**2 / float(np.max(rate)) ** 2)
    if not ramps:
        sd = np.full(len(grid), math.sqrt(x_c))
        return SegmentProfile(
            seg, path, knots, press, grid, sd, np.zeros(len(grid) - 1), _times(grid, sd)
        )
    qss = np.abs(path(grid, 2))
    zero = np.zeros(6)
    c = np.array([rnea(robot, qi, zero, zero) for qi in q])
    a = np.abs(np.array([rnea(robot, qi, zero, si) for qi, si in zip(q, qs, strict=True)]) - c)
    b = np.abs(
        np.array(
            [rnea(robot, qi, si, ssi) for qi, si, ssi in zip(q, qs, path(grid, 2), strict=True)]
        )
        - c
    )
    c = np.abs(c)
    if np.any(c >= tau_lim):
        raise SegmentRetimingError(index, seg.kind, "gravity exceeds a torque limit on the path")
    with np.errstate(divide="ignore"):
        x_c = min(
            x_c,
            0.5 * float(np.min(a_lim / qss)),
            0.5 * float(np.min((tau_lim - c) / b)),
        )
        acc = float(
            min(
                np.min((a_lim - qss * x_c) / np.maximum(np.abs(qs), 1e-300)),
                np.min((tau_lim - c - b * x_c) / np.maximum(a, 1e-300)),
            )
        )
    x = np.minimum(x_c, 2.0 * acc * np.minimum(grid, grid[-1] - grid))
    sd = np.sqrt(np.maximum(x, 0.0))
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * np.diff(grid))
    return SegmentProfile(seg, path, knots, press, grid, sd, sdd, _times(grid, sd))


def constant_speed_timing(
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings | None = None,
    ramps: bool = False,
) -> Trajectory:
    """The constant-speed baseline of :func:`constant_speed_profile` for every segment,
    sampled like :func:`retime`. Without ramps: one speed along each segment's spline
    (corners not split), ``qdd = q'' sd^2`` and the speed jumps at segment ends are not
    represented. With ramps: split at corners like :func:`retime`."""
    settings = settings or RetimeSettings()
    if ramps:  # the same pieces as retime(): a feasible reference on the same geometry
        pieces, owners = _pieces(plan, settings)
    else:  # a first attempt knows no corners: one speed along each segment's spline
        pieces, owners = list(plan.segments), list(range(len(plan.segments)))
    profiles = [
        constant_speed_profile(seg, robot, settings, ramps, k)
        for seg, k in zip(pieces, owners, strict=True)
    ]
    return sample_profiles(profiles, robot, settings.dt, plan.cell.base_T_canvas, owners)
