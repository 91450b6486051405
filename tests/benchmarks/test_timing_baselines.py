"""The reference timings of the benchmarks: rest to rest per segment (limits at the samples,
rests at every segment end and corner, the spline through a corner) and constant speed
(never faster than TOPP-RA where it is feasible)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.micro.retime import plan_from_strokes, robot_for
from benchmarks.studies.timing_baselines import (
    constant_speed,
    rest_to_rest,
    rest_to_rest_profile,
    split_at_corners,
)
from planner.geometry import segment_distance
from planner.retime import RetimeSettings
from planner.types import JointPlan, PathSegment, Trajectory
from robot.cell import default_cell
from robot.kinematics import fk, jacobian
from robot.model import RobotModel

LIMIT_TOL = 1.01
STRAIGHT = np.array([[0.05, 0.05], [0.25, 0.15]])
CORNER = np.array([[0.10, 0.15], [0.12, 0.05], [0.20, 0.06]])


@pytest.fixture(scope="module")
def setup() -> tuple[JointPlan, RobotModel, RetimeSettings, Trajectory]:
    cell = default_cell()
    robot = robot_for(cell)
    plan = plan_from_strokes(robot, cell, [STRAIGHT, CORNER])
    settings = RetimeSettings()
    return plan, robot, settings, rest_to_rest(plan, robot, settings)


def _mask(traj: Trajectory, k: int) -> np.ndarray:
    s = traj.segments[k]
    return (traj.t >= s.t_start) & (traj.t <= s.t_end)


def _deviation(robot: RobotModel, q: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    tcp = np.array([fk(robot, x)[:3, 3] for x in q])
    return np.min(segment_distance(tcp[:, None], polyline[None, :-1], polyline[None, 1:]), axis=1)


def test_limits_hold_at_every_sample(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    v, a, tau = settings.limits(robot)
    assert np.max(np.abs(traj.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj.tau) / tau) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) > 0.95
    for k, seg in enumerate(plan.segments):
        if seg.kind == "paint":
            m = _mask(traj, k)
            speed = [
                np.linalg.norm(jacobian(robot, x)[:3] @ y)
                for x, y in zip(traj.q[m], traj.qd[m], strict=True)
            ]
            assert max(speed) <= settings.tcp_speed * LIMIT_TOL
            assert np.median(speed) > 0.95 * settings.tcp_speed


def test_every_segment_is_rest_to_rest(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    assert [s.kind for s in traj.segments] == [s.kind for s in plan.segments]
    for k, seg in enumerate(plan.segments):
        prof = rest_to_rest_profile(seg, robot, settings, k)
        assert prof.sd[0] == 0.0 and prof.sd[-1] == 0.0
        _, q, qd, _ = prof.evaluate(np.array([0.0, prof.duration]))
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(q, seg.q[[0, -1]], atol=1e-12)


def test_samples_stay_on_the_geometric_path(setup: tuple) -> None:
    plan, robot, _, traj = setup
    for k, seg in enumerate(plan.segments):
        dev = _deviation(robot, traj.q[_mask(traj, k)], seg.tcp)
        assert dev.max() < 1e-4, (k, seg.kind, dev.max())  # 1 mm waypoints, corners split
        if seg.kind == "paint" and seg.stroke == 0:  # straight stroke
            assert dev.max() < 1e-6


def test_corners_are_split_so_the_spline_does_not_overshoot(setup: tuple) -> None:
    plan, robot, settings, _ = setup
    seg = plan.segments[5]  # the CORNER stroke
    pieces = split_at_corners(seg, settings.corner_angle)
    assert len(pieces) == 2
    np.testing.assert_array_equal(pieces[0].q[-1], pieces[1].q[0])
    assert len(split_at_corners(plan.segments[1], settings.corner_angle)) == 1  # straight
    alone = JointPlan(plan.drawing, plan.cell, (seg,))
    one = rest_to_rest(alone, robot, RetimeSettings(corner_angle=None))
    split = rest_to_rest(alone, robot, settings)
    dev = {
        name: _deviation(robot, tr.q, seg.tcp).max()
        for name, tr in (("one", one), ("split", split))
    }
    assert dev["split"] < 1e-5 < 3e-5 < dev["one"]
    assert split.duration > one.duration  # the stop at the corner costs a little time


def test_no_slower_than_constant_joint_speed(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    base = constant_speed(plan, robot, settings)
    assert traj.duration <= base.duration
    for s, b in zip(traj.segments, base.segments, strict=True):
        if s.kind == "paint":
            assert s.t_end - s.t_start <= b.t_end - b.t_start
    v, _, _ = settings.limits(robot)
    assert np.max(np.abs(base.qd) / v) == pytest.approx(1.0, abs=1e-6)


def test_no_slower_than_a_feasible_trapezoid_on_every_segment(setup: tuple) -> None:
    # Without ramps the baseline is infeasible at the segment ends and beats TOPP-RA on
    # short moves; with ramps it is feasible, so TOPP-RA is never slower.
    plan, robot, settings, traj = setup
    base = constant_speed(plan, robot, settings, ramps=True)
    v, a, tau = settings.limits(robot)
    assert np.max(np.abs(base.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(base.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(base.tau) / tau) <= LIMIT_TOL
    for s, b in zip(traj.segments, base.segments, strict=True):
        assert s.t_end - s.t_start <= (b.t_end - b.t_start) * (1 + 1e-6), s.kind


def test_static_and_duplicate_waypoints(setup: tuple) -> None:
    plan, robot, settings, _ = setup
    q = plan.segments[3].q
    dup = np.concatenate([q[:1], q[:1], q, q[-1:]])
    seg = PathSegment("travel", None, dup, np.zeros((len(dup), 3)), np.zeros(len(dup), bool))
    prof = rest_to_rest_profile(seg, robot, settings)
    ref = rest_to_rest_profile(plan.segments[3], robot, settings)
    assert prof.duration == pytest.approx(ref.duration, rel=1e-6)
    still = PathSegment("dip", None, np.repeat(q[:1], 3, 0), np.zeros((3, 3)), np.zeros(3, bool))
    assert rest_to_rest_profile(still, robot, settings).duration == 0.0
    traj = rest_to_rest(JointPlan(plan.drawing, plan.cell, (still, seg)), robot, settings)
    assert traj.duration == pytest.approx(ref.duration, rel=1e-6)
    assert traj.segments[0].t_end == 0.0


def test_the_retiming_benchmark_runs() -> None:
    from benchmarks.micro.retime import run

    res = run(n_strokes=3, repeats=1, grids=(50, 200))
    assert res["segments"] == 3 * 3 + 2
    assert res["cycle_time_ratio_trapezoid"] <= 1.0 + 1e-6
