"""Speed and quality of the retiming stage: ``python -m benchmarks.micro.retime``.

* cost vs gridpoints: one segment retimed with 100, 1000, 10000 gridpoints, and the fitted
  exponent of ``time ~ N^p`` (linear is ``p ~ 1``);
* a synthetic 300-stroke drawing (about 1200 segments) retimed end to end [s];
* its cycle time against the constant-joint-speed baseline on the same paths (ratio), both
  the trapezoid-free one (speed jumps at segment ends: infeasible, so faster than possible on
  short moves) and the feasible trapezoid
  (:func:`benchmarks.studies.timing_baselines.constant_speed`).

Prints medians of ``--repeats`` runs as JSON. The plan builders here (straight IK strokes
on the default cell) are also what the planner tests use.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import statistics
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from benchmarks.studies.timing_baselines import constant_speed
from planner.retime import GridPolicy, RetimeSettings, gridpoints, joint_path, retime
from planner.types import JointPlan, PathSegment
from robot.cell import Cell, default_cell
from robot.ik import ToolIK
from robot.kinematics import fk
from robot.model import RobotModel
from robot.reach import tool_down_poses
from strokes.types import Drawing, Stroke

logger = logging.getLogger(__name__)

#: A comfortable elbow-up, wrist-down seed over the default canvas [rad].
Q_SEED = np.array([0.0, 0.35, 0.25, 0.0, 0.95, 0.0])
#: Hover height of approach/retreat/travel above the canvas [m].
HOVER = 0.03


def robot_for(cell: Cell) -> RobotModel:
    """The robot model carrying the cell's brush and payload."""
    return RobotModel.for_cell(cell)


