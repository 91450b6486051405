"""The continuous timing end to end: limits at the samples, the paint speed, rests only where
the arm must rest, the zones' speeds, the pool, bad settings and inputs.

Tolerances: limits (velocity, acceleration, torque, TCP speed) may be exceeded by at most 1 %
at the samples (TOPP-RA enforces them at the gridpoints, the refinement between them to 1e-4).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.micro.retime import travel_segment
from planner.errors import RetimingError, SegmentRetimingError, SettingsError
from planner.retime import (
    RetimeSettings,
    plan_pieces,
    retime,
    retime_pieces,
    timing,
    workers_for,
)
from planner.settings import PlanSettings
from planner.types import JointPlan, PathSegment, Trajectory
from robot.kinematics import fk, jacobian
from robot.model import RobotModel
from tests.planner.retime.conftest import planned

LIMIT_TOL = 1.01
STRAIGHT = np.array([[0.05, 0.05], [0.25, 0.15]])
CORNER = np.array([[0.10, 0.15], [0.12, 0.05], [0.20, 0.06]])


@pytest.fixture(scope="module")
def two() -> tuple[JointPlan, RobotModel, Trajectory]:
    plan, robot = planned([STRAIGHT, CORNER])
    return plan, robot, retime(plan, robot, RetimeSettings())


def _tcp_speed(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    return np.array(
        [np.linalg.norm(jacobian(robot, a)[:3] @ b) for a, b in zip(q, qd, strict=True)]
    )


def _valid(plan: JointPlan, traj: Trajectory) -> None:
    from planner.check import ValidationSettings, validate_plan

    report = validate_plan(traj, plan, ValidationSettings())
    assert report.ok, [str(v) for v in report.violations[:3]]


def test_limits_hold_at_every_sample_and_are_reached(two: tuple) -> None:
    plan, robot, traj = two
    v, a, tau = RetimeSettings().limits(robot)
    assert np.max(np.abs(traj.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj.tau) / tau) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) > 0.95  # time-optimal, not merely feasible
    _valid(plan, traj)


def test_paint_speed_is_held_while_painting(two: tuple) -> None:
    _, robot, traj = two
    s = RetimeSettings()
    for g in traj.segments:
        if g.kind != "paint":
            continue
        m = (traj.t >= g.t_start) & (traj.t <= g.t_end)
        speed = _tcp_speed(robot, traj.q[m], traj.qd[m])
        assert speed.max() <= s.tcp_speed * LIMIT_TOL
        assert np.median(speed) > 0.9 * s.tcp_speed


def test_samples_stay_on_the_painted_path(two: tuple) -> None:
    from planner.geometry import segment_distance

    plan, robot, traj = two
    for k, (seg, span) in enumerate(zip(plan.segments, traj.segments, strict=True)):
        if seg.kind != "paint":
            continue
        painting = (traj.t >= span.t_start) & (traj.t <= span.t_end)
        tcp = np.array([fk(robot, q)[:3, 3] for q in traj.q[painting]])
        dev = np.min(segment_distance(tcp[:, None], seg.tcp[None, :-1], seg.tcp[None, 1:]), axis=1)
        assert dev.max() < RetimeSettings().blend_tolerance + 1e-5, (k, dev.max())


def test_scaled_limits_are_respected_and_slower(two: tuple) -> None:
    plan, robot, traj = two
    slow = RetimeSettings(velocity_scale=0.5, acceleration_scale=0.5, torque_scale=0.8)
    traj2 = retime(plan, robot, slow)
    v, a, tau = slow.limits(robot)
    assert np.max(np.abs(traj2.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj2.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj2.tau) / tau) <= LIMIT_TOL
    assert traj2.duration > traj.duration


def _painted_speed(
    robot: RobotModel, traj: Trajectory, stroke: int, s: RetimeSettings
) -> np.ndarray:
    """TCP speed over the stroke's paint segment, without the ramps at its ends."""
    m = np.flatnonzero(traj.stroke == stroke)
    assert np.all(np.diff(m) == 1), "one touch-down and one lift-off"
    (span,) = [g for g in traj.segments if g.kind == "paint" and g.stroke == stroke]
    ramp = 4 * s.tcp_speed / s.tcp_acceleration + 2 * s.dt
    inside = (traj.t > span.t_start + ramp) & (traj.t < span.t_end - ramp)
    return _tcp_speed(robot, traj.q[inside], traj.qd[inside])


