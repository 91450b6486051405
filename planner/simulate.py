"""Closed-loop simulation of a timed trajectory: computed torque + PD on pinocchio dynamics.

The controller uses the robot model given; the plant is that model with its masses scaled
(:func:`scaled_plant`, model mismatch), integrated at a fixed step with the torque held over
the step (zero-order hold, as a digital controller does). :func:`simulate` reports the
joint and TCP tracking errors; :func:`stroke_error` measures how far the simulated brush
paints from the strokes, the verdict ``paintplan simulate`` gives.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import BPoly

from planner.errors import SettingsError
from planner.types import Trajectory
from robot.cell import Cell
from robot.model import RobotModel
from strokes.types import Drawing

__all__ = ["SimReport", "SimSettings", "StrokeError", "scaled_plant", "simulate", "stroke_error"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimSettings:
    """Simulation settings.

    Attributes:
        dt: integration and control step [s] (1 kHz).
        omega: natural frequency of the PD error dynamics [rad/s].
        zeta: damping ratio of the error dynamics.
        mass_scale: factor on the plant's link masses and inertias (1.1 = 10 % heavier than
            the controller's model).
        saturate: clip commanded torques at the model's torque limits.
        integrator: "rk4" (4 ABA calls a step) or "euler" (semi-implicit, 1 call).
    """

    dt: float = 0.001
    omega: float = 40.0
    zeta: float = 1.0
    mass_scale: float = 1.0
    saturate: bool = True
    integrator: str = "rk4"

    def __post_init__(self) -> None:
        if self.integrator not in ("rk4", "euler"):
            raise SettingsError(f"simulate.integrator: 'rk4' or 'euler', got {self.integrator!r}")
        for name in ("dt", "omega", "zeta", "mass_scale"):
            if not getattr(self, name) > 0:
                raise SettingsError(f"simulate.{name}: must be positive")


@dataclass(frozen=True)
class SimReport:
    """What the simulated arm did, at the trajectory's sample times.

    Attributes:
        t: (N,) sample times [s]; ``q``, ``qd``: (N, 6) executed joint state;
        tau: (N, 6) commanded (saturated) torques [N m].
        joint_error_max, joint_error_rms: (6,) ``|q_r - q|`` over all integration steps [rad].
        tcp_error_max, tcp_error_rms: TCP position error over all steps [m].
        saturated_fraction: share of steps in which some joint hit its torque limit.
        mass_scale: the plant's mass factor.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    joint_error_max: np.ndarray
    joint_error_rms: np.ndarray
    tcp_error_max: float
    tcp_error_rms: float
    saturated_fraction: float
    mass_scale: float


def scaled_plant(robot: RobotModel, mass_scale: float) -> RobotModel:
    """A copy of ``robot`` with every body's spatial inertia scaled: ``m -> k m``,
    ``I_com -> k I_com`` (centres of mass kept), so ``M, C, g`` all scale by ``k``."""
    plant = RobotModel(brush=robot.brush, payload_mass=robot.payload_mass)
    model = plant.model
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        model.inertias[i] = pin.Inertia(
            inertia.mass * mass_scale, inertia.lever.copy(), inertia.inertia * mass_scale
        )
    plant.data = model.createData()
    return plant


def _reference(traj: Trajectory) -> tuple[BPoly, BPoly, BPoly]:
    """Quintic Hermite interpolant of the ``(q, qd, qdd)`` samples and its two derivatives,
    so a consistent trajectory is followed between samples without kinks."""
    y = np.stack([traj.q, traj.qd, traj.qdd], axis=1)  # (N, 3, 6)
    bp = BPoly.from_derivatives(traj.t, y)
    return bp, bp.derivative(), bp.derivative(2)


def _substeps(t0: float, t1: float, dt: float) -> tuple[int, float, np.ndarray]:
    """``n`` equal steps ``h <= dt`` [s] from ``t0`` that land exactly on ``t1``, and their
    start times (n,)."""
    n = max(1, math.ceil((t1 - t0) / dt - 1e-9))
    h = (t1 - t0) / n
    return n, h, t0 + h * np.arange(n)


