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

Continuous timing (the default, :func:`retime_continuous`): the plan's waypoints are cut
only where the arm must rest (:func:`plan_pieces`: true stroke corners, joint reversals,
touch-down and lift-off unless ``touchdown="moving"``, and turns a spline cannot pass
within the tracking budget even with shortened knot intervals); each piece, possibly
spanning several segments, is one rest-to-rest TOPP-RA problem. The TCP speed limit is set
per gridpoint (``tcp_speed`` on paint, ``contact_speed`` on dips near the paint,
``press_speed`` below ``contact_zone`` above the paper, none in free air; sinking
through that zone, the speed along the canvas normal is at most ``contact_speed``:
the landing), and painted gridpoints also get the per-axis TCP
acceleration limit ``|p'(s) sdd + p''(s) sd^2| <= a_tcp`` (``p'' = J q'' + Jdot q'``).

Rest-to-rest timing (``continuous=False``): every segment starts and ends at rest
(``sd = 0``). A segment whose joint-space waypoint chords turn by more than
``RetimeSettings.corner_angle`` is cut there and the arm stops on the corner: a C2 spline
through a sharp corner overshoots it (0.09 mm at a 70 deg stroke corner with 1 mm waypoints,
0.2 mm with 2 mm ones; 1e-11 m when split), and a true corner cannot be passed at speed.

Both: TOPP-RA enforces the limits at gridpoints; where the profile exceeds a joint velocity
or acceleration limit between them (checked at four instants an interval), those intervals
are quartered and the problem solved again (:func:`_solve`).

The profile is exact under constant path acceleration per grid interval (toppra's
``ParametrizeConstAccel``), evaluated here vectorised for all controller samples of a
segment at once; a test checks the two agree.

Grid rule (:class:`GridPolicy`): by default about one gridpoint per ``interval`` (8 ms) of
motion at the speed the joint limits and the TCP limit allow (see :class:`GridPolicy`),
every waypoint a gridpoint, and the zones' ends (the paper, the contact zone's top). The
older rule (``interval=None``): the gridpoint density along ``s`` is

.. math::

    \\rho(s) = \\max\\Big(\\frac{1}{\\Delta s_{max}},\\;
    \\sqrt{\\frac{\\|q''(s)\\|}{2\\,e_{tol}}},\\;
    \\frac{k_{wp}}{\\Delta s_{waypoint}}\\Big)

