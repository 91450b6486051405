"""The NLP refinement keeps every painting constraint and smooths the QP's joint paths.

Checks are independent of casadi: FK by the numpy DH product of ``robot.model.dh_chain``,
clearance by exact fcl queries, validity by ``planner.check`` after retiming.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from planner.geometry import segment_distance
from planner.path.plan import plan_drawing
from planner.path.refine import (
    RefineResult,
    SegmentRefiner,
    curvature_cost,
    refine_plan,
    refine_segment,
    tcp_points,
)
from planner.settings import PlanSettings
from planner.types import JointPlan, PathSegment
from robot.cell import Cell, default_cell
from robot.collision import CollisionModel
from robot.kinematics import fk
from robot.model import RobotModel, dh_chain
from strokes.types import Drawing, Stroke

SETTINGS = PlanSettings()


def _tcp_by_dh(q: np.ndarray, flange_T_tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP position and brush axis by the DH product, one configuration at a time."""
    T = np.eye(4)
    for A in dh_chain(q):
        T = T @ A
    T = T @ flange_T_tcp
    return T[:3, 3], T[:3, 2]


@pytest.fixture(scope="module")
def cell() -> Cell:
    return default_cell()


@pytest.fixture(scope="module")
def robot(cell: Cell) -> RobotModel:
    return RobotModel.for_cell(cell)


@pytest.fixture(scope="module")
def collision(robot: RobotModel, cell: Cell) -> CollisionModel:
    return CollisionModel(robot, cell)


@pytest.fixture(scope="module")
def plan(cell: Cell) -> JointPlan:
    t = np.linspace(0.0, 0.8 * np.pi, 16)
    arc = np.column_stack([0.15 + 0.03 * np.cos(t), 0.10 + 0.02 * np.sin(t)])
    drawing = Drawing(0.297, 0.21, (Stroke(arc, 0.002),))
    return plan_drawing(drawing, cell, SETTINGS)


@pytest.fixture(scope="module")
def paint(plan: JointPlan) -> PathSegment:
    return next(s for s in plan.segments if s.kind == "paint")


