"""Planning on a measured canvas surface: the brush presses below the surface, not the plane."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.studies.calibration import bowed, grid, points_csv, press_depths, touch, true_pose
from planner.calibrate import calibrate_canvas
from planner.path.plan import Planner, plan_drawing
from planner.path.transitions import TransitionPlanner
from planner.retime import retime
from planner.settings import PlanSettings
from robot.cell import Cell
from robot.collision import CollisionModel
from robot.ik import ik
from robot.model import RobotModel
from robot.reach import tool_down_poses
from robot.surface import MAX_SLOPE, CanvasSurface
from strokes.types import Drawing, Stroke

W, H = 0.297, 0.210
T = true_pose()
TRUE = bowed(W, H)


@pytest.fixture(scope="module")
def bowed_cell(tmp_path_factory: pytest.TempPathFactory) -> Cell:
    d: Path = tmp_path_factory.mktemp("bowed")
    xy = grid(W, H, 4, 4)
    (d / "points.csv").write_text(points_csv(xy, touch(T, xy, TRUE, rng=np.random.default_rng(0))))
    return calibrate_canvas(d / "points.csv", d / "cell.toml").cell


def _lines() -> Drawing:
    """Strokes over the whole board, where it bows most (edges, corners) and least."""
    m = 0.012
    paths = [
        [(m, m), (W - m, m)],
        [(W - m, H - m), (m, H - m)],
        [(m, H / 2), (W - m, H / 2)],
        [(W / 2, m), (W / 2, H - m)],
        [(m, m), (W - m, H - m)],
    ]
    widths = (0.002, 0.004, 0.003, 0.0015, 0.006)
    return Drawing(W, H, tuple(Stroke(np.array(p), w) for p, w in zip(paths, widths, strict=True)))


def _depth_error(cell: Cell) -> float:
    drawing = _lines()
    settings = PlanSettings()
    plan = plan_drawing(drawing, cell, settings)
    assert plan.complete
    tr = retime(plan, RobotModel.for_cell(cell))
    spans = [
        (s.t_start, s.t_end, int(s.stroke))
        for s in tr.segments
        if s.kind == "paint" and s.stroke is not None
    ]
    depth, want = press_depths(
        tr.q,
        tr.t,
        spans,
        [s.width for s in drawing.strokes],
        settings.brush,
        T,
        TRUE,
        cell.brush.flange_T_tcp,
    )
    return float(np.abs(depth - want).max())


def test_a_bowed_board_is_pressed_to_depth_below_its_true_surface(bowed_cell: Cell) -> None:
    # +-3 mm bow, 16 touched points with 0.05 mm noise: the depth of every paint sample of
    # the retimed trajectory (FK), against the TRUE surface (not the fitted one).
    assert _depth_error(bowed_cell) <= 0.2e-3
    # The same plan on the fitted plane alone misses by millimetres (what the surface fixes).
    assert _depth_error(replace(bowed_cell, surface=CanvasSurface())) > 1e-3


def test_targets_come_from_the_surface(bowed_cell: Cell) -> None:
    p = Planner(bowed_cell)
    xy = grid(W, H, 5, 4)
    pts = p.to_base(xy, -0.002)
    local = (pts - bowed_cell.base_T_canvas[:3, 3]) @ bowed_cell.base_T_canvas[:3, :3]
    np.testing.assert_allclose(local[:, :2], xy, atol=1e-15)
    np.testing.assert_allclose(local[:, 2], bowed_cell.surface.height(xy) - 0.002, atol=1e-15)


def test_air_moves_keep_their_height_above_the_surface(bowed_cell: Cell) -> None:
    robot = RobotModel.for_cell(bowed_cell)
    tp = TransitionPlanner(robot, CollisionModel(robot, bowed_cell), bowed_cell, 0.0075, 0.04)
    for xy in ([0.01, 0.01], [W / 2, H / 2], [W - 0.01, 0.1]):
        h = float(bowed_cell.surface.height(np.array([xy]))[0])
        for above in (0.004, 0.012):
            T0 = tool_down_poses(bowed_cell.base_T_canvas, np.array(xy), h + above)[0]
            q = ik(T0, robot.brush.flange_T_tcp)[0]
            expect = (above - 0.0075) / math.hypot(1.0, MAX_SLOPE)
            assert tp.tip_margin(q) == pytest.approx(expect, abs=1e-9)


def test_the_timing_follows_the_surface(bowed_cell: Cell) -> None:
    """The retimed trajectory labels a sample painting where the tip is at or below the
    calibrated surface (the validator agrees), and within the contact zone above the surface
    the brush moves at most at the press speed, where the board bows up too."""
    from planner.check import validate_plan
    from planner.retime import RetimeSettings
    from robot.kinematics import fk_batch

    plan = plan_drawing(_lines(), bowed_cell, PlanSettings())
    rs = RetimeSettings()
    tr = retime(plan, RobotModel.for_cell(bowed_cell), rs)
    report = validate_plan(tr, plan)
    assert report.ok, report.violations[:3]
    tip = (fk_batch(tr.q)[5] @ bowed_cell.brush.flange_T_tcp)[:, :3, 3]
    T = bowed_cell.base_T_canvas
    local = (tip - T[:3, 3]) @ T[:3, :3]
    height = local[:, 2] - bowed_cell.surface.height(local[:, :2])
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / np.diff(tr.t)
    kind = np.full(len(tr.t), "", dtype=object)
    for s in tr.segments:
        kind[(tr.t >= s.t_start) & (tr.t <= s.t_end)] = s.kind
    inside = (height > 0.0) & (height < rs.contact_zone - 2e-4)
    near = inside[:-1] & inside[1:]  # both ends of the step in the zone
    near &= np.isin(kind[:-1], ["approach", "retreat", "travel"]) & (tr.stroke[:-1] < 0)
    assert near.sum() > 20  # the brush passes through the zone at every stroke's ends
    assert speed[near].max() <= rs.press_speed * 1.05
