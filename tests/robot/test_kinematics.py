"""Forward kinematics against the thesis, the ROS-I URDF chain, and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robot.kinematics import fk, fk_jacobian, jacobian, manipulability
from robot.model import RobotModel, dh_chain
from tests.conftest import random_q

# The six factors printed in the thesis for fkine([0, -pi/2, 0, 0, 0, pi]) (section 5), mm.
THESIS_FACTORS = [
    [[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 290], [0, 0, 0, 1]],
    [[0, 1, 0, 0], [-1, 0, 0, -270], [0, 0, 1, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 70], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 302], [0, 0, 0, 1]],
    [[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]],
    [[-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 1, 72], [0, 0, 0, 1]],
]


def _mm_to_m(T: list[list[float]]) -> np.ndarray:
    A = np.array(T, dtype=float)
    A[:3, 3] /= 1000.0
    return A


def test_dh_factors_match_the_thesis_worked_example() -> None:
    for A, printed in zip(dh_chain(np.zeros(6)), THESIS_FACTORS, strict=True):
        np.testing.assert_allclose(A, _mm_to_m(printed), atol=1e-12)


def test_fk_at_calibration_pose_is_the_thesis_product(robot: RobotModel) -> None:
    expected = np.eye(4)
    for printed in THESIS_FACTORS:
        expected = expected @ _mm_to_m(printed)
    np.testing.assert_allclose(fk(robot, np.zeros(6), "flange"), expected, atol=1e-12)
    # IRB120.md: flange at (374, 0, 630) mm, flange z along base +x.
    np.testing.assert_allclose(expected[:3, 3], [0.374, 0.0, 0.630], atol=1e-12)
    np.testing.assert_allclose(expected[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)


def test_fk_equals_dh_product_at_random_q(robot: RobotModel, rng: np.random.Generator) -> None:
    for q in random_q(rng, robot, 200):
        T = np.eye(4)
        for A in dh_chain(q):
            T = T @ A
        np.testing.assert_allclose(fk(robot, q, "flange"), T, atol=1e-12)


def _urdf_chain(q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """The ROS-I URDF chain from IRB120.md, written independently: link frames and tool0."""
    axes = "zyyxyx"
    offsets = [(0, 0, 0), (0, 0, 0.29), (0, 0, 0.27), (0, 0, 0.07), (0.302, 0, 0), (0.072, 0, 0)]
    T = np.eye(4)
    links = []
    for axis, off, qi in zip(axes, offsets, q, strict=True):
        J = np.eye(4)
        J[:3, 3] = off
        J[:3, :3] = {
            "x": pin.utils.rotate("x", qi),
            "y": pin.utils.rotate("y", qi),
            "z": pin.utils.rotate("z", qi),
        }[axis]
        T = T @ J
        links.append(T.copy())
    tool0 = T.copy()
    tool0[:3, :3] = T[:3, :3] @ pin.utils.rotate("y", np.pi / 2)
    return links, tool0


def test_link_frames_and_flange_match_the_rosi_urdf_chain(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    for q in random_q(rng, robot, 300):
        links, tool0 = _urdf_chain(q)
        np.testing.assert_allclose(fk(robot, q, "flange"), tool0, atol=1e-12)
        for i, T in enumerate(links, start=1):
            np.testing.assert_allclose(fk(robot, q, f"link_{i}"), T, atol=1e-12)


def test_positive_q2_tilts_forward_positive_q3_lowers_forearm(robot: RobotModel) -> None:
    p0 = fk(robot, np.zeros(6), "flange")[:3, 3]
    p2 = fk(robot, np.array([0, 0.2, 0, 0, 0, 0.0]), "flange")[:3, 3]
    p3 = fk(robot, np.array([0, 0, 0.2, 0, 0, 0.0]), "flange")[:3, 3]
    assert p2[0] > p0[0] and p2[2] < p0[2]
    assert p3[2] < p0[2]


def test_tcp_is_brush_length_along_flange_z(robot: RobotModel, rng: np.random.Generator) -> None:
    q = random_q(rng, robot)
    F, T = fk(robot, q, "flange"), fk(robot, q, "tcp")
    np.testing.assert_allclose(T[:3, 3], F[:3, 3] + robot.brush.length * F[:3, 2], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], F[:3, :3], atol=1e-12)


@pytest.mark.parametrize("frame", ["tcp", "flange", "link_4"])
def test_jacobian_matches_finite_differences(
    robot: RobotModel, rng: np.random.Generator, frame: str
) -> None:
    eps = 1e-6
    for q in random_q(rng, robot, 20):
        J = jacobian(robot, q, frame)
        T0 = fk(robot, q, frame)
        Jfd = np.zeros((6, 6))
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = eps
            Tp, Tm = fk(robot, q + dq, frame), fk(robot, q - dq, frame)
            Jfd[:3, k] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps)
            # Angular part: dR R^T = [w]x, in base axes.
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * eps) @ T0[:3, :3].T
            Jfd[3:, k] = [W[2, 1], W[0, 2], W[1, 0]]
        np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_fk_jacobian_returns_the_pose_of_the_same_pass(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    q = random_q(rng, robot)
    T, J = fk_jacobian(robot, q, robot.tcp_id)
    np.testing.assert_allclose(T, fk(robot, q, "tcp"), atol=1e-14)
    np.testing.assert_allclose(J, jacobian(robot, q, "tcp"), atol=1e-14)


def test_manipulability_vanishes_at_wrist_singularity(robot: RobotModel) -> None:
    assert manipulability(robot, np.array([0.3, 0.2, -0.4, 0.5, 0.0, 0.1])) < 1e-7
    assert manipulability(robot, np.array([0.3, 0.2, -0.4, 0.5, 0.8, 0.1])) > 1e-3


@pytest.mark.parametrize("block", [1, 5, 64])
def test_fk_batch_does_not_depend_on_its_block(
    robot: RobotModel, rng: np.random.Generator, block: int
) -> None:
    """Every frame of every sample: the same bits in blocks of any size as in one block."""
    from robot.kinematics import fk_batch

    q = random_q(rng, robot, 300)
    assert np.array_equal(fk_batch(q, block), fk_batch(q, len(q)))
