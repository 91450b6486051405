"""Baselines, each producing a :class:`~planner.types.JointPlan` and a timed trajectory that
go through the same validator as paintplan's.

1. ``dls``: per-waypoint numerical IK (damped least squares, iterated from the previous
   solution; joint limits by clipping only; no collision model) on paintplan's Cartesian
   waypoints, timed at a constant joint speed per segment without ramps
   (:func:`benchmarks.studies.timing_baselines.constant_speed`, ``ramps=False``): what a
   first attempt does.
2. ``cvxpy``: paintplan's own planner with the QP re-formulated and solved by cvxpy at every
   step (``PlanSettings(qp_backend="cvxpy")``), retimed like paintplan.
3. ``closed_form``: the closed-form IK per waypoint with branch continuity (the solution
   nearest to the previous one), one spin for the whole drawing (paintplan's rest pose's),
   retimed by TOPP-RA (:func:`planner.retime.retime`).
4. ``pink``: pink's ``solve_ik`` (DAQP) per waypoint: a ``FrameTask`` on the TCP with zero
   cost on the spin about the brush axis, a light ``PostureTask``, ``ConfigurationLimit`` and
   ``VelocityLimit``; no collision avoidance; retimed by TOPP-RA. Optional (``pin-pink``).

Baselines 1, 3 and 4 re-solve the joint path of every segment of a paintplan plan (its
``tcp`` reference rows; the tool axis of paintplan's waypoint, i.e. canvas -z while
painting) and keep its skipped parts: they inherit paintplan's decisions about what can be
painted and change only how each waypoint is reached.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np

from benchmarks.studies.timing_baselines import constant_speed
from planner.ik.configuration import Configuration
from planner.path.plan import plan_drawing
from planner.path.seed import tool_pose
from planner.retime import RetimeSettings, retime
from planner.settings import PlanSettings
from planner.types import JointPlan, PathSegment, Trajectory
from robot.cell import Cell
from robot.ik import ToolIK
from robot.kinematics import fk_batch
from robot.model import RobotModel
from strokes.types import Drawing

__all__ = [
    "BASELINES",
    "BaselineRun",
    "dls_ik",
    "has_pink",
    "replan_waypoints",
    "run_closed_form",
    "run_cvxpy",
    "run_dls",
    "run_pink",
    "tool_axes",
]

T = TypeVar("T")

#: Stop iterating once the TCP is this close to its waypoint [m] ...
POSITION_TOL = 1e-6
#: ... and the tool axis within this angle of its target [rad].
AXIS_TOL = 1e-5


@dataclass
class BaselineRun:
    """A baseline's plan and timed trajectory, its stage times [s] and notes."""

    plan: JointPlan
    trajectory: Trajectory
    timings: dict[str, float]
    notes: list[str] = field(default_factory=list)


def has_pink() -> bool:
    """True when the optional ``pin-pink`` package can be imported."""
    return importlib.util.find_spec("pink") is not None


def robot_for(cell: Cell) -> RobotModel:
    return RobotModel.for_cell(cell)


def tool_axes(q: np.ndarray, cell: Cell) -> np.ndarray:
    """(n, 3) brush axes (TCP z) in the base frame at configurations ``q`` (n, 6)."""
    flange = fk_batch(q)[5]
    return np.einsum("nij,j->ni", flange[:, :3, :3], cell.brush.flange_T_tcp[:3, 2])


