"""The retiming's settings: limits and sampling (:class:`RetimeSettings`), the grid rule's
parameters (:class:`GridPolicy`), and which solver a plan gets (:func:`solver_for`) and
whether its kernels run compiled (:func:`kernels_compiled`).

The rules these parameters feed are stated in ``docs/retime.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.errors import SettingsError
from robot import irb120
from robot.model import RobotModel

__all__ = [
    "COMPILED_MIN_PIECES",
    "MIN_SPEED_SCALE",
    "SOLVERS",
    "GridPolicy",
    "RetimeSettings",
    "kernels_compiled",
    "solver_for",
]

#: Fewest pieces for which ``solver="auto"`` takes the compiled solver, and for which the
#: kernels (constraint rows, grids, sampling) run compiled by numba rather than as numpy
#: (the same bits): numba compiles once per installation and takes a fraction of a second
#: to start in each process, more than a smaller plan's whole retiming with toppra.
COMPILED_MIN_PIECES = 500

#: ``RetimeSettings.solver`` values: "auto", the compiled solver, and toppra's wrappers.
SOLVERS = ("auto", "compiled", "seidel", "hotqpoases", "qpoases", "ecos", "cvxpy")


@dataclass(frozen=True)
class GridPolicy:
    """How many TOPP-RA gridpoints a path gets, and where (the grid rule, ``docs/retime.md``).

    ``interval`` set (the default): about one gridpoint per ``interval`` seconds of motion
    at the speed the limits allow there,

    .. math::

        \\Delta s(s) = \\text{interval}\\cdot\\dot s_{est}(s),\\qquad
        \\dot s_{est} = \\min\\Big(\\min_j \\frac{\\dot q_{j,max}}{|q_j'|},\\;
        \\min_j \\sqrt{\\frac{\\ddot q_{j,max}}{|q_j''|}},\\; \\dot s_{cap}\\Big)

    evaluated at the knots (``sd_cap``: the zones' TCP speed over the TCP chord).
    ``interval=None``: the length and chord-error rule, density
    ``max(1 / max_step, sqrt(|q''| / (2 chord_tol)))``.

    Attributes:
        interval: target time per grid interval [s] (time-based rule), or None.
        max_step: largest interval of joint-space arc length [rad] (``interval=None``).
        chord_tol: chord-error bound ``0.5 |q''| ds^2`` [rad] (``interval=None``).
        per_waypoint: minimum intervals per waypoint interval; when positive, every
            waypoint is also a gridpoint (0 disables both).
        min_intervals: fewest intervals of any path.
        max_intervals: most intervals of any path (caps pathological inputs).
        fixed: if set, exactly this many gridpoints, uniform in ``s`` (benchmarks, tests).

    Raises:
        SettingsError: a parameter out of range.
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


#: Slowest speed override of :attr:`RetimeSettings.speed_scale` (20 times the cycle).
MIN_SPEED_SCALE = 0.05


@dataclass(frozen=True)
class RetimeSettings:
    """Limits and sampling of the retiming stage (SI units; the rules: ``docs/retime.md``).

    Attributes:
        dt: controller period [s]; the trajectory is sampled at ``k dt`` plus the final instant.
        tcp_speed: TCP speed limit while painting [m/s].
        contact_speed: limit [m/s] on the speed along the canvas normal while the tip sinks
            through the ``contact_zone`` above the paper (the landing), and the TCP speed
            limit on a dip in the paint and over ``contact_zone`` above its surface.
        velocity_scale, acceleration_scale, torque_scale: fractions (0, 1] of the IRB120
            limits (``robot.irb120`` velocity/acceleration, the model's torque limits).
        grid: the gridpoint policy.
        junction_tol: largest allowed jump [rad] between one segment's end and the next
            one's start.
        solver: "compiled" (the compiled TOPP-RA solver, all pieces of a refinement round in
            one call), a toppra solver wrapper ("seidel": exact 2-D LP; any of
            :data:`SOLVERS`), or "auto" (the default: "compiled" from
            :data:`COMPILED_MIN_PIECES` pieces, "seidel" below; :func:`solver_for`).
        corner_angle: the rest-to-rest baseline's corner rule [rad]
            (``benchmarks.studies.timing_baselines``); the continuous timing does not read it.
        continuous: always True: the timing is continuous (one TOPP-RA problem per run of
            segments between true rests); the rest-to-rest timing is a benchmark baseline
            (``benchmarks.studies.timing_baselines.rest_to_rest``). Kept in the settings record of
            plan.json.
        contact_zone: tip heights above the canvas [m] below which a non-paint move is held
            to ``press_speed`` and, sinking, to ``contact_speed`` along the normal.
        tcp_acceleration: per-axis TCP acceleration limit while painting [m/s^2].
        stop_angle: a turn of the stroke (TCP polyline) above this is a true corner: the
            brush stops on it [rad].
        blend_tolerance: largest distance [m] of the spline through painted waypoints from
            the reference polyline; where it is exceeded the path is cut and the arm stops.
        air_tolerance: the same in free air, in joint space [rad].
        touchdown: "rest" (the brush lands and lifts off at rest, the default) or "moving"
            (the approach, stroke and retreat are one TOPP-RA problem, still cut where the
            turn at touch-down exceeds ``stop_angle``).
        press_speed: TCP speed limit [m/s] while the tip is below the paper off the stroke
            (pressing into or releasing the bristles) and anywhere in the ``contact_zone``
            above it.
        speed_scale: the speed override ``k`` in [:data:`MIN_SPEED_SCALE`, 1] (first runs on
            a real arm): the time-optimal timing slowed uniformly, ``t -> t / k``
            (``qd -> k qd``, ``qdd -> k^2 qdd``, torques from the model), exactly, on the
            profiles before they are sampled
            (:meth:`planner.retime.profile.SegmentProfile.slowed`); every speed, the paint
            speed included, is ``k`` times the plan's.
        workers: processes for the toppra solver's pieces (independent problems, the same
            result); 0: one per core this process may use, or 1 in a child process
            (:func:`planner.workers.worker_count`). The compiled solver runs in this process.

    Raises:
        SettingsError: a value out of range.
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
        if self.solver not in SOLVERS:
            raise SettingsError(f"retime.solver: one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.continuous is not True:
            raise SettingsError(
                "retime.continuous: the timing is continuous; the rest-to-rest timing is "
                "benchmarks.studies.timing_baselines.rest_to_rest"
            )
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


def solver_for(settings: RetimeSettings, pieces: int) -> str:
    """The solver that retimes ``pieces`` pieces: ``settings.solver``, with "auto" resolved
    by :data:`COMPILED_MIN_PIECES`."""
    if settings.solver != "auto":
        return settings.solver
    return "compiled" if pieces >= COMPILED_MIN_PIECES else "seidel"


def kernels_compiled(settings: RetimeSettings, n_pieces: int) -> bool:
    """Whether the kernels (constraint rows, grids, checks, sampling) of a plan of
    ``n_pieces`` pieces run compiled: where the compiled solver runs (numba is loaded
    anyway), or from :data:`COMPILED_MIN_PIECES` pieces (where the compile pays); else
    numpy, scipy and pinocchio."""
    return solver_for(settings, n_pieces) == "compiled" or n_pieces >= COMPILED_MIN_PIECES
