"""The start search over spin x tilt x branch, the shared margins and the skip reasons."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.suite.cases import boundary_cell, clamp_cell
from planner.ik.configuration import Configuration
from planner.path.plan import Planner, plan_drawing
from planner.path.seed import cone_levels, tilted_axis
from robot.cell import default_cell, easel_cell
from robot.errors import ConfigError
from robot.kinematics import fk
from robot.reach import check_cell_reachable
from strokes.types import Drawing, Stroke

#: Canvas y of the boundary case's stroke 7 (the grid's eighth horizontal line) [m].
FAR_Y = 0.015 + 7 * 0.18 / 8


def _start_points(planner: Planner, xy: np.ndarray, depth: float = 0.001) -> list[np.ndarray]:
    t = planner.to_base(xy, -depth)
    hover = t[0] + (planner.settings.hover_height + depth) * planner.base_T_canvas[:3, 2]
    return [hover, *t]


def test_tilted_axis_is_in_the_cone_and_leans_toward_the_azimuth() -> None:
    axis, ref = np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0])
    for tilt in (0.01, 0.05, 0.087):
        for lean in np.linspace(0, 2 * np.pi, 7):
            a = tilted_axis(axis, ref, tilt, lean)
            assert abs(np.linalg.norm(a) - 1) < 1e-12
            assert abs(np.arccos(a @ axis) - tilt) < 1e-9
    # Lean 0 is toward the reference direction (projected normal to the axis).
    assert tilted_axis(axis, ref, 0.05, 0.0) @ ref > 0
    levels = cone_levels(axis, ref, np.radians(5.0))
    assert [len(lv) for lv in levels] == [1, 8, 8]


def test_stroke_reachable_only_tilted_is_painted_whole_leaning_as_searched() -> None:
    """Far edge of the boundary case: no upright start, nor one at 2.5 deg; the search
    leans the brush 4.9 deg and the planner paints all 60 mm inside the 5 deg cone."""
    cell = boundary_cell()
    planner = Planner(cell)
    xy = np.array([[0.02, FAR_Y], [0.08, FAR_Y]])
    points = _start_points(planner, xy)
    ref = cell.base_T_canvas[:3, 0]
    seeder = planner.seeder
    tol = seeder.tilt_tolerance
    seeder.tilt_tolerance = 0.0  # upright only
    assert seeder.choose_in_cone(points, planner.axis, ref, np.zeros(6)) is None
    seeder.tilt_tolerance = tol
    start = seeder.choose_in_cone(points, planner.axis, ref, np.zeros(6))
    assert start is not None and np.radians(4.0) < start.tilt < np.radians(5.0)

    plan = plan_drawing(Drawing(0.297, 0.21, (Stroke(xy, 0.002),)), cell)
    assert plan.complete, plan.skipped
    paint = [s for s in plan.segments if s.kind == "paint"]
    assert len(paint) == 1
    lean = start.axis - (start.axis @ planner.axis) * planner.axis
    lean /= np.linalg.norm(lean)
    for q in paint[0].q:
        z = fk(planner.robot, q, "tcp")[:3, 2]
        tilt = np.arccos(np.clip(z @ planner.axis, -1, 1))
        assert np.radians(4.0) < tilt < np.radians(5.0)
        side = z - (z @ planner.axis) * planner.axis
        assert side @ lean / np.linalg.norm(side) > np.cos(np.radians(10.0))


def test_seeder_and_tracker_share_the_margins() -> None:
    cell = clamp_cell()
    planner = Planner(cell)
    m = planner.margins
    assert m.clearance == cell.clearance  # what the validator checks
    assert planner.tracker.damper.d_safe == planner.seeder.safe_distance == m.safe_distance
    assert m.safe_distance > m.clearance
    assert planner.seeder.min_sin_q5 == planner.tracker.margins.min_sin_q5
    np.testing.assert_array_equal(planner.seeder.lo, planner.tracker.position_limit.lower)


def test_a_start_the_seeder_accepts_never_fails_the_first_step_for_clearance() -> None:
    """Starts along the clamp case's stroke 0 (the clamp stands over it): every accepted
    start keeps the dampers' safe distance, so the tracker's first step is feasible."""
    cell = clamp_cell()
    planner = Planner(cell)
    ref = cell.base_T_canvas[:3, 0]
    accepted = rejected = 0
    for x in np.arange(0.150, 0.200, 0.004):
        xy = np.array([[x, 0.015], [x + 0.01, 0.015]])
        points = _start_points(planner, xy)
        start = planner.seeder.choose_in_cone(points, planner.axis, ref, np.zeros(6))
        if start is None:
            rejected += 1
            continue
        accepted += 1
        conf = Configuration(planner.robot, start.q)
        planner.tracker.damper.reset()
        con = planner.tracker.damper.compute_constraint(conf)
        assert np.all(con.h >= 0.0), con.names  # dq = 0 satisfies every damper row
        assert planner.collision.query(start.q).distance.min() >= planner.margins.safe_distance
        target = planner.to_base(xy, -0.001)[0]
        planner.tracker.solve_step(conf, target, start.axis, start.q, 0.05)  # does not raise
    assert accepted and rejected  # the stretch has both


def test_truly_unreachable_part_is_reported_with_that_reason() -> None:
    """A stroke beyond reach at every tilt and spin is skipped whole, saying so."""
    cell = boundary_cell()
    xy = np.array([[0.10, 0.205], [0.14, 0.205]])
    plan = plan_drawing(Drawing(0.297, 0.21, (Stroke(xy, 0.002),)), cell)
    assert len(plan.skipped) == 1
    part = plan.skipped[0]
    assert part.reason == "unreachable"
    assert "out of reach at any tilt" in part.detail
    assert part.start == 0.0 and abs(part.end - 0.04) < 1e-9


def test_collision_blocked_start_says_which_object_and_what_frees_it() -> None:
    cell = clamp_cell()
    planner = Planner(cell)
    # Under the clamp (canvas x 0.1485 m is base y 0; the clamp spans base x 0.28-0.32 m).
    p = planner.to_base(np.array([[0.1485, 0.05]]), -0.001)[0]
    reason, detail = planner.seeder.explain(p, planner.axis, cell.base_T_canvas[:3, 0])
    assert reason == "collision"
    assert "clamp" in detail


@pytest.mark.parametrize("make", [default_cell, easel_cell])
def test_a_canvas_the_loader_accepts_has_a_start_everywhere(make) -> None:  # type: ignore[no-untyped-def]
    """robot.reach and the planner agree: on a canvas the reach check accepts, the planner's
    own start search finds a start at every point of a lattice finer than the check's, so it
    calls no part unreachable."""
    cell = make()
    check_cell_reachable(cell)  # raises otherwise
    planner = Planner(cell)
    ref = cell.base_T_canvas[:3, 0]
    c = cell.canvas
    for u in np.linspace(0.0, c.width, 10):
        for v in np.linspace(0.0, c.height, 8):
            points = _start_points(planner, np.array([[u, v]]))
            start = planner.seeder.choose_in_cone(points, planner.axis, ref, np.zeros(6))
            assert start is not None, (u, v)


def test_the_boundary_canvas_is_refused_by_the_loader() -> None:
    with pytest.raises(ConfigError, match="out of reach"):
        check_cell_reachable(boundary_cell())


def test_ring_spins_keep_axis_6_between_starts_across_the_canvas() -> None:
    """Spins are measured from the direction to axis 1, so over a level canvas an upright
    start keeps axis 6 where the previous start left it, however far axis 1 turns (with a
    fixed reference, axis 6 turned back by axis 1's travel at every start)."""
    cell = default_cell()
    planner = Planner(cell)
    ref = cell.base_T_canvas[:3, 0]
    corners = [(0.03, 0.03), (0.26, 0.03), (0.26, 0.18), (0.03, 0.18), (0.15, 0.10)]
    q_prev = None
    for x, y in corners:
        points = _start_points(planner, np.array([[x, y], [x + 0.01, y]]))
        start = planner.seeder.choose_in_cone(
            points, planner.axis, ref, planner.home() if q_prev is None else q_prev
        )
        assert start is not None and start.tilt == 0.0
        if q_prev is not None:
            assert abs(start.q[5] - q_prev[5]) < 1e-6, (start.q[5], q_prev[5])
            turned = abs(start.q[0] - q_prev[0])
        q_prev = start.q
    assert turned > 0.05  # axis 1 did turn between the last two starts
