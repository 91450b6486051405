"""The validator: a clean synthetic plan passes, each planted fault is caught on its own,
and its independent pieces (DH FK, distances, Lagrangian) agree with pinocchio and fcl."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from planner.check import JointLimits, Shape, ValidationScene, ValidationSettings, validate
from planner.check.dynamics import inverse_dynamics_batch
from planner.check.fk import fk_batch
from planner.check.geometry import capsule_shape_distance, segment_distance
from planner.types import SegmentTiming, Trajectory
from robot.cell import Box, Cell, default_cell
from robot.dynamics import rnea
from robot.ik import ToolIK
from robot.kinematics import fk
from robot.model import RobotModel
from robot.reach import tool_down_poses
from strokes.types import Drawing, Stroke
from tests.conftest import random_q

DT = 0.004
HOVER = 0.03  # [m] above the canvas
PRESS = 0.0005  # [m] below the surface while painting
WIDTH = 0.0015  # [m] the strokes' width: what the default brush model paints at PRESS


@dataclass
class Case:
    """A synthetic plan: two strokes painted on the default cell's canvas."""

    cell: Cell
    drawing: Drawing
    trajectory: Trajectory

    @property
    def scene(self) -> ValidationScene:
        return ValidationScene.from_cell(self.cell)


def _smooth(u: np.ndarray) -> np.ndarray:
    """Quintic rest-to-rest time scaling ``10u^3 - 15u^4 + 6u^5``."""
    return u**3 * (10 - 15 * u + 6 * u**2)


