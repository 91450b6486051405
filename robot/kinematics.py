"""Forward kinematics, geometric Jacobian and manipulability on :class:`RobotModel`."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robot import irb120
from robot.model import RobotModel

#: Jacobian reference frame: the frame's origin, axes of the base ("world") frame.
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def fk(robot: RobotModel, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
    """Pose ``base_T_frame`` (4x4) of a named frame at joint angles ``q`` [rad]."""
    fid = robot.model.getFrameId(frame)
    pin.forwardKinematics(robot.model, robot.data, q)
    return pin.updateFramePlacement(robot.model, robot.data, fid).homogeneous


def fk_all(robot: RobotModel, q: np.ndarray, frames: list[int]) -> list[np.ndarray]:
    """Poses ``base_T_frame`` of several frame ids after one kinematics pass."""
    pin.forwardKinematics(robot.model, robot.data, q)
    return [pin.updateFramePlacement(robot.model, robot.data, f).homogeneous for f in frames]


def fk_jacobian(robot: RobotModel, q: np.ndarray, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Pose ``base_T_frame`` and geometric Jacobian of a frame, in one pass.

    The Jacobian ``J`` (6 x 6) maps ``qd`` to the frame's twist ``[v; w]``: ``v`` the
    velocity of the frame origin and ``w`` the angular velocity, both in base axes.
    """
    J = pin.computeFrameJacobian(robot.model, robot.data, q, frame_id, WORLD_ALIGNED)
    return robot.data.oMf[frame_id].homogeneous, J


def jacobian(robot: RobotModel, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
    """Geometric Jacobian (6 x 6, ``[v; w]`` in base axes) of a named frame at ``q``."""
    return fk_jacobian(robot, q, robot.model.getFrameId(frame))[1]


def manipulability(robot: RobotModel, q: np.ndarray, frame: str = "tcp") -> float:
    """Yoshikawa's manipulability ``w = sqrt(det(J J^T))``; zero at a singularity."""
    J = jacobian(robot, q, frame)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def fk_batch(q: np.ndarray, block: int = 4096) -> np.ndarray:
    """DH frames 1..6 in the base frame for many samples at once: ``T_0i = A_1 ... A_i``.

    ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with ``theta_i = q_i + offset_i``, the
    factors of :func:`robot.model.dh_chain` (pinocchio-free, vectorised over samples).

    Args:
        q: (N, 6) joint angles [rad] (ABB axis angles).
        block: samples computed at a time (the factors and partial products of a block stay
            in the cache; each sample's frames are the same bits whatever the block).

    Returns:
        (6, N, 4, 4) poses ``base_T_dh_i``; ``[5]`` is the flange.
    """
    q = np.atleast_2d(np.asarray(q, float))
    theta = q + irb120.DH_THETA_OFFSET
    n = len(q)
    out = np.empty((6, n, 4, 4))
    for start in range(0, n, block):
        th = theta[start : start + block]
        T = None
        for i in range(6):
            ct, st = np.cos(th[:, i]), np.sin(th[:, i])
            ca, sa = math.cos(irb120.DH_ALPHA[i]), math.sin(irb120.DH_ALPHA[i])
            a, d = irb120.DH_A[i], irb120.DH_D[i]
            A = np.zeros((len(th), 4, 4))
            A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
            A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
            A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, d
            A[:, 3, 3] = 1.0
            T = A if T is None else T @ A
            out[i, start : start + block] = T
    return out