def dls_ik(
    robot: RobotModel,
    q0: np.ndarray,
    target: np.ndarray,
    axis: np.ndarray,
    damping: float = 1e-2,
    iterations: int = 50,
) -> tuple[np.ndarray, bool]:
    r"""Damped least squares from ``q0`` to TCP ``target`` [m] with the brush along ``axis``.

    .. math::

        \Delta q = J^T (J J^T + \lambda^2 I)^{-1} e, \quad
        J = \begin{bmatrix} J_v \\ -[z]_\times J_\omega \end{bmatrix}, \quad
        e = \begin{bmatrix} p^* - p \\ z^* - z \end{bmatrix},

    (the spin about ``z`` is free), ``q`` clipped to the joint range after every step.
    Returns the configuration and whether it converged.
    """
    q = np.array(q0, dtype=float)
    lam2 = damping**2
    for _ in range(iterations):
        conf = Configuration(robot, q)
        z = conf.tool_axis
        e = np.concatenate([target - conf.tcp_position, axis - z])
        if np.linalg.norm(e[:3]) < POSITION_TOL and np.linalg.norm(e[3:]) < AXIS_TOL:
            return q, True
        Jw = conf.J_tcp[3:]
        Jz = -np.cross(z[:, None], Jw, axis=0)  # -[z]_x J_w, column by column
        J = np.vstack([conf.J_tcp[:3], Jz])
        q = np.clip(
            q + J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e), robot.q_min, robot.q_max
        )
    conf = Configuration(robot, q)
    ok = np.linalg.norm(target - conf.tcp_position) < POSITION_TOL * 10
    return q, bool(ok)


def replan_waypoints(
    plan: JointPlan,
    solve: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, bool]],
) -> tuple[JointPlan, int]:
    """Re-solve every waypoint of ``plan`` in order with ``solve(q_prev, tcp, axis) -> (q,
    ok)``, starting from the plan's first configuration (each segment starts where the
    previous one ended); the number of failed waypoints (kept where the solver left them)
    is returned with the new plan."""
    q = plan.segments[0].q[0].copy()
    failures = 0
    segments: list[PathSegment] = []
    for seg in plan.segments:
        axes = tool_axes(seg.q, plan.cell)
        qs = np.empty_like(seg.q)
        for i, (p, z) in enumerate(zip(seg.tcp, axes, strict=True)):
            if i == 0 and segments:
                qs[0] = q  # segments meet where the previous one ended
                continue
            q, ok = solve(q, p, z)
            failures += not ok
            qs[i] = q
        segments.append(PathSegment(seg.kind, seg.stroke, qs, seg.tcp, seg.press))
    return replace(plan, segments=tuple(segments), timings={}), failures