def make_case(tilt_deg: float = 0.0, cell: Cell | None = None) -> Case:
    """Approach, paint, retreat for two straight strokes, with travel between, sampled at 4 ms.

    Each segment is a straight TCP line (canvas frame, heights above the cell's surface)
    with a quintic rest-to-rest profile; joints by closed-form IK, ``qd`` and ``qdd`` by
    differentiation, ``tau`` by pinocchio RNEA.
    ``tilt_deg`` tilts the brush about the canvas x axis throughout.
    """
    cell = cell or default_cell()
    strokes = (
        Stroke(np.array([[0.10, 0.10], [0.16, 0.10]]), WIDTH),
        Stroke(np.array([[0.16, 0.13], [0.13, 0.13], [0.10, 0.12]]), WIDTH),
    )
    drawing = Drawing(cell.canvas.width, cell.canvas.height, strokes)
    # (kind, stroke, start xyz, end xyz, duration) in the canvas frame.
    plan: list[tuple[str, int | None, np.ndarray, np.ndarray, float]] = []
    prev = None
    for i, s in enumerate(strokes):
        start, end = s.points[0], s.points[-1]
        if prev is not None:
            plan.append(("travel", None, np.r_[prev, HOVER], np.r_[start, HOVER], 0.5))
        plan.append(("approach", i, np.r_[start, HOVER], np.r_[start, -PRESS], 0.3))
        for a, b in zip(s.points[:-1], s.points[1:], strict=True):
            dur = max(0.2, float(np.linalg.norm(b - a)) / 0.06)
            plan.append(("paint", i, np.r_[a, -PRESS], np.r_[b, -PRESS], dur))
        plan.append(("retreat", i, np.r_[end, -PRESS], np.r_[end, HOVER], 0.3))
        prev = end
    T_total = sum(p[4] for p in plan)
    n = int(math.floor(T_total / DT + 1e-9)) + 1
    t = np.arange(n) * DT
    if t[-1] < T_total - 1e-12:
        t = np.r_[t, T_total]
    bounds = np.concatenate([[0.0], np.cumsum([p[4] for p in plan])])
    ik = ToolIK(cell.brush.flange_T_tcp)
    base_T_canvas = cell.base_T_canvas
    c, s_ = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    tilt = np.array([[1, 0, 0, 0], [0, c, -s_, 0], [0, s_, c, 0], [0, 0, 0, 1.0]])
    q = np.zeros((len(t), 6))
    z = np.zeros(len(t))
    label = np.full(len(t), -1)
    seed = None
    segments = []
    for k, tk in enumerate(t):
        j = int(np.clip(np.searchsorted(bounds, tk, side="right") - 1, 0, len(plan) - 1))
        kind, stroke, a, b, dur = plan[j]
        u = _smooth(np.clip((tk - bounds[j]) / dur, 0.0, 1.0))
        p = a + u * (b - a)
        height = p[2] + float(cell.surface.height(p[None, :2])[0])  # above the surface
        pose = tool_down_poses(base_T_canvas, p[:2], height)[0]
        if tilt_deg:
            pose = pose.copy()
            pose[:3, :3] = (
                base_T_canvas[:3, :3] @ tilt[:3, :3] @ base_T_canvas[:3, :3].T @ pose[:3, :3]
            )
        sol = ik.solve(pose, seed)
        q[k] = sol[0]
        seed = q[k]
        z[k] = p[2]
        if stroke is not None and p[2] <= 0.0:
            label[k] = stroke
    for j, (kind, stroke, *_rest) in enumerate(plan):
        segments.append(SegmentTiming(kind, stroke, float(bounds[j]), float(bounds[j + 1])))
    qd = np.asarray(np.gradient(q, t, axis=0, edge_order=2))
    qdd = np.asarray(np.gradient(qd, t, axis=0, edge_order=2))
    robot = RobotModel.for_cell(cell)
    tau = np.array([rnea(robot, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    traj = Trajectory(t, q, qd, qdd, tau, label, tuple(segments))
    return Case(cell, drawing, traj)


@pytest.fixture(scope="module")
def case() -> Case:
    return make_case()


def _with(tr: Trajectory, **arrays: np.ndarray) -> Trajectory:
    return replace(tr, **arrays)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# Clean plan


def test_clean_plan_passes(case: Case) -> None:
    report = validate(case.trajectory, case.drawing, case.scene)
    assert report.ok, [str(v) for v in report.violations]
    assert report.covered_strokes == (0, 1)
    assert report.max_tracking_error < 1e-9
    assert report.max_tilt < 1e-6
    assert report.min_clearance > case.cell.clearance
    assert 0 < report.max_velocity_ratio < 1
    assert 0 < report.max_torque_ratio < 1
    assert report.max_torque_model_error < 1e-6
    assert report.paint_time > 1.0


# ---------------------------------------------------------------------------------------------
# Planted faults, one each


def test_joint_past_its_limit(case: Case) -> None:
    q = case.trajectory.q.copy()
    hi = JointLimits.irb120().position[0, 1]
    q[100:103, 0] = hi + 0.01
    report = validate(_with(case.trajectory, q=q), case.drawing, case.scene)
    assert not report.ok
    hits = [v for v in report.violations if v.kind == "position"]
    assert len(hits) == 1 and hits[0].joint_or_pair == "joint_1" and hits[0].count == 3
    assert hits[0].index in (100, 101, 102) and hits[0].limit == pytest.approx(hi)


def test_torque_spike(case: Case) -> None:
    tau = case.trajectory.tau.copy()
    tau[300, 1] += 200.0
    report = validate(_with(case.trajectory, tau=tau), case.drawing, case.scene)
    kinds = report.kinds()
    assert {"torque", "torque_model"} <= kinds
    v = next(v for v in report.violations if v.kind == "torque")
    assert (v.index, v.joint_or_pair) == (300, "joint_2")
    assert report.max_torque_ratio > 1


def test_model_inconsistent_torque_within_limits(case: Case) -> None:
    tau = case.trajectory.tau.copy()
    tau[300, 3] += 1.0  # 1 N m off the model, still within the 12 N m limit
    report = validate(_with(case.trajectory, tau=tau), case.drawing, case.scene)
    assert report.kinds() == {"torque_model"}


def test_sample_inside_an_obstacle(case: Case) -> None:
    # A clamp on the canvas under the travel between the strokes (canvas y = 0.115).
    clamp_canvas = np.array([0.16, 0.115, 0.0, 1.0])
    centre = (case.cell.base_T_canvas @ clamp_canvas)[:3] + np.array([0.0, 0.0, 0.02])
    cell = replace(case.cell, obstacles=(Box("clamp", tuple(centre), (0.02, 0.02, 0.04)),))
    report = validate(case.trajectory, case.drawing, ValidationScene.from_cell(cell))
    assert "clearance" in report.kinds()
    assert report.min_clearance < 0
    assert report.min_clearance_pair is not None and report.min_clearance_pair[1] == "clamp"
    assert all(v.value < cell.clearance for v in report.violations if v.kind == "clearance")


def test_tcp_off_its_stroke(case: Case) -> None:
    shifted = [s.with_points(s.points + [0.0, 3e-4]) for s in case.drawing.strokes]
    report = validate(case.trajectory, shifted, case.scene)
    assert "tracking" in report.kinds()
    assert report.max_tracking_error == pytest.approx(3e-4, abs=1e-6)


def test_skipped_stroke(case: Case) -> None:
    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    report = validate(case.trajectory, drawing, case.scene)
    assert report.kinds() == {"coverage"}
    v = report.violations[0]
    assert v.joint_or_pair == "stroke 2" and v.value == pytest.approx(extra.length)
    assert report.covered_strokes == (0, 1)


def test_stroke_painted_in_part(case: Case) -> None:
    stroke = case.trajectory.stroke.copy()
    painted = np.flatnonzero(stroke == 0)
    mid = painted[len(painted) // 2]
    stroke[mid - 20 : mid + 20] = -1  # a gap of ~40 samples: also unlabelled contact
    report = validate(_with(case.trajectory, stroke=stroke), case.drawing, case.scene)
    assert {"coverage", "contact"} <= report.kinds()
    assert 0 not in report.covered_strokes


def test_declared_skip_is_excused(case: Case) -> None:
    from planner.types import SkippedPart

    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    skipped = [SkippedPart(2, 0.0, extra.length, "unreachable")]
    report = validate(case.trajectory, drawing, case.scene, skipped=skipped)
    assert report.ok and report.covered_strokes == (0, 1)


def test_jump(case: Case) -> None:
    q = case.trajectory.q.copy()
    q[400:, 3] += 0.05
    report = validate(_with(case.trajectory, q=q), case.drawing, case.scene)
    jumps = [v for v in report.violations if v.kind == "jump"]
    assert len(jumps) == 1 and jumps[0].index == 400 and jumps[0].joint_or_pair == "joint_4"


def test_tilted_brush() -> None:
    tilted = make_case(tilt_deg=8.0)
    report = validate(tilted.trajectory, tilted.drawing, tilted.scene, ValidationSettings())
    assert "tilt" in report.kinds()
    assert report.max_tilt == pytest.approx(math.radians(8.0), abs=1e-6)
    # Within a 10 degree cone the same plan passes the tilt check.
    loose = validate(
        tilted.trajectory, tilted.drawing, tilted.scene, ValidationSettings(tilt_tolerance=0.18)
    )
    assert loose.ok, [str(v) for v in loose.violations]


def test_bad_stroke_index_and_time(case: Case) -> None:
    stroke = case.trajectory.stroke.copy()
    stroke[5] = 7
    t = case.trajectory.t.copy()
    t[50:] += 0.001  # one long step
    report = validate(_with(case.trajectory, stroke=stroke, t=t), case.drawing, case.scene)
    assert {"stroke_index", "period"} <= report.kinds()


def test_unlabelled_contact(case: Case) -> None:
    stroke = case.trajectory.stroke.copy()
    k = int(np.flatnonzero(stroke == 1)[10])
    stroke[k] = -1
    report = validate(_with(case.trajectory, stroke=stroke), case.drawing, case.scene)
    assert "contact" in report.kinds()


def test_below_the_plane_off_the_canvas_is_no_contact(case: Case) -> None:
    stroke = case.trajectory.stroke.copy()
    k = int(np.flatnonzero(stroke == 1)[10])
    stroke[k] = -1
    # A canvas shrunk to its lower-left 5 cm: the sample now lies beside it, not over it.
    scene = replace(case.scene, canvas_size=(0.05, 0.05))
    report = validate(_with(case.trajectory, stroke=stroke), case.drawing, scene)
    assert "contact" not in report.kinds()


def test_nonfinite(case: Case) -> None:
    qd = case.trajectory.qd.copy()
    qd[10, 2] = np.nan
    report = validate(_with(case.trajectory, qd=qd), case.drawing, case.scene)
    assert "nonfinite" in report.kinds()


def test_raise_if_invalid(case: Case) -> None:
    from planner.errors import ValidationError

    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    report = validate(case.trajectory, [*case.drawing.strokes, extra], case.scene)
    with pytest.raises(ValidationError) as info:
        report.raise_if_invalid()
    assert info.value.report is report


# ---------------------------------------------------------------------------------------------
# The independent pieces agree with pinocchio and fcl


def test_fk_batch_matches_pinocchio(robot: RobotModel, rng: np.random.Generator) -> None:
    q = random_q(rng, robot, 50)
    frames = fk_batch(q)
    for k in range(len(q)):
        np.testing.assert_allclose(frames[5, k], fk(robot, q[k], "flange"), atol=1e-12)


def test_lagrangian_batch_matches_rnea(robot: RobotModel, rng: np.random.Generator) -> None:
    q = random_q(rng, robot, 40)
    qd = rng.uniform(-2, 2, (40, 6))
    qdd = rng.uniform(-10, 10, (40, 6))
    from planner.check import dynamics

    tau = inverse_dynamics_batch(q, qd, qdd, robot.brush, 0.0)
    ref = np.array([rnea(robot, *x) for x in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(tau, ref, atol=1e-9)
    # The compiled function gives the virtual machine's numbers (the same operations).
    compiled = dynamics._dynamics_function(robot.brush, 0.0, True).map(len(q))
    np.testing.assert_array_equal(np.asarray(compiled(q.T, qd.T, qdd.T)).T, tau)


def test_only_long_trajectories_wait_for_the_compiler(
    monkeypatch: pytest.MonkeyPatch, rng: np.random.Generator
) -> None:
    """A short trajectory (the demo's 6,000 samples) is checked by casadi's virtual machine,
    never waiting for the C compiler; from COMPILE_MIN_SAMPLES samples the Lagrangian is
    compiled (once per installation)."""
    from planner.check import dynamics

    compiled: list[object] = []
    monkeypatch.setattr(dynamics, "_compile", lambda fn: compiled.append(fn) or None)
    dynamics._dynamics_function.cache_clear()
    dynamics._chunk_map.cache_clear()
    try:
        for n in (6000, dynamics.COMPILE_MIN_SAMPLES):
            q, qd, qdd = (rng.normal(size=(n, 6)) for _ in range(3))
            inverse_dynamics_batch(q, qd, qdd)
            assert len(compiled) == (n >= dynamics.COMPILE_MIN_SAMPLES)
    finally:
        dynamics._dynamics_function.cache_clear()
        dynamics._chunk_map.cache_clear()


def _brute_segment(p0: np.ndarray, p1: np.ndarray, r0: np.ndarray, r1: np.ndarray) -> float:
    s = np.linspace(0, 1, 801)
    a = p0 + s[:, None] * (p1 - p0)
    b = r0 + s[:, None] * (r1 - r0)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=2)))


def test_segment_distance_brute_force(rng: np.random.Generator) -> None:
    p0, p1, r0, r1 = (rng.normal(size=(30, 3)) for _ in range(4))
    p1[0] = p0[0]  # a point
    r1[1] = r0[1] + 2 * (p1[1] - p0[1])  # parallel
    r0[2], r1[2] = p0[2], p1[2]  # identical
    d = segment_distance(p0, p1, r0, r1)
    ref = np.array([_brute_segment(*x) for x in zip(p0, p1, r0, r1, strict=True)])
    assert np.all(d <= ref + 1e-12)
    np.testing.assert_allclose(d, ref, atol=5e-3)


def test_capsule_shape_distance_matches_fcl(rng: np.random.Generator) -> None:
    import fcl

    from planner.check.geometry import sd_box, sd_cylinder

    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R[:, 0] *= np.sign(np.linalg.det(R))  # a rotation
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.1, -0.2, 0.3]
    box = Shape("box", "box", T, (0.3, 0.2, 0.1))
    cyl = Shape("cyl", "cylinder", T, (0.05, 0.2, 0.0))
    p0 = rng.uniform(-0.5, 0.8, (40, 3))
    p1 = p0 + rng.normal(scale=0.1, size=(40, 3))
    radius = 0.02
    u = np.linspace(0.0, 1.0, 4001)
    for shape, geom, sd in (
        (box, fcl.Box(0.3, 0.2, 0.1), lambda x: sd_box(x, np.array([0.15, 0.1, 0.05]))),
        (cyl, fcl.Cylinder(0.05, 0.2), lambda x: sd_cylinder(x, 0.05, 0.1)),
    ):
        d = capsule_shape_distance(p0, p1, radius, shape)
        obj = fcl.CollisionObject(geom, fcl.Transform(R, T[:3, 3]))
        for k in range(len(p0)):
            # Golden section against a dense scan of the same point distance.
            pts = (p0[k] + u[:, None] * (p1[k] - p0[k]) - T[:3, 3]) @ R
            dense = float(sd(pts).min()) - radius
            assert dense - 1e-6 <= d[k] <= dense + 1e-12
            # And against fcl (capsule as a swept sphere: its distance from the segment).
            axis = p1[k] - p0[k]
            z = axis / np.linalg.norm(axis)
            x = np.cross([1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0], z)
            x /= np.linalg.norm(x)
            cap = fcl.CollisionObject(
                fcl.Capsule(radius, float(np.linalg.norm(axis))),
                fcl.Transform(np.column_stack([x, np.cross(z, x), z]), (p0[k] + p1[k]) / 2),
            )
            ref = fcl.distance(cap, obj, fcl.DistanceRequest(), fcl.DistanceResult())
            if ref > 1e-3:  # separated; fcl's GJK is good to ~1e-5 m
                assert d[k] == pytest.approx(ref, abs=2e-5)
            else:
                assert d[k] < 2e-3


def test_clearance_agrees_with_collision_model(case: Case) -> None:
    """The validator's distances match robot.collision (fcl) on every pair but link 6's:
    capsule pairs exactly (both closed form), shape pairs within fcl's GJK error (up to
    ~0.4 mm here for capsule-cylinder; the golden section is checked exactly above)."""
    from planner.check.geometry import clearances
    from robot.collision import CollisionModel

    robot = RobotModel.for_cell(case.cell)
    coll = CollisionModel(robot, case.cell)
    ks = np.linspace(0, len(case.trajectory.t) - 1, 12).astype(int)
    q = case.trajectory.q[ks]
    names, dists = clearances(fk_batch(q), case.scene, clearance=10.0)  # exact everywhere
    mine = {pair: d for pair, d in zip(names, dists, strict=True)}
    for row, k in enumerate(ks):
        res = coll.query(case.trajectory.q[k])
        for pair, ref in zip(res.names, res.distance, strict=True):
            if "link_6" in pair or pair not in mine:
                continue
            shape_pair = pair[1] in {sh.name for sh in case.scene.shapes}
            tol = 1e-3 if shape_pair else 1e-9
            assert mine[pair][row] == pytest.approx(ref, abs=tol), pair
        # Link 6's sphere bound never reports more room than fcl's disc.
        for pair, ref in zip(res.names, res.distance, strict=True):
            if "link_6" in pair and pair in mine:
                assert mine[pair][row] <= ref + 1e-6


def test_scene_from_plan_matches_cell(case: Case) -> None:
    from planner.io.export import plan_document

    doc = plan_document(case.trajectory, case.drawing, case.cell)
    a, b = ValidationScene.from_plan(doc), case.scene
    np.testing.assert_allclose(a.base_T_canvas, b.base_T_canvas)
    assert [s.name for s in a.shapes] == [s.name for s in b.shapes]
    for sa, sb in zip(a.shapes, b.shapes, strict=True):
        np.testing.assert_allclose(sa.base_T_shape, sb.base_T_shape)
        assert sa.size == pytest.approx(sb.size)
    assert a.brush == b.brush and a.clearance == b.clearance


def test_validate_plan_uses_the_plans_drawing_and_cell(case: Case) -> None:
    from planner.check import validate_plan
    from planner.types import JointPlan, SkippedPart

    extra = Stroke(np.array([[0.05, 0.05], [0.08, 0.06]]), 0.004)
    drawing = case.drawing.with_strokes([*case.drawing.strokes, extra])
    plan = JointPlan(drawing, case.cell, (), (SkippedPart(2, 0.0, extra.length, "collision"),))
    assert validate_plan(case.trajectory, plan).ok
    assert not validate_plan(case.trajectory, replace(plan, skipped=())).ok


def test_capsule_shape_distance_stops_early_only_above(rng: np.random.Generator) -> None:
    """With ``above``, samples nearer than it get the exact value; the others stay above."""
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.3]
    box = Shape("box", "box", T, (0.3, 0.2, 0.1))
    p0 = rng.uniform(-0.5, 0.8, (400, 3))
    p1 = p0 + rng.normal(scale=0.1, size=(400, 3))
    # Long segments sweeping past the box: sharp minima far from both ends.
    z = rng.uniform(0.36, 0.45, (400, 1))
    p0 = np.vstack([p0, np.hstack([np.full((400, 1), -0.9), rng.uniform(-0.6, 0.2, (400, 1)), z])])
    p1 = np.vstack([p1, np.hstack([np.full((400, 1), 1.1), rng.uniform(-0.6, 0.2, (400, 1)), z])])
    exact = capsule_shape_distance(p0, p1, 0.02, box)
    for above in (0.0, 0.05, 0.2, float(np.median(exact[400:]))):
        d = capsule_shape_distance(p0, p1, 0.02, box, above=above)
        near = exact <= above
        assert near.any() and (~near).any()
        np.testing.assert_array_equal(d[near], exact[near])
        assert np.all(d[~near] > above) and np.all(d >= exact - 1e-15)


def test_clearance_broadphase_is_exact_where_it_matters(rng: np.random.Generator) -> None:
    """Blocks of samples and early stops leave every value at or below the threshold (and
    the least one) exact, and every other one above it, on a motion into the table."""
    from planner.check.geometry import BLOCK, clearances

    cell = default_cell()
    scene = ValidationScene.from_cell(cell)
    n = 7 * BLOCK + 5  # a padded last block
    t = np.linspace(0.0, 1.0, n)[:, None]
    q = t * np.array([0.3, 1.3, 0.6, 0.0, 0.5, 0.0]) + 0.1 * np.sin(9 * t) * rng.normal(size=6)
    frames = fk_batch(q)
    names, exact = clearances(frames, scene, clearance=10.0)  # exact everywhere
    for limit in (0.0, 0.01, 0.05):
        names2, fast = clearances(frames, scene, clearance=limit)
        assert names2 == names
        lowest = min(float(d.min()) for d in exact)
        threshold = max(limit, lowest)
        assert min(float(d.min()) for d in fast) == lowest
        violations = 0
        for d0, d1 in zip(exact, fast, strict=True):
            low = d0 <= threshold
            np.testing.assert_allclose(d1[low], d0[low], rtol=0, atol=1e-15)
            assert np.all(d1[~low] > threshold)
            np.testing.assert_array_equal(d1 < limit, d0 < limit)
            violations += int(np.sum(d0 < limit))
        assert violations > 0  # the motion does reach the table


def test_capsule_over_one_face_is_solved_in_closed_form(rng: np.random.Generator) -> None:
    """Segments over one face of a box or a cylinder's top: the nearer end's distance,
    matching the golden section on the same segments shifted to break the shortcut."""
    from planner.check.geometry import _over_one_face

    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.3]
    box = Shape("box", "box", T, (0.3, 0.2, 0.1))
    cyl = Shape("cyl", "cylinder", T, (0.05, 0.2, 0.0))
    for shape, top in ((box, 0.35), (cyl, 0.4)):
        xy = rng.uniform(-0.03, 0.03, (200, 2)) + T[:2, 3]
        p0 = np.hstack([xy, rng.uniform(top, top + 0.1, (200, 1))])
        p1 = np.hstack([xy[::-1], rng.uniform(top, top + 0.1, (200, 1))])
        local0, local1 = (p0 - T[:3, 3]), (p1 - T[:3, 3])
        assert _over_one_face(local0, local1, shape).all()
        d = capsule_shape_distance(p0, p1, 0.01, shape)
        np.testing.assert_allclose(d, np.minimum(p0[:, 2], p1[:, 2]) - top - 0.01, atol=1e-12)
        # An end beyond the face's extent, or through the shape and out below it: not the
        # shortcut, and the search agrees with a dense scan (through: inside, negative).
        beside, through = p1.copy(), p1.copy()
        beside[:, 0] += 0.5
        through[:, 2] = 2 * T[2, 3] - top - 0.05
        u = np.linspace(0.0, 1.0, 2001)
        for end in (beside, through):
            assert not _over_one_face(local0, end - T[:3, 3], shape).any()
            d2 = capsule_shape_distance(p0, end, 0.01, shape)
            for k in range(0, 200, 20):
                pts = p0[k] + u[:, None] * (end[k] - p0[k])
                ref = capsule_shape_distance(pts, pts, 0.01, shape).min()
                assert ref - 1e-4 <= d2[k] <= ref + 1e-12  # the scan is an upper bound
        assert np.all(capsule_shape_distance(p0, through, 0.0, shape) < 0)


