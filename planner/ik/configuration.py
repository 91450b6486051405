"""Kinematics computed once per QP step, read by every task and limit (pink's idea).

Each :class:`Configuration` owns its pinocchio ``Data`` (as pink's does): what it holds is
the kinematics at its own ``q``, whatever else ran on the robot's shared data since.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robot.model import RobotModel

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Configuration:
    """The arm at one joint configuration ``q`` with its TCP pose and Jacobian.

    Attributes:
        q: joint angles [rad] (a read-only copy).
        data: pinocchio data holding the joint placements and Jacobians at ``q`` (owned).
        base_T_tcp: TCP pose in the base frame (4x4).
        J_tcp: TCP geometric Jacobian (6 x 6), ``[v; w]`` in base axes.
    """

    def __init__(self, robot: RobotModel, q: np.ndarray, data: pin.Data | None = None) -> None:
        """``data``: pinocchio data this configuration takes over (a loop that builds one
        configuration per step passes one it owns, sparing ``createData`` in the hot loop;
        it must not use that data for anything else meanwhile). None: a new
        one of its own, as pink copies its data ("less error-prone for newcomers")."""
        self.robot = robot
        self.q = np.array(q, dtype=float)
        self.q.setflags(write=False)
        model = robot.model
        self.data = data = model.createData() if data is None else data
        # One pass: joint placements and joint Jacobians, then frames read from them.
        pin.computeJointJacobians(model, data, self.q)
        self.base_T_tcp = pin.updateFramePlacement(model, data, robot.tcp_id).homogeneous
        self.J_tcp = pin.getFrameJacobian(model, data, robot.tcp_id, _WORLD)
        self._frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def tcp_position(self) -> np.ndarray:
        return self.base_T_tcp[:3, 3]

    @property
    def tool_axis(self) -> np.ndarray:
        """The TCP z axis (brush direction) in the base frame."""
        return self.base_T_tcp[:3, 2]

    def frame_jacobian(self, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Jacobian (6 x 6, base axes) and origin [m] of a frame, computed once per step."""
        cached = self._frames.get(frame_id)
        if cached is None:
            model, data = self.robot.model, self.data
            J = pin.getFrameJacobian(model, data, frame_id, _WORLD)
            cached = (J, pin.updateFramePlacement(model, data, frame_id).translation.copy())
            self._frames[frame_id] = cached
        return cached

    def projected_point_jacobian(
        self, frame_id: int, point: np.ndarray, n: np.ndarray | Sequence[float]
    ) -> np.ndarray:
        """Row ``n^T J_p`` (6,) of a point fixed to a frame, along a direction ``n``.

        ``n^T (v_o + w x r) = [n; r x n]^T [v_o; w]`` with ``r = p - o``: one mat-vec.
        """
        J, origin = self.frame_jacobian(frame_id)
        # Python floats: the same IEEE products as numpy scalars', a few us less a row.
        rx, ry, rz = (point - origin).tolist()
        nx, ny, nz = n.tolist() if isinstance(n, np.ndarray) else n
        w = np.array([nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx])
        return w @ J