def test_a_straight_stroke_is_painted_at_constant_speed() -> None:
    plan, robot = planned([STRAIGHT])
    traj = retime(plan, robot, RetimeSettings())
    _valid(plan, traj)
    speed = _painted_speed(robot, traj, 0, RetimeSettings())
    assert len(speed) > 50
    np.testing.assert_allclose(speed, RetimeSettings().tcp_speed, rtol=0.01)


def test_a_small_kink_is_painted_through_and_a_true_corner_stops() -> None:
    s = RetimeSettings()
    kink = np.array([[0.06, 0.08], [0.14, 0.08], [0.22, 0.08 + 0.08 * np.tan(np.radians(5.0))]])
    right = np.array([[0.08, 0.06], [0.16, 0.06], [0.16, 0.14]])
    plan, robot = planned([kink, right])
    traj = retime(plan, robot, s)
    _valid(plan, traj)
    assert _painted_speed(robot, traj, 0, s).min() > 0.8 * s.tcp_speed
    corner = _painted_speed(robot, traj, 1, s)
    # rests on the 90 deg corner: a sample lands up to dt/2 from the rest, where the speed
    # is a_tcp dt / 2 (8 % of the paint speed); a blend within the 60 um budget keeps
    # v = sqrt(a_tcp r) (28 %)
    assert corner.min() < 0.1 * s.tcp_speed
    assert np.sum(corner < 0.2 * s.tcp_speed) < 0.2 * len(corner)


def test_a_hop_between_near_strokes_stays_low_and_never_rests() -> None:
    a = np.array([[0.08, 0.08], [0.20, 0.08]])
    plan, robot = planned([a, (a + [0.0, 0.005])[::-1]])
    traj = retime(plan, robot, RetimeSettings())
    _valid(plan, traj)
    T = plan.cell.base_T_canvas
    m0, m1 = np.flatnonzero(traj.stroke == 0), np.flatnonzero(traj.stroke == 1)
    air = np.arange(m0[-1] + 1, m1[0])
    tip = np.array([fk(robot, q)[:3, 3] for q in traj.q[air]])
    height = (tip - T[:3, 3]) @ T[:3, 2]
    assert height.max() < PlanSettings().hover_height
    assert height.max() < RetimeSettings().contact_zone  # 5 mm apart: inside the zone
    assert np.linalg.norm(traj.qd[air], axis=1).min() > 1e-3  # moving at every air sample


def test_a_landing_while_moving_is_passed_without_a_stop() -> None:
    plan, robot = planned([STRAIGHT])
    s = RetimeSettings(touchdown="moving")
    traj = retime(plan, robot, s)
    _valid(plan, traj)
    (span,) = [g for g in traj.segments if g.kind == "paint"]
    m = np.abs(traj.t - span.t_start) <= 3 * traj.t[1]
    assert _tcp_speed(robot, traj.q[m], traj.qd[m]).min() > 0.02 * s.tcp_speed


def test_press_landing_and_dip_speeds() -> None:
    plan, robot = planned([STRAIGHT])
    s = RetimeSettings()
    traj = retime(plan, robot, s)
    T = plan.cell.base_T_canvas
    tip = np.array([fk(robot, q)[:3, 3] for q in traj.q])
    height = (tip - T[:3, 3]) @ T[:3, 2]
    speed = _tcp_speed(robot, traj.q, traj.qd)
    kinds = np.full(len(traj.t), "", dtype=object)
    for g in traj.segments:
        kinds[(traj.t >= g.t_start) & (traj.t < g.t_end)] = g.kind
    below = (height < -1e-4) & (kinds != "paint")
    assert below.any() and speed[below].max() <= s.press_speed * 1.01
    zone = (
        (height > 1e-4) & (height < s.contact_zone - 1e-4) & (kinds != "paint") & (kinds != "dip")
    )
    rate = np.diff(height) / np.diff(traj.t)
    sinking = np.flatnonzero(zone[:-1] & zone[1:] & (rate < 0))
    assert speed[zone].max() <= s.press_speed * 1.01
    assert len(sinking) and -rate[sinking].min() <= s.contact_speed * 1.01  # the landing
    assert speed[sinking].max() > 1.1 * s.contact_speed  # a hop leans as it sinks
    slow = retime(plan, robot, replace(s, press_speed=s.contact_speed))
    assert slow.duration > traj.duration
    dips = [g for g in traj.segments if g.kind == "dip"]
    bottom = min(float(seg.tcp[:, 2].min()) for seg in plan.segments if seg.kind == "dip")
    in_dip = np.zeros(len(traj.t), dtype=bool)
    for g in dips:
        in_dip |= (traj.t >= g.t_start) & (traj.t < g.t_end)
    above_paint = tip[:, 2] - bottom - PlanSettings().dip_depth
    wet = in_dip & (above_paint < s.contact_zone - 1e-4)
    dry = in_dip & (above_paint > s.contact_zone + 0.01)
    assert wet.any() and dry.any()
    assert speed[wet].max() <= s.contact_speed * 1.01
    assert speed[dry].max() > 2 * s.contact_speed  # the way down to the pot is not a crawl


