"""Forward kinematics, geometric Jacobian and manipulability on :class:`RobotModel`."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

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