class _Controller:
    """Computed torque + PD on the nominal model ``M, h``, saturated at the torque limits:

    .. math::

        \\tau = \\mathrm{sat}\\big(M(q)\\,[\\ddot q_r + K_d(\\dot q_r - \\dot q) + K_p(q_r - q)]
               + h(q, \\dot q)\\big), \\quad K_p = \\omega^2, \\; K_d = 2 \\zeta \\omega,

    computed in one RNEA call.
    """

    def __init__(self, robot: RobotModel, settings: SimSettings) -> None:
        self.model, self.data = robot.model, robot.model.createData()
        self.kp = settings.omega**2
        self.kd = 2.0 * settings.zeta * settings.omega
        self.tau_max = np.asarray(robot.model.effortLimit, dtype=float)
        self.saturate = settings.saturate

    def torque(
        self, q: np.ndarray, qd: np.ndarray, e: np.ndarray, qdr: np.ndarray, qddr: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """The commanded torque [N m] for the error ``e = q_r - q`` and whether it was
        clipped."""
        v = qddr + self.kd * (qdr - qd) + self.kp * e
        tau = pin.rnea(self.model, self.data, q, qd, v).copy()
        if self.saturate and np.any(np.abs(tau) > self.tau_max):
            np.clip(tau, -self.tau_max, self.tau_max, out=tau)
            return tau, True
        return tau, False


class _Plant:
    """Forward dynamics (ABA) of the plant, the torque held over a step of ``h`` [s].

    Classical RK4 by default; semi-implicit Euler is first order, and its half-step lag
    alone costs ~0.5 mrad on a fast move.
    """

    def __init__(self, plant: RobotModel, integrator: str) -> None:
        self.model, self.data = plant.model, plant.data
        self.integrator = integrator

    def _aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(pin.aba(self.model, self.data, q, qd, tau))

    def step(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qd)`` after ``h``: semi-implicit Euler (``qd += h qdd; q += h qd``) or
        classical RK4 on ``(q, qd)' = (qd, ABA(q, qd, tau))``."""
        aba = self._aba
        if self.integrator == "euler":
            qd = qd + h * aba(q, qd, tau)
            return q + h * qd, qd
        a1 = aba(q, qd, tau)
        v2 = qd + 0.5 * h * a1
        a2 = aba(q + 0.5 * h * qd, v2, tau)
        v3 = qd + 0.5 * h * a2
        a3 = aba(q + 0.5 * h * v2, v3, tau)
        v4 = qd + h * a3
        a4 = aba(q + h * v3, v4, tau)
        q_next = q + h / 6.0 * (qd + 2.0 * v2 + 2.0 * v3 + v4)
        return q_next, qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


class _Errors:
    """Joint and TCP tracking errors accumulated over the integration steps."""

    def __init__(self, robot: RobotModel) -> None:
        self.model, self.data, self.tcp = robot.model, robot.model.createData(), robot.tcp_id
        self.joint_max = np.zeros(6)
        self.joint_sq = np.zeros(6)
        self.tcp_max = 0.0
        self.tcp_sq = 0.0
        self.steps = 0
        self.saturated = 0

    def _tcp(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tcp).translation

    def add(self, e: np.ndarray, qr: np.ndarray, q: np.ndarray, saturated: bool) -> None:
        """One step's errors: joint error ``e = q_r - q``, TCP distance ``|p(q) - p(q_r)|``."""
        ae = np.abs(e)
        np.maximum(self.joint_max, ae, out=self.joint_max)
        self.joint_sq += ae * ae
        p_ref = self._tcp(qr).copy()
        d = float(np.linalg.norm(self._tcp(q) - p_ref))
        self.tcp_max = max(self.tcp_max, d)
        self.tcp_sq += d * d
        self.steps += 1
        self.saturated += saturated


def simulate(traj: Trajectory, robot: RobotModel, settings: SimSettings | None = None) -> SimReport:
    """Track ``traj`` in closed loop (see the module docstring) and report the errors.

    Errors are taken at the start of each step (the state the controller sees) and at the
    final state; ``tau`` holds the torque commanded at each sample.
    """
    settings = settings or SimSettings()
    ctrl = _Controller(robot, settings)
    N = len(traj)
    q, qd = traj.q[0].copy(), traj.qd[0].copy()
    if N < 2:
        tau0 = pin.rnea(ctrl.model, ctrl.data, q, qd, traj.qdd[0])
        zero = np.zeros(6)
        return SimReport(traj.t, q[None], qd[None], tau0[None], zero, zero, 0.0, 0.0, 0.0, 1.0)
    plant = _Plant(scaled_plant(robot, settings.mass_scale), settings.integrator)
    errors = _Errors(robot)
    ref_q, ref_qd, ref_qdd = _reference(traj)
    out_q, out_qd, out_tau = np.empty((N, 6)), np.empty((N, 6)), np.empty((N, 6))
    out_q[0], out_qd[0] = q, qd
    tau = np.zeros(6)
    for i in range(N - 1):
        n, h, ts = _substeps(float(traj.t[i]), float(traj.t[i + 1]), settings.dt)
        qr, qdr = ref_q(ts), ref_qd(ts)
        # Feedforward at the step's midpoint: the held torque then matches the mean
        # acceleration over the step (no half-step lag of the zero-order hold).
        qddr = ref_qdd(ts + 0.5 * h)
        for j in range(n):
            e = qr[j] - q
            tau, clipped = ctrl.torque(q, qd, e, qdr[j], qddr[j])
            if j == 0:
                out_tau[i] = tau
            errors.add(e, qr[j], q, clipped)
            q, qd = plant.step(q, qd, tau, h)
        out_q[i + 1], out_qd[i + 1] = q, qd
    np.maximum(errors.joint_max, np.abs(traj.q[-1] - q), out=errors.joint_max)
    out_tau[-1] = tau
    return _report(traj, out_q, out_qd, out_tau, errors, settings.mass_scale)


def _report(
    traj: Trajectory,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    errors: _Errors,
    mass_scale: float,
) -> SimReport:
    steps = errors.steps
    report = SimReport(
        t=traj.t.copy(),
        q=q,
        qd=qd,
        tau=tau,
        joint_error_max=errors.joint_max,
        joint_error_rms=np.sqrt(errors.joint_sq / steps),
        tcp_error_max=errors.tcp_max,
        tcp_error_rms=math.sqrt(errors.tcp_sq / steps),
        saturated_fraction=errors.saturated / steps,
        mass_scale=mass_scale,
    )
    logger.debug(
        "simulated %.3f s in %d steps: max TCP error %.3g m, saturated %.1f %%",
        traj.duration,
        steps,
        report.tcp_error_max,
        100 * report.saturated_fraction,
    )
    return report


@dataclass(frozen=True)
class StrokeError:
    """The simulated brush against the plan, on the samples that paint (``stroke >= 0``).

    Attributes:
        max_distance: largest in-plane distance [m] of the simulated TCP (canvas x, y) to the
            polyline of the stroke the sample paints (0 when nothing is painted).
        index: the sample where it is largest (-1 when nothing is painted).
        stroke: its stroke (-1 when nothing is painted).
        max_depth_error: largest ``|z_sim - z_plan|`` [m] of the TCP along the canvas normal
            (the press depth, hence the mark's width ``w = tip + slope * depth``, is off by
            that much).
        depth_index: the sample where it is largest (-1 when nothing is painted).
    """

    max_distance: float
    index: int
    stroke: int
    max_depth_error: float = 0.0
    depth_index: int = -1


def _canvas_tcp(q: np.ndarray, cell: Cell) -> np.ndarray:
    """TCP positions (N, 3) in the canvas frame of joint samples ``q`` (N, 6)."""
    from robot.kinematics import fk_batch

    base_T_tcp = fk_batch(q)[5] @ cell.brush.flange_T_tcp
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    out: np.ndarray = base_T_tcp[:, :3, 3] @ canvas_T_base[:3, :3].T + canvas_T_base[:3, 3]
    return out


def stroke_error(report: SimReport, traj: Trajectory, drawing: Drawing, cell: Cell) -> StrokeError:
    """:class:`StrokeError` of the simulated joints ``report.q`` at the samples of ``traj``
    that paint: ``max_k min_{x in stroke_k} |p_xy(q_sim,k) - x|`` and
    ``max_k |p_z(q_sim,k) - p_z(q_k)|``, with ``p`` the TCP in the canvas frame (DH forward
    kinematics, the cell's brush and canvas)."""
    from planner.check.geometry import point_polyline_distance

    label = np.asarray(traj.stroke).astype(int)
    painting = np.flatnonzero(label >= 0)
    if not len(painting):
        return StrokeError(0.0, -1, -1)
    sim = _canvas_tcp(report.q[painting], cell)
    depth = np.abs(sim[:, 2] - _canvas_tcp(np.asarray(traj.q)[painting], cell)[:, 2])
    dist = np.zeros(len(painting))
    for k in np.unique(label[painting]):
        at = label[painting] == k
        poly = np.asarray(drawing.strokes[int(k)].points, float).reshape(-1, 2)
        dist[at] = point_polyline_distance(sim[at, :2], poly)
    i, j = int(np.argmax(dist)), int(np.argmax(depth))
    return StrokeError(
        float(dist[i]), int(painting[i]), int(label[painting[i]]), float(depth[j]), int(painting[j])
    )