(length, the chord-error criterion of toppra's ``propose_gridpoints`` ``0.5 |q''| ds^2 <=
e_tol``, and a minimum per waypoint interval so the path's knots are resolved), and the
``ceil(int rho ds)`` intervals are equidistributed in it. The cost is linear in the number of
gridpoints (see ``benchmarks/bench_retime.py``).

Cost (continuous timing): one TOPP-RA problem per piece plus its refinement re-solves; the
torque constraint's three RNEA calls and the TCP kinematics per gridpoint are computed once
per gridpoint and kept across the re-solves (:class:`_GridCache`); pieces are spread over a
fork process pool (``RetimeSettings.workers``). ``python -m benchmarks.motion --cost``
prints the cost per path and per gridpoint.
"""

from __future__ import annotations

import functools
import logging
import math
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm as talgo
import toppra.constraint as tcon
from toppra.constraint import canlinear_colloc_to_interpolate

from planner import retime_pass as rp
from planner.errors import InputTooLargeError, RetimingError, SettingsError, TimingDefectError
from planner.settings import MAX_SAMPLES, PlanSettings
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

# toppra asks importlib which solvers are installed on every problem it sets up (about
# 1 ms, as much as solving a short path); the answer cannot change within a process.
toppra.solverwrapper.available_solvers = functools.cache(toppra.solverwrapper.available_solvers)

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

    def __reduce__(self) -> tuple[type, tuple[int, str, str]]:  # raised in a worker process
        return (type(self), (self.segment, self.kind, self.reason))


@dataclass(frozen=True)
class GridPolicy:
    """How many TOPP-RA gridpoints a segment gets, and where (see the module docstring).

    Two rules. ``interval`` set (the default): time-based, about one gridpoint per
    ``interval`` seconds of motion at the fastest speed the path allows there,

    .. math::

        \\Delta s(s) = \\text{interval}\\cdot\\dot s_{est}(s),\\qquad
        \\dot s_{est} = \\min\\Big(\\min_j \\frac{\\dot q_{j,max}}{|q_j'|},\\;
        \\min_j \\sqrt{\\frac{\\ddot q_{j,max}}{|q_j''|}},\\; \\dot s_{cap}\\Big)

    (joint velocity, the acceleration a curve needs at constant speed, and a cap from
    the caller, e.g. the TCP speed limit over the TCP chord), evaluated at the knots: the
    grid is as dense in time everywhere, denser in ``s`` where curvature or a limit makes
    the arm slow. TOPP-RA only needs the constraint coefficients resolved on the time
    scale on which the profile can change; where the profile still exceeds a joint limit
    between gridpoints the retiming refines it there (:func:`_solve`). ``interval=None``:
    the older length and chord-error rule of the module docstring (``max_step``,
    ``chord_tol``), denser in free air (see ``benchmarks/motion.py --cost``).

    Attributes:
        interval: target time per grid interval [s] (time-based rule), or None.
        max_step: largest interval of joint-space arc length [rad] (``interval=None``).
        chord_tol: chord-error bound ``0.5 |q''| ds^2`` [rad] (``interval=None``).
        per_waypoint: minimum intervals per waypoint interval; when positive, every
            waypoint is also a gridpoint (0 disables both).
        min_intervals: fewest intervals of any segment.
        max_intervals: most intervals of any segment (caps pathological inputs).
        fixed: if set, exactly this many gridpoints, uniform in ``s`` (benchmarks, tests).
    """

    interval: float | None = 0.008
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
        if self.interval is not None and not self.interval > 0:
            raise SettingsError("retime.grid.interval: must be positive or None")

    def gridpoints(
        self,
        path: toppra.SplineInterpolator,
        knots: np.ndarray,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        sd_cap: np.ndarray | None = None,
        derivatives: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Gridpoints ``0 = s_0 < ... < s_N = s_end`` for a path with waypoints at ``knots``.

        ``limits`` (joint velocity, acceleration) and ``sd_cap`` (per knot interval, the
        caller's bound on ``sd``, e.g. from a TCP speed limit) feed the time-based rule;
        without ``limits`` the length and chord-error rule is used. ``derivatives``:
        ``(path(knots, 1), path(knots, 2))`` when the caller has them already.
        """
        s_end = float(knots[-1])
        if self.fixed is not None:
            return np.linspace(0.0, s_end, self.fixed)
        ds = np.diff(knots)
        if self.interval is not None and limits is not None:
            qs, qss = derivatives or (path(knots, 1), path(knots, 2))
            sd_knot = self.knot_speed(qs, qss, limits)
            rho = self.time_density(sd_knot[:-1], sd_knot[1:], sd_cap)
        else:
            # q'' of a cubic spline is linear between knots, so its norm peaks at a knot.
            curv = np.linalg.norm(path(knots, 2), axis=1)
            rho_knot = np.maximum(1.0 / self.max_step, np.sqrt(curv / (2.0 * self.chord_tol)))
            rho = np.maximum(rho_knot[:-1], rho_knot[1:])
        return self.spread(knots, ds, rho)

    @staticmethod
    def knot_speed(
        qs: np.ndarray, qss: np.ndarray, limits: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """The time-based rule's ``sd_est`` at knots with path derivatives ``qs``, ``qss``
        (rows: knots, of one path or of many)."""
        v_lim, a_lim = limits
        with np.errstate(divide="ignore"):
            sd_v = np.min(v_lim / np.abs(qs), axis=1)
            sd_a = np.min(np.sqrt(a_lim / np.abs(qss)), axis=1)
        return np.minimum(sd_v, sd_a)

    def time_density(
        self, sd0: np.ndarray, sd1: np.ndarray, sd_cap: np.ndarray | None
    ) -> np.ndarray:
        """Gridpoints per unit ``s`` of each knot interval, ``1 / (interval sd)``, from the
        :meth:`knot_speed` at its two ends and the caller's cap (elementwise: one path or
        the intervals of many)."""
        assert self.interval is not None
        sd = np.minimum(sd0, sd1)
        if sd_cap is not None:
            sd = np.minimum(sd, sd_cap)
        return 1.0 / (self.interval * np.maximum(sd, 1e-9))

    def spread(self, knots: np.ndarray, ds: np.ndarray, rho: np.ndarray) -> np.ndarray:
        """The grid of a path with waypoints at ``knots`` (``ds = diff(knots)``) and density
        ``rho`` per knot interval (gridpoints per unit ``s``)."""
        s_end = float(knots[-1])
        rho = np.maximum(rho, self.per_waypoint / ds)
        cum = np.concatenate(([0.0], np.cumsum(rho * ds)))
        n = int(np.clip(math.ceil(cum[-1] - 1e-9), self.min_intervals, self.max_intervals))
        grid = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, knots)
        # Every waypoint is a gridpoint too: then no interval straddles a spline knot, where
        # q'' peaks, so the limits checked at gridpoints hold between them (uneven waypoint
        # steps otherwise let joint accelerations overshoot by a few per cent mid-interval).
        # (With ``per_waypoint = 0`` the grid ignores the waypoints altogether.)
        # A spread point nearer a knot than GRID_MIN_GAP gives way to it (no slivers).
        if self.per_waypoint > 0:
            j = np.clip(np.searchsorted(knots, grid), 1, len(knots) - 1)
            near = np.minimum(grid - knots[j - 1], knots[j] - grid) <= rp.GRID_MIN_GAP
            grid = np.union1d(grid[~near], knots)
            grid = grid[np.concatenate(([True], np.diff(grid) > 1e-9 * max(s_end, 1e-9)))]
        grid[0], grid[-1] = 0.0, s_end
        return grid


#: Slowest speed override of :attr:`RetimeSettings.speed_scale` (20 times the cycle).
MIN_SPEED_SCALE = 0.05


@dataclass(frozen=True)
class RetimeSettings:
    """Limits and sampling of the retiming stage.

    Attributes:
        dt: controller period [s]; the trajectory is sampled at ``k dt`` plus the final instant.
        tcp_speed: TCP speed limit on paint segments [m/s].
        contact_speed: TCP speed limit on approach, retreat and dip segments [m/s]
            (rest-to-rest timing); continuous timing: the limit on the speed along the
            canvas normal while the tip sinks through the ``contact_zone`` above the
            paper, where the bristles meet it (the landing: they meet it along the
            normal, so a hop between strokes may lean along the canvas as it sinks; the
            zone's ``press_speed`` caps the TCP speed there; on a vertical touch-down
            this is the old TCP rule), and the TCP limit on a dip in the paint and over
            ``contact_zone`` above its surface (free above: a dip from the rest pose no
            longer crawls 50 mm down to the pot).
        velocity_scale, acceleration_scale, torque_scale: fractions (0, 1] of the IRB120
            limits (``robot.irb120`` velocity/acceleration, the model's torque limits).
        grid: the gridpoint policy.
        junction_tol: largest allowed jump [rad] between one segment's end and the next
            one's start.
        solver: "compiled": the continuous timing's pieces are solved by
            :mod:`planner.retime_pass`, a compiled TOPP-RA of the same problem, all pieces
            of a refinement round in one call; a toppra solver wrapper ("seidel": exact
            2-D LP, the fastest of toppra's) retimes each piece with toppra, the previous
            path and the reference; "auto" (the default): "compiled" for plans of at least
            :data:`COMPILED_MIN_PIECES` pieces, "seidel" below (:func:`solver_for`).
            Rest-to-rest timing always uses toppra ("seidel" for "compiled" and "auto").
        corner_angle: a waypoint where the joint-space chord turns by more than this [rad]
            is a corner: the segment's path is split there and the arm stops on it (a cubic
            spline through a corner overshoots, 0.2 mm at a 70 deg stroke corner with 2 mm
            waypoints). ``None`` keeps one spline per segment. Rest-to-rest timing only.
        continuous: one TOPP-RA problem per run of segments between true rests
            (:func:`plan_pieces`): air moves (lift-off, travel, touch-down) pass their via
            points at speed and strokes are painted through their small turns. False: every
            segment (split at ``corner_angle``) rest to rest, the old timing.
        contact_zone: tip heights above the canvas [m] below which a non-paint move is held
            to ``press_speed`` and, sinking, to ``contact_speed`` along the normal
            (continuous; above it the joint limits alone apply).
        tcp_acceleration: per-axis TCP acceleration limit while painting [m/s^2]
            (continuous): with the speed limit it sets the speed on curves, ``v^2 k <= a``.
        stop_angle: a turn of the stroke (TCP polyline) above this is a true corner: the
            brush stops on it [rad] (continuous).
        blend_tolerance: largest distance [m] of the spline through painted waypoints from
            the reference polyline (checked at quarter points of each interval whose spline
            strays from linear interpolation); where it is exceeded the path is cut at the
            corner and the arm stops there (continuous). Below the validator's tracking
            tolerance (0.1 mm) with room for the peak between the checked points.
        air_tolerance: the same in free air, in joint space [rad].
        touchdown: "rest": the brush lands and lifts off at rest (the default: the stroke
            starts and ends on its end points, with no tail dragged in while landing; costs
            a ramp of ``tcp_speed / tcp_acceleration`` per stroke end); "moving": the
            approach, stroke and retreat are one TOPP-RA problem (still cut where the turn
            at touch-down exceeds ``stop_angle``). Rest is the better default for the
            painting: below the paper the brush must stay on the stroke (the tracking
            tolerance), so a touch-down that keeps moving must press in along the
            stroke, and the footprint grows from the tip's 1 mm to the stroke's width
            over that press-in: the mark ends tapered and short by up to
            ``(width - tip) / 2`` per end, 8-34 % of the painted area of 5-10 mm strokes
            2-6 mm wide pressed in over a quarter to a half of their depth
            (``strokes.footprint`` at 20 um pixels), while at rest it ends in the round
            cap the strokes are drawn with. Over vertical touch-downs "moving" only
            rounds the landing corner (photo outline, before the low hops: 82.2 s
            against 82.1 at rest).
        press_speed: TCP speed limit [m/s] while the tip is below the paper off the
            stroke (pressing into the bristles before a stroke, releasing them after it)
            and anywhere in the ``contact_zone`` above it (continuous timing). The
            bristles already touch the paper there, so nothing lands: the speed only sets
            how fast they bend, and the stroke starts at rest at full depth
            (``touchdown="rest"``), so the mark is the same. 0.25 m/s presses 6 mm in
            ~24 ms at speed, a few periods of a 20 mm tuft's bending (tens of Hz), i.e.
            still quasi-static. Measured (paint case, 178 strokes, 6 mm presses): cycle
            161.0 s at 0.1 m/s (the old contact crawl), 146.1 s at 0.25, 145.6 s at 0.5
            (a 12 ms grid): above 0.25 the press is bound by the joint accelerations (a
            6 mm rest-to-rest move takes ``2 sqrt(d / a)``), so a faster setting buys
            nothing.
        speed_scale: the speed override ``k`` in [:data:`MIN_SPEED_SCALE`, 1] (first runs on
            a real arm): the time-optimal timing slowed uniformly, ``t -> t / k``
            (``qd -> k qd``, ``qdd -> k^2 qdd``, torques from the model), exactly, on the
            profiles before they are sampled (:meth:`SegmentProfile.slowed`); every
            speed, the paint speed included, is ``k`` times the plan's.
        workers: processes for the continuous timing's toppra problems (a toppra
            ``solver``; independent pieces, same result); 0: one per core this process
            may use, or 1 in a child process (``workers_for``). Plans of fewer than
            :data:`POOL_MIN_PIECES` pieces are retimed in this process. The compiled pass
            always runs in this process: it retimes a 2,000-stroke plan in
            a few seconds of one core.
    """

    dt: float = 0.004
    tcp_speed: float = 0.05
    contact_speed: float = 0.1
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    torque_scale: float = 1.0
    grid: GridPolicy = field(default_factory=GridPolicy)
    junction_tol: float = 1e-6
    solver: str = "auto"
    corner_angle: float | None = math.radians(20.0)
    continuous: bool = True
    contact_zone: float = 0.003
    tcp_acceleration: float = 2.0
    stop_angle: float = math.radians(60.0)
    blend_tolerance: float = 6e-5
    air_tolerance: float = 1e-3
    touchdown: str = "rest"
    press_speed: float = 0.25
    workers: int = 0
    speed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not MIN_SPEED_SCALE <= self.speed_scale <= 1:
            raise SettingsError(
                f"retime.speed_scale: must be in [{MIN_SPEED_SCALE:g}, 1], got {self.speed_scale!r}"
            )
        if self.touchdown not in ("rest", "moving"):
            raise SettingsError(f"retime.touchdown: 'rest' or 'moving', got {self.touchdown!r}")
        for name in ("contact_zone", "tcp_acceleration", "blend_tolerance", "air_tolerance"):
            if not getattr(self, name) > 0:
                raise SettingsError(f"retime.{name}: must be positive, got {getattr(self, name)!r}")
        if not 0 < self.stop_angle <= math.pi:
            raise SettingsError(f"retime.stop_angle: must be in (0, pi], got {self.stop_angle!r}")
        if self.workers < 0:
            raise SettingsError(f"retime.workers: 0 (one per core) or more, got {self.workers!r}")
        if not self.dt > 0:
            raise SettingsError(f"retime.dt: must be positive, got {self.dt!r}")
        for name in ("tcp_speed", "contact_speed", "press_speed"):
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
    return _Spline(knots, qk), knots, group


class _Spline(toppra.SplineInterpolator):
    # (``coef``: the coefficients when already computed, (4, n - 1, 6))
    """``toppra.SplineInterpolator(knots, q)`` (not-a-knot cubic, the same spline to
    round-off: a test compares them), set up without ``scipy.interpolate.CubicSpline``'s
    input checks and dense 3-point solve (about 1 ms a path; the continuous timing builds
    thousands of them while cutting a plan)."""

    def __init__(self, knots: np.ndarray, q: np.ndarray, coef: np.ndarray | None = None) -> None:
        from scipy.interpolate import PPoly

        x = np.asarray(knots, dtype=float)
        self.ss_waypoints = x
        self._q_waypoints = np.asarray(q, dtype=float)
        c = (
            rp.cubic_coefficients(x, self._q_waypoints, rp.not_a_knot_slopes(x, self._q_waypoints))
            if coef is None
            else coef
        )
        # (the arrays themselves: PPoly.c and .x check the array API on every access)
        self.coef, self.knots = c, x
        self.cspl = PPoly.construct_fast(c, x)

    # The derivative splines when first asked for (most paths are only ever evaluated
    # through their coefficients, by the compiled pass).
    @functools.cached_property
    def cspld(self) -> object:
        from scipy.interpolate import PPoly

        c = self.coef
        return PPoly.construct_fast(c[:-1] * np.array([3.0, 2.0, 1.0])[:, None, None], self.knots)

    @functools.cached_property
    def cspldd(self) -> object:
        from scipy.interpolate import PPoly

        c = self.coef
        return PPoly.construct_fast(c[:-2] * np.array([6.0, 2.0])[:, None, None], self.knots)


def _coefficients(path: object) -> np.ndarray | None:
    """The cubic coefficients (4, n - 1, 6) of a path, None if it is no piecewise cubic."""
    c = getattr(path, "coef", None)
    return c if c is not None else getattr(getattr(path, "cspl", None), "c", None)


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
        owner: plan segment index of each knot interval when the profile spans several
            segments (continuous timing); None: all of it is one segment.
    """

    segment: PathSegment
    path: toppra.SplineInterpolator | None
    knots: np.ndarray
    press: np.ndarray
    grid: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    ts: np.ndarray
    owner: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.ts[-1])

    def slowed(self, k: float) -> SegmentProfile:
        """This profile run ``k`` times as fast, ``0 < k <= 1``: ``s_k(t) = s(k t)``, so
        ``sd -> k sd``, ``sdd -> k^2 sdd``, ``ts -> ts / k`` (the same path, exactly)."""
        if k == 1.0 or self.path is None:
            return self
        return replace(self, sd=self.sd * k, sdd=self.sdd * (k * k), ts=self.ts / k)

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
        are given; otherwise the nearer waypoint's flag (interpolant >= 0.5). With FK, the
        intervals next to those decide by height too: a spline through a landing passed at
        speed (``touchdown="moving"``) may dip below the paper one interval early."""
        if len(self.knots) < 2:
            return np.full(len(s), bool(self.press[-1]))
        value = np.interp(s, self.knots, self.press.astype(float))
        out = value >= 1.0 - 1e-12
        near = value > 1e-12
        if q is not None and len(self.knots) > 2:
            iv = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)
            p = np.concatenate(([False], self.press, [False]))
            near |= p[iv] | p[iv + 3]  # knots i - 1 and i + 2
        mixed = np.flatnonzero(near & ~out)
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
    common, paint, contact = constraints or segment_constraints(robot, settings)
    used = paint if seg.kind == "paint" else contact if seg.kind in CONTACT_KINDS else common
    cap = _segment_cap(seg, knots, group, settings)
    return _solve(lambda grid: used, seg, path, knots, press, robot, settings, index, sd_cap=cap)


def _segment_cap(
    seg: PathSegment, knots: np.ndarray, group: np.ndarray, settings: RetimeSettings
) -> np.ndarray:
    """The grid's speed cap per knot interval of a rest-to-rest segment (:func:`_sd_cap`)."""
    v_tcp = settings.tcp_speed if seg.kind == "paint" else settings.contact_speed
    limited = seg.kind == "paint" or seg.kind in CONTACT_KINDS
    return _sd_cap(
        seg.tcp[_group_first(group)], knots, np.full(len(knots) - 1, v_tcp if limited else _FREE)
    )


def _solve(
    constraints: Callable[[np.ndarray], list[object]],
    seg: PathSegment,
    path: toppra.SplineInterpolator,
    knots: np.ndarray,
    press: np.ndarray,
    robot: RobotModel,
    settings: RetimeSettings,
    index: int,
    owner: np.ndarray | None = None,
    sd_cap: np.ndarray | None = None,
    extra: np.ndarray | None = None,
) -> SegmentProfile:
    """Rest-to-rest TOPP-RA over ``path`` with ``constraints(grid)``, on the grid of
    ``settings.grid`` (``sd_cap``: its speed cap per knot interval; ``extra``: more
    gridpoints); where the profile
    exceeds a joint velocity or acceleration limit between gridpoints
    (:func:`_overshoot`), those intervals and their neighbours are
    quartered and the problem solved again (the discretisation error falls with the
    square of the step, 16 times a round).

    Raises:
        SegmentRetimingError: TOPP-RA found no parametrisation.
    """
    v_lim, a_lim, _ = settings.limits(robot)
    grid = _initial_grid(settings, path, knots, (v_lim, a_lim), sd_cap, extra)
    best: tuple[SegmentProfile, float, float] | None = None  # (profile, worst, score)
    for _ in range(_REFINE_ROUNDS + 1):
        try:
            algo = talgo.TOPPRA(
                constraints(grid), path, gridpoints=grid, solver_wrapper=_toppra_solver(settings)
            )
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
        prof = SegmentProfile(seg, path, knots, press, grid, sd, sdd, ts, owner)
        stall = _stalls(sd, np.array([0, len(sd)]))[:-1]
        finite = bool(np.isfinite(ts[-1]))
        ratio = _overshoot(prof, v_lim, a_lim) if finite else np.full(len(sd) - 1, np.inf)
        worst = float(ratio.max(initial=0.0))
        # A stalled profile is the worst of all; its intervals at the stall are refined.
        score = np.inf if stall.any() or not finite else worst
        if best is None or score < best[2]:
            best = (prof, worst, score)
        bad = np.flatnonzero((ratio > 1.0 + _LIMIT_SLACK) | stall)
        bad = np.unique(np.clip(np.concatenate((bad - 1, bad, bad + 1)), 0, len(grid) - 2))
        # Below this step the solver's round-off in x, amplified by 1 / ds in sdd, would
        # outweigh the discretisation error being removed.
        bad = bad[np.diff(grid)[bad] > _MIN_STEP]
        if len(bad) == 0:
            break
        f = np.array([0.25, 0.5, 0.75])
        grid = np.union1d(grid, (grid[bad, None] + f * np.diff(grid)[bad, None]).ravel())
    assert best is not None  # at least one round ran
    if not np.isfinite(best[0].duration):
        raise SegmentRetimingError(index, seg.kind, "path velocity vanishes inside the segment")
    _report_excess(index, best[1])
    return best[0]


def _toppra_solver(settings: RetimeSettings) -> str:
    """toppra's solver wrapper for ``settings.solver`` ("compiled" and "auto" have none:
    their problems outside the continuous timing go to toppra's "seidel")."""
    return "seidel" if settings.solver in ("compiled", "auto") else settings.solver


#: Fewest pieces for which ``solver="auto"`` uses the compiled pass. Its kernels compile
#: once per installation (~12 s on this 2-core machine, then ~0.4 s to load the cache per
#: process) and then solve ~10x faster than toppra (0.5 ms against 5.8 ms of CPU a piece,
#: paint_2000): at 500 pieces toppra takes ~3 s, so a small plan (the demo's 60 pieces)
#: never waits for the first compile, and a big one pays it at most once.
COMPILED_MIN_PIECES = 500


def solver_for(settings: RetimeSettings, pieces: int) -> str:
    """The solver that retimes ``pieces`` continuous pieces: ``settings.solver``, with
    "auto" resolved by :data:`COMPILED_MIN_PIECES`."""
    if settings.solver != "auto":
        return settings.solver
    return "compiled" if pieces >= COMPILED_MIN_PIECES else "seidel"


def _report_excess(index: int, worst: float) -> None:
    """Log a joint limit still exceeded between gridpoints after the refinement (ratio
    ``worst`` to the limit)."""
    if worst > 1.0 + _LIMIT_SLACK:
        # Within the validator's default limit tolerance this is a note, not a warning: the
        # plan is still checked at every controller sample, and a user cannot act on it.
        level = logging.WARNING if worst > 1.0 + _WARN_EXCESS else logging.INFO
        logger.log(
            level,
            "segment %d: a joint limit exceeded by %.2g (relative) between TOPP-RA gridpoints",
            index,
            worst - 1,
        )


def _initial_grid(
    settings: RetimeSettings,
    path: toppra.SplineInterpolator,
    knots: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray],
    sd_cap: np.ndarray | None,
    extra: np.ndarray | None,
    derivatives: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The first TOPP-RA grid of a path: ``settings.grid`` plus the ``extra`` gridpoints
    (zone ends), none closer than 1e-6 of the path to another."""
    return _with_extra(
        settings, settings.grid.gridpoints(path, knots, limits, sd_cap, derivatives), extra
    )


def _with_extra(settings: RetimeSettings, grid: np.ndarray, extra: np.ndarray | None) -> np.ndarray:
    """``grid`` with the ``extra`` gridpoints of :func:`_initial_grid`."""
    if extra is not None and len(extra) and settings.grid.fixed is None:
        extra = extra[(extra > 0.0) & (extra < grid[-1])]
        j = np.clip(np.searchsorted(grid, extra), 1, len(grid) - 1)
        gap = np.minimum(extra - grid[j - 1], grid[j] - extra)
        grid = np.union1d(grid, extra[gap > _EXTRA_GAP * grid[-1]])
    return grid


def _group_first(group: np.ndarray) -> np.ndarray:
    """Index of the first input waypoint of each kept waypoint (``group`` of
    :func:`joint_path`)."""
    return np.flatnonzero(np.concatenate(([True], np.diff(group) > 0)))


def _sd_cap(tcp: np.ndarray, knots: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Path speed bound per knot interval from TCP speed limits ``v`` [m/s]: ``v`` over
    the TCP chord per unit ``s`` (the grid's speed estimate, not a constraint)."""
    rate = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.maximum(np.diff(knots), 1e-300)
    return v / np.maximum(rate, 1e-12)


def _check_junctions(plan: JointPlan, tol: float) -> None:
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


#: A profile longer than ``REFERENCE_FACTOR`` times its :func:`reference_time` plus
#: ``REFERENCE_SLACK`` [s] is a defect of the retiming (:func:`check_durations`).
REFERENCE_FACTOR = 10.0
REFERENCE_SLACK = 0.1
#: Profiles with a grid interval longer than this [s], or longer than ``_SUSPECT_DURATION``
#: [s] in all, are compared with their reference time (the others are bounded already).
_SUSPECT_INTERVAL = 0.05
_SUSPECT_DURATION = 2.0


def reference_time(
    path: toppra.SplineInterpolator, grid: np.ndarray, robot: RobotModel, settings: RetimeSettings
) -> float:
    """The time [s] the limits imply for a rest-to-rest move along ``path`` over ``grid``:
    ``sum_i ds_i / sd_ref(s_i + ds_i / 2)`` with

    .. math::

        \\dot s_{ref} = \\min\\Big(\\min_j \\frac{\\dot q_{j,max}}{|q_j'|},
        \\sqrt{\\min_j \\frac{\\ddot q_{j,max}}{|q_j''|}},
        \\frac{v_{min}}{\\|p'\\|}, \\sqrt{\\frac{a_{tcp}}{\\|p''\\|}},
        \\sqrt{2 A\\, \\min(s, L - s)}\\Big),\\qquad
        A = \\min\\Big(\\min_j \\frac{\\ddot q_{j,max}}{|q_j'|}, \\frac{a_{tcp}}{\\|p'\\|}\\Big)

    (joint speeds, the acceleration a curve needs at constant speed, the slowest TCP speed
    limit of the settings and the TCP acceleration everywhere, a ramp from and to rest).
    Torques are left out, and the TCP limits are applied everywhere, so it is an estimate
    of the optimum, not a bound either way; :func:`check_durations` allows a wide factor.
    """
    v_lim, a_lim, _ = settings.limits(robot)
    v_tcp = min(settings.tcp_speed, settings.contact_speed, settings.press_speed)
    a_tcp = settings.tcp_acceleration
    mid = 0.5 * (grid[:-1] + grid[1:])
    q, qs, qss = path(mid), path(mid, 1), path(mid, 2)
    _, ps, pss = _tcp_kinematics(robot, q, qs, qss)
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
    profiles: list[SegmentProfile],
    robot: RobotModel,
    settings: RetimeSettings,
    owners: list[int] | None = None,
) -> None:
    """Refuse a profile far slower than its limits imply: longer than ``REFERENCE_FACTOR``
    times its :func:`reference_time` plus ``REFERENCE_SLACK``. Only profiles with a grid
    interval over ``_SUSPECT_INTERVAL`` or a duration over ``_SUSPECT_DURATION`` are
    compared (the others take at most that long). ``owners``: the plan segment of each
    profile (default: its ``owner``'s first, else its position).

    Raises:
        TimingDefectError: naming the first such profile's segment.
    """
    for k, prof in enumerate(profiles):
        if prof.path is None or len(prof.grid) < 2:
            continue
        dur = prof.duration
        if dur <= _SUSPECT_DURATION and float(np.max(np.diff(prof.ts))) <= _SUSPECT_INTERVAL:
            continue
        ref = reference_time(prof.path, prof.grid, robot, settings)
        if not dur <= REFERENCE_FACTOR * ref + REFERENCE_SLACK:  # (NaN and inf fail too)
            seg = prof.segment
            at = owners[k] if owners is not None else (
                int(prof.owner[0]) if prof.owner is not None and len(prof.owner) else k
            )  # fmt: skip
            raise TimingDefectError(at, seg.kind, seg.stroke, dur, ref)