@pytest.fixture(scope="module")
def refined(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> RefineResult:
    return refine_segment(paint, robot, cell, SETTINGS, collision)


def test_refinement_is_accepted_and_lowers_the_curvature(
    refined: RefineResult, paint: PathSegment
) -> None:
    assert refined.accepted, refined.reason
    assert refined.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert refined.cost_before == pytest.approx(curvature_cost(paint.q))
    assert refined.cost_after == pytest.approx(curvature_cost(refined.q))
    assert refined.cost_after < refined.cost_before
    assert refined.q.shape == paint.q.shape


def test_endpoints_unchanged(refined: RefineResult, paint: PathSegment) -> None:
    np.testing.assert_array_equal(refined.q[0], paint.q[0])
    np.testing.assert_array_equal(refined.q[-1], paint.q[-1])


def test_tcp_stays_on_the_stroke(
    refined: RefineResult, paint: PathSegment, robot: RobotModel
) -> None:
    """Waypoints and joint-space chord midpoints within half the tracking tolerance (the
    tracker's own rule), by an FK independent of casadi."""
    half = 0.5 * SETTINGS.tracking_tolerance
    T = robot.brush.flange_T_tcp
    q, ref = refined.q, paint.tcp
    for k in range(len(q)):
        p, _ = _tcp_by_dh(q[k], T)
        assert np.linalg.norm(p - ref[k]) <= half
    for k in range(len(q) - 1):
        p, _ = _tcp_by_dh(0.5 * (q[k] + q[k + 1]), T)
        assert segment_distance(p, ref[k], ref[k + 1]) <= half
    assert refined.max_tcp_error <= half and refined.max_midpoint_error <= half


def test_tilt_cone_and_joint_limits(refined: RefineResult, robot: RobotModel, cell: Cell) -> None:
    axis = -cell.base_T_canvas[:3, 2]
    T = robot.brush.flange_T_tcp
    q = refined.q
    mids = 0.5 * (q[1:] + q[:-1])
    for qk in np.vstack([q, mids]):
        _, z = _tcp_by_dh(qk, T)
        assert z @ axis >= math.cos(SETTINGS.tilt_tolerance)
    m = SETTINGS.joint_margin
    assert np.all(q >= robot.q_min + m - 1e-9)
    assert np.all(q <= robot.q_max - m + 1e-9)


def test_clearance_kept(refined: RefineResult, collision: CollisionModel, cell: Cell) -> None:
    for qk in refined.q:
        assert float(np.min(collision.query(qk).distance)) >= cell.clearance


def test_casadi_fk_matches_pinocchio(
    robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(robot.q_min, robot.q_max, size=(20, 6))
    refiner = SegmentRefiner(robot, cell, SETTINGS, collision)
    fn = refiner._pose  # the symbolic DH product the NLP uses
    p_np, z_np = tcp_points(q, robot.brush.flange_T_tcp)
    for k in range(len(q)):
        T = fk(robot, q[k], "tcp")
        p, z = (np.array(v).ravel() for v in fn(q[k]))
        np.testing.assert_allclose(p, T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(z, T[:3, 2], atol=1e-12)
        np.testing.assert_allclose(p_np[k], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(z_np[k], T[:3, 2], atol=1e-12)


def test_clearance_rows_match_finite_differences(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    """The linearised row's gradient is the distance's derivative (seeded random directions).

    Central differences with a 1 mrad step: fcl's GJK (capsule-box pairs) is noisy at the
    1e-7 m level, which swamps smaller steps; capsule-capsule pairs agree to 1e-9.
    """
    refiner = SegmentRefiner(robot, cell, SETTINGS, collision)
    k = len(paint.q) // 2
    q0 = paint.q[k]
    G, h, dmin = refiner.clearance_rows(paint.q[k : k + 1])
    res = collision.query(q0)
    assert dmin[0] == pytest.approx(float(np.min(res.distance)))
    rows = [j for j in range(G.shape[1]) if np.any(G[0, j])]
    assert rows, "expected a pair within the influence distance on the canvas"
    order = [i for i in np.argsort(res.distance) if collision.object_frame(res.names[i][0]) >= 0
             or collision.object_frame(res.names[i][1]) >= 0]  # fmt: skip
    rng = np.random.default_rng(7)
    eps = 1e-3
    for j in rows:
        idx = order[j]
        for _ in range(3):
            v = rng.normal(size=6)
            v /= np.linalg.norm(v)
            d_plus = collision.query(q0 + eps * v).distance[idx]
            d_minus = collision.query(q0 - eps * v).distance[idx]
            fd = (d_plus - d_minus) / (2 * eps)
            assert G[0, j] @ v == pytest.approx(fd, abs=5e-4)


def test_short_path_is_left_alone(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    seg = replace(paint, q=paint.q[:2], tcp=paint.tcp[:2], press=paint.press[:2])
    res = refine_segment(seg, robot, cell, SETTINGS, collision)
    assert not res.accepted and res.reason == "too short"
    np.testing.assert_array_equal(res.q, seg.q)


def test_refine_plan_replaces_only_paint_paths(plan: JointPlan) -> None:
    results: list[RefineResult] = []
    out = refine_plan(plan, results=results)
    assert len(out.segments) == len(plan.segments)
    assert len(results) == sum(s.kind == "paint" for s in plan.segments)
    for a, b in zip(plan.segments, out.segments, strict=True):
        assert a.kind == b.kind and a.stroke == b.stroke
        np.testing.assert_array_equal(a.tcp, b.tcp)
        np.testing.assert_array_equal(a.press, b.press)
        if a.kind != "paint":
            assert b is a
    # Segments still meet end to end.
    for s0, s1 in zip(out.segments[:-1], out.segments[1:], strict=True):
        np.testing.assert_allclose(s0.q[-1], s1.q[0], atol=1e-12)
    assert out.timings["refine_segments"] == len(results)
    assert out.timings["refine_accepted"] == sum(r.accepted for r in results)


def test_solver_is_built_once_and_reused(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    """The NLP is parametric: a second refinement reuses the solver and gives the same path."""
    first = refine_segment(paint, robot, cell, SETTINGS, collision)
    again = refine_segment(paint, robot, cell, SETTINGS, collision)
    assert again.build_time == 0.0
    np.testing.assert_allclose(again.q, first.q, atol=1e-12)


def test_built_problem_is_inspectable_and_its_warm_start_feasible(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    """build -> solve: the problem carries the QP path, its rows and a solver whose bounds
    hold the warm start (the NLP's own constraint function, evaluated at the QP path)."""
    refiner = SegmentRefiner(robot, cell, SETTINGS, collision)
    problem = refiner.build(paint)
    n = len(paint.q)
    assert problem.nlp is not None and problem.nlp.size >= n
    assert problem.G.shape == (n, refiner.options.pairs_per_waypoint, 6)
    np.testing.assert_array_equal(problem.q0, paint.q)
    args = refiner.window_arguments(
        problem.nlp.size, paint.q, paint.q, paint.tcp, problem.G, problem.h, pin_start=1
    )
    assert np.all(args["lbx"] <= args["x0"]) and np.all(args["x0"] <= args["ubx"])
    g = np.array(problem.nlp.solver.get_function("nlp_g")(args["x0"], args["p"])).ravel()
    assert np.all(args["lbg"] - 1e-9 <= g) and np.all(g <= args["ubg"] + 1e-9)
    solved = refiner.solve(problem)
    np.testing.assert_array_equal(solved.q, refiner.refine(paint).q)


def test_a_short_path_builds_no_solver(
    paint: PathSegment, robot: RobotModel, cell: Cell, collision: CollisionModel
) -> None:
    refiner = SegmentRefiner(robot, cell, SETTINGS, collision)
    short = replace(paint, q=paint.q[:3], tcp=paint.tcp[:3], press=paint.press[:3])
    problem = refiner.build(short)
    assert problem.nlp is None
    result = refiner.solve(problem)
    assert result.reason == "too short" and not result.accepted


def test_solver_cache_is_bounded() -> None:
    from planner.path.refine_nlp import NLP_CACHE_SIZE, build_nlp

    info = build_nlp.cache_info()
    assert info.maxsize == NLP_CACHE_SIZE and info.currsize <= NLP_CACHE_SIZE


def test_refine_plan_reads_the_plans_own_settings(plan: JointPlan, robot: RobotModel) -> None:
    """The plan carries its PlanSettings (typed): refining it checks against those
    tolerances (a tolerance the QP path itself misses rejects every refinement)."""
    assert plan.settings == SETTINGS
    ok: list[RefineResult] = []
    refine_plan(plan, robot, results=ok)
    assert ok and all(r.accepted for r in ok)
    tight = replace(plan, settings=replace(SETTINGS, tracking_tolerance=1e-8))
    rejected: list[RefineResult] = []
    refine_plan(tight, robot, results=rejected)
    assert rejected and all(r.reason in ("tracking", "midpoint") for r in rejected)
