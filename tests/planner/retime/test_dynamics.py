"""The chain's kinematics and dynamics against pinocchio, compiled against numpy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.retime.dynamics import (
    Chain,
    inverse_dynamics,
    path_dynamics,
    path_dynamics_pinocchio,
    tcp_positions,
)
from planner.types import JointPlan
from robot.model import RobotModel


@pytest.fixture(scope="module")
def points(wave: tuple[JointPlan, RobotModel]) -> tuple[np.ndarray, ...]:
    _, robot = wave
    rng = np.random.default_rng(3)
    n = 5000  # (over a numpy block)
    q = rng.uniform(robot.q_min, robot.q_max, (n, 6))
    return q, rng.normal(size=(n, 6)), 3.0 * rng.normal(size=(n, 6))


def test_path_dynamics_and_kinematics_match_pinocchio(wave: tuple, points: tuple) -> None:
    # Tolerance 1e-10: round-off of the same equations.
    _, robot = wave
    q, qs, qss = points
    chain = Chain.of(robot)
    ours = path_dynamics(chain, q[:50], qs[:50], qss[:50], compiled=False)
    ref = path_dynamics_pinocchio(robot, q[:50], qs[:50], qss[:50])
    for a, b in zip(ours, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)
    m, d = robot.model, robot.data
    tau = np.array([pin.rnea(m, d, q[i], qs[i], qss[i]) for i in range(50)])
    np.testing.assert_allclose(inverse_dynamics(chain, q[:50], qs[:50], qss[:50], compiled=False),
                               tau, atol=1e-10)  # fmt: skip
    np.testing.assert_allclose(tcp_positions(chain, q[:50]), ref[0], atol=1e-12)


def test_compiled_kernels_give_the_numpy_bits(wave: tuple, points: tuple) -> None:
    _, robot = wave
    q, qs, qss = points
    chain = Chain.of(robot)
    for a, b in zip(path_dynamics(chain, q, qs, qss, compiled=False),
                    path_dynamics(chain, q, qs, qss, compiled=True), strict=True):  # fmt: skip
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(inverse_dynamics(chain, q, qs, qss, compiled=False),
                                  inverse_dynamics(chain, q, qs, qss, compiled=True))  # fmt: skip
    np.testing.assert_array_equal(tcp_positions(chain, q), tcp_positions(chain, q, compiled=True))


def test_the_chain_is_read_from_its_model() -> None:
    # Each model its own arrays (no cache to outlive a model: a freed model's address
    # reused by a heavier payload's robot once gave it the old masses).
    masses = [Chain.of(RobotModel(payload_mass=m)).mass[-1] for m in (0.2, 1.5, 0.7)]
    assert masses[0] < masses[2] < masses[1]
    robot = RobotModel()
    robot.model.armature[2] = 0.1
    with pytest.raises(ValueError, match="armature"):
        Chain.of(robot)
