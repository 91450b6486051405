"""Reachability of a cell, and the one set of margins every stage of planning shares.

:class:`Margins` states the clearance, joint and wrist margins once: the planner's seeder
and tracker (velocity dampers, diagnosis) and this module's reach check all read them,
and the validator checks the cell's ``clearance`` they keep above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot import irb120
from robot.cell import Cell
from robot.collision import CollisionModel
from robot.errors import ConfigError
from robot.ik import ik
from robot.model import RobotModel


@dataclass(frozen=True)
class Margins:
    """What a configuration must keep to count as feasible, for every planning stage.

    Attributes:
        clearance: smallest distance of any checked pair [m]: the cell's, which the
            validator checks.
        buffer: kept above ``clearance`` by the start search and the tracker's velocity
            dampers [m], so that joint-space moves leaving a tracked path (checked
            against ``clearance`` itself) start free.
        joint: kept from each joint limit [rad].
        wrist: smallest ``|q5|`` [rad]: the distance from the wrist singularity.
    """

    clearance: float = 0.008
    buffer: float = 0.001
    joint: float = math.radians(2.0)
    wrist: float = math.radians(2.0)

    @property
    def safe_distance(self) -> float:
        """``clearance + buffer`` [m]: what a start and every tracked step keep."""
        return self.clearance + self.buffer

    @property
    def min_sin_q5(self) -> float:
        return math.sin(self.wrist)

    def joint_range(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """``(q_min + joint, q_max - joint)`` [rad]."""
        return robot.q_min + self.joint, robot.q_max - self.joint


#: Joint-limit margin a reachable point must keep in the cell check [rad] (5 deg): more
#: than the planner's :attr:`Margins.joint`, so that a canvas this check calls reachable
#: leaves the planner room between the lattice points it samples.
LIMIT_MARGIN = np.deg2rad(5.0)
#: Tilt of the brush tried where upright fails [rad]: half the planner's default 5 deg cone,
#: its first tilt level (planner.path.seed.TILT_FRACTIONS).
TILT = math.radians(2.5)
#: Lean directions tried at :data:`TILT`.
LEANS = 8
#: Spins about the tool axis tried at each point (the spin is free when painting).
SPINS = np.deg2rad(np.arange(0.0, 360.0, 30.0))


def tool_down_poses(
    base_T_surface: np.ndarray,
    point: np.ndarray,
    height: float,
    tilt: float = 0.0,
    lean: float = 0.0,
) -> list[np.ndarray]:
    """TCP poses at ``point`` (surface frame, [m]) lifted by ``height`` along the surface
    normal, tool z along the surface's -z (tilted by ``tilt`` [rad], the tip leaning toward
    surface azimuth ``lean`` [rad]), for each spin in :data:`SPINS`."""
    # Tilting the tool z from -z toward (cos l, sin l, 0): rotate about (sin l, -cos l, 0).
    k = np.array([math.sin(lean), -math.cos(lean), 0.0])
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    tilt_R = np.eye(3) + math.sin(tilt) * K + (1.0 - math.cos(tilt)) * (K @ K)
    poses = []
    for spin in SPINS:
        c, s = np.cos(spin), np.sin(spin)
        # Rx(pi) turns the tool z onto -z of the surface; Rz(spin) is the free spin.
        surface_R_tcp = np.array([[c, -s, 0.0], [-s, -c, 0.0], [0.0, 0.0, -1.0]])
        T = np.eye(4)
        T[:3, :3] = base_T_surface[:3, :3] @ tilt_R @ surface_R_tcp
        T[:3, 3] = (
            base_T_surface[:3, :3] @ np.array([point[0], point[1], height]) + base_T_surface[:3, 3]
        )
        poses.append(T)
    return poses


def reachable_configuration(
    robot: RobotModel,
    base_T_surface: np.ndarray,
    point: np.ndarray,
    height: float,
    collision: CollisionModel | None = None,
    clearance: float = 0.0,
    min_sin_q5: float = 0.0,
    tilted: bool = False,
) -> np.ndarray | None:
    """A configuration with the tool upright over ``point`` or tilted by :data:`TILT`
    (the planner's first tilt level, in :data:`LEANS` directions) when ``tilted``, limits
    kept with :data:`LIMIT_MARGIN`, ``|sin q5| >= min_sin_q5`` and (if ``collision`` is
    given) no pair closer than ``clearance``; ``None`` if there is none."""
    lo = robot.q_min + LIMIT_MARGIN
    hi = robot.q_max - LIMIT_MARGIN
    flange_T_tcp = robot.brush.flange_T_tcp
    axes = [(0.0, 0.0)]
    if tilted:
        axes += [(TILT, 2 * math.pi * j / LEANS) for j in range(LEANS)]
    poses = [T for t, le in axes for T in tool_down_poses(base_T_surface, point, height, t, le)]
    for T in poses:
        for q in ik(T, flange_T_tcp):
            if np.all(q >= lo) and np.all(q <= hi) and abs(math.sin(q[4])) >= min_sin_q5:
                if collision is None:
                    return q
                res = collision.query(q)
                # Not the free bristles: an obstacle lying on the canvas blocks only the strokes
                # under it (the planner skips those; a warning names the obstacle).
                arm = [
                    float(d)
                    for d, n in zip(res.distance, res.names, strict=True)
                    if "bristles" not in n
                ]
                if min(arm) >= clearance:
                    return q
    return None


def check_cell_reachable(cell: Cell, grid: int = 7, hover: float = 0.03) -> None:
    """Raise :class:`ConfigError` unless every point of a ``grid`` x ``grid`` lattice on the
    canvas (corners included) and every pot rim is reachable, near upright, on the surface and
    ``hover`` [m] above it, within the limits with margin and free of collisions.

    The rules are the planner's (:class:`Margins`: the wrist margin and the clearance plus
    the dampers' buffer), with a wider joint margin (:data:`LIMIT_MARGIN`) and the brush
    upright or tilted by :data:`TILT` only (the planner tilts up to its cone), so that a
    start the planner accepts exists at every lattice point, with room between them."""
    robot = RobotModel.for_cell(cell)
    coll = CollisionModel(robot, cell)
    margins = Margins(clearance=cell.clearance)
    c = cell.canvas
    for u in np.linspace(0.0, 1.0, grid):
        for v in np.linspace(0.0, 1.0, grid):
            point = np.array([u * c.width, v * c.height])
            for h in (0.0, hover):
                if (
                    reachable_configuration(
                        robot,
                        c.base_T_canvas,
                        point,
                        h,
                        coll,
                        margins.safe_distance,
                        margins.min_sin_q5,
                        tilted=True,
                    )
                    is None
                ):
                    free = reachable_configuration(robot, c.base_T_canvas, point, h)
                    if free is not None:  # in reach, but something is in the way: say what
                        res = coll.query(free)
                        arm = [
                            float(d) if "bristles" not in n else np.inf
                            for d, n in zip(res.distance, res.names, strict=True)
                        ]
                        k = int(np.argmin(arm))
                        raise ConfigError(
                            "canvas",
                            f"canvas point ({point[0]:.3f}, {point[1]:.3f}) m at height "
                            f"{h:.3f} m is in reach but blocked: {' and '.join(res.names[k])} "
                            f"{max(float(res.distance[k]), 0.0) * 1e3:.0f} mm apart "
                            f"(clearance {cell.clearance * 1e3:.0f} mm)",
                        )
                    raise ConfigError(
                        "canvas",
                        f"canvas point ({point[0]:.3f}, {point[1]:.3f}) m at height {h:.3f} m "
                        "is out of reach with the brush near upright "
                        "(move canvas.origin or shrink it)",
                    )
    for i, pot in enumerate(cell.pots):
        T = np.eye(4)
        T[:3, 3] = pot.rim_center
        if reachable_configuration(robot, T, np.zeros(2), hover) is None:
            raise ConfigError(
                f"pots[{i}].base", f"pot {pot.color} at {list(pot.base)} is out of reach"
            )


def paint_speed_limit(cell: Cell, grid: int = 3, directions: int = 8) -> float:
    """The TCP speed [m/s] the arm keeps along the canvas everywhere on it: the least, over
    a ``grid`` x ``grid`` of canvas points (the tool upright, from 10 % to 90 % of each side)
    and ``directions`` directions in the canvas plane, of the fastest the joints allow.

    At a point, a TCP velocity ``v u`` along unit ``u`` with the tool axis kept (spin free)
    needs the joint rates ``qd = v J5^+ [u; 0; 0]``, ``J5`` the TCP position rows and the
    tool's x and y angular rows of the Jacobian; the joint limits allow
    ``v <= min_j vmax_j / |(J5^+ [u; 0; 0])_j|``. A paint speed above this limit is one the
    arm cannot hold along every stroke.
    """
    from robot.kinematics import fk_jacobian

    robot = RobotModel.for_cell(cell)
    vmax = np.asarray(irb120.VELOCITY_LIMITS, dtype=float)
    R = cell.base_T_canvas[:3, :3]
    angles = np.linspace(0.0, np.pi, directions, endpoint=False)  # +u and -u alike
    along = (R @ np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])).T
    tcp = robot.model.getFrameId("tcp")
    best = math.inf
    for fx in np.linspace(0.1, 0.9, grid):
        for fy in np.linspace(0.1, 0.9, grid):
            point = np.array([fx * cell.canvas.width, fy * cell.canvas.height])
            q = reachable_configuration(robot, cell.base_T_canvas, point, 0.0)
            if q is None:
                continue
            T, J = fk_jacobian(robot, q, tcp)
            J5 = np.vstack([J[:3], (T[:3, :3].T @ J[3:])[:2]])
            rates = np.linalg.pinv(J5)[:, :3] @ along.T  # (6, directions) per unit speed
            best = min(best, float(np.min(np.min(vmax[:, None] / np.abs(rates), axis=0))))
    return best
