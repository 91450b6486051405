"""The tracker's assembled step QP is bit for bit the generic build_qp of its tasks and limits."""

from __future__ import annotations

import numpy as np

from planner.ik.configuration import Configuration
from planner.ik.limits import JointVelocityLimit
from planner.ik.qp import build_qp
from planner.ik.track import Tracker
from planner.settings import PlanSettings
from robot import irb120
from robot.cell import default_cell
from robot.collision import CollisionModel
from robot.kinematics import fk
from robot.model import RobotModel
from tests.conftest import random_q


def test_step_qp_equals_build_qp_bitwise(robot: RobotModel, rng: np.random.Generator) -> None:
    """Random configurations (some with the brush close to the table, so damper rows are
    active) and targets: every array equal with ``==``, not just close."""
    cell = default_cell()
    settings = PlanSettings()
    # Two trackers: the damper keeps per-pair distance caches, so each side has its own.
    fast = Tracker(robot, CollisionModel(robot, cell), settings)
    slow = Tracker(robot, CollisionModel(robot, cell), settings)
    near_table = np.array([0.0, 0.9, 0.3, 0.0, 0.4, 0.0])
    qs = list(random_q(rng, robot, 12)) + [near_table + rng.normal(0, 0.02, 6) for _ in range(8)]
    rows = 0
    for q in qs:
        T = fk(robot, q, "tcp")
        target = T[:3, 3] + rng.normal(0, 0.002, 3)
        axis = T[:3, 2] + rng.normal(0, 0.05, 3)  # not unit: the task normalises it
        q_ref = q + rng.normal(0, 0.1, 6)
        dt = float(rng.uniform(1e-3, 0.05))
        conf = Configuration(robot, q)
        got = fast.step_qp(conf, target, axis, q_ref, dt)
        want = build_qp(
            conf,
            slow.step_tasks(target, axis, q_ref),
            [
                slow.position_limit.compute_bounds(conf),
                JointVelocityLimit(irb120.VELOCITY_LIMITS, dt).compute_bounds(conf),
            ],
            [slow.damper.compute_constraint(conf)],
            settings.damping,
        )
        for name in ("H", "c", "lower", "upper", "G", "h"):
            a, b = getattr(got, name), getattr(want, name)
            assert a.shape == b.shape, name
            assert np.array_equal(a, b), name
        rows += got.G.shape[0]
    assert rows > 0  # the damper rows were compared too


def test_solve_step_counts_and_moves_toward_target(robot: RobotModel) -> None:
    tracker = Tracker(robot, CollisionModel(robot, default_cell()), PlanSettings())
    q = np.array([0.1, 0.4, 0.3, 0.2, 1.0, 0.3])
    T = fk(robot, q, "tcp")
    target = T[:3, 3] + np.array([0.002, -0.001, 0.0])
    dq = tracker.solve_step(Configuration(robot, q), target, T[:3, 2], q, 0.02)
    assert tracker.steps == 1
    before = np.linalg.norm(T[:3, 3] - target)
    after = np.linalg.norm(fk(robot, q + dq, "tcp")[:3, 3] - target)
    assert after < 0.1 * before
