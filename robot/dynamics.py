"""Rigid-body dynamics through pinocchio, and the derivation of the torque-limit estimates.

The equations of motion are ``tau = M(q) qdd + C(q, qd) qd + g(q)``; pinocchio's RNEA
computes ``tau`` directly, CRBA gives ``M``. The thesis' Lagrangian (``robot.lagrangian``)
is an independent formulation of the same equations, checked against these in the tests.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robot import irb120
from robot.model import RobotModel
from robot.tool import Brush


def rnea(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Joint torques ``tau = M(q) qdd + C(q, qd) qd + g(q)`` [N m]."""
    return np.array(pin.rnea(robot.model, robot.data, q, qd, qdd))


def mass_matrix(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix ``M(q)`` (6 x 6, symmetric) [kg m^2]."""
    M = pin.crba(robot.model, robot.data, q)
    return np.triu(M) + np.triu(M, 1).T


def gravity(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Gravity torques ``g(q)`` [N m] (the torques that hold the arm still at ``q``)."""
    return np.array(pin.computeGeneralizedGravity(robot.model, robot.data, q))


def forward_dynamics(
    robot: RobotModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Joint accelerations ``qdd = M^-1 (tau - C qd - g)`` (ABA) [rad/s^2]."""
    return np.array(pin.aba(robot.model, robot.data, q, qd, tau))


def derive_torque_limits(
    gravity_margin: float = 1.5,
    speed_ramp_time: float = 0.25,
    payload_mass: float = irb120.RATED_PAYLOAD,
    samples: int = 4000,
    seed: int = 0,
) -> np.ndarray:
    """Estimate per-axis torque limits from the dynamic model [N m].

    ``tau_max_i = gravity_margin * max_q |g_i(q)| + (max_q M_ii(q) + J_i) * v_max_i / T``

    with ``T = speed_ramp_time``, the rated payload at the tool tip, ``J_i`` the product
    spec's wrist-load inertia limits (J5 <= 0.175, J6 <= 0.085 kg m^2, zero elsewhere), and
    the maxima over seeded random poses within the joint limits: every axis holds the
    payload anywhere with a margin, and on top can bring itself to the datasheet speed in
    ``speed_ramp_time``. ABB publishes no torque limits; these are estimates, rounded up to
    0.5 N m.
    """
    robot = RobotModel(brush=Brush(), payload_mass=payload_mass)
    rng = np.random.default_rng(seed)
    g_max = np.zeros(6)
    m_max = np.zeros(6)
    for _ in range(samples):
        q = rng.uniform(robot.q_min, robot.q_max)
        g_max = np.maximum(g_max, np.abs(gravity(robot, q)))
        m_max = np.maximum(m_max, np.diag(mass_matrix(robot, q)))
    tau = gravity_margin * g_max + (m_max + irb120.WRIST_LOAD_INERTIA) * (
        irb120.VELOCITY_LIMITS / speed_ramp_time
    )
    return np.ceil(tau * 2.0) / 2.0
