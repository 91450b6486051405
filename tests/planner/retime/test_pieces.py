"""The cutting: the batched blend check against the per-piece rule, the screen against the
exact cutting, rests where the arm must rest and nowhere else."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from benchmarks.micro.retime import plan_from_strokes, robot_for
from planner.geometry import segment_distance
from planner.retime import RetimeSettings, joint_path, plan_pieces
from planner.retime.dynamics import Chain, tcp_positions
from planner.retime.pieces import (
    TCP_LEVER,
    Piece,
    blend_cuts,
    concat,
    hard_cuts,
    split,
    turns,
)
from planner.retime.spline import DUPLICATE_STEP
from planner.retime.zones import STROKE_KINDS, PlanZones
from planner.types import JointPlan
from robot.cell import default_cell
from tests.planner.retime.conftest import planned

STRAIGHT = np.array([[0.05, 0.05], [0.25, 0.15]])
CORNER = np.array([[0.10, 0.15], [0.12, 0.05], [0.20, 0.06]])


def _blend_cuts_one(
    piece: Piece, plan: JointPlan, chain: Chain, settings: RetimeSettings
) -> np.ndarray:
    """The blend check of one piece (the batched check's reference): at each interval's
    midpoint the spline's distance from linear interpolation (joint space, off the paper),
    or the TCP's from the TCP chord at its quarter points (on or near it); each failing
    interval cuts at its end waypoint that turns most."""
    path, knots, _ = piece.spline or joint_path(piece.q)
    if path is None or len(knots) < 3:
        return np.zeros(0, dtype=int)
    moving = np.linalg.norm(np.diff(piece.q, axis=0), axis=1) > DUPLICATE_STEP
    keep = np.flatnonzero(np.concatenate(([True], moving)))
    qk = piece.q[keep]
    dev = np.linalg.norm(path(0.5 * (knots[:-1] + knots[1:])) - 0.5 * (qk[:-1] + qk[1:]), axis=1)
    kinds = np.array([s.kind for s in plan.segments])
    near = np.isin(kinds[piece.owner[moving]], STROKE_KINDS)
    painted = near | piece.press[keep][:-1] | piece.press[keep][1:]
    bad = ~painted & (dev > settings.air_tolerance)
    check = np.flatnonzero(painted & (TCP_LEVER * dev > 0.2 * settings.blend_tolerance))
    tk = piece.tcp[keep]
    for i in check.tolist():
        x = tcp_positions(
            chain, path(knots[i] + np.array([0.25, 0.5, 0.75]) * (knots[i + 1] - knots[i]))
        )
        if segment_distance(x, tk[i], tk[i + 1]).max() > settings.blend_tolerance:
            bad[i] = True
    turn = turns(qk)
    out = set()
    for i in np.flatnonzero(bad):
        j = i if turn[i] >= turn[i + 1] else i + 1
        if 0 < j < len(qk) - 1:
            out.add(int(keep[j]))
    return np.array(sorted(out), dtype=int)


def _zigzag() -> JointPlan:
    cell = default_cell()
    points = np.array([[0.10 + 0.004 * i, 0.10 + 0.003 * (i % 2)] for i in range(12)])
    return plan_from_strokes(robot_for(cell), cell, [points])


def test_blend_cuts_of_many_pieces_equal_the_per_piece_check(wave: tuple) -> None:
    # On the first pieces of plans whose splines stray (moving touch-downs, a zigzag).
    robot = wave[1]
    chain = Chain.of(robot)
    n_cuts = 0
    for plan in (wave[0], _zigzag()):
        settings = RetimeSettings(touchdown="moving", blend_tolerance=2e-5)
        zones = PlanZones.of(plan)
        whole = concat(plan)
        parts = [
            replace(p, spline=joint_path(p.q))
            for p in split(whole, hard_cuts(whole, zones, settings))
        ]
        many = blend_cuts(parts, zones, chain, settings)
        for piece, cuts in zip(parts, many, strict=True):
            np.testing.assert_array_equal(cuts, _blend_cuts_one(piece, plan, chain, settings))
            n_cuts += len(cuts)
    assert n_cuts > 0


def test_screened_cutting_equals_the_exact_cutting(wave: tuple) -> None:
    # The screen only clears pieces the exact check would not cut: the same pieces, the
    # same waypoints, the same splines (to round-off), in path order.
    cell = default_cell()
    corners = plan_from_strokes(robot_for(cell), cell, [CORNER])
    for plan, touchdown in ((wave[0], "rest"), (corners, "rest"), (_zigzag(), "moving")):
        settings = RetimeSettings(touchdown=touchdown)
        exact = plan_pieces(plan, wave[1], settings, use_screen=False)
        screened = plan_pieces(plan, wave[1], settings)
        assert len(exact) == len(screened)
        for a, b in zip(screened[:-1], screened[1:], strict=True):
            np.testing.assert_array_equal(a.q[-1], b.q[0])
        np.testing.assert_array_equal(screened[0].q[0], plan.segments[0].q[0])
        np.testing.assert_array_equal(screened[-1].q[-1], plan.segments[-1].q[-1])
        moving = 0
        for a, b in zip(exact, screened, strict=True):
            for name in ("q", "tcp", "press", "owner"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert a.spline is not None and b.spline is not None
            np.testing.assert_array_equal(a.spline[1], b.spline[1])
            if a.spline[0] is not None:
                ca, cb = a.spline[0].coef, b.spline[0].coef
                np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-12 * np.abs(ca).max())
                moving += 1
        assert moving > 0


def test_pieces_rest_at_touch_down_only_when_asked() -> None:
    # touchdown="rest": a piece ends where paint starts; "moving": the landing is left to
    # the blend check, which rounds it within the tracking budget (no piece ends there).
    plan, robot = planned([STRAIGHT])
    (paint,) = [seg for seg in plan.segments if seg.kind == "paint"]
    for mode in ("rest", "moving"):
        starts = [p.q[0] for p in plan_pieces(plan, robot, RetimeSettings(touchdown=mode))]
        rests = any(np.abs(q - paint.q[0]).max() < 1e-12 for q in starts)
        assert rests == (mode == "rest")


def test_a_true_corner_is_a_rest_and_a_small_kink_is_not() -> None:
    kink = np.array([[0.06, 0.08], [0.14, 0.08], [0.22, 0.08 + 0.08 * np.tan(np.radians(5.0))]])
    right = np.array([[0.08, 0.06], [0.16, 0.06], [0.16, 0.14]])
    plan, robot = planned([kink, right])
    pieces = plan_pieces(plan, robot, RetimeSettings())
    ends = np.array([p.tcp[-1] for p in pieces])
    T = plan.cell.base_T_canvas
    corner = T[:3, :3] @ np.array([0.16, 0.06, 0.0]) + T[:3, 3]
    bend = T[:3, :3] @ np.array([0.14, 0.08, 0.0]) + T[:3, 3]
    depth = np.abs((ends - T[:3, 3]) @ T[:3, 2]).max()  # (the press depth below the paper)
    assert np.linalg.norm(ends - corner, axis=1).min() < depth + 1e-4
    assert np.linalg.norm(ends - bend, axis=1).min() > 1e-3
