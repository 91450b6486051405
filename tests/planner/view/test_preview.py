"""preview.png's brush-tip positions: the batched DH kinematics against pinocchio's model."""

from __future__ import annotations

import numpy as np

from benchmarks.micro.retime import plan_from_strokes, robot_for
from planner.retime import retime
from planner.view.preview import canvas_tips
from robot.cell import default_cell
from robot.kinematics import fk


def test_canvas_tips_equal_pinocchio_fk_where_painting() -> None:
    cell = default_cell()
    robot = robot_for(cell)
    plan = plan_from_strokes(robot, cell, [np.array([[0.08, 0.06], [0.12, 0.09]])])
    traj = retime(plan, robot)
    painting = np.flatnonzero(traj.stroke >= 0)
    assert 10 < len(painting) < len(traj.t)
    tips = canvas_tips(traj, cell, chunk=7)  # several chunks
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    for i in painting[:: max(len(painting) // 25, 1)]:
        want = canvas_T_base[:3, :3] @ fk(robot, traj.q[i], "tcp")[:3, 3] + canvas_T_base[:3, 3]
        np.testing.assert_allclose(tips[i], want, atol=1e-12)
    assert np.all(np.isnan(tips[traj.stroke < 0]))
    assert np.all(tips[painting, 2] < 1e-3)  # on the canvas


def test_painted_panel_the_same_with_the_compiled_sweep(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Large trajectories sweep with the compiled kernel: the same pixels as numpy's."""
    from planner.settings import BrushModel
    from planner.view import preview

    cell = default_cell()
    robot = robot_for(cell)
    strokes = [np.array([[0.08, 0.06], [0.12, 0.09], [0.15, 0.07]])]
    plan = plan_from_strokes(robot, cell, strokes)
    traj = retime(plan, robot)
    images = []
    for threshold in (10**9, 0):  # numpy, then compiled
        monkeypatch.setattr(preview, "COMPILED_SWEEP_SAMPLES", threshold)
        images.append(np.asarray(preview.painted_image(traj, plan.drawing, cell, BrushModel())))
    assert (images[0] != 255).any()  # something painted
    assert np.array_equal(images[0], images[1])


def test_a_bowed_board_is_painted_at_the_widths_its_depths_below_the_surface_give() -> None:
    """The same strokes pressed to the same depth below a bowed surface and below a flat
    canvas render alike (the width comes from the depth below the surface, not the plane)."""
    from dataclasses import replace

    from planner.settings import BrushModel
    from planner.view.preview import painted_image
    from robot.surface import CanvasSurface, monomials
    from tests.planner.check.test_validate import make_case

    c = np.zeros(len(monomials(2)))
    c[0], c[3] = 0.0015, -0.0020  # up to 3.5 mm off the plane
    flat = make_case()
    surface = CanvasSurface(2, tuple(c), (0.0, 0.297, 0.0, 0.21))
    bowed = make_case(cell=replace(default_cell(), surface=surface))
    brush = BrushModel()
    a = np.asarray(painted_image(flat.trajectory, flat.drawing, flat.cell, brush))
    b = np.asarray(painted_image(bowed.trajectory, bowed.drawing, bowed.cell, brush))
    ink_a, ink_b = (a < 128).all(axis=2).sum(), (b < 128).all(axis=2).sum()
    assert ink_a > 100
    assert abs(int(ink_b) - int(ink_a)) <= 0.03 * ink_a
    # measured against the plane instead, the same painting comes out at other widths
    plane = np.asarray(painted_image(bowed.trajectory, bowed.drawing, flat.cell, brush))
    assert abs(int((plane < 128).all(axis=2).sum()) - int(ink_a)) > 0.2 * ink_a