def _timed(fn: Callable[[], T]) -> tuple[T, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def run_dls(plan: JointPlan, retime_settings: RetimeSettings) -> BaselineRun:
    """Baseline 1: DLS per waypoint, constant joint speed without ramps."""
    robot = robot_for(plan.cell)
    (new, failures), t_plan = _timed(
        lambda: replan_waypoints(plan, lambda q, p, z: dls_ik(robot, q, p, z))
    )
    traj, t_time = _timed(lambda: constant_speed(new, robot, retime_settings, ramps=False))
    notes = [f"{failures} waypoints not converged"] if failures else []
    return BaselineRun(new, traj, {"plan": t_plan, "retime": t_time}, notes)


def run_closed_form(plan: JointPlan, retime_settings: RetimeSettings) -> BaselineRun:
    """Baseline 3: closed-form IK nearest the previous solution, one spin, TOPP-RA."""
    robot = robot_for(plan.cell)
    ik = ToolIK(plan.cell.brush.flange_T_tcp)
    # The spin of paintplan's rest pose: the brush x axis there, kept for every waypoint.
    home = plan.segments[0].q[0]
    flange = fk_batch(home[None])[5][0]
    x_ref = flange[:3, :3] @ plan.cell.brush.flange_T_tcp[:3, 0]

    def solve(q: np.ndarray, p: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, bool]:
        sols = ik.solve(tool_pose(p, z, x_ref), q)
        if len(sols) == 0:
            return q, False
        return np.asarray(sols[0], dtype=float), True

    (new, failures), t_plan = _timed(lambda: replan_waypoints(plan, solve))
    traj, t_time = _timed(lambda: retime(new, robot, retime_settings))
    notes = [f"{failures} waypoints without an IK solution"] if failures else []
    return BaselineRun(new, traj, {"plan": t_plan, "retime": t_time}, notes)


def run_cvxpy(
    drawing: Drawing, cell: Cell, settings: PlanSettings, retime_settings: RetimeSettings
) -> BaselineRun:
    """Baseline 2: paintplan's planner with every QP step solved by cvxpy."""
    cv = replace(settings, qp_backend="cvxpy")
    new, t_plan = _timed(lambda: plan_drawing(drawing, cell, cv))
    traj, t_time = _timed(lambda: retime(new, robot_for(cell), retime_settings))
    notes = [f"{len(new.skipped)} skipped parts"] if new.skipped else []
    return BaselineRun(new, traj, {"plan": t_plan, "retime": t_time}, notes)


class PinkIK:
    """pink's differential IK toward one waypoint at a time (no collision model)."""

    def __init__(self, robot: RobotModel, posture_cost: float = 1e-3, iterations: int = 20):
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self.pink = pink
        self.robot = robot
        self.frame = FrameTask("tcp", position_cost=1.0, orientation_cost=[1.0, 1.0, 0.0])
        self.posture = PostureTask(cost=posture_cost)
        self.limits = [ConfigurationLimit(robot.model), VelocityLimit(robot.model)]
        self.iterations = iterations

    def target(self, q: np.ndarray, p: np.ndarray, z: np.ndarray) -> object:
        """The pinocchio SE3 target: ``p``, brush along ``z``, spin of configuration ``q``."""
        import pinocchio as pin

        conf = Configuration(self.robot, q)
        T = tool_pose(p, z, conf.base_T_tcp[:3, 0])
        return pin.SE3(T[:3, :3], T[:3, 3])

    def step(self, q: np.ndarray, p: np.ndarray, z: np.ndarray, dt: float) -> np.ndarray:
        """One ``solve_ik`` step from ``q``: the new configuration."""
        import pinocchio as pin

        model = self.robot.model
        conf = self.pink.Configuration(model, self.robot.data, q, copy_data=False)
        self.frame.set_target(self.target(q, p, z))
        v = self.pink.solve_ik(
            conf, [self.frame, self.posture], dt, solver="daqp", limits=self.limits,
            safety_break=False,
        )  # fmt: skip
        return np.asarray(pin.integrate(model, q, v * dt))

    def solve(self, q0: np.ndarray, p: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, bool]:
        """Iterate :meth:`step` until the TCP is on ``p`` with the brush along ``z``."""
        q = np.array(q0, dtype=float)
        conf = Configuration(self.robot, q)
        dt = max(float(np.linalg.norm(p - conf.tcp_position)) / 0.05, 1e-3)
        self.posture.set_target(q0)
        for _ in range(self.iterations):
            conf = Configuration(self.robot, q)
            if (
                np.linalg.norm(conf.tcp_position - p) < POSITION_TOL
                and np.linalg.norm(conf.tool_axis - z) < AXIS_TOL
            ):
                return q, True
            q = self.step(q, p, z, dt)
        conf = Configuration(self.robot, q)
        return q, bool(np.linalg.norm(conf.tcp_position - p) < 10 * POSITION_TOL)


def run_pink(plan: JointPlan, retime_settings: RetimeSettings) -> BaselineRun:
    """Baseline 4: pink + DAQP per waypoint (no collisions), TOPP-RA."""
    robot = robot_for(plan.cell)
    solver = PinkIK(robot)
    (new, failures), t_plan = _timed(lambda: replan_waypoints(plan, solver.solve))
    traj, t_time = _timed(lambda: retime(new, robot, retime_settings))
    notes = [f"{failures} waypoints not converged"] if failures else []
    return BaselineRun(new, traj, {"plan": t_plan, "retime": t_time}, notes)


#: Baseline names in report order, with what they are.
BASELINES: dict[str, str] = {
    "dls": "1: DLS IK per waypoint, constant joint speed",
    "cvxpy": "2: paintplan's QP solved by cvxpy",
    "closed_form": "3: closed-form IK per waypoint, TOPP-RA",
    "pink": "4: pink solve_ik + DAQP per waypoint, TOPP-RA",
}
