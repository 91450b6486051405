"""Closed-loop simulation of a timed trajectory: computed torque + PD on pinocchio dynamics.

Controller (nominal model ``M, h`` of the :class:`RobotModel` given):

.. math::

    \\tau = \\mathrm{sat}\\big(M(q)\\,[\\ddot q_r + K_d(\\dot q_r - \\dot q) + K_p(q_r - q)]
           + h(q, \\dot q)\\big), \\quad K_p = \\omega^2, \\; K_d = 2 \\zeta \\omega,

computed in one RNEA call, saturated at the torque limits. Plant: forward dynamics (ABA)
of a model whose link masses and inertias (brush and payload included) are scaled by
``mass_scale`` (model mismatch), integrated at a fixed step ``dt`` (default 1 kHz) with the
torque held over the step (zero-order hold, as a digital controller does) by classical RK4
(default) or semi-implicit Euler (``qd += dt qdd; q += dt qd``; first order: its half-step
lag alone costs ~0.5 mrad on a fast move, which is why RK4 is the default).

The reference between the trajectory's samples is the quintic Hermite interpolant of its
``(q, qd, qdd)`` samples, so a consistent trajectory is followed without kinks.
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
from robot.model import RobotModel

__all__ = ["SimReport", "SimSettings", "scaled_plant", "simulate"]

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
    """Quintic Hermite interpolant of the samples and its two derivatives."""
    y = np.stack([traj.q, traj.qd, traj.qdd], axis=1)  # (N, 3, 6)
    bp = BPoly.from_derivatives(traj.t, y)
    return bp, bp.derivative(), bp.derivative(2)


def simulate(traj: Trajectory, robot: RobotModel, settings: SimSettings | None = None) -> SimReport:
    """Track ``traj`` in closed loop (see the module docstring) and report the errors."""
    settings = settings or SimSettings()
    plant = scaled_plant(robot, settings.mass_scale)
    ctrl_model, ctrl_data = robot.model, robot.model.createData()
    plant_model, plant_data = plant.model, plant.data
    kin_data = robot.model.createData()
    tcp = robot.tcp_id
    kp = settings.omega**2
    kd = 2.0 * settings.zeta * settings.omega
    tau_max = np.asarray(robot.model.effortLimit, dtype=float)
    N = len(traj)
    q = traj.q[0].copy()
    qd = traj.qd[0].copy()
    out_q = np.empty((N, 6))
    out_qd = np.empty((N, 6))
    out_tau = np.empty((N, 6))
    out_q[0], out_qd[0] = q, qd
    err_max = np.zeros(6)
    err_sq = np.zeros(6)
    tcp_max = 0.0
    tcp_sq = 0.0
    steps = 0
    saturated = 0
    if N < 2:
        out_tau[0] = pin.rnea(ctrl_model, ctrl_data, q, qd, traj.qdd[0])
        zero = np.zeros(6)
        return SimReport(traj.t, out_q, out_qd, out_tau, zero, zero, 0.0, 0.0, 0.0, 1.0)
    ref_q, ref_qd, ref_qdd = _reference(traj)

    def aba(q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(pin.aba(plant_model, plant_data, q, qd, tau))

    def step(
        q: np.ndarray, qd: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        if settings.integrator == "euler":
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

    tau = np.zeros(6)
    for i in range(N - 1):
        t0, t1 = float(traj.t[i]), float(traj.t[i + 1])
        n = max(1, math.ceil((t1 - t0) / settings.dt - 1e-9))
        h = (t1 - t0) / n  # equal substeps land exactly on the next sample
        ts = t0 + h * np.arange(n)
        qr, qdr = ref_q(ts), ref_qd(ts)
        # Feedforward at the step's midpoint: the held torque then matches the mean
        # acceleration over the step (no half-step lag of the zero-order hold).
        qddr = ref_qdd(ts + 0.5 * h)
        for j in range(n):
            e = qr[j] - q
            v = qddr[j] + kd * (qdr[j] - qd) + kp * e
            tau = pin.rnea(ctrl_model, ctrl_data, q, qd, v).copy()
            if settings.saturate and np.any(np.abs(tau) > tau_max):
                saturated += 1
                np.clip(tau, -tau_max, tau_max, out=tau)
            if j == 0:
                out_tau[i] = tau
            # error bookkeeping at the start of the step (the state the controller sees)
            ae = np.abs(e)
            np.maximum(err_max, ae, out=err_max)
            err_sq += ae * ae
            pin.forwardKinematics(ctrl_model, kin_data, qr[j])
            p_ref = pin.updateFramePlacement(ctrl_model, kin_data, tcp).translation.copy()
            pin.forwardKinematics(ctrl_model, kin_data, q)
            p = pin.updateFramePlacement(ctrl_model, kin_data, tcp).translation
            d = float(np.linalg.norm(p - p_ref))
            tcp_max = max(tcp_max, d)
            tcp_sq += d * d
            steps += 1
            q, qd = step(q, qd, tau, h)
        out_q[i + 1], out_qd[i + 1] = q, qd
    # final sample: error of the state reached at the end
    e = np.abs(traj.q[-1] - q)
    np.maximum(err_max, e, out=err_max)
    out_tau[-1] = tau
    report = SimReport(
        t=traj.t.copy(),
        q=out_q,
        qd=out_qd,
        tau=out_tau,
        joint_error_max=err_max,
        joint_error_rms=np.sqrt(err_sq / steps),
        tcp_error_max=tcp_max,
        tcp_error_rms=math.sqrt(tcp_sq / steps),
        saturated_fraction=saturated / steps,
        mass_scale=settings.mass_scale,
    )
    logger.debug(
        "simulated %.3f s in %d steps: max TCP error %.3g m, saturated %.1f %%",
        traj.duration,
        steps,
        report.tcp_error_max,
        100 * report.saturated_fraction,
    )
    return report