def sample_profiles(
    profiles: list[SegmentProfile],
    robot: RobotModel,
    dt: float,
    base_T_canvas: np.ndarray | None = None,
    owners: list[int] | None = None,
    plan: JointPlan | None = None,
    speed_scale: float = 1.0,
) -> Trajectory:
    """Concatenate profiles and sample at ``t_k = k dt`` plus the final instant (each
    profile :meth:`SegmentProfile.slowed` by ``speed_scale`` first).

    Each profile belongs to plan segment ``owners[i]`` (default: one each), or, when it
    has an ``owner`` array (continuous timing, ``plan`` given), spans several segments;
    the trajectory's ``segments`` has one :class:`SegmentTiming` per plan segment.

    ``tau = rnea(q, qd, qdd)`` at every sample; ``stroke`` is the segment's stroke index where
    :meth:`SegmentProfile.pressed` holds (paint, approach, retreat; with ``base_T_canvas``
    the touch-down and lift-off intervals are decided by the tip's canvas height), -1
    elsewhere. A sample at a junction belongs to the segment that starts there.
    """
    if not profiles:
        raise RetimingError("the plan has no segments")
    profiles = [p.slowed(speed_scale) for p in profiles]
    durations = np.array([p.duration for p in profiles])
    t_end = np.cumsum(durations)
    t_start = t_end - durations
    total = float(t_end[-1])
    if not total / dt < MAX_SAMPLES:  # (before anything is allocated; NaN fails too)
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
    which = np.minimum(np.searchsorted(t_end, t, side="right"), len(profiles) - 1)
    bounds = np.searchsorted(which, np.arange(len(profiles) + 1))
    N = len(t)
    q = np.empty((N, 6))
    qd = np.empty((N, 6))
    qdd = np.empty((N, 6))
    stroke = np.full(N, -1, dtype=int)
    own_default = np.arange(len(profiles)) if owners is None else np.asarray(owners)
    spans: list[tuple[int, float, float]] = []  # (plan segment, t_start, t_end)
    labels = (
        np.array(
            [-1 if g.stroke is None or g.kind not in _STROKE_KINDS else g.stroke
             for g in plan.segments]
        ) if plan is not None else None
    )  # fmt: skip
    fast = _evaluate_all(profiles, t, bounds, t_start)
    done = np.zeros(len(profiles), dtype=bool)  # spans and samples of these: batched
    if (
        fast is not None and plan is not None and robot is not None
        and base_T_canvas is not None and all(p.owner is not None for p in profiles)
    ):  # fmt: skip
        assert labels is not None
        q, qd, qdd = fast[2], fast[3], fast[4]  # (fresh arrays: adopted, the loop fills the rest)
        batch_spans, done = _batched_spans_and_labels(
            profiles, t, bounds, t_start, t_end, fast, q, robot, base_T_canvas, labels, stroke
        )
        spans += batch_spans
    for k, prof in enumerate(profiles):
        if done[k]:
            continue
        if prof.owner is None or plan is None:
            spans.append((int(own_default[k]), float(t_start[k]), float(t_end[k])))
        elif len(prof.owner):
            change = np.flatnonzero(np.diff(prof.owner)) + 1
            firsts = np.concatenate(([0], change))
            lasts = np.concatenate((change, [len(prof.owner)]))
            tt = _time_at(prof, prof.knots[np.concatenate((firsts, lasts))]) + t_start[k]
            ta, tb = tt[: len(firsts)], tt[len(firsts) :]
            ta[0], tb[-1] = t_start[k], t_end[k]
            spans += [
                (int(prof.owner[f]), float(x), float(y))
                for f, x, y in zip(firsts, ta, tb, strict=True)
            ]
        lo, hi = int(bounds[k]), int(bounds[k + 1])
        if lo == hi:
            continue
        if fast is not None and fast[0][k] >= 0:
            s = fast[1][lo:hi]
            q[lo:hi], qd[lo:hi], qdd[lo:hi] = fast[2][lo:hi], fast[3][lo:hi], fast[4][lo:hi]
        else:
            s, q[lo:hi], qd[lo:hi], qdd[lo:hi] = prof.evaluate(t[lo:hi] - t_start[k])
        pressed = prof.pressed(s, q[lo:hi], robot, base_T_canvas)
        if prof.owner is not None and plan is not None and len(prof.owner):
            j = np.clip(np.searchsorted(prof.knots, s, side="right") - 1, 0, len(prof.owner) - 1)
            assert labels is not None
            stroke[lo:hi] = np.where(pressed, labels[prof.owner[j]], -1)
        else:
            seg = prof.segment
            if seg.stroke is not None and seg.kind in _STROKE_KINDS:
                stroke[lo:hi] = np.where(pressed, seg.stroke, -1)
    tau = _inverse_dynamics(robot, q, qd, qdd)
    return Trajectory(
        t=t, q=q, qd=qd, qdd=qdd, tau=tau, stroke=stroke,
        segments=_segment_timings(spans, profiles, plan),
    )  # fmt: skip


def _batched_spans_and_labels(
    profiles: list[SegmentProfile],
    t: np.ndarray,
    bounds: np.ndarray,
    t_start: np.ndarray,
    t_end: np.ndarray,
    fast: tuple[np.ndarray, ...],
    q: np.ndarray,
    robot: RobotModel,
    base_T_canvas: np.ndarray,
    labels: np.ndarray,
    stroke: np.ndarray,
) -> tuple[list[tuple[int, float, float]], np.ndarray]:
    """:func:`sample_profiles`' per-profile work for all moving profiles (``owner`` set,
    evaluated by :func:`_evaluate_all` where they have samples) at once, the same
    operations: the (segment, start, end) span of each owner run (:func:`_time_at` at
    its ends), and the stroke label of each sample (:meth:`SegmentProfile.pressed`,
    FK by pinocchio as there). Writes ``stroke``; returns the spans, in profile order,
    and which profiles were handled (the others: static, or moving without a
    compiled evaluation, are left to the caller)."""
    n_samples = np.diff(bounds)
    moving = [
        k for k, p in enumerate(profiles)
        if p.owner is not None and len(p.owner) and len(p.knots) >= 2 and len(p.grid) >= 2
        and (n_samples[k] == 0 or fast[0][k] >= 0)
    ]  # fmt: skip
    done = np.zeros(len(profiles), dtype=bool)
    if not moving:
        return [], done
    done[moving] = True
    mv = [profiles[k] for k in moving]
    m_idx = np.array(moving)
    owners = [p.owner for p in mv if p.owner is not None]  # (all of them: see above)
    n_own = np.array([len(o) for o in owners])
    n_grid = np.array([len(p.grid) for p in mv])
    ooff = np.concatenate(([0], np.cumsum(n_own))).astype(np.int64)
    koff = ooff + np.arange(len(mv) + 1)  # (one knot more than owner entries)
    goff = np.concatenate(([0], np.cumsum(n_grid))).astype(np.int64)
    owner = np.concatenate(owners)
    knots = np.concatenate([p.knots for p in mv])
    grid, sd, ts = (np.concatenate([getattr(p, f) for p in mv]) for f in ("grid", "sd", "ts"))
    sdd = np.concatenate([p.sdd for p in mv])
    # spans: each run of equal owners, from the time at its first knot to its last
    pk = np.repeat(np.arange(len(mv)), n_own)
    start = np.ones(len(owner), dtype=bool)
    start[1:] = (owner[1:] != owner[:-1]) | (pk[1:] != pk[:-1])
    firsts = np.flatnonzero(start)
    lasts = np.append(firsts[1:], len(owner))  # the next run's first, or the profile end
    pr = pk[firsts]
    lasts = np.minimum(lasts, ooff[pr + 1])
    at = np.concatenate((firsts, lasts)) + np.concatenate((pr, pr))  # (knot rows)
    tt = rp.time_at_batch(np.concatenate((pr, pr)), knots[at], goff, grid, sd, sdd, ts)
    tt = tt + t_start[m_idx][np.concatenate((pr, pr))]
    ta, tb = tt[: len(firsts)], tt[len(firsts) :]
    head = np.ones(len(firsts), dtype=bool)
    head[1:] = pr[1:] != pr[:-1]
    tail = np.append(head[1:], True)
    ta[head] = t_start[m_idx][pr[head]]
    tb[tail] = t_end[m_idx][pr[tail]]
    spans = list(zip(owner[firsts].tolist(), ta.tolist(), tb.tolist(), strict=True))
    # labels: the pressed samples of a profile carry its segment's stroke
    pos = np.full(len(profiles), -1)
    pos[m_idx] = np.arange(len(mv))
    which = np.repeat(np.arange(len(profiles)), n_samples)
    rows = np.flatnonzero(pos[which] >= 0)
    pid = pos[which[rows]]
    press = np.concatenate([p.press for p in mv]).astype(float)
    out, near, iv = rp.press_batch(pid, fast[1][rows], koff, knots, press)
    R, p0 = base_T_canvas[:3, :3], base_T_canvas[:3, 3]
    for i in np.flatnonzero(near & ~out).tolist():
        pin.forwardKinematics(robot.model, robot.data, q[rows[i]])
        p = pin.updateFramePlacement(robot.model, robot.data, robot.tcp_id).translation
        out[i] = float(R[:, 2] @ (p - p0)) <= 0.0
    stroke[rows] = np.where(out, labels[owner[ooff[pid] + iv]], -1)
    return spans, done


