"""Retiming where the torque limit is the active constraint, checked from outside the retimer.

The retimer (``planner.retime``) bounds torques with pinocchio's RNEA and reads its limits
from the robot model. Here the torques are recomputed with the thesis' Lagrangian
(:class:`robot.lagrangian.LagrangianDynamics`, casadi, a separate formulation), the speed
limits are the datasheet's (written below in deg/s, from ``shared/IRB120.md``), and the torque
limits are set on the model by the test itself. A time-optimal retiming must then *touch*
the torque limit (not merely stay under it) and be slower than with loose torque limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.retime import RetimeSettings, retime
from planner.types import JointPlan, PathSegment, Trajectory
from robot import RobotModel
from robot.cell import default_cell
from robot.lagrangian import LagrangianDynamics
from strokes.types import Drawing

#: Datasheet axis speeds (ROB0149EN_D) [deg/s].
SPEEDS_DEG = np.array([250, 250, 250, 320, 320, 420], float)
#: Rated payload at the brush tip [kg] (datasheet).
PAYLOAD = 3.0
#: The documented torque-limit estimates [N m] (ABB publishes none; robot/irb120.py derives
#: them from the dynamic model).
ESTIMATES = np.array([50.0, 120.5, 50.0, 12.0, 15.5, 3.0])
#: Torque limits of this test [N m]: half the estimates, tight enough that holding and
#: swinging the loaded forearm, not the speeds, limits the motion.
TIGHT = 0.5 * ESTIMATES
TOL = 1.01  # TOPP-RA enforces limits at gridpoints; 1 % between them


def _swing(cell) -> JointPlan:
    """A rest-to-rest joint-space move lifting the loaded arm: axes 1 and 2 turn, the
    forearm stays stretched forward (the largest gravity and inertia load on axes 2, 3)."""
    q0 = np.array([0.0, -0.2, -0.9, 0.0, 0.5, 0.0])
    q1 = np.array([0.4, 0.9, -0.9, 0.0, 0.5, 0.0])
    n = 40
    q = q0 + np.linspace(0.0, 1.0, n)[:, None] * (q1 - q0)
    seg = PathSegment("travel", None, q, np.zeros((n, 3)), np.zeros(n, bool))
    return JointPlan(Drawing(cell.canvas.width, cell.canvas.height, ()), cell, (seg,))


def _timed(effort: np.ndarray) -> tuple[Trajectory, RobotModel]:
    cell = default_cell()
    robot = RobotModel(brush=cell.brush, payload_mass=PAYLOAD)
    robot.model.effortLimit = np.array(effort, float)
    return retime(_swing(cell), robot, RetimeSettings()), robot


@pytest.fixture(scope="module")
def tight() -> tuple[Trajectory, np.ndarray]:
    traj, _ = _timed(TIGHT)
    lag = LagrangianDynamics(default_cell().brush, PAYLOAD)
    tau = np.array(
        [
            lag.inverse_dynamics(q, qd, qdd)
            for q, qd, qdd in zip(traj.q, traj.qd, traj.qdd, strict=True)
        ]
    )
    return traj, tau


def test_torque_limit_is_touched_never_exceeded(tight: tuple[Trajectory, np.ndarray]) -> None:
    traj, tau = tight
    ratio = np.abs(tau) / TIGHT
    assert ratio.max() <= TOL, f"Lagrangian torque {ratio.max():.3f} x the limit"
    # Time-optimal: some axis runs at its torque limit (the bang-bang of TOPP-RA).
    assert ratio.max() >= 0.99, f"torque never reaches its limit (max {ratio.max():.3f})"


def test_torque_not_speed_is_what_binds(tight: tuple[Trajectory, np.ndarray]) -> None:
    traj, tau = tight
    speed = np.abs(traj.qd) / np.deg2rad(SPEEDS_DEG)
    assert speed.max() <= TOL
    # Where a torque sits at its limit, no axis is at its datasheet speed: torque binds.
    at_limit = np.any(np.abs(tau) / TIGHT >= 0.99, axis=1)
    assert at_limit.any()
    assert speed[at_limit].max() < 0.95
    # And the motion is slower than the same retiming with torque limits ten times looser.
    loose, _ = _timed(10 * TIGHT)
    assert traj.duration > 1.3 * loose.duration, (traj.duration, loose.duration)


def test_retimer_torques_are_the_lagrangian_ones(tight: tuple[Trajectory, np.ndarray]) -> None:
    # The trajectory's tau column (pinocchio RNEA) agrees with the thesis' equations.
    traj, tau = tight
    np.testing.assert_allclose(traj.tau, tau, rtol=0, atol=1e-6 * TIGHT.max())


def test_default_limits_hold_by_the_documents() -> None:
    """With the model's own limits, the loaded swing stays within the datasheet speeds, the
    documented acceleration estimate (datasheet speed reached in 0.15 s) and the documented
    torque estimates, all written here, torques by the Lagrangian; and it is time-optimal:
    some limit is reached."""
    cell = default_cell()
    robot = RobotModel(brush=cell.brush, payload_mass=PAYLOAD)
    traj = retime(_swing(cell), robot, RetimeSettings())
    lag = LagrangianDynamics(cell.brush, PAYLOAD)
    tau = np.array(
        [
            lag.inverse_dynamics(q, qd, qdd)
            for q, qd, qdd in zip(traj.q, traj.qd, traj.qdd, strict=True)
        ]
    )
    speed = np.deg2rad(SPEEDS_DEG)
    ratios = {
        "speed": np.abs(traj.qd) / speed,
        "acceleration": np.abs(traj.qdd) / (speed / 0.15),
        "torque": np.abs(tau) / ESTIMATES,
    }
    for name, r in ratios.items():
        assert r.max() <= TOL, f"{name} {r.max():.3f} x its limit"
    assert max(r.max() for r in ratios.values()) >= 0.99