def test_chunked_inverse_dynamics_is_one_map(rng: np.random.Generator) -> None:
    """Torques computed chunk by chunk (and a remainder) equal one map over every sample."""
    from planner.check import dynamics
    from robot.tool import Brush

    n = 2 * dynamics.CHUNK + 7
    q, qd, qdd = (rng.normal(size=(n, 6)) for _ in range(3))
    chunked = inverse_dynamics_batch(q, qd, qdd)
    fn = dynamics._dynamics_function(Brush(), 0.0, True)
    whole = np.asarray(fn.map(n)(q.T, qd.T, qdd.T)).T
    np.testing.assert_array_equal(chunked, whole)


def test_forked_clearance_gives_the_serial_report(
    case: Case, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The clearance check in a forked process: the same report, violations in order, as
    the serial run (a clamp under the travel, a torque fault before it, a small cap)."""
    import importlib

    from planner.check.report import ValidationSettings

    validate_mod = importlib.import_module("planner.check.validate")
    monkeypatch.setattr(validate_mod, "can_fork", lambda: True)  # even on one core

    clamp_canvas = np.array([0.16, 0.115, 0.0, 1.0])
    centre = (case.cell.base_T_canvas @ clamp_canvas)[:3] + np.array([0.0, 0.0, 0.02])
    cell = replace(case.cell, obstacles=(Box("clamp", tuple(centre), (0.02, 0.02, 0.04)),))
    scene = ValidationScene.from_cell(cell)
    tau = case.trajectory.tau.copy()
    tau[300, 1] += 200.0
    traj = _with(case.trajectory, tau=tau)
    settings = ValidationSettings(max_violations_per_kind=2)
    reports = []
    for parallel_from in (10**9, 1):
        monkeypatch.setattr(validate_mod, "PARALLEL_FROM", parallel_from)
        report = validate(traj, case.drawing, scene, settings)
        report.elapsed = 0.0
        reports.append(report)
    serial, forked = reports
    assert {"clearance", "torque"} <= serial.kinds()
    assert serial.dropped > 0  # the cap holds in the child as in the serial run
    assert forked == serial and forked.violations == serial.violations