def _evaluate_all(
    profiles: list[SegmentProfile], t: np.ndarray, bounds: np.ndarray, t_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """:meth:`SegmentProfile.evaluate` of every moving profile at its samples
    ``t[bounds[k] : bounds[k + 1]]``, in one compiled call (:func:`planner.retime_pass.
    sample_eval`; the spline evaluated by Horner's rule, equal to scipy's to round-off).
    Returns ``(index, s, q, qd, qdd)`` over all samples with ``index[k]`` the profile's
    position among the evaluated ones (-1: not evaluated here), or None when there are none
    or a path is not a piecewise-polynomial spline."""
    idx = np.full(len(profiles), -1)
    parts: list[tuple[np.ndarray, ...]] = []
    pid = np.full(len(t), -1, dtype=np.int64)
    for k, prof in enumerate(profiles):
        lo, hi = int(bounds[k]), int(bounds[k + 1])
        if prof.path is None or hi == lo or len(prof.grid) < 2:
            continue
        c = _coefficients(prof.path)
        if c is None:
            continue
        idx[k] = len(parts)
        pid[lo:hi] = idx[k]
        x = getattr(prof.path, "knots", None)
        x = prof.path.cspl.x if x is None else x
        parts.append((prof.ts, prof.grid, prof.sd, prof.sdd, x, c))
    if not parts:
        return None
    sel = np.flatnonzero(pid >= 0)
    which = np.repeat(np.arange(len(profiles)), np.diff(bounds))  # profile of each sample
    local = t[sel] - t_start[which[sel]]
    s_, q_, qd_, qdd_ = rp.sample_eval(pid[sel], local, parts)
    n = len(t)
    if len(sel) == n:  # (every sample evaluated here: no scatter)
        return idx, s_, q_, qd_, qdd_
    s, q, qd, qdd = np.zeros(n), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
    s[sel], q[sel], qd[sel], qdd[sel] = s_, q_, qd_, qdd_
    return idx, s, q, qd, qdd


def _inverse_dynamics(
    robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> np.ndarray:
    """``tau = rnea(q, qd, qdd)`` per row: compiled (:func:`planner.retime_pass.inverse_dynamics`,
    equal to pinocchio's to 1e-13) for the 6R arm it supports, else pinocchio per row."""
    try:
        tables = rp.tables_for(robot)
    except ValueError:
        return np.array([rnea(robot, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    return rp.inverse_dynamics(tables, q, qd, qdd)


def _segment_timings(
    spans: list[tuple[int, float, float]],
    profiles: list[SegmentProfile],
    plan: JointPlan | None,
) -> tuple[SegmentTiming, ...]:
    """One timing per plan segment from the (segment, start, end) spans, in order; a
    segment with no span (it does not move) gets an empty one where it lies."""
    segs = plan.segments if plan is not None else [p.segment for p in profiles]
    n = len(segs) if plan is not None else max(k for k, _, _ in spans) + 1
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
    if plan is None:  # one profile per owner run: kinds from the profiles
        kinds = {k: profiles[i].segment for i, (k, _, _) in enumerate(spans)}
        return tuple(
            SegmentTiming(kinds[k].kind, kinds[k].stroke, start[k], end[k])  # type: ignore[arg-type]
            for k in range(n)
        )
    return tuple(
        SegmentTiming(s.kind, s.stroke, a, b)  # type: ignore[arg-type]
        for s, a, b in zip(segs, start, end, strict=True)
    )


def retime(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings | None = None
) -> Trajectory:
    """Time-optimal timing of the plan, sampled at ``settings.dt``: continuous
    (:func:`retime_continuous`) or, with ``settings.continuous=False``, rest to rest per
    segment.

    Raises:
        SegmentRetimingError: (a :class:`RetimingError`) naming the first segment that
            TOPP-RA cannot parametrise, or two segments that do not meet.
    """
    settings = settings or RetimeSettings()
    _check_junctions(plan, settings.junction_tol)
    if settings.continuous:
        return retime_continuous(plan, robot, settings)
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
    check_durations(profiles, robot, settings, owners)
    return sample_profiles(
        profiles, robot, settings.dt, plan.cell.base_T_canvas, owners, plan, settings.speed_scale
    )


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
    v_lim, a_lim, tau_lim = settings.limits(robot)
    cap = _segment_cap(seg, knots, group, settings)
    grid = settings.grid.gridpoints(path, knots, (v_lim, a_lim), cap)  # retime_segment's grid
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
    return sample_profiles(
        profiles, robot, settings.dt, plan.cell.base_T_canvas, owners, plan, settings.speed_scale
    )


# -- continuous timing: one TOPP-RA problem per run of segments between true rests -------

#: Upper bound on ``||dp/dq||`` [m/rad] of the IRB120 TCP (reach plus brush): a joint-space
#: deviation ``e`` moves the TCP by at most ``TCP_LEVER e``; only waypoints past
#: ``blend_tolerance / TCP_LEVER`` are checked with forward kinematics.
TCP_LEVER = 0.8
#: Waypoint steps [rad] merged before continuous timing.
_MERGE_STEP = 1e-5
#: Shortest TCP step [m] (painted) or joint step [rad] (air) that is halved near a turn.
MIN_CHORD = 2.5e-4
MIN_AIR_CHORD = 2e-3
#: Heights [m] this far above the contact zone still count as in it (its top waypoint).
_ZONE_TOL = 1e-5
#: Speed bound [m/s] standing for "no TCP limit" (a finite x bound keeps the LPs finite).
_FREE = 1e3
#: Refinement rounds of the grid where limits fail between gridpoints.
_REFINE_ROUNDS = 6
#: Points per grid interval where the limits are checked after solving.
_CHECKS = 4
#: Relative excess between gridpoints taken as round-off, far below the validator's 1e-3.
_LIMIT_SLACK = 1e-4
#: Relative excess between gridpoints above which the retimer warns (the validator's default
#: ``limit_tolerance``, 1e-3, checked at every controller sample).
_WARN_EXCESS = 1e-3
#: Smallest grid interval [rad] the refinement still splits.
_MIN_STEP = 2e-6
#: An interior gridpoint whose path speed is below this fraction of its faster neighbour's
#: has stalled (:func:`_stalls`).
_STALL = 0.05
#: An extra gridpoint (a zone end) closer than this fraction of the path to the grid is
#: left out (:func:`_with_extra`).
_EXTRA_GAP = 1e-6


@dataclass(frozen=True)
class Piece:
    """Consecutive waypoints of the plan, maybe over several segments, timed rest to rest.

    ``owner[i]`` is the plan segment that waypoint interval ``i`` (from waypoint ``i`` to
    ``i + 1``) belongs to; ``q``, ``tcp``, ``press`` as in :class:`PathSegment`;
    ``spline`` is :func:`joint_path` of ``q`` once computed (kept for the retiming).
    """

    q: np.ndarray
    tcp: np.ndarray
    press: np.ndarray
    owner: np.ndarray
    spline: tuple[toppra.SplineInterpolator | None, np.ndarray, np.ndarray] | None = None


def _concat(plan: JointPlan) -> Piece:
    """The whole plan as one waypoint sequence (junction waypoints shared)."""
    q, tcp, press, owner = [], [], [], []
    for k, seg in enumerate(plan.segments):
        lo = 0 if k == 0 else 1
        q.append(seg.q[lo:])
        tcp.append(seg.tcp[lo:])
        press.append(seg.press[lo:])
        owner.append(np.full(len(seg.q) - 1, k))
    whole = Piece(np.concatenate(q), np.concatenate(tcp), np.concatenate(press),
                  np.concatenate(owner))  # fmt: skip
    # Near-duplicate waypoints (a leg of a few microradians) make a knot interval so short
    # that the spline's q'' spikes inside it: merge them (the chord error is below one
    # _MERGE_STEP per merged waypoint, micrometres at the TCP).
    tiny = np.flatnonzero(np.linalg.norm(np.diff(whole.q, axis=0), axis=1) < _MERGE_STEP)
    if len(tiny) == 0:
        return whole
    n = len(whole.q)
    drop = np.where(tiny + 1 < n - 1, tiny + 1, tiny)
    keep = np.ones(n, dtype=bool)
    keep[drop[drop > 0]] = False
    keep_iv = np.ones(n - 1, dtype=bool)
    keep_iv[tiny[drop > 0]] = False
    return Piece(whole.q[keep], whole.tcp[keep], whole.press[keep], whole.owner[keep_iv])


def _turns(x: np.ndarray) -> np.ndarray:
    """Turn angle [rad] of the polyline ``x`` at each waypoint (0 at the ends and where a
    neighbouring step is a duplicate)."""
    d = np.diff(x, axis=0)
    n = np.linalg.norm(d, axis=1)
    out = np.zeros(len(x))
    ok = (n[:-1] > _DUPLICATE_STEP) & (n[1:] > _DUPLICATE_STEP)
    u = d / np.maximum(n, 1e-300)[:, None]
    cos = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
    out[1:-1] = np.where(ok, np.arccos(cos), 0.0)
    return out


def _hard_cuts(whole: Piece, plan: JointPlan, settings: RetimeSettings) -> np.ndarray:
    """Waypoints where the arm must rest: the ends, true stroke corners (TCP turn above
    ``stop_angle`` on painted waypoints), joint-space reversals (turn above ``stop_angle``
    and 90 deg: a dip's bottom), and touch-down / lift-off (the waypoints where paint
    starts and ends) when ``touchdown == "rest"``; with "moving" those are left to the
    blend test, which rounds the landing within the tracking budget."""
    paint = np.array([plan.segments[k].kind == "paint" for k in whole.owner])
    landing = np.zeros(len(whole.q), dtype=bool)
    landing[np.flatnonzero(paint[1:] != paint[:-1]) + 1] = True
    cut = (_turns(whole.tcp) > settings.stop_angle) & whole.press & ~landing
    cut |= _turns(whole.q) > max(settings.stop_angle, math.radians(90.0))
    if settings.touchdown == "rest":
        cut |= landing
    cut[[0, -1]] = True
    return np.flatnonzero(cut)


def _split(whole: Piece, cuts: np.ndarray) -> list[Piece]:
    return [
        Piece(whole.q[a : b + 1], whole.tcp[a : b + 1], whole.press[a : b + 1], whole.owner[a:b])
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
        if b > a
    ]


_KINDS: dict[int, tuple[object, np.ndarray]] = {}


def _kinds(plan: JointPlan) -> np.ndarray:
    """The kind of each plan segment as an array (built once per segment list: the cutting
    looks them up for every piece it tries)."""
    key = id(plan.segments)
    hit = _KINDS.get(key)
    if hit is None or hit[0] is not plan.segments:
        hit = (plan.segments, np.array([s.kind for s in plan.segments]))
        _KINDS.clear()
        _KINDS[key] = hit
    return hit[1]


def _tcp_position(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    try:  # compiled forward kinematics of the 6R arm (equal to pinocchio's, a test)
        return rp.tcp_positions(rp.tables_for(robot), q)
    except ValueError:
        pass
    out = np.empty((len(q), 3))
    for i, qi in enumerate(q):
        pin.forwardKinematics(robot.model, robot.data, qi)
        out[i] = pin.updateFramePlacement(robot.model, robot.data, robot.tcp_id).translation
    return out


def _blend_cuts(
    piece: Piece, plan: JointPlan, robot: RobotModel, settings: RetimeSettings
) -> np.ndarray:
    """Interior waypoints of ``piece`` where its spline strays too far from linear
    interpolation (the geometry the planner checked): at an interval's midpoint, TCP
    distance ``> blend_tolerance`` on painted intervals, joint distance ``> air_tolerance``
    elsewhere. Each failing interval cuts at its end waypoint that turns most."""
    path, knots, group = piece.spline or joint_path(piece.q)
    if path is None or len(knots) < 3:
        return np.zeros(0, dtype=int)
    moving = np.linalg.norm(np.diff(piece.q, axis=0), axis=1) > _DUPLICATE_STEP
    keep = np.flatnonzero(np.concatenate(([True], moving)))
    qk = piece.q[keep]
    mid = 0.5 * (knots[:-1] + knots[1:])
    lin = 0.5 * (qk[:-1] + qk[1:])
    dev = np.linalg.norm(path(mid) - lin, axis=1)
    # Intervals on or near the paper (painted, or the vertical moves in the contact zone)
    # are held to the tracking budget in TCP space; free-air ones to a joint-space one.
    near = np.isin(_kinds(plan)[piece.owner[moving]], _STROKE_KINDS)
    painted = near | piece.press[keep][:-1] | piece.press[keep][1:]
    bad = ~painted & (dev > settings.air_tolerance)
    check = np.flatnonzero(painted & (TCP_LEVER * dev > 0.2 * settings.blend_tolerance))
    if len(check):
        tk = piece.tcp[keep]
        a, b = tk[check], tk[check + 1]
        ab = b - a
        worst = np.zeros(len(check))
        for f in (0.25, 0.5, 0.75):
            x = _tcp_position(robot, path(knots[check] + f * np.diff(knots)[check]))
            u = np.clip(((x - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-30), 0.0, 1.0)
            worst = np.maximum(worst, np.linalg.norm(a + u[:, None] * ab - x, axis=1))
        bad[check[worst > settings.blend_tolerance]] = True
    turn = _turns(qk)
    out = set()
    for i in np.flatnonzero(bad):
        j = i if turn[i] >= turn[i + 1] else i + 1
        if 0 < j < len(qk) - 1:
            out.add(int(keep[j]))
    return np.array(sorted(out), dtype=int)


def _blend_cuts_many(
    pieces: list[Piece], plan: JointPlan, robot: RobotModel, settings: RetimeSettings
) -> list[np.ndarray]:
    """:func:`_blend_cuts` of each piece (its ``spline`` set, a :class:`_Spline`), the
    array work over all pieces at once: the same operations on the same rows (row norms,
    elementwise arithmetic, the spline evaluated as scipy's ``PPoly`` does:
    :func:`planner.retime_pass.ppoly_eval`), so the same cuts (a test)."""
    out = [np.zeros(0, dtype=int) for _ in pieces]
    sel = []
    for i, p in enumerate(pieces):
        if p.spline is None or p.spline[0] is None or len(p.spline[1]) < 3:
            if p.spline is None:  # (not set up: the per-piece check makes its spline)
                out[i] = _blend_cuts(p, plan, robot, settings)
        elif _coefficients(p.spline[0]) is None:  # (no piecewise cubic: per piece)
            out[i] = _blend_cuts(p, plan, robot, settings)
        else:
            sel.append(i)
    if not sel:
        return out
    P = [pieces[i] for i in sel]
    sizes = np.array([len(p.q) for p in P])
    first = np.concatenate(([0], np.cumsum(sizes)))
    Q = np.concatenate([p.q for p in P])
    moving = np.linalg.norm(np.diff(Q, axis=0), axis=1) > _DUPLICATE_STEP
    keep = np.concatenate(([True], moving))
    keep[first[:-1]] = True
    rows = np.flatnonzero(keep)  # kept waypoints, piece by piece
    piece_of = np.repeat(np.arange(len(P)), sizes)[rows]
    n_k = np.bincount(piece_of, minlength=len(P))
    kstart = np.concatenate(([0], np.cumsum(n_k)))
    K = np.concatenate([p.spline[1] for p in P])  # type: ignore[index]
    coef = np.ascontiguousarray(
        np.concatenate([np.transpose(_coefficients(p.spline[0]), (1, 0, 2)) for p in P])  # type: ignore[arg-type,index]
    )
    knot_off = kstart.astype(np.int64)
    valid = np.ones(len(rows) - 1, dtype=bool)
    valid[kstart[1:-1] - 1] = False  # (from a piece's last kept waypoint to the next's first)
    iv = np.flatnonzero(valid)  # kept intervals
    pid = piece_of[iv].astype(np.int64)
    qk = Q[rows]
    mid = 0.5 * (K[iv] + K[iv + 1])
    lin = 0.5 * (qk[iv] + qk[iv + 1])
    dev = np.linalg.norm(rp.ppoly_eval(pid, mid, knot_off, K, coef) - lin, axis=1)
    # (per piece: the owners of its moving waypoint intervals, in order: its kept ones)
    owner = np.concatenate([p.owner for p in P])[(rows[1:] - 1 - piece_of[1:])[iv]]
    near = np.isin(_kinds(plan)[owner], _STROKE_KINDS)
    pk = np.concatenate([p.press for p in P])[rows]
    painted = near | pk[iv] | pk[iv + 1]
    bad = ~painted & (dev > settings.air_tolerance)
    check = np.flatnonzero(painted & (TCP_LEVER * dev > 0.2 * settings.blend_tolerance))
    if len(check):
        tk = np.concatenate([p.tcp for p in P])[rows]
        a, b = tk[iv][check], tk[iv + 1][check]
        ab = b - a
        k0 = K[iv][check]
        dk = (K[iv + 1] - K[iv])[check]
        worst = np.zeros(len(check))
        for f in (0.25, 0.5, 0.75):
            x = _tcp_position(robot, rp.ppoly_eval(pid[check], k0 + f * dk, knot_off, K, coef))
            u = np.clip(((x - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-30), 0.0, 1.0)
            worst = np.maximum(worst, np.linalg.norm(a + u[:, None] * ab - x, axis=1))
        bad[check[worst > settings.blend_tolerance]] = True
    turn = _turns(qk)  # of each piece's kept waypoints (0 at its ends:)
    turn[kstart[:-1]] = 0.0
    turn[kstart[1:] - 1] = 0.0
    g = iv[np.flatnonzero(bad)]  # failing intervals (from kept row g to g + 1)
    j = np.where(turn[g] >= turn[g + 1], g, g + 1)
    pj = piece_of[j]
    inner = (j > kstart[pj]) & (j < kstart[pj + 1] - 1)
    j, pj = j[inner], pj[inner]
    local = rows[j] - first[pj]
    split = np.split(local, np.searchsorted(pj, np.arange(1, len(P))))
    for k, cuts in zip(sel, split, strict=True):
        out[k] = np.unique(cuts).astype(int)
    return out


def _subdivide(piece: Piece, intervals: np.ndarray, base_T_canvas: np.ndarray) -> Piece:
    """``piece`` with a waypoint inserted in the middle of each of ``intervals`` (linear in
    joint space: the interpolation the planner's tracking tolerance is stated for); it is
    pressed when a neighbour is and its reference is at or below the canvas surface."""
    at = intervals + 1
    q = np.insert(piece.q, at, 0.5 * (piece.q[intervals] + piece.q[at]), axis=0)
    mid = 0.5 * (piece.tcp[intervals] + piece.tcp[at])
    tcp = np.insert(piece.tcp, at, mid, axis=0)
    low = (mid - base_T_canvas[:3, 3]) @ base_T_canvas[:3, 2] <= 1e-9
    press = np.insert(piece.press, at, (piece.press[intervals] | piece.press[at]) & low)
    owner = np.insert(piece.owner, at, piece.owner[intervals])
    return Piece(q, tcp, press, owner)


def plan_pieces(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings, screen: bool = True
) -> list[Piece]:
    """The plan cut into the pieces that are each one TOPP-RA problem, rest to rest, in order.

    Cut at :func:`_hard_cuts`. Where a spline through a waypoint would stray from the
    checked geometry (``_blend_cuts``), the two intervals beside it are halved first (the
    spline's overshoot at a turn shrinks with its knot spacing, while the turn's sharper
    curvature lowers the speed through it, ``v^2 k <= a_tcp``); a turn still too sharp
    once they are shorter than :data:`MIN_CHORD` (TCP) or :data:`MIN_AIR_CHORD` (joint
    space, in air) is cut, and the arm stops on it. ``screen``: first check all pieces at
    once (:func:`planner.retime_pass.screen_pieces`; the same result, faster).
    """
    whole = _concat(plan)
    base_T_canvas = plan.cell.base_T_canvas  # (a rotation from Euler angles on every call)

    def refine(pieces: list[Piece], depth: int) -> list[tuple[Piece | None, list[Piece]]]:
        """Per piece ``(piece, [])`` when it needs no cut (maybe subdivided), else
        ``(None, parts)``, the parts to refine at ``depth + 1``. All pieces step by step
        together (the blend check over all of them at once); each piece's steps depend
        on it alone."""
        out: list[tuple[Piece | None, list[Piece]] | None] = [None] * len(pieces)
        work = list(pieces)
        last_cuts: list[np.ndarray] = [np.zeros(0, dtype=int)] * len(pieces)
        active = list(range(len(pieces)))
        for _ in range(16):
            for i in active:
                work[i] = replace(work[i], spline=joint_path(work[i].q))
            found = (
                _blend_cuts_many([work[i] for i in active], plan, robot, settings)
                if depth < 8 else [np.zeros(0, dtype=int)] * len(active)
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
                # Halve the long intervals beside each turn (one side may already be
                # short: a touch-down's steps below the paper are, the stroke's are not).
                before, after = long[cuts - 1], long[cuts]
                if not (before | after).any():
                    ends = np.concatenate(([0], cuts, [len(piece.q) - 1]))
                    out[i] = (None, _split(piece, ends))
                    continue
                at = np.unique(np.concatenate((cuts[before] - 1, cuts[after])))
                work[i] = _subdivide(piece, at, base_T_canvas)
                again.append(i)
            active = again
            if not active:
                break
        for i in active:  # (16 subdivisions and still cut: the last cuts, as they were)
            ends = np.concatenate(([0], last_cuts[i], [len(work[i].q) - 1]))
            out[i] = (None, _split(work[i], ends))
        assert all(o is not None for o in out)
        return out  # type: ignore[return-value]

    def refine_all(parts: list[Piece], depth: int) -> list[list[Piece]]:
        """Per part, the pieces it ends as. Level by level: the parts of every piece cut
        at this depth are refined together at the next (each piece's refinement depends
        on it alone, so the pieces and their order are those of refining depth first)."""
        # Most pieces need no cut: one batched check of all of them, with a margin; only
        # those it cannot clear go through refine() (so the result is the same as without
        # it). The parts of all cut pieces are screened the same way, at once.
        splines = screen_pieces(parts, plan, robot, settings) if screen else [None] * len(parts)
        out: list[list[Piece]] = []
        children: list[Piece] = []
        spans: dict[int, tuple[int, int]] = {}  # part -> its children
        todo = [i for i, spline in enumerate(splines) if spline is None]
        refined = dict(zip(todo, refine([parts[i] for i in todo], depth), strict=True))
        for i, (piece, spline) in enumerate(zip(parts, splines, strict=True)):
            if spline is not None:
                out.append([replace(piece, spline=spline)])
                continue
            whole, sub = refined[i]
            out.append([] if whole is None else [whole])
            if whole is None:
                spans[i] = (len(children), len(children) + len(sub))
                children.extend(sub)
        if children:
            below = refine_all(children, depth + 1)
            for i, (a, b) in spans.items():
                out[i] = [p for c in below[a:b] for p in c]
        return out

    parts = refine_all(_split(whole, _hard_cuts(whole, plan, settings)), 0)
    return [p for part in parts for p in part]


class _Precomputed(tcon.LinearConstraint):
    """A canonical linear constraint with coefficients computed once for a fixed grid
    (shared kinematics of the TCP speed and acceleration limits)."""

    def __init__(self, params: tuple, interp: bool, identical: bool, label: str) -> None:
        super().__init__()
        self.params = params
        self.identical = identical
        self.dof = 6
        if interp:
            self.discretization_type = tcon.DiscretizationType.Interpolation
        self._format_string = f"    {label}\n"

    def compute_constraint_params(
        self, path: object, gridpoints: np.ndarray, *a: object, **k: object
    ) -> tuple:
        return self.params


def _tcp_kinematics(
    robot: RobotModel, q: np.ndarray, qs: np.ndarray, qss: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TCP position ``p``, ``p' = J q'`` and ``p'' = J q'' + Jdot q'`` (the frame's classical
    acceleration for velocity ``q'`` and acceleration ``q''``) at path points, base frame."""
    model, data, fid = robot.model, robot.data, robot.tcp_id
    n = len(q)
    p, ps, pss = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    frame = pin.LOCAL_WORLD_ALIGNED
    for i in range(n):
        pin.forwardKinematics(model, data, q[i], qs[i], qss[i])
        p[i] = pin.updateFramePlacement(model, data, fid).translation
        ps[i] = pin.getFrameVelocity(model, data, fid, frame).linear
        pss[i] = pin.getFrameClassicalAcceleration(model, data, fid, frame).linear
    return p, ps, pss


def _tcp_constraints(
    path: toppra.SplineInterpolator,
    grid: np.ndarray,
    knots: np.ndarray,
    owner: np.ndarray,
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    cache: _GridCache | None = None,
) -> list[object]:
    """TCP speed (x bound) and, on painted gridpoints, TCP acceleration constraints
    (kinematics from ``cache`` when given).

    Speed at gridpoint ``s``: :func:`_zone_speed` of the segments on either side (the
    lower), and where either side lands (:func:`_landing`) also
    ``|n . p'(s)| sd <= contact_speed`` (``n`` the canvas normal): both bound ``x = sd^2``
    from above, so the bound is the smaller. Acceleration, per base axis:
    ``|p'(s) sdd + p''(s) sd^2| <= a_tcp``.
    """
    at = (cache or _GridCache(path, robot)).at(grid)
    p, ps, pss = at["p"], at["ps"], at["pss"]
    kind = np.array([plan.segments[k].kind for k in owner])
    j = np.clip(np.searchsorted(knots, grid, side="right") - 1, 0, len(owner) - 1)
    before = np.clip(np.searchsorted(knots, grid, side="left") - 1, 0, len(owner) - 1)
    paint = (kind[j] == "paint") | (kind[before] == "paint")
    sides = tuple((kind[k], _heights(plan, p, owner[k])) for k in (j, before))
    v = np.minimum(*(_zone_speed(k, h, settings) for k, h in sides))
    rate2 = np.maximum(np.einsum("ij,ij->i", ps, ps), 1e-300)
    # The landing: speed along the canvas normal <= contact_speed, |n . p'| sd <= v_c.
    x_max = _landing_xmax(v**2 / rate2, ps, sides, plan, settings)
    xbound = np.column_stack([np.zeros(len(grid)), x_max])
    speed = _Precomputed((None, None, None, None, None, None, xbound), False, False, "TCP speed")
    a = np.where(paint[:, None], ps, 0.0)
    b = np.where(paint[:, None], pss, 0.0)
    F = np.vstack([np.eye(3), -np.eye(3)])
    g = np.full(6, settings.tcp_acceleration)
    params = canlinear_colloc_to_interpolate(
        a, b, np.zeros_like(a), F, g, None, None, grid, identical=True
    )
    accel = _Precomputed(params, True, True, "TCP acceleration")
    return [speed, accel] if paint.any() else [speed]


class _GridCache:
    """Kinematics and inverse dynamics of one path at gridpoints, each computed once.

    The refinement rounds of :func:`_solve` only add gridpoints, so a round computes the
    new ones only. Per gridpoint ``s``: ``q``, ``qs = q'``, ``qss = q''``; the TCP's
    ``p``, ``ps = p'``, ``pss = p''`` (:func:`_tcp_kinematics`); and the torque
    constraint's ``tau = a sdd + b sd^2 + c`` with ``c = g(q) = RNEA(q, 0, 0)``,
    ``a = M q' = RNEA(q, 0, q') - c``, ``b = M q'' + C(q, q') q' = RNEA(q, q', q'') - c``
    (toppra's ``JointTorqueConstraint`` computes the same, per problem).
    """

    def __init__(self, path: toppra.SplineInterpolator, robot: RobotModel) -> None:
        self.path = path
        self.robot = robot
        self.s = np.zeros(0)
        self.data: dict[str, np.ndarray] = {}

    def _compute(self, s: np.ndarray) -> dict[str, np.ndarray]:
        q, qs, qss = self.path(s), self.path(s, 1), self.path(s, 2)
        p, ps, pss = _tcp_kinematics(self.robot, q, qs, qss)
        model, data = self.robot.model, self.robot.data
        zero = np.zeros(6)
        a, b, c = np.empty((len(s), 6)), np.empty((len(s), 6)), np.empty((len(s), 6))
        for i in range(len(s)):
            c[i] = pin.rnea(model, data, q[i], zero, zero)
            a[i] = pin.rnea(model, data, q[i], zero, qs[i])
            b[i] = pin.rnea(model, data, q[i], qs[i], qss[i])
        return {"p": p, "ps": ps, "pss": pss, "a": a - c, "b": b - c, "c": c}

    def at(self, grid: np.ndarray) -> dict[str, np.ndarray]:
        """The quantities at ``grid`` (computing those not seen before)."""
        new = np.setdiff1d(grid, self.s)
        if len(new):
            fresh = self._compute(new)
            s = np.concatenate((self.s, new))
            order = np.argsort(s, kind="stable")
            self.s = s[order]
            self.data = {
                k: np.concatenate((self.data[k], v))[order] if self.data else v[order]
                for k, v in fresh.items()
            }
        idx = np.searchsorted(self.s, grid)
        return {k: v[idx] for k, v in self.data.items()}


def _torque_constraint(cache: _GridCache, grid: np.ndarray, tau_lim: np.ndarray) -> _Precomputed:
    """``|a sdd + b sd^2 + c| <= tau_max`` from the cached dynamics, interpolation
    discretisation (as ``segment_constraints``' toppra constraint)."""
    at = cache.at(grid)
    F = np.vstack([np.eye(6), -np.eye(6)])
    g = np.concatenate((tau_lim, tau_lim))
    params = canlinear_colloc_to_interpolate(
        at["a"], at["b"], at["c"], F, g, None, None, grid, identical=True
    )
    return _Precomputed(params, True, True, "torque limit")


def _zone_speed(kind: np.ndarray, height: np.ndarray, settings: RetimeSettings) -> np.ndarray:
    """TCP speed limit [m/s] by segment kind and tip height above the canvas [m]
    (continuous timing): ``tcp_speed`` on paint; ``contact_speed`` on a dip in the paint
    and in the ``contact_zone`` above its surface (heights from :func:`_heights`);
    ``press_speed`` with the tip below the paper (pressing into or releasing the
    bristles) and anywhere else in the ``contact_zone`` above it; free elsewhere. The
    landing's own limit is on the speed along the canvas normal (:func:`_landing`)."""
    # The zones' ends (the paper, the zone's top) are gridpoints (_level_crossings) and
    # belong to the slower side to within 10 um: otherwise the grid interval across an
    # end would be limited at one end only, and the speed between would exceed it.
    zone = height < settings.contact_zone + _ZONE_TOL
    v = np.where(zone, settings.press_speed, _FREE)
    v = np.where(kind == "dip", np.where(zone, settings.contact_speed, _FREE), v)
    return np.where(kind == "paint", settings.tcp_speed, v)


def _landing(
    kind: np.ndarray, height: np.ndarray, rise: np.ndarray, settings: RetimeSettings
) -> np.ndarray:
    """Where the landing rule holds: off paint and dips, in the ``contact_zone`` above the
    paper, moving toward it (``rise``: the motion along the canvas normal, < 0). There the
    speed along the normal is at most ``contact_speed``: the bristles meet the paper
    along it, while the TCP limit of the zone (``press_speed``) leaves a hop free to lean
    along the canvas as it sinks. On a vertical touch-down both are the old TCP rule."""
    zone = (height >= -_ZONE_TOL) & (height < settings.contact_zone + _ZONE_TOL)
    return zone & (rise < 0.0) & (kind != "paint") & (kind != "dip")


def _landing_cap(
    cap: np.ndarray,
    tk: np.ndarray,
    knots: np.ndarray,
    kind: np.ndarray,
    h0: np.ndarray,
    h1: np.ndarray,
    normal: np.ndarray,
    settings: RetimeSettings,
) -> np.ndarray:
    """The grid's speed cap per knot interval (``cap``) with the landing's normal speed
    limit (:func:`_landing`): ``sd <= contact_speed / |n . dp / ds|`` from the TCP chord
    ``tk`` along the canvas normal ``n`` (``normal``, base frame), where either end of the
    interval lands."""
    rise = np.diff(tk, axis=0) @ normal
    land = _landing(kind, h0, rise, settings) | _landing(kind, h1, rise, settings)
    rate_n = np.abs(rise) / np.maximum(np.diff(knots), 1e-300)
    return np.where(land, np.minimum(cap, settings.contact_speed / np.maximum(rate_n, 1e-12)), cap)


def _landing_xmax(
    x_max: np.ndarray,
    ps: np.ndarray,
    sides: tuple[tuple[np.ndarray, np.ndarray], ...],
    plan: JointPlan,
    settings: RetimeSettings,
) -> np.ndarray:
    """``x_max = sd_max^2`` at gridpoints with the landing's normal speed limit:
    ``x <= contact_speed^2 / (n . p'(s))^2`` where the segment on either side
    (``sides``: (kinds, tip heights) of each) lands (:func:`_landing`)."""
    rise = ps @ plan.cell.base_T_canvas[:3, 2]
    land = np.zeros(len(ps), dtype=bool)
    for kind, height in sides:
        land |= _landing(kind, height, rise, settings)
    bound = settings.contact_speed**2 / np.maximum(rise**2, 1e-300)
    return np.where(land, np.minimum(x_max, bound), x_max)


def _time_at(prof: SegmentProfile, s: np.ndarray) -> np.ndarray:
    """Times [s] at which the profile reaches path positions ``s`` (inverse of ``s(t)``)."""
    if prof.path is None:
        return np.zeros(len(s))
    i = np.clip(np.searchsorted(prof.grid, s, side="right") - 1, 0, len(prof.sdd) - 1)
    ds = np.maximum(s - prof.grid[i], 0.0)
    sd = prof.sd[i]
    root = np.sqrt(np.maximum(sd**2 + 2.0 * prof.sdd[i] * ds, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(sd + root > 0, 2.0 * ds / (sd + root), 0.0)
    return np.minimum(prof.ts[i] + tau, prof.ts[i + 1])


def _overshoot(prof: SegmentProfile, v_lim: np.ndarray, a_lim: np.ndarray) -> np.ndarray:
    """Per grid interval, the largest ratio of a joint velocity or acceleration to its limit
    between gridpoints.

    Velocity: at :data:`_CHECKS` interior instants of the interval. Acceleration: exactly,
    wherever no spline knot lies inside the interval: there ``q'`` is quadratic and
    ``q''`` linear in ``s``, and ``x = sd^2`` is linear (constant ``sdd = u``), so
    ``qdd_j(s) = q_j'(s) u + q_j''(s) x(s)`` is a quadratic whose extremum is at an end or
    at its vertex (the quadratic through the ends and the midpoint). On a coarse grid the
    peak may fall between the sampled instants.
    """
    dt = np.diff(prof.ts)
    f = (np.arange(_CHECKS) + 0.5) / _CHECKS
    t = (prof.ts[:-1, None] + f[None, :] * dt[:, None]).ravel()
    _, _, qd, qdd = prof.evaluate(t)
    ratio = np.maximum(np.abs(qd) / v_lim, np.abs(qdd) / a_lim).max(axis=1)
    sampled = ratio.reshape(-1, _CHECKS).max(axis=1)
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


def _stalls(sd: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Per grid interval of the profiles concatenated in ``sd`` (profile ``k`` at
    ``off[k] : off[k + 1]``), whether an end of it is an interior gridpoint where the path
    speed collapsed: ``sd_i < _STALL max(sd_{i-1}, sd_{i+1})``.

    A piece rests only at its ends, and no constraint forces ``sd = 0`` inside it (every
    speed bound is positive), so such a point is an artefact of the grid: TOPP-RA's greedy
    forward pass is optimal only where the top of the one-step reachable set,
    ``x + 2 ds U(x)``, grows with ``x``; a row ``a u + b x <= c`` with ``2 ds b / a > 1`` (the
    TCP acceleration where ``p''`` is large beside a small ``p'``) breaks that, so running
    at the top of one controllable set forces a stop at the next gridpoint. Refining the
    grid there (``ds < a / (2 b)``) restores it. The last entry of each profile (no
    interval) is False.
    """
    n = len(sd)
    out = np.zeros(n, dtype=bool)
    if n < 3:
        return out
    inner = np.ones(n, dtype=bool)
    inner[off[:-1]] = False
    inner[off[1:] - 1] = False
    i = np.flatnonzero(inner)
    stalled = i[sd[i] < _STALL * np.maximum(sd[i - 1], sd[i + 1])]
    out[stalled - 1] = True
    out[stalled] = True
    return out


def _piece_parts(
    piece: Piece, plan: JointPlan
) -> tuple[
    PathSegment,
    toppra.SplineInterpolator | None,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    SegmentProfile | None,
]:
    """What both solvers set a piece up from: ``(seg, path, knots, press, owner, tcp,
    static)``: the piece as one segment, its spline and knots (duplicate waypoints
    dropped), the press depth at the knots, the owning segment of each knot interval, the
    TCP at the knots, and for a piece that does not move (``path`` None) its static
    profile."""
    path, knots, _ = piece.spline or joint_path(piece.q)
    moving = np.linalg.norm(np.diff(piece.q, axis=0), axis=1) > _DUPLICATE_STEP
    first = int(piece.owner[0])
    seg0 = plan.segments[first]
    seg = PathSegment(seg0.kind, seg0.stroke, piece.q, piece.tcp, piece.press)
    keep = np.concatenate(([True], moving))
    press = _press_at_knots(seg, np.cumsum(keep) - 1, len(knots))
    static = None
    if path is None:
        static = replace(_static_profile(seg, knots, press), owner=np.full(0, first))
    return seg, path, knots, press, piece.owner[moving], piece.tcp[keep], static


def _all_piece_parts(pieces: list[Piece], plan: JointPlan) -> list[tuple]:
    """:func:`_piece_parts` of every piece, the array work over all pieces at once (the
    same values: row norms, comparisons and ORs are per row)."""
    if not pieces or any(p.spline is None for p in pieces):
        return [_piece_parts(p, plan) for p in pieces]
    sizes = np.array([len(p.q) for p in pieces])
    first = np.concatenate(([0], np.cumsum(sizes)))
    Q = np.concatenate([p.q for p in pieces])
    keep = np.concatenate(([True], np.linalg.norm(np.diff(Q, axis=0), axis=1) > _DUPLICATE_STEP))
    keep[first[:-1]] = True  # (a piece's first waypoint; the steps across pieces unused)
    group = np.cumsum(keep) - 1  # knot of each waypoint, numbered over all pieces
    press = np.zeros(int(group[-1]) + 1, dtype=bool)
    np.logical_or.at(press, group, np.concatenate([p.press for p in pieces]))
    kfirst = group[first[:-1]]
    out = []
    for j, piece in enumerate(pieces):
        path, knots, _ = piece.spline  # type: ignore[misc]
        a, b = int(first[j]), int(first[j + 1])
        kp = keep[a:b]
        moving = kp[1:]
        owner0 = int(piece.owner[0])
        seg0 = plan.segments[owner0]
        seg = PathSegment(seg0.kind, seg0.stroke, piece.q, piece.tcp, piece.press)
        pk = press[int(kfirst[j]) : int(kfirst[j]) + len(knots)]
        static = None
        if path is None:
            static = replace(_static_profile(seg, knots, pk), owner=np.full(0, owner0))
        out.append((seg, path, knots, pk, piece.owner[moving], piece.tcp[kp], static))
    return out


def retime_piece(
    piece: Piece,
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    common: list[object],
    index: int = 0,
) -> SegmentProfile:
    """One rest-to-rest TOPP-RA problem over ``piece`` (several segments, one spline).

    The joint limits (``common``, from :func:`segment_constraints`) and the TCP limits of
    :func:`_tcp_constraints` hold at the gridpoints; where the profile exceeds a joint
    velocity or acceleration limit between them, those grid intervals and their neighbours
    are quartered and the problem solved again (the discretisation error falls with the
    square of the step, 16 times a round).
    """
    seg, path, knots, press, owner, tk, static = _piece_parts(piece, plan)
    if path is None:
        assert static is not None  # set exactly when the piece does not move
        return static
    kind = np.array([plan.segments[k].kind for k in owner])
    h0, h1 = _heights(plan, tk[:-1], owner), _heights(plan, tk[1:], owner)
    v = np.minimum(_zone_speed(kind, h0, settings), _zone_speed(kind, h1, settings))
    normal = plan.cell.base_T_canvas[:3, 2]
    cap = _landing_cap(_sd_cap(tk, knots, v), tk, knots, kind, h0, h1, normal, settings)
    levels = _level_crossings(knots, h0, h1, (0.0, settings.contact_zone))
    cache = _GridCache(path, robot)
    _, _, tau_lim = settings.limits(robot)

    def constraints(grid: np.ndarray) -> list[object]:
        return [
            *common[:2],  # joint velocity and acceleration (cheap: the spline's q', q'')
            _torque_constraint(cache, grid, tau_lim),
            *_tcp_constraints(path, grid, knots, owner, plan, robot, settings, cache),
        ]

    return _solve(
        constraints,
        seg, path, knots, press, robot, settings, index, owner, cap, levels,
    )  # fmt: skip


def _level_crossings(
    knots: np.ndarray, h0: np.ndarray, h1: np.ndarray, levels: tuple[float, ...]
) -> np.ndarray:
    """Path positions ``s`` where the tip height crosses one of ``levels`` [m], from the
    heights ``h0``, ``h1`` at the two ends of each knot interval (linear in ``s`` in
    between: the planner's vertical moves are straight)."""
    out = []
    for level in levels:
        d0, d1 = h0 - level, h1 - level
        i = np.flatnonzero(d0 * d1 < 0.0)
        f = d0[i] / (d0[i] - d1[i])
        out.append(knots[i] + f * (knots[i + 1] - knots[i]))
    return np.concatenate(out)


def _heights(plan: JointPlan, p: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """Tip height [m] of TCP points ``p`` (base frame) belonging to plan segments ``owner``:
    above the canvas, or, on a dip, above the pot's paint surface (``dip_depth`` above the
    dip's lowest end; the planner dips along base z)."""
    T = plan.cell.base_T_canvas
    h = (p - T[:3, 3]) @ T[:3, 2]
    ps = plan.settings  # a dict in plans pickled by older trees (benchmark caches)
    default = PlanSettings().dip_depth
    depth = float(ps.get("dip_depth", default) if isinstance(ps, dict) else ps.dip_depth)
    low = _dip_lows(plan)[owner]  # per segment: a dip's lowest end, NaN elsewhere
    dip = ~np.isnan(low)
    h[dip] = p[dip, 2] - low[dip] - depth
    return h


_DIP_LOWS: dict[int, tuple[object, np.ndarray]] = {}


def _dip_lows(plan: JointPlan) -> np.ndarray:
    """Per plan segment, the base z [m] of a dip's lower end, NaN for other kinds (built
    once per segment list: the continuous timing asks for every gridpoint)."""
    key = id(plan.segments)
    hit = _DIP_LOWS.get(key)
    if hit is None or hit[0] is not plan.segments:
        lows = np.array(
            [min(float(g.tcp[0, 2]), float(g.tcp[-1, 2])) if g.kind == "dip" else np.nan
             for g in plan.segments]
        )  # fmt: skip
        hit = (plan.segments, lows)
        _DIP_LOWS.clear()
        _DIP_LOWS[key] = hit
    return hit[1]


def retime_continuous(plan: JointPlan, robot: RobotModel, settings: RetimeSettings) -> Trajectory:
    """Continuous timing: :func:`plan_pieces`, one TOPP-RA problem each, sampled."""
    common, _, _ = segment_constraints(robot, settings)
    pieces = plan_pieces(plan, robot, settings)
    settings = replace(settings, solver=solver_for(settings, len(pieces)))
    if settings.solver == "compiled":
        profiles = retime_pieces(pieces, plan, robot, settings)
    else:
        profiles = _map_pieces(pieces, plan, robot, settings, common)
    logger.debug(
        "retimed %d segments as %d pieces over %d gridpoints",
        len(plan.segments), len(profiles), sum(len(p.grid) for p in profiles),
    )  # fmt: skip
    check_durations(profiles, robot, settings)
    return sample_profiles(
        profiles, robot, settings.dt, plan.cell.base_T_canvas, plan=plan,
        speed_scale=settings.speed_scale,
    )  # fmt: skip


# -- the pieces over several processes ----------------------------------------------------

#: Fewest pieces for which the retiming uses a process pool (starting one costs ~0.1 s).
POOL_MIN_PIECES = 64
#: Chunks per worker (contiguous runs of pieces; more balance the load, fewer pickle less).
_CHUNKS_PER_WORKER = 8
#: What forked workers retime: (plan, robot, settings, constraints, pieces); set only while
#: a pool runs (fork start: the children inherit it, nothing of it is pickled).
_WORK: tuple[JointPlan, RobotModel, RetimeSettings, list[object], list[Piece]] | None = None


#: What a worker sends back per piece: (grid, sd, sdd, ts) of its profile, or None when the
#: piece does not move; the parent already holds the piece's spline and segment data.
_Timing = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None


def _retime_range(bounds: tuple[int, int]) -> list[_Timing]:
    assert _WORK is not None, "only in a worker forked by _map_pieces"
    plan, robot, settings, common, pieces = _WORK
    out: list[_Timing] = []
    for p in pieces[bounds[0] : bounds[1]]:
        prof = retime_piece(p, plan, robot, settings, common, int(p.owner[0]))
        out.append(None if prof.path is None else (prof.grid, prof.sd, prof.sdd, prof.ts))
    return out


def _with_timing(
    piece: Piece, plan: JointPlan, robot: RobotModel, settings: RetimeSettings, timing: _Timing
) -> SegmentProfile:
    """The profile :func:`retime_piece` returned in a worker, rebuilt from its timing."""
    path = piece.spline[0] if piece.spline is not None else None
    if timing is None or path is None:  # static pieces are cheap: redo them here
        return retime_piece(piece, plan, robot, settings, [], int(piece.owner[0]))
    _, knots, _ = piece.spline  # type: ignore[misc]
    moving = np.linalg.norm(np.diff(piece.q, axis=0), axis=1) > _DUPLICATE_STEP
    seg0 = plan.segments[int(piece.owner[0])]
    seg = PathSegment(seg0.kind, seg0.stroke, piece.q, piece.tcp, piece.press)
    press = _press_at_knots(seg, np.cumsum(np.concatenate(([True], moving))) - 1, len(knots))
    return SegmentProfile(seg, path, knots, press, *timing, piece.owner[moving])


def workers_for(settings: RetimeSettings, n_pieces: int) -> int:
    """Processes the continuous retiming uses: ``settings.workers`` (0: one per core this
    process may run on), 1 below :data:`POOL_MIN_PIECES` pieces, without fork, or when
    this process is itself a child process and ``workers`` is 0 (``paintplan batch`` runs
    plans in parallel already: a pool in each would oversubscribe the cores)."""
    if settings.workers == 0 and multiprocessing.parent_process() is not None:
        return 1
    n = settings.workers or len(os.sched_getaffinity(0))
    if n_pieces < POOL_MIN_PIECES or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n, n_pieces))


def _map_pieces(
    pieces: list[Piece],
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    common: list[object],
) -> list[SegmentProfile]:
    """:func:`retime_piece` of every piece, in order; over :func:`workers_for` processes
    (each piece is an independent TOPP-RA problem, so the result is the same)."""
    global _WORK
    workers = workers_for(settings, len(pieces))
    if workers == 1:
        return [retime_piece(p, plan, robot, settings, common, int(p.owner[0])) for p in pieces]
    cuts = np.linspace(0, len(pieces), workers * _CHUNKS_PER_WORKER + 1).astype(int)
    ranges = [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
    _WORK = (plan, robot, settings, common, pieces)
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            timings = [t for chunk in pool.map(_retime_range, ranges) for t in chunk]
        return [
            _with_timing(p, plan, robot, settings, t) for p, t in zip(pieces, timings, strict=True)
        ]
    finally:
        _WORK = None


# -- the compiled pass over all pieces (planner.retime_pass) ---------------------------


@dataclass
class _Item:
    """One moving piece: its segment view, spline, knots, press flags, interval owners,
    current grid, and the best profile so far ``(grid, sd, worst excess ratio)``."""

    index: int
    seg: PathSegment
    path: object
    knots: np.ndarray
    press: np.ndarray
    owner: np.ndarray
    grid: np.ndarray
    best: tuple[np.ndarray, np.ndarray, float] | None = None


def retime_pieces(
    pieces: list[Piece],
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    stats: dict[str, float] | None = None,
    reuse: bool = True,
) -> list[SegmentProfile]:
    """:func:`planner.retime.retime_piece` of every piece (same constraints, grid and
    refinement), all pieces of a refinement round solved in one compiled call.

    ``stats``, when given, receives ``problems`` (moving pieces), ``rounds``, ``solves``
    (problems solved over all rounds), ``solved_gridpoints`` and ``gridpoints`` (final).
    ``reuse``: a refined grid keeps the point data (spline, dynamics, speed bounds, all
    pointwise) of its old gridpoints and computes only its new ones (False: all again;
    the same numbers, a test).

    Raises:
        SegmentRetimingError: TOPP-RA found no parametrisation of a piece (the first one).
    """
    v_lim, a_lim, tau_lim = settings.limits(robot)
    tables = rp.tables_for(robot)
    kinds = np.array([s.kind for s in plan.segments])
    profiles: list[SegmentProfile | None] = [None] * len(pieces)
    items: list[_Item] = []
    prep = []
    for k, (seg, path, knots, press, owner, tk, static) in enumerate(
        _all_piece_parts(pieces, plan)
    ):
        if path is None:
            profiles[k] = static
            continue
        prep.append((k, seg, path, knots, press, owner, tk))
    if not prep:
        return profiles  # type: ignore[return-value]
    # Zone speeds as retime_piece sets them, the tip heights of all pieces in one call.
    own = np.concatenate([o for *_, o, _ in prep])
    h0 = _heights(plan, np.concatenate([tk[:-1] for *_, tk in prep]), own)
    h1 = _heights(plan, np.concatenate([tk[1:] for *_, tk in prep]), own)
    v_all = np.minimum(_zone_speed(kinds[own], h0, settings), _zone_speed(kinds[own], h1, settings))
    n_iv = np.array([len(o) for *_, o, _ in prep])  # knot intervals per piece
    piv = np.repeat(np.arange(len(prep)), n_iv)
    # All splines as one table: piece p's knots are knots[knot_off[p] : knot_off[p + 1]],
    # its cubic coefficients rows knot_off[p] - p onwards (one interval fewer than knots).
    knot_off = np.concatenate(([0], np.cumsum(n_iv + 1))).astype(np.int64)
    knots = np.concatenate([kn for _, _, _, kn, *_ in prep])
    coefs = [_coefficients(pa) for _, _, pa, *_ in prep]
    assert all(c is not None for c in coefs)  # (pieces' paths are _Spline: joint_path)
    coef = np.ascontiguousarray(np.concatenate([np.transpose(c, (1, 0, 2)) for c in coefs]))  # type: ignore[arg-type]
    # Per knot interval of every piece (the rows of coef), as retime_piece sets them:
    # the grid's speed cap (zone speeds, landing) and the zone ends crossed.
    lo = np.arange(len(piv)) + piv  # interval row -> its first knot
    tk = np.concatenate([t for *_, t in prep])  # (as knots: one row per knot)
    dk = knots[lo + 1] - knots[lo]
    normal = plan.cell.base_T_canvas[:3, 2]  # (a rotation from Euler angles on every call)
    chord = tk[lo + 1] - tk[lo]
    rate = np.linalg.norm(chord, axis=1) / np.maximum(dk, 1e-300)
    cap_all = v_all / np.maximum(rate, 1e-12)  # _sd_cap
    rise = chord @ normal  # _landing_cap
    k_all = kinds[own]
    land = _landing(k_all, h0, rise, settings) | _landing(k_all, h1, rise, settings)
    rate_n = np.abs(rise) / np.maximum(dk, 1e-300)
    cap_all = np.where(
        land, np.minimum(cap_all, settings.contact_speed / np.maximum(rate_n, 1e-12)), cap_all
    )
    lev_iv, lev_s = [], []  # _level_crossings
    for level in (0.0, settings.contact_zone):
        d0, d1 = h0 - level, h1 - level
        cross = np.flatnonzero(d0 * d1 < 0.0)
        f = d0[cross] / (d0[cross] - d1[cross])
        lev_iv.append(cross)
        lev_s.append(knots[lo[cross]] + f * (knots[lo[cross] + 1] - knots[lo[cross]]))
    # per piece, level by level, each in path order (as _level_crossings; lexsort is stable)
    lev_p = piv[np.concatenate(lev_iv)]
    by_level = np.lexsort((np.repeat(np.arange(len(lev_iv)), [len(c) for c in lev_iv]), lev_p))
    lev_s_all, lev_p = np.concatenate(lev_s)[by_level], lev_p[by_level]
    lev_cut = np.searchsorted(lev_p, np.arange(1, len(prep)))
    # path(knots, 1), path(knots, 2) of every piece from the table, as scipy's PPoly
    # evaluates its derivative polynomials (bitwise, a test checks): at a knot, the
    # interval to its right at s = 0; at a piece's end, its last interval at s = its length.
    pk = np.repeat(np.arange(len(prep)), n_iv + 1)
    end = np.zeros(len(knots), dtype=bool)
    end[knot_off[1:] - 1] = True
    row = np.arange(len(knots)) - pk - end
    c0, c1, c2 = coef[row, 0], coef[row, 1], coef[row, 2]
    qs_k, qss_k = c2.copy(), 2.0 * c1
    e = np.flatnonzero(end)
    h = (knots[e] - knots[e - 1])[:, None]
    qs_k[e] = (c2[e] + 2.0 * c1[e] * h) + 3.0 * c0[e] * (h * h)
    qss_k[e] = 2.0 * c1[e] + 6.0 * c0[e] * h
    cut = np.cumsum(n_iv)[:-1]
    caps = np.split(cap_all, cut)
    levels_p = np.split(lev_s_all, lev_cut)
    policy = settings.grid
    batched = policy.fixed is None and policy.interval is not None
    if batched:  # GridPolicy.gridpoints' density and spread of all pieces at once
        sd_knot = policy.knot_speed(qs_k, qss_k, (v_lim, a_lim))
        rho = policy.time_density(sd_knot[lo], sd_knot[lo + 1], cap_all)
        weight = np.maximum(rho, policy.per_waypoint / dk) * dk  # (as GridPolicy.spread)
        extra_off = np.concatenate(([0], lev_cut, [len(lev_s_all)])).astype(np.int64)
        grids, grid_off = rp.spread_grids(
            knots, knot_off, weight, policy.per_waypoint > 0, policy.min_intervals,
            policy.max_intervals, np.ascontiguousarray(lev_s_all), extra_off, _EXTRA_GAP,
        )  # fmt: skip
    for j, (k, seg, path, kn, press, owner, _) in enumerate(prep):
        if batched:
            grid = grids[grid_off[j] : grid_off[j + 1]]
        else:
            sl = slice(int(knot_off[j]), int(knot_off[j + 1]))
            derivs = (qs_k[sl], qss_k[sl])
            grid = _initial_grid(settings, path, kn, (v_lim, a_lim), caps[j], levels_p[j], derivs)
        items.append(_Item(k, seg, path, kn, press, owner, grid))
    owner_all = np.concatenate([it.owner for it in items])
    row0 = knot_off[:-1] - np.arange(len(items))

    def point_data(pid: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, ...]:
        """Everything TOPP-RA needs at gridpoints ``s`` of items ``pid``, pointwise (so a
        refined grid only computes its new points): ``q'``, ``q''``, the torque rows
        ``a, b, c``, the TCP rows (zero off paint) and ``x_max``."""
        q, qs, qss, right, left = rp.spline_eval(pid, s, knot_off, knots, coef)
        p, ps, pss, ta, tb, tc = rp.path_dynamics(tables, q, qs, qss)
        own_r, own_l = owner_all[row0[pid] + right], owner_all[row0[pid] + left]
        k_r, k_l = kinds[own_r], kinds[own_l]
        paint = (k_r == "paint") | (k_l == "paint")
        sides = ((k_r, _heights(plan, p, own_r)), (k_l, _heights(plan, p, own_l)))
        v = np.minimum(*(_zone_speed(k, h, settings) for k, h in sides))
        with np.errstate(divide="ignore"):
            x_vel = np.min((v_lim / np.abs(qs)) ** 2, axis=1)
        x_tcp = v**2 / np.maximum(np.einsum("ij,ij->i", ps, ps), 1e-300)
        xmax = np.minimum(_landing_xmax(x_tcp, ps, sides, plan, settings), x_vel)
        tcp_ps, tcp_pss = np.where(paint[:, None], ps, 0.0), np.where(paint[:, None], pss, 0.0)
        return qs, qss, ta, tb, tc, tcp_ps, tcp_pss, xmax

    # The gridpoints of the active items, concatenated in item order (item active[j] at
    # off[j] : off[j + 1]), and their point data.
    active = np.arange(len(items))
    lens = np.array([len(it.grid) for it in items])
    s = np.concatenate([it.grid for it in items])
    pid = np.repeat(active, lens).astype(np.int64)
    data = point_data(pid, s)
    best_w = np.full(len(items), np.nan)  # worst excess ratio of each item's best profile
    has_best = np.zeros(len(items), dtype=bool)
    counts = {"problems": len(items), "rounds": 0, "solves": 0, "solved_gridpoints": 0}
    for rnd in range(_REFINE_ROUNDS + 1):
        counts["rounds"] += 1
        counts["solves"] += len(active)
        counts["solved_gridpoints"] += int(lens.sum())
        off = np.concatenate(([0], np.cumsum(lens))).astype(np.int64)
        qs, qss, ta, tb, tc, tcp_ps, tcp_pss, xmax = data
        x, status = rp.topp_batch(
            off, s, qs, qss, (ta, tb, tc), (tcp_ps, tcp_pss), xmax, a_lim, tau_lim,
            settings.tcp_acceleration,
        )  # fmt: skip
        failed = np.flatnonzero(status >= 0)
        if len(failed):
            f0 = int(failed[0])
            it = items[int(active[f0])]
            raise SegmentRetimingError(
                int(it.owner[0]), it.seg.kind,
                f"TOPP-RA found no feasible parametrisation (stage {status[f0]} of "
                f"{lens[f0] - 1}) over {lens[f0]} gridpoints, path length {it.knots[-1]:.4g} rad",
            )  # fmt: skip
        ratio = rp.overshoot_batch(off, pid, s, x, knot_off, knots, coef, v_lim, a_lim)
        sd_all = np.sqrt(np.maximum(x, 0.0))
        sd_all[off[:-1]] = 0.0  # rest to rest
        sd_all[off[1:] - 1] = 0.0
        worst_all = np.maximum.reduceat(ratio, off[:-1])  # (a piece's last entry is 0)
        stall = _stalls(sd_all, off)
        # A stalled profile is the worst of all; its intervals at the stall are refined.
        score = np.where(np.add.reduceat(stall, off[:-1]) > 0, np.inf, worst_all)
        better = ~has_best[active] | (score < best_w[active])
        for j in np.flatnonzero(better).tolist():
            items[int(active[j])].best = (s[off[j] : off[j + 1]], sd_all[off[j] : off[j + 1]],
                                          float(worst_all[j]))  # fmt: skip
        has_best[active[better]] = True
        best_w[active[better]] = score[better]
        if rnd == _REFINE_ROUNDS:
            break
        refined = _refined_grids(s, pid, off, np.where(stall, np.inf, ratio))
        if refined is None:
            break
        s, pid, src = refined
        if reuse:
            new = src < 0
            data = tuple(
                _gather(a, src, new, b)
                for a, b in zip(data, point_data(pid[new], s[new]), strict=True)
            )
        else:
            data = point_data(pid, s)
        active = np.unique(pid)
        lens = np.bincount(np.searchsorted(active, pid), minlength=len(active))
    if stats is not None:
        stats.update({k: float(v) for k, v in counts.items()})
        stats["gridpoints"] = float(sum(len(it.best[0]) for it in items if it.best is not None))
    # Every item's best profile at once: constant path acceleration per interval, exactly
    # consistent with sd, and the times (as _times, one running sum per item).
    bests = [it.best for it in items if it.best is not None]
    assert len(bests) == len(items)
    grid = np.concatenate([b[0] for b in bests])
    sd = np.concatenate([b[1] for b in bests])
    goff = np.concatenate(([0], np.cumsum([len(b[0]) for b in bests]))).astype(np.int64)
    ds = np.diff(grid)
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)  # (entries across two items: unused)
    denom = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        dts = np.where(denom > 0, 2.0 * ds / denom, np.inf)
    ts = rp.segment_cumsum(dts, goff)
    for j, it in enumerate(items):
        a, b = int(goff[j]), int(goff[j + 1])
        if not np.isfinite(ts[b - 1]):
            raise SegmentRetimingError(
                int(it.owner[0]), it.seg.kind, "path velocity vanishes inside the segment"
            )
        _report_excess(int(it.owner[0]), bests[j][2])
        profiles[it.index] = SegmentProfile(
            it.seg, it.path, it.knots, it.press, bests[j][0], bests[j][1], sdd[a : b - 1],
            ts[a:b], it.owner,
        )  # fmt: skip
    return profiles  # type: ignore[return-value]


def _gather(old: np.ndarray, src: np.ndarray, new: np.ndarray, fresh: np.ndarray) -> np.ndarray:
    """Rows ``old[src]``, with ``fresh`` (in order) where ``new`` (``src < 0``)."""
    f = np.ascontiguousarray
    if old.ndim == 1:
        return rp.gather_rows(f(old[:, None]), src, f(fresh[:, None]))[:, 0]
    return rp.gather_rows(f(old), src, f(fresh))


def _refined_grids(
    s: np.ndarray, pid: np.ndarray, off: np.ndarray, ratio: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The next refinement round's grids of the items whose profiles exceed a limit.

    ``s``: the gridpoints of all items of this round, item ``pid[g]``, item ``j``'s at
    ``off[j] : off[j + 1]``; ``ratio``: :func:`planner.retime_pass.overshoot_batch`'s
    excess per grid interval. Every interval with ``ratio > 1 + _LIMIT_SLACK`` and its
    neighbours (within the item), when longer than ``_MIN_STEP``, gets gridpoints at its
    quarters; an item's new grid is ``np.union1d`` of its grid and those. Returns
    ``(s, pid, src)`` over the refined items only (same order), ``src`` the index in this
    round's arrays of an old gridpoint, -1 for a new one; None when nothing is refined.
    """
    lens = np.diff(off)
    bad = np.flatnonzero(ratio > 1.0 + _LIMIT_SLACK)
    j = np.searchsorted(off, bad, side="right") - 1
    local = np.clip(bad[:, None] - off[j, None] + np.array([-1, 0, 1]), 0, lens[j, None] - 2)
    bad = np.unique((local + off[j, None]).ravel())
    bad = bad[s[bad + 1] - s[bad] > _MIN_STEP]  # (bad + 1: the same item's next gridpoint)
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


def screen_pieces(
    pieces: list[Piece], plan: JointPlan, robot: RobotModel, settings: RetimeSettings
) -> list[tuple[object, np.ndarray, np.ndarray] | None]:
    """Per piece, ``planner.retime.joint_path`` of its waypoints when the blend check
    (``planner.retime._blend_cuts``) certainly finds nothing to cut in it, else None.

    All pieces at once: their not-a-knot systems as one block-diagonal tridiagonal solve
    (zero couplings: LAPACK's elimination never pivots across a block, so each block's
    slopes are those of its own solve, bitwise on all but 3 of paint_2000's 6,340 pieces
    and within 1e-12 relative on those), the spline's deviation from the chords at
    every interval midpoint, and the TCP distance at quarter points (compiled FK) where
    ``_blend_cuts`` checks it. A piece is cleared only with a margin of
    :data:`_SCREEN_MARGIN` below every tolerance (the evaluation order differs from
    scipy's by round-off); the others go through the exact per-piece check.
    """
    out: list[tuple[object, np.ndarray, np.ndarray] | None] = [None] * len(pieces)
    tol = 1.0 - _SCREEN_MARGIN
    # All pieces' waypoints as one array (row r of piece p at first[p] + r), the kept ones
    # as joint_path keeps them: a piece's first, then each after a step > _DUPLICATE_STEP.
    sizes = np.array([len(p.q) for p in pieces])
    first = np.concatenate(([0], np.cumsum(sizes)))
    Q = np.concatenate([p.q for p in pieces])
    steps = np.linalg.norm(np.diff(Q, axis=0), axis=1)  # (row norms: as per piece)
    keep = np.concatenate(([True], steps > _DUPLICATE_STEP))
    keep[first[:-1]] = True
    pc = np.repeat(np.arange(len(pieces)), sizes)
    n_keep = np.bincount(pc[keep], minlength=len(pieces))
    big = np.flatnonzero(n_keep >= 4)  # (short pieces: the exact per-piece path, cheap)
    if not len(big):
        return out
    rows = np.flatnonzero(keep & (n_keep >= 4)[pc])  # kept rows of the big pieces
    n_k = n_keep[big]
    start = np.concatenate(([0], np.cumsum(n_k)[:-1]))
    later = np.ones(len(rows), dtype=bool)  # (not a piece's first)
    later[start] = False
    # knots: per piece 0, then the running sum of its kept steps (one cumsum each, as
    # joint_path: a cumsum over all pieces would round differently)
    x = np.zeros(len(rows))
    for a, b in zip(start.tolist(), (start + n_k).tolist(), strict=True):
        x[a + 1 : b] = np.cumsum(steps[rows[a + 1 : b] - 1])
    qlin = Q[rows]
    y = qlin.copy()
    y[start + n_k - 1] = Q[first[big + 1] - 1]  # (a piece ends exactly on its last row)
    gcum = np.cumsum(keep)  # group of row r in piece p: gcum[r] - gcum[first[p]]
    from scipy.linalg.lapack import dgtsv

    start = np.concatenate(([0], np.cumsum(n_k)[:-1]))
    end = start + n_k - 1
    h = np.diff(x)
    m = np.diff(y, axis=0) / np.where(h == 0.0, 1.0, h)[:, None]
    diag = np.empty(len(x))
    lower = np.zeros(len(x) - 1)
    upper = np.zeros(len(x) - 1)
    b = np.empty_like(y)
    inner = np.ones(len(x), dtype=bool)
    inner[start] = inner[end] = False
    i = np.flatnonzero(inner)
    diag[i] = 2.0 * (h[i - 1] + h[i])
    upper[i] = h[i - 1]
    lower[i - 1] = h[i]
    b[i] = 3.0 * (h[i, None] * m[i - 1] + h[i - 1, None] * m[i])
    d = x[start + 2] - x[start]
    h0, h1 = h[start], h[start + 1]
    diag[start], upper[start] = h1, d
    b[start] = (
        (h0 + 2.0 * d)[:, None] * h1[:, None] * m[start] + (h0**2)[:, None] * m[start + 1]
    ) / d[:, None]
    d = x[end] - x[end - 2]
    hl, hp = h[end - 1], h[end - 2]
    diag[end], lower[end - 1] = hp, d
    b[end] = (
        (hl**2)[:, None] * m[end - 2] + (2.0 * d + hl)[:, None] * hp[:, None] * m[end - 1]
    ) / d[:, None]
    *_, slopes, info = dgtsv(lower, diag, upper, b, 1, 1, 1, 1)
    if info != 0:
        return out  # (a singular block: leave every piece to the exact path)
    valid = np.ones(len(x) - 1, dtype=bool)
    valid[end[:-1]] = False  # the intervals between two pieces
    iv = np.flatnonzero(valid)
    hv = h[iv][:, None]
    t = (slopes[iv] + slopes[iv + 1] - 2.0 * m[iv]) / hv
    coef = np.stack([t / hv, (m[iv] - slopes[iv]) / hv - t, slopes[iv], y[iv]])
    # deviation of the spline from the chord at each interval midpoint (Horner)
    dm = 0.5 * h[iv][:, None]
    mid = ((coef[0] * dm + coef[1]) * dm + coef[2]) * dm + coef[3]
    # (qlin: as _blend_cuts, the kept waypoints)
    dev = np.linalg.norm(mid - 0.5 * (qlin[iv] + qlin[iv + 1]), axis=1)
    kinds = _kinds(plan)
    r_in = rows[later]  # (owner is per waypoint interval: piece p's start at first[p] - p)
    own = np.concatenate([p.owner for p in pieces])[r_in - pc[r_in] - 1]
    press = np.concatenate([p.press for p in pieces])[rows]
    tcp = np.concatenate([p.tcp for p in pieces])[rows]
    pv = press[:-1] | press[1:]
    pv = pv[iv]
    painted = np.isin(kinds[own], _STROKE_KINDS) | pv
    bad = ~painted & (dev > tol * settings.air_tolerance)
    check = np.flatnonzero(painted & (TCP_LEVER * dev > 0.2 * tol * settings.blend_tolerance))
    if len(check):
        a, bq = tcp[iv][check], tcp[iv + 1][check]
        ab = bq - a
        worst = np.zeros(len(check))
        tables = rp.tables_for(robot)
        for f in (0.25, 0.5, 0.75):
            df = (f * h[iv][check])[:, None]
            c = coef[:, check]
            qf = ((c[0] * df + c[1]) * df + c[2]) * df + c[3]
            p = rp.tcp_positions(tables, qf)
            u = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-30), 0.0, 1.0)
            worst = np.maximum(worst, np.linalg.norm(a + u[:, None] * ab - p, axis=1))
        bad[check[worst > tol * settings.blend_tolerance]] = True
    # per piece: any bad interval (its intervals are iv rows start_j - j .. end_j - j - 1)
    first_row = start - np.arange(len(big))
    n_bad = np.add.reduceat(bad.astype(np.int64), first_row)
    for j, k in enumerate(big.tolist()):
        if n_bad[j] == 0:
            iv_rows = slice(int(first_row[j]), int(first_row[j] + n_k[j] - 1))
            kn = slice(int(start[j]), int(start[j] + n_k[j]))
            group = gcum[first[k] : first[k + 1]] - gcum[first[k]]
            spline = _Spline(x[kn].copy(), y[kn].copy(), np.ascontiguousarray(coef[:, iv_rows]))
            out[k] = (spline, spline.ss_waypoints, group)
    return out


#: Relative margin below each tolerance within which :func:`screen_pieces` leaves a piece
#: to the exact per-piece check.
_SCREEN_MARGIN = 1e-6
