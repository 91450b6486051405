"""plan_drawing end to end: coverage, tolerance, limits and clearance checked independently.

The checks recompute the TCP from the DH product (robot.model.dh_chain), not from the
planner's pinocchio frames or bookkeeping.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.path.plan import plan_drawing
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import Box, Canvas, default_cell, easel_cell
from robot.collision import CollisionModel
from robot.model import RobotModel, dh_chain
from strokes.types import Drawing, Stroke

TOL = 1e-4  # the default tracking tolerance [m]


def dh_tcp(q: np.ndarray, flange_T_tcp: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for A in dh_chain(q):
        T = T @ A
    return T @ flange_T_tcp


def _polyline_distance(p: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0, 1
    )
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def check_plan(plan: JointPlan, tol: float = TOL) -> dict[int, float]:
    """Assert limits, clearance, tilt and tracking; return the covered fraction per stroke."""
    cell = plan.cell
    robot = RobotModel.for_cell(cell)
    coll = CollisionModel(robot, cell)
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    f_T_t = cell.brush.flange_T_tcp
    painted: dict[int, list[np.ndarray]] = {}
    for seg in plan.segments:
        q = seg.q
        assert np.all(q >= robot.q_min - 1e-9) and np.all(q <= robot.q_max + 1e-9)
        # Joint-linear interpolation between waypoints, as the retimer's path follows it.
        fine = np.vstack(
            [a + u * (b - a) for a, b in zip(q[:-1], q[1:], strict=True) for u in (0.0, 0.5)]
            + [q[-1:]]
        )
        for qk in fine[:: max(len(fine) // 40, 1)]:
            assert coll.query(qk).distance.min() >= cell.clearance - 1e-6
        if seg.kind != "paint":
            continue
        stroke = plan.drawing.strokes[seg.stroke]
        xy = np.asarray(stroke.points)
        pts = []
        for qk in fine:
            T = canvas_T_base @ dh_tcp(qk, f_T_t)
            pts.append(T[:2, 3])
            # In the stroke's plane within tolerance, tool axis within the 5 deg cone.
            assert _polyline_distance(T[:2, 3], xy) <= tol
            assert -T[2, 2] >= np.cos(np.deg2rad(5.0))
            assert T[2, 3] <= 1e-9  # pressed
        painted.setdefault(seg.stroke, []).append(np.array(pts))
    covered = {}
    for i, stroke in enumerate(plan.drawing.strokes):
        xy = np.asarray(stroke.points)
        n = max(int(stroke.length / 0.001), 2)
        # Sample the stroke every mm; a sample is covered if a painted TCP path passes by.
        samples = np.vstack(
            [
                a + t * (b - a)
                for a, b in zip(xy[:-1], xy[1:], strict=True)
                for t in np.linspace(
                    0, 1, max(int(np.linalg.norm(b - a) / 0.001), 1), endpoint=False
                )
            ]
            + [xy[-1:]]
        )
        hits = np.zeros(len(samples), bool)
        for path in painted.get(i, []):
            for k, s in enumerate(samples):
                if not hits[k] and len(path) > 1 and _polyline_distance(s, path) <= tol:
                    hits[k] = True
        # Never silently lost: every sample is painted or inside a part declared skipped.
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))])
        excused = np.zeros(len(samples), bool)
        for p in plan.skipped:
            if p.stroke == i:
                excused |= (arc >= p.start - 1e-9) & (arc <= p.end + 1e-9)
        lost = arc[~hits & ~excused]
        assert lost.size == 0, f"stroke {i}: unpainted, not reported skipped at {lost[:5]} m"
        covered[i] = float(hits.mean()) if n else 1.0
    return covered


def _drawing() -> Drawing:
    t = np.linspace(0, 2 * np.pi, 40)
    return Drawing(
        0.297,
        0.21,
        (
            Stroke(np.array([[0.02, 0.03], [0.27, 0.03], [0.27, 0.18]]), 0.003),
            Stroke(
                np.column_stack([0.15 + 0.08 * np.cos(t), 0.105 + 0.06 * np.sin(t)]),
                0.002,
                "#d62728",
            ),
            Stroke(np.array([[0.04, 0.19], [0.12, 0.12]]), 0.004),
        ),
    )


@pytest.fixture(scope="module")
def table_plan() -> JointPlan:
    return plan_drawing(_drawing(), default_cell())


def test_every_stroke_covered_end_to_end(table_plan: JointPlan) -> None:
    assert table_plan.complete
    covered = check_plan(table_plan)
    assert all(c == 1.0 for c in covered.values()), covered


def test_segments_are_labelled_and_continuous(table_plan: JointPlan) -> None:
    kinds = [s.kind for s in table_plan.segments]
    assert (
        kinds.count("paint") >= 3 and "approach" in kinds and "retreat" in kinds and "dip" in kinds
    )
    for a, b in zip(table_plan.segments[:-1], table_plan.segments[1:], strict=True):
        np.testing.assert_allclose(
            a.q[-1], b.q[0], atol=1e-12
        )  # each segment starts where the last ended
    # Colour change (black -> red -> black) rinses and dips: at least 3 paint dips and a rinse.
    assert kinds.count("dip") >= 8


def test_near_the_wrist_singularity_on_the_easel() -> None:
    cell = easel_cell()
    drawing = Drawing(
        0.297,
        0.21,
        (
            Stroke(np.array([[0.03, 0.03], [0.27, 0.03], [0.27, 0.18], [0.03, 0.18]]), 0.003),
            Stroke(np.array([[0.03, 0.105], [0.27, 0.105]]), 0.002),
        ),
    )
    plan = plan_drawing(drawing, cell)
    check_plan(plan)  # every part painted within tolerance or reported as skipped


def test_reach_boundary_is_reported_not_dropped() -> None:
    cell = replace(
        default_cell(), canvas=Canvas(origin=(0.40, 0.1485, 0.005))
    )  # far edge out of reach
    drawing = Drawing(0.297, 0.21, (Stroke(np.array([[0.15, 0.02], [0.15, 0.20]]), 0.003),))
    plan = plan_drawing(drawing, cell)
    assert not plan.complete
    assert {p.reason for p in plan.skipped} <= {
        "unreachable",
        "joint limit",
        "singular",
        "tracking",
        "collision",
    }
    covered = check_plan(plan)
    assert covered[0] > 0.3  # the near part is painted


def test_obstacle_over_the_canvas_keeps_clearance() -> None:
    clamp = Box("clamp", (0.30, 0.0, 0.03), (0.04, 0.06, 0.06))
    cell = replace(default_cell(), obstacles=(clamp,))
    drawing = Drawing(0.297, 0.21, (Stroke(np.array([[0.02, 0.02], [0.28, 0.02]]), 0.003),))
    plan = plan_drawing(drawing, cell)
    covered = check_plan(plan)  # clearance asserted along every segment
    assert plan.skipped
    assert 0.4 < covered[0] < 0.9  # the part beside the clamp is what is lost


def test_cvxpy_backend_plans_the_same_stroke() -> None:
    drawing = Drawing(0.297, 0.21, (Stroke(np.array([[0.05, 0.05], [0.10, 0.08]]), 0.003),))
    fast = plan_drawing(drawing, default_cell(), PlanSettings(qp_backend="daqp"))
    ref = plan_drawing(drawing, default_cell(), PlanSettings(qp_backend="cvxpy"))
    pa = [s for s in fast.segments if s.kind == "paint"][0]
    pb = [s for s in ref.segments if s.kind == "paint"][0]
    assert len(pa.q) == len(pb.q)
    np.testing.assert_allclose(pa.tcp, pb.tcp, atol=1e-12)
    np.testing.assert_allclose(pa.q, pb.q, atol=1e-4)


def test_dips_go_to_the_nearest_pot_of_the_stroke_colour() -> None:
    from planner.path.plan import pot_for
    from robot.cell import Pot

    far, near = Pot("#ff0000", (0.1, -0.3, 0.0)), Pot("#ff0000", (0.1, 0.3, 0.0))
    cell = replace(default_cell(), pots=(Pot("#0000ff", (0.1, 0.25, 0.0)), far, near))
    here = np.array([0.3, 0.2, 0.1])
    assert pot_for(cell, "#fe0101", here) is near
    assert pot_for(cell, "#fe0101", -here) is far
    assert pot_for(cell, "#0000ee", here).color == "#0000ff"
    assert pot_for(replace(cell, pots=()), "#ff0000") is None


def test_air_moves_are_blended_and_lift_only_as_needed(table_plan: JointPlan) -> None:
    # After blending, retreat and approach are only the vertical moves below HOP_LOW, in
    # steps of at most NEAR_STEP (a touch-down's below the paper: twice that), but the
    # last lift-off: the move home is not blended.
    from planner.path.transitions import HOP_LOW, NEAR_STEP

    T = table_plan.cell.base_T_canvas
    last = max(i for i, g in enumerate(table_plan.segments) if g.kind == "retreat")
    for i, seg in enumerate(table_plan.segments):
        if seg.kind in ("approach", "retreat") and i != last:
            h = (seg.tcp - T[:3, 3]) @ T[:3, 2]
            assert abs(h.max() - HOP_LOW) < 1e-5
            steps = np.abs(np.diff(h))
            below = (h[:-1] + h[1:] < 0) & (seg.kind == "approach")
            assert steps[~below].max() <= NEAR_STEP + 1e-5  # joint-linear: um off
            assert steps.max() <= 2 * NEAR_STEP + 1e-5