def ik_track(
    robot: RobotModel,
    cell: Cell,
    points: np.ndarray,
    heights: np.ndarray,
    seed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint waypoints (nearest IK branch to the previous one) and TCP positions [m] for canvas
    ``points`` (n, 2) [m] lifted by ``heights`` (n,) [m], brush upright, spin 0."""
    solver = ToolIK(robot.brush.flange_T_tcp)
    qs = np.empty((len(points), 6))
    tcp = np.empty((len(points), 3))
    q = np.asarray(seed, dtype=float)
    for i, (p, h) in enumerate(zip(points, heights, strict=True)):
        pose = tool_down_poses(cell.base_T_canvas, p, float(h))[0]
        sols = solver.solve(pose, q.tolist())
        if len(sols) == 0:
            raise ValueError(f"canvas point {p} at height {h} is out of reach")
        q = sols[0]
        qs[i] = q
        tcp[i] = pose[:3, 3]
    return qs, tcp


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polyline at (at most) ``spacing`` [m], vertices kept."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def stroke_segments(
    robot: RobotModel,
    cell: Cell,
    index: int,
    points: np.ndarray,
    seed: np.ndarray,
    spacing: float = 0.001,
    hover: float = HOVER,
    approach_points: int = 8,
) -> list[PathSegment]:
    """Approach (straight down), paint (``points`` at ``spacing``) and retreat segments."""
    path = resample_polyline(np.asarray(points, dtype=float), spacing)
    down = np.linspace(hover, 0.0, approach_points)
    qa, pa = ik_track(robot, cell, np.repeat(path[:1], approach_points, 0), down, seed)
    qp, pp = ik_track(robot, cell, path, np.zeros(len(path)), qa[-1])
    qr, pr = ik_track(robot, cell, np.repeat(path[-1:], approach_points, 0), down[::-1], qp[-1])
    qp[0], qr[0] = qa[-1], qp[-1]  # junctions meet exactly
    press_a = down <= 0.0
    return [
        PathSegment("approach", index, qa, pa, press_a),
        PathSegment("paint", index, qp, pp, np.ones(len(path), dtype=bool)),
        PathSegment("retreat", index, qr, pr, press_a[::-1]),
    ]


def travel_segment(robot: RobotModel, q0: np.ndarray, q1: np.ndarray) -> PathSegment:
    """A straight joint-space move (waypoints every 0.05 rad), brush clear of the canvas."""
    n = max(2, math.ceil(float(np.linalg.norm(q1 - q0)) / 0.05) + 1)
    q = q0 + (q1 - q0) * np.linspace(0.0, 1.0, n)[:, None]
    tcp = np.array([fk(robot, qi)[:3, 3] for qi in q])
    return PathSegment("travel", None, q, tcp, np.zeros(n, dtype=bool))


def plan_from_strokes(
    robot: RobotModel, cell: Cell, strokes: list[np.ndarray], spacing: float = 0.001
) -> JointPlan:
    """A JointPlan painting each polyline (canvas frame [m]) in order, with travel between."""
    segments: list[PathSegment] = []
    seed = Q_SEED
    for k, pts in enumerate(strokes):
        segs = stroke_segments(robot, cell, k, pts, seed, spacing)
        if segments:
            segments.append(travel_segment(robot, segments[-1].q[-1], segs[0].q[0]))
        segments.extend(segs)
        seed = segs[-1].q[-1]
    drawing = Drawing(
        cell.canvas.width, cell.canvas.height, tuple(Stroke(p, 0.004) for p in strokes)
    )
    return JointPlan(drawing=drawing, cell=cell, segments=tuple(segments))


def random_strokes(n: int, cell: Cell, seed: int = 0) -> list[np.ndarray]:
    """``n`` random arcs (1-6 cm, curvature up to 40 1/m) inside the canvas, 5 mm margin."""
    rng = np.random.default_rng(seed)
    w, h, m = cell.canvas.width, cell.canvas.height, 0.005
    out: list[np.ndarray] = []
    while len(out) < n:
        length = rng.uniform(0.01, 0.06)
        kappa = rng.uniform(-40.0, 40.0)
        heading = rng.uniform(0, 2 * np.pi)
        u = np.linspace(0.0, length, 13)
        ang = heading + kappa * u
        d = np.column_stack([np.cos(ang), np.sin(ang)]) * (length / 12)
        pts = rng.uniform([m, m], [w - m, h - m]) + np.concatenate([[[0, 0]], np.cumsum(d, 0)])[:-1]
        if np.all(pts >= m) and np.all(pts <= [w - m, h - m]):
            out.append(pts)
    return out


def synthetic_plan(n_strokes: int = 300, seed: int = 0) -> tuple[JointPlan, RobotModel]:
    """A drawing of ``n_strokes`` random arcs on the default cell, as a JointPlan."""
    cell = default_cell()
    robot = robot_for(cell)
    return plan_from_strokes(robot, cell, random_strokes(n_strokes, cell, seed)), robot


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def run(
    n_strokes: int = 300, repeats: int = 5, grids: tuple[int, ...] = (100, 1000, 10000)
) -> dict:
    """All figures of the benchmark (see the module docstring)."""
    cell = default_cell()
    robot = robot_for(cell)
    results: dict[str, object] = {}
    # One long stroke (a 25 cm line across the canvas) for the grid scaling.
    line = np.array([[0.02, 0.05], [0.27, 0.16]])
    one = plan_from_strokes(robot, cell, [line])
    paint = JointPlan(one.drawing, one.cell, (one.segments[1],))
    times = []
    for n in grids:
        fixed = RetimeSettings(grid=GridPolicy(fixed=n))
        times.append(_median_time(partial(retime, paint, robot, fixed), repeats))
    slope = float(np.polyfit(np.log(grids), np.log(times), 1)[0])
    results["grid_seconds"] = dict(zip(map(str, grids), times, strict=True))
    results["grid_exponent"] = slope  # fit over all sizes (fixed overhead flattens it)
    results["grid_exponent_largest"] = float(
        np.log(times[-1] / times[-2]) / np.log(grids[-1] / grids[-2])
    )
    results["grid_us_per_point_largest"] = times[-1] / grids[-1] * 1e6

    t0 = time.perf_counter()
    plan, _ = synthetic_plan(n_strokes)
    results["build_plan_seconds"] = time.perf_counter() - t0
    results["segments"] = len(plan.segments)
    settings = RetimeSettings()
    results["gridpoints_total"] = _gridpoints(plan, robot, settings)
    traj = retime(plan, robot, settings)
    results["retime_seconds"] = _median_time(lambda: retime(plan, robot, settings), repeats)
    base = constant_speed(plan, robot, settings)
    results["samples"] = len(traj)
    results["cycle_time_toppra"] = traj.duration
    results["cycle_time_constant_speed"] = base.duration
    results["cycle_time_ratio"] = traj.duration / base.duration
    paint_t = sum(s.t_end - s.t_start for s in traj.segments if s.kind == "paint")
    paint_b = sum(s.t_end - s.t_start for s in base.segments if s.kind == "paint")
    travel_t = sum(s.t_end - s.t_start for s in traj.segments if s.kind == "travel")
    travel_b = sum(s.t_end - s.t_start for s in base.segments if s.kind == "travel")
    results["paint_time_ratio"] = paint_t / paint_b
    results["travel_time_ratio"] = travel_t / travel_b
    ramped = constant_speed(plan, robot, settings, ramps=True)
    results["cycle_time_trapezoid"] = ramped.duration
    results["cycle_time_ratio_trapezoid"] = traj.duration / ramped.duration
    v, a, tau = settings.limits(robot)
    results["max_velocity_ratio"] = float(np.max(np.abs(traj.qd) / v))
    results["max_acceleration_ratio"] = float(np.max(np.abs(traj.qdd) / a))
    results["max_torque_ratio"] = float(np.max(np.abs(traj.tau) / tau))
    return results


def _gridpoints(plan: JointPlan, robot: RobotModel, settings: RetimeSettings) -> int:
    total = 0
    for seg in plan.segments:
        path, _, _ = joint_path(seg.q)
        if path is not None:
            total += len(gridpoints(settings.grid, path))
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strokes", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    results = run(args.strokes, args.repeats)
    results = {"python": platform.python_version(), **results}
    print(json.dumps(results, indent=2))  # the benchmark's report is its output
    # Quality the benchmark asserts: within the limits (1 %), never slower than a feasible
    # constant-speed trapezoid on the same paths.
    bad = [
        k
        for k in ("max_velocity_ratio", "max_acceleration_ratio", "max_torque_ratio")
        if results[k] > 1.01
    ]
    if results["cycle_time_ratio_trapezoid"] > 1.0 + 1e-6:
        bad.append("cycle_time_ratio_trapezoid")
    if bad:
        raise SystemExit(f"quality check failed: {', '.join(bad)}")


if __name__ == "__main__":
    main()


__all__ = [
    "HOVER",
    "Q_SEED",
    "ik_track",
    "plan_from_strokes",
    "random_strokes",
    "robot_for",
    "run",
    "stroke_segments",
    "synthetic_plan",
    "travel_segment",
]