def test_pieces_are_the_problems_and_a_pool_gives_the_same_timing(
    wave: tuple[JointPlan, RobotModel], monkeypatch: pytest.MonkeyPatch
) -> None:
    plan, robot = wave
    settings = RetimeSettings(workers=1, solver="seidel")
    pieces = plan_pieces(plan, robot, settings)
    assert len(pieces) < len(plan.segments)
    stats: dict[str, float] = {}
    serial = retime_pieces(pieces, plan, robot, settings, stats)
    assert stats["problems"] <= len(pieces) <= stats["solves"]
    monkeypatch.setattr(timing, "POOL_MIN_PIECES", 1)
    assert workers_for(replace(settings, workers=2), len(pieces)) == 2
    pooled = retime_pieces(pieces, plan, robot, replace(settings, workers=2))
    for a, b in zip(serial, pooled, strict=True):
        for name in ("grid", "sd", "sdd", "ts", "owner"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def _workers_in_child(n_pieces: int) -> int:
    return workers_for(RetimeSettings(), n_pieces)


def test_no_pool_inside_a_child_process() -> None:
    # paintplan batch plans in worker processes: the retiming there stays in one process.
    assert workers_for(RetimeSettings(workers=2), 10_000) == 2
    assert workers_for(RetimeSettings(workers=2), 3) == 1  # too few pieces for a pool
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        assert pool.submit(_workers_in_child, 10_000).result() == 1


def test_a_still_segment_takes_no_time(two: tuple) -> None:
    plan, robot, traj = two
    first = plan.segments[0]
    still = PathSegment(first.kind, first.stroke, np.repeat(first.q[:1], 3, axis=0),
                        np.repeat(first.tcp[:1], 3, axis=0), np.zeros(3, bool))  # fmt: skip
    longer = retime(replace(plan, segments=(still, *plan.segments)), robot, RetimeSettings())
    assert longer.segments[0].t_end == 0.0
    assert longer.duration == pytest.approx(traj.duration, rel=1e-6)


def test_an_infeasible_plan_names_its_first_segment(two: tuple) -> None:
    plan, robot, _ = two
    with pytest.raises(RetimingError) as info:
        retime(plan, robot, RetimeSettings(torque_scale=0.05))  # gravity exceeds 5 %
    err = info.value
    assert isinstance(err, SegmentRetimingError)
    assert err.segment == 0 and err.kind == plan.segments[0].kind
    assert f"segment 0 ({plan.segments[0].kind})" in str(err)


def test_segments_that_do_not_meet_are_named(wave: tuple[JointPlan, RobotModel]) -> None:
    plan, robot = wave
    segs = list(plan.segments)
    for k in (2, len(segs) - 1):
        moved = list(segs)
        g = moved[k]
        moved[k] = type(g)(g.kind, g.stroke, g.q + 0.01, g.tcp, g.press)
        with pytest.raises(
            SegmentRetimingError, match=rf"segment {k} .*rad away from where segment {k - 1}"
        ):
            retime(replace(plan, segments=tuple(moved)), robot, RetimeSettings(workers=1))
    q1 = plan.segments[0].q[0] + 0.1
    bad = JointPlan(
        plan.drawing, plan.cell, (plan.segments[0], travel_segment(robot, q1, q1 + 0.1))
    )
    with pytest.raises(SegmentRetimingError, match="segment 1"):
        retime(bad, robot)


@pytest.mark.parametrize(
    "kwargs",
    [{"dt": 0.0}, {"tcp_speed": -1.0}, {"velocity_scale": 0.0}, {"torque_scale": 1.5},
     {"press_speed": 0.0}, {"workers": -1}, {"solver": "simplex"}, {"continuous": False},
     {"touchdown": "hover"}, {"stop_angle": 0.0}],
)  # fmt: skip
def test_bad_settings(kwargs: dict) -> None:
    with pytest.raises(SettingsError):
        RetimeSettings(**kwargs)
