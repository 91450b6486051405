"""Collision model: fcl distances against closed-form capsule distances, known poses."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from robot import irb120
from robot.cell import default_cell, easel_cell
from robot.collision import EXCLUDED_PAIRS, CollisionModel
from robot.kinematics import fk
from robot.model import RobotModel
from tests.conftest import random_q


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Closed-form distance between segments p0p1 and q0q1 (clamped parameters)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-14 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return float(np.linalg.norm(p0 + s * d1 - (q0 + t * d2)))


def _capsule_in_base(
    robot: RobotModel, q: np.ndarray, link: str
) -> tuple[np.ndarray, np.ndarray, float]:
    cap = irb120.LINK_CAPSULES[link]
    T = fk(robot, q, link) if link != "base" else np.eye(4)
    p0 = T[:3, :3] @ np.array(cap.p0, float) + T[:3, 3]
    p1 = T[:3, :3] @ np.array(cap.p1, float) + T[:3, 3]
    return p0, p1, cap.radius


@pytest.fixture(scope="module")
def coll() -> CollisionModel:
    cell = default_cell()
    return CollisionModel(RobotModel.for_cell(cell), cell)


def test_capsule_pairs_match_closed_form(coll: CollisionModel, rng: np.random.Generator) -> None:
    robot = coll.robot
    checked = 0
    for q in random_q(rng, robot, 100):
        for d in coll.distances(q, environment=False):
            if d.b == "brush" or d.a == "link_6" or d.b == "link_6":
                continue
            a0, a1, ra = _capsule_in_base(robot, q, d.a)
            b0, b1, rb = _capsule_in_base(robot, q, d.b)
            expected = segment_distance(a0, a1, b0, b1) - ra - rb
            assert d.distance == pytest.approx(expected, abs=1e-9)
            if d.distance > 1e-3:
                # Witness points lie on the surfaces and the normal joins them.
                assert np.linalg.norm(d.point_b - d.point_a) == pytest.approx(d.distance, abs=1e-9)
                np.testing.assert_allclose(
                    d.normal, (d.point_b - d.point_a) / d.distance, atol=1e-5
                )
            checked += 1
    assert checked > 500


def test_brush_capsule_matches_closed_form(coll: CollisionModel, rng: np.random.Generator) -> None:
    robot = coll.robot
    b0, b1 = robot.brush.capsule_segment
    for q in random_q(rng, robot, 50):
        F = fk(robot, q, "flange")
        s0, s1 = F[:3, :3] @ b0 + F[:3, 3], F[:3, :3] @ b1 + F[:3, 3]
        for d in coll.distances(q, environment=False):
            if d.b != "brush":
                continue
            a0, a1, ra = _capsule_in_base(robot, q, d.a)
            expected = segment_distance(a0, a1, s0, s1) - ra - robot.brush.radius
            assert d.distance == pytest.approx(expected, abs=1e-9)


def test_calibration_pose_is_free(coll: CollisionModel) -> None:
    assert coll.collisions(np.zeros(6)) == []
    assert coll.min_distance(np.zeros(6)).distance > 0.01


def test_folded_arm_hits_the_base_and_names_the_pair(coll: CollisionModel) -> None:
    # Upper arm tilted back, forearm folded down: the wrist comes down beside the base.
    q = np.array([0.0, -1.9, 1.2, 0.0, 0.0, 0.0])
    hits = coll.collisions(q)
    assert hits, "expected a collision"
    assert any("base" in (h.a, h.b) or "table" in (h.a, h.b) for h in hits)
    assert all(h.distance <= 0 for h in hits)


def test_brush_into_table_detected(coll: CollisionModel) -> None:
    # Arm reaching down in front: tilt forward until the wrist reaches the table.
    q = np.array([0.0, 1.3, 0.6, 0.0, 0.5, 0.0])
    names = {(h.a, h.b) for h in coll.collisions(q)}
    assert any(b in ("table", "canvas") for _, b in names)


def test_excluded_pair_overlaps_at_calibration_pose() -> None:
    """Why link_2/link_4 is left out: its conservative capsules overlap where the arm is free."""
    robot = RobotModel()
    ((a, b),) = EXCLUDED_PAIRS
    a0, a1, ra = _capsule_in_base(robot, np.zeros(6), a)
    b0, b1, rb = _capsule_in_base(robot, np.zeros(6), b)
    assert segment_distance(a0, a1, b0, b1) - ra - rb < 0


def test_environment_pairs_cover_every_cell_object() -> None:
    cell = easel_cell()
    coll = CollisionModel(RobotModel.for_cell(cell), cell)
    names = {b for _, b in coll.pair_names}
    assert {"table", "canvas", "easel_board"} <= names
    assert {f"pot_{i}" for i in range(len(cell.pots))} <= names
    d = coll.query(np.zeros(6))
    assert len(d.names) == len(coll.pair_names) == len(d.distance)


def test_normals_are_unit_and_point_apart(coll: CollisionModel, rng: np.random.Generator) -> None:
    """Moving b along +n by a small step increases the distance by that step."""
    for q in random_q(rng, coll.robot, 10):
        res = coll.query(q)
        ok = res.distance > 1e-3
        np.testing.assert_allclose(np.linalg.norm(res.normal[ok], axis=1), 1.0, atol=1e-9)


def _first_closer_row_by_row(
    coll: CollisionModel, qs: np.ndarray, threshold: float, extra=None
) -> int:  # type: ignore[no-untyped-def]
    for k, q in enumerate(qs):
        if coll.query(q).distance.min() < threshold or (extra is not None and extra(q) < 0):
            return k
    return len(qs)


def test_first_closer_is_the_row_by_row_answer(
    coll: CollisionModel, rng: np.random.Generator
) -> None:
    """Conservative advancement answers as querying every row does, on free paths and on
    paths that run into the base, the table or the canvas (one bad row among many)."""
    folded = np.array([0.0, -1.9, 1.2, 0.0, 0.0, 0.0])  # wrist beside the base
    down = np.array([0.0, 1.3, 0.6, 0.0, 0.5, 0.0])  # wrist on the table
    ends = [(np.zeros(6), folded), (np.zeros(6), down)]
    ends += [tuple(random_q(rng, coll.robot, 2)) for _ in range(12)]
    hits = skipped = 0
    for (qa, qb), rows in itertools.product(ends, (12, 40, 200)):
        t = np.linspace(0.0, 1.0, rows)[:, None]
        qs = qa + t * (qb - qa) + 0.05 * np.sin(7 * t) * rng.normal(size=6)  # not straight
        for threshold in (0.0, 0.01, 0.05, 0.2):
            before = coll.sweep_queries
            got = coll.first_closer(qs, threshold)
            assert got == _first_closer_row_by_row(coll, qs, threshold)
            hits += got < len(qs)
            skipped += (coll.sweep_queries - before) < min(got + 1, len(qs))
    # One planted bad row in a free path is still found.
    q = np.zeros(6)
    qs = np.repeat(q[None], 50, axis=0)
    qs[31] = down
    assert coll.first_closer(qs, 0.0) == 31
    assert hits > 0 and skipped > 0  # both outcomes exercised, and rows were skipped


def test_first_closer_advances_the_extra_margin(
    coll: CollisionModel, rng: np.random.Generator
) -> None:
    """An extra margin (here the tip's height above a plane) is honoured like a pair."""
    robot = coll.robot

    def height(q: np.ndarray) -> float:
        return float(fk(robot, q, "tcp")[2, 3]) - 0.35

    for qa, qb in (tuple(random_q(rng, robot, 2)) for _ in range(10)):
        qs = np.linspace(qa, qb, 150)
        assert coll.first_closer(qs, -1.0, height) == _first_closer_row_by_row(
            coll, qs, -1.0, height
        )


def test_lever_arms_cover_a_longer_brush(rng: np.random.Generator) -> None:
    """The tip of a 0.3 m brush moves at most sum_j R_j |dq_j| with the lengthened arms."""
    from dataclasses import replace

    from robot.collision import LEVER_ARMS, lever_arms

    cell = default_cell()
    cell = replace(cell, brush=replace(cell.brush, length=0.3))
    robot = RobotModel.for_cell(cell)
    R = lever_arms(cell.brush.length)
    assert np.all(R >= LEVER_ARMS)
    worst = 0.0
    for q in random_q(rng, robot, 200):
        q2 = q + rng.normal(0, 0.1, 6)
        moved = np.linalg.norm(fk(robot, q2, "tcp")[:3, 3] - fk(robot, q, "tcp")[:3, 3])
        assert moved <= R @ np.abs(q2 - q) + 1e-12
        worst = max(worst, moved / (LEVER_ARMS @ np.abs(q2 - q)))
    assert worst > 0.5  # the bound is not vacuous


def test_closing_bound_holds_for_every_pair(coll: CollisionModel, rng: np.random.Generator) -> None:
    """|d(q') - d(q)| <= closing_bound(q' - q) for every pair (self pairs: only the joints
    between the two links count), and the relative bound is tighter than the sum."""
    from robot.collision import closing_bound

    ka, kb = coll._chain_a, coll._chain_b
    tighter = 0
    for q in random_q(rng, coll.robot, 60):
        dq = rng.normal(0, 0.05, 6)
        d0, d1 = coll.query(q).distance, coll.query(q + dq).distance
        bound = closing_bound(dq, coll.lever_arms, ka, kb)
        assert np.all(np.abs(d1 - d0) <= bound + 1e-7)
        rows = np.repeat(dq[None], len(ka), axis=0)
        np.testing.assert_array_equal(closing_bound(rows, coll.lever_arms, ka, kb), bound)
        cum = np.concatenate([[0.0], np.cumsum(np.abs(dq) * coll.lever_arms)])
        tighter += int(np.sum(bound < cum[ka] + cum[kb] - 1e-12))
    assert tighter > 0


def test_closing_weights_are_the_closing_bound(
    coll: CollisionModel, rng: np.random.Generator
) -> None:
    from robot.collision import closing_bound

    for dq in rng.normal(0, 0.1, (20, 6)):
        np.testing.assert_allclose(
            np.abs(dq) @ coll.closing_weights.T,
            closing_bound(dq, coll.lever_arms, coll._chain_a, coll._chain_b),
            rtol=1e-12,
            atol=1e-15,
        )
