"""Closed-form IK: FK round trip over 10,000 poses, seed recovery, limits, singularity."""

from __future__ import annotations

import numpy as np
import pytest

from robot.errors import UnreachableError
from robot.ik import ik, ik_flange, ik_flange_all, ik_nearest
from robot.kinematics import fk
from robot.model import RobotModel
from tests.conftest import random_q


def test_round_trip_and_seed_among_solutions(robot: RobotModel, rng: np.random.Generator) -> None:
    lo, hi = robot.q_min, robot.q_max
    worst = 0.0
    for q in rng.uniform(lo, hi, size=(10_000, 6)):
        T = fk(robot, q, "tcp")
        sols = ik(T, robot.brush.flange_T_tcp, seed=q)
        assert len(sols), f"no solution for reachable q={q}"
        for s in sols:
            assert np.all(s >= lo - 1e-12) and np.all(s <= hi + 1e-12)
            worst = max(worst, float(np.abs(fk(robot, s, "tcp") - T).max()))
        # The seed's own configuration is returned, and first (distance zero).
        np.testing.assert_allclose(sols[0], q, atol=1e-7)
    assert worst < 1e-9


def test_up_to_eight_branches_plus_axis6_turns(robot: RobotModel) -> None:
    q = np.array([0.2, 0.1, -0.3, 0.4, 0.7, 0.2])
    T = fk(robot, q, "flange")
    branches = ik_flange_all(T)
    # A pose well inside the workspace: 2 shoulder x 2 elbow x 2 wrist branches, all exact.
    assert len(branches) == 8
    for b in branches:
        np.testing.assert_allclose(fk(robot, np.array(b), "flange"), T, atol=1e-9)
    sols = ik_flange(T)
    # Filtered to the limits; each kept branch's q6 also shifted by +-2 pi within +-400 deg.
    for s in sols:
        assert any(
            np.allclose(s[:5], b[:5], atol=1e-12)
            and abs((s[5] - b[5]) / (2 * np.pi) - round((s[5] - b[5]) / (2 * np.pi))) < 1e-12
            for b in branches
        )
    q6s = sorted(s[5] for s in sols if np.allclose(s[:5], q[:5], atol=1e-9))
    np.testing.assert_allclose(q6s, [q[5] - 2 * np.pi, q[5], q[5] + 2 * np.pi], atol=1e-9)
    # Distinct arm branches (shoulder/elbow/wrist) appear.
    assert len({tuple(np.round(s[:5], 6)) for s in sols}) >= 2


def test_solutions_ordered_by_distance_to_seed(robot: RobotModel, rng: np.random.Generator) -> None:
    for q in random_q(rng, robot, 50):
        seed = q + rng.normal(0, 0.3, 6)
        sols = ik(fk(robot, q, "tcp"), robot.brush.flange_T_tcp, seed)
        d = [float(np.linalg.norm(s - seed)) for s in sols]
        assert d == sorted(d)


def test_wrist_singularity_keeps_seed_q4(robot: RobotModel) -> None:
    q = np.array([0.3, 0.2, -0.4, 0.5, 0.0, 0.1])
    T = fk(robot, q, "flange")
    seed = np.array([0.3, 0.2, -0.4, 0.9, 0.0, 0.0])
    sols = ik_flange(T, seed)
    assert len(sols)
    best = sols[0]
    assert best[3] == pytest.approx(0.9)
    assert best[3] + best[5] == pytest.approx(q[3] + q[5])
    np.testing.assert_allclose(fk(robot, best, "flange"), T, atol=1e-9)


def test_out_of_reach_is_a_clear_result(robot: RobotModel) -> None:
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.5]
    assert ik(T, robot.brush.flange_T_tcp).shape == (0, 6)
    with pytest.raises(UnreachableError, match="no IK solution"):
        ik_nearest(T, robot.brush.flange_T_tcp)
