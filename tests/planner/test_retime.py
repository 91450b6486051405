"""TOPP-RA retiming: limits at the controller samples, TCP speed, rests, geometry, baseline.

Tolerances: limits (velocity, acceleration, torque, TCP speed) may be exceeded by at most
1 % at the samples (TOPP-RA enforces them at the gridpoints; between them the path's
coefficients vary slightly).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import toppra

from benchmarks.bench_retime import plan_from_strokes, robot_for, travel_segment
from planner.errors import RetimingError, SettingsError
from planner.retime import (
    GridPolicy,
    RetimeSettings,
    SegmentRetimingError,
    constant_speed_timing,
    joint_path,
    retime,
    retime_segment,
    split_at_corners,
)
from planner.types import JointPlan, PathSegment, Trajectory
from robot.cell import default_cell
from robot.kinematics import fk, jacobian
from robot.model import RobotModel

LIMIT_TOL = 1.01  # at most 1 % over a limit at any sample
STRAIGHT = np.array([[0.05, 0.05], [0.25, 0.15]])
CORNER = np.array([[0.10, 0.15], [0.12, 0.05], [0.20, 0.06]])


@pytest.fixture(scope="module")
def setup() -> tuple[JointPlan, RobotModel, RetimeSettings, Trajectory]:
    cell = default_cell()
    robot = robot_for(cell)
    plan = plan_from_strokes(robot, cell, [STRAIGHT, CORNER])
    settings = RetimeSettings(continuous=False)  # the rest-to-rest timing; continuous below
    return plan, robot, settings, retime(plan, robot, settings)


def _segment_mask(traj: Trajectory, k: int) -> np.ndarray:
    s = traj.segments[k]
    return (traj.t >= s.t_start) & (traj.t <= s.t_end)


def _tcp_speed(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    return np.array(
        [np.linalg.norm(jacobian(robot, a)[:3] @ b) for a, b in zip(q, qd, strict=True)]
    )


def _distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    out = np.empty(len(points))
    for i, x in enumerate(points):
        u = np.clip(((x - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-30), 0.0, 1.0)
        out[i] = np.min(np.linalg.norm(a + u[:, None] * ab - x, axis=1))
    return out


def test_limits_hold_at_every_sample(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    v, a, tau = settings.limits(robot)
    assert np.max(np.abs(traj.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj.tau) / tau) <= LIMIT_TOL
    # The limits are actually reached (time-optimal, not merely feasible).
    assert np.max(np.abs(traj.qdd) / a) > 0.95


def test_torque_is_inverse_dynamics(setup: tuple) -> None:
    _, robot, _, traj = setup
    from robot.dynamics import rnea

    for i in (0, len(traj) // 3, len(traj) - 1):
        np.testing.assert_allclose(traj.tau[i], rnea(robot, traj.q[i], traj.qd[i], traj.qdd[i]))


def test_tcp_speed_limited_on_paint_segments(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    for k, seg in enumerate(plan.segments):
        if seg.kind != "paint":
            continue
        m = _segment_mask(traj, k)
        speed = _tcp_speed(robot, traj.q[m], traj.qd[m])
        assert speed.max() <= settings.tcp_speed * LIMIT_TOL
        # and it paints at that speed over most of the stroke
        assert np.median(speed) > 0.95 * settings.tcp_speed


def test_uniform_sampling_at_controller_period(setup: tuple) -> None:
    _, _, settings, traj = setup
    dts = np.diff(traj.t)
    assert traj.t[0] == 0.0
    np.testing.assert_allclose(dts[:-1], settings.dt, rtol=0, atol=1e-12)
    assert 0 < dts[-1] <= settings.dt + 1e-12
    assert traj.duration == pytest.approx(traj.segments[-1].t_end)
    for n, arr in (("q", traj.q), ("qd", traj.qd), ("qdd", traj.qdd), ("tau", traj.tau)):
        assert arr.shape == (len(traj), 6), n


def test_segments_are_contiguous_and_rest_to_rest(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    segs = traj.segments
    assert [s.kind for s in segs] == [s.kind for s in plan.segments]
    assert segs[0].t_start == 0.0
    for s0, s1 in zip(segs[:-1], segs[1:], strict=True):
        assert s1.t_start == pytest.approx(s0.t_end)
    np.testing.assert_allclose(traj.qd[[0, -1]], 0.0, atol=1e-12)
    for k, seg in enumerate(plan.segments):
        prof = retime_segment(seg, robot, settings, k)
        assert prof.sd[0] == 0.0 and prof.sd[-1] == 0.0
        _, q, qd, _ = prof.evaluate(np.array([0.0, prof.duration]))
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(q, seg.q[[0, -1]], atol=1e-12)


def test_positions_are_continuous(setup: tuple) -> None:
    _, robot, settings, traj = setup
    v, _, _ = settings.limits(robot)
    step = np.abs(np.diff(traj.q, axis=0))
    assert np.all(step <= v * settings.dt * LIMIT_TOL)


def test_samples_stay_on_the_geometric_path(setup: tuple) -> None:
    plan, robot, _, traj = setup
    for k, seg in enumerate(plan.segments):
        m = _segment_mask(traj, k)
        tcp = np.array([fk(robot, q)[:3, 3] for q in traj.q[m]])
        dev = _distance_to_polyline(tcp, seg.tcp)
        # 1 mm waypoints: the spline stays within 0.1 mm of the polyline (corners included).
        assert dev.max() < 1e-4, (k, seg.kind, dev.max())
        if seg.kind == "paint" and seg.stroke == 0:  # straight stroke
            assert dev.max() < 1e-6


def test_corners_are_split_so_the_spline_does_not_overshoot(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    seg = plan.segments[5]  # the CORNER stroke
    pieces = split_at_corners(seg, settings.corner_angle)
    assert len(pieces) == 2
    np.testing.assert_array_equal(pieces[0].q[-1], pieces[1].q[0])
    assert len(split_at_corners(plan.segments[1], settings.corner_angle)) == 1  # straight
    # with the split, samples follow the corner closely; one spline through it overshoots
    one = retime(
        JointPlan(plan.drawing, plan.cell, (seg,)),
        robot,
        RetimeSettings(corner_angle=None, continuous=False),
    )
    split = retime(JointPlan(plan.drawing, plan.cell, (seg,)), robot, settings)
    dev = {}
    for name, tr in (("one", one), ("split", split)):
        tcp = np.array([fk(robot, q)[:3, 3] for q in tr.q])
        dev[name] = _distance_to_polyline(tcp, seg.tcp).max()
    assert dev["split"] < 1e-5 < 3e-5 < dev["one"]
    assert split.duration > one.duration  # the stop at the corner costs a little time


def test_stroke_labels(setup: tuple) -> None:
    plan, _, _, traj = setup
    for k, seg in enumerate(plan.segments):
        labels = traj.stroke[_segment_mask(traj, k)][:-1]  # last sample starts the next one
        if seg.kind == "paint":
            assert np.all(labels == seg.stroke)
        elif seg.kind == "travel":
            assert np.all(labels == -1)
        else:  # approach ends pressed, retreat starts pressed, both clear at the hover end
            assert set(labels) <= {-1, seg.stroke}
            assert (labels[-1] if seg.kind == "approach" else labels[0]) in (-1, seg.stroke)
            assert (labels[0] if seg.kind == "approach" else labels[-1]) == -1
    assert set(np.unique(traj.stroke)) == {-1, 0, 1}


def test_stroke_labels_match_the_tip_height(setup: tuple) -> None:
    # Every sample with the tip at/below the canvas carries its stroke, and no labelled
    # sample is above it (the touch-down/lift-off interval is decided by FK).
    plan, robot, _, traj = setup
    T = plan.cell.base_T_canvas
    z = np.array([(fk(robot, q)[:3, 3] - T[:3, 3]) @ T[:3, 2] for q in traj.q])
    assert np.all(z[traj.stroke < 0] > -1e-6)
    assert np.all(z[traj.stroke >= 0] < 1e-6)


def test_exact_constant_acceleration_matches_toppra_parametrizer(setup: tuple) -> None:
    plan, robot, settings, _ = setup
    prof = retime_segment(plan.segments[5], robot, settings)
    ref = toppra.parametrizer.ParametrizeConstAccel(prof.path, prof.grid, prof.sd)
    ts = np.linspace(0.0, prof.duration, 301)
    _, q, qd, qdd = prof.evaluate(ts)
    assert ref.duration == pytest.approx(prof.duration, rel=1e-12)
    np.testing.assert_allclose(q, ref(ts), atol=1e-10)
    np.testing.assert_allclose(qd, ref(ts, 1), atol=1e-9)
    np.testing.assert_allclose(qdd, ref(ts, 2), atol=1e-7)


def test_no_slower_than_constant_joint_speed(setup: tuple) -> None:
    plan, robot, settings, traj = setup
    base = constant_speed_timing(plan, robot, settings)
    assert traj.duration <= base.duration
    # per paint segment too (the baseline is held back by the path's worst point)
    for s, b in zip(traj.segments, base.segments, strict=True):
        if s.kind == "paint":
            assert s.t_end - s.t_start <= b.t_end - b.t_start
    v, _, _ = settings.limits(robot)
    assert np.max(np.abs(base.qd) / v) == pytest.approx(1.0, abs=1e-6)


def test_no_slower_than_a_feasible_trapezoid_on_every_segment(setup: tuple) -> None:
    # Without ramps the baseline is infeasible at the segment ends and beats TOPP-RA on
    # short rest-to-rest moves; with ramps it is feasible, so TOPP-RA is never slower.
    plan, robot, settings, traj = setup
    base = constant_speed_timing(plan, robot, settings, ramps=True)
    v, a, tau = settings.limits(robot)
    assert np.max(np.abs(base.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(base.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(base.tau) / tau) <= LIMIT_TOL
    for s, b in zip(traj.segments, base.segments, strict=True):
        assert s.t_end - s.t_start <= (b.t_end - b.t_start) * (1 + 1e-6), s.kind


def test_scaled_limits_are_respected_and_slower(setup: tuple) -> None:
    plan, robot, _, traj = setup
    slow = RetimeSettings(
        velocity_scale=0.5, acceleration_scale=0.5, torque_scale=0.8, continuous=False
    )
    traj2 = retime(plan, robot, slow)
    v, a, tau = slow.limits(robot)
    assert np.max(np.abs(traj2.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj2.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj2.tau) / tau) <= LIMIT_TOL
    assert traj2.duration > traj.duration


def test_infeasible_segment_names_index_and_kind(setup: tuple) -> None:
    plan, robot, _, _ = setup
    weak = RetimeSettings(torque_scale=0.05)  # gravity alone exceeds 5 % of the limits
    with pytest.raises(RetimingError) as info:
        retime(plan, robot, weak)
    err = info.value
    assert isinstance(err, SegmentRetimingError)
    assert err.segment == 0 and err.kind == "approach"
    assert "segment 0 (approach)" in str(err)


def test_segments_that_do_not_meet_are_rejected(setup: tuple) -> None:
    plan, robot, _, _ = setup
    q0, q1 = plan.segments[0].q[0], plan.segments[0].q[0] + 0.1
    bad = JointPlan(
        plan.drawing, plan.cell, (plan.segments[0], travel_segment(robot, q1, q1 + 0.1))
    )
    assert np.max(np.abs(q0 - q1)) > 0
    with pytest.raises(SegmentRetimingError, match="segment 1"):
        retime(bad, robot)


def test_static_and_duplicate_waypoints(setup: tuple) -> None:
    plan, robot, settings, _ = setup
    q = plan.segments[3].q
    dup = np.concatenate([q[:1], q[:1], q, q[-1:]])  # duplicates at both ends
    seg = PathSegment("travel", None, dup, np.zeros((len(dup), 3)), np.zeros(len(dup)))
    prof = retime_segment(seg, robot, settings)
    ref = retime_segment(plan.segments[3], robot, settings)
    assert prof.duration == pytest.approx(ref.duration, rel=1e-6)
    still = PathSegment("dip", None, np.repeat(q[:1], 3, 0), np.zeros((3, 3)), np.zeros(3))
    prof = retime_segment(still, robot, settings)
    assert prof.duration == 0.0
    traj = retime(JointPlan(plan.drawing, plan.cell, (still, seg)), robot, settings)
    assert traj.duration == pytest.approx(ref.duration, rel=1e-6)
    assert traj.segments[0].t_end == 0.0


def test_grid_policy_follows_length_and_curvature(setup: tuple) -> None:
    plan, _, _, _ = setup
    policy = GridPolicy(per_waypoint=0.0)
    straight_path, straight_knots, _ = joint_path(plan.segments[3].q)  # joint-space line
    corner_path, corner_knots, _ = joint_path(plan.segments[5].q)
    assert straight_path is not None and corner_path is not None
    g = policy.gridpoints(straight_path, straight_knots)
    assert len(g) - 1 == max(policy.min_intervals, int(np.ceil(g[-1] / policy.max_step)))
    g2 = policy.gridpoints(corner_path, corner_knots)
    assert np.all(np.diff(g2) > 0) and g2[0] == 0.0 and g2[-1] == corner_knots[-1]
    # denser where the path bends: the smallest interval sits at the stroke's corner
    corner_s = corner_knots[np.argmax(np.linalg.norm(corner_path(corner_knots, 2), axis=1))]
    i = int(np.argmin(np.diff(g2)))
    assert abs(g2[i] - corner_s) < 0.05 * corner_knots[-1]
    assert len(GridPolicy(fixed=57).gridpoints(corner_path, corner_knots)) == 57


def test_retimes_a_planned_drawing() -> None:
    # The planner's own output (dips, travel, approach/paint/retreat) retimes within limits.
    from planner.path.plan import plan_drawing
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    robot = robot_for(cell)
    drawing = Drawing(
        cell.canvas.width,
        cell.canvas.height,
        (Stroke(np.array([[0.05, 0.05], [0.15, 0.10], [0.20, 0.05]]), 0.004),),
    )
    plan = plan_drawing(drawing, cell)
    settings = RetimeSettings()
    traj = retime(plan, robot, settings)
    v, a, tau = settings.limits(robot)
    assert np.max(np.abs(traj.qd) / v) <= LIMIT_TOL
    assert np.max(np.abs(traj.qdd) / a) <= LIMIT_TOL
    assert np.max(np.abs(traj.tau) / tau) <= LIMIT_TOL
    assert len(traj.segments) == len(plan.segments)
    assert set(np.unique(traj.stroke)) == {-1, 0}


def test_benchmark_runs() -> None:
    from benchmarks.bench_retime import run

    res = run(n_strokes=3, repeats=1, grids=(50, 200))
    assert res["segments"] == 3 * 3 + 2
    assert res["cycle_time_ratio_trapezoid"] <= 1.0 + 1e-6


@pytest.mark.parametrize(
    "kwargs",
    [
        {"dt": 0.0},
        {"tcp_speed": -1.0},
        {"velocity_scale": 0.0},
        {"torque_scale": 1.5},
        {"press_speed": 0.0},
        {"workers": -1},
    ],
)
def test_bad_settings(kwargs: dict) -> None:
    with pytest.raises(SettingsError):
        RetimeSettings(**kwargs)
    with pytest.raises(SettingsError):
        GridPolicy(max_step=0.0)


# -- continuous timing (the default) ---------------------------------------------------------


def _planned(strokes: list[np.ndarray]) -> tuple[JointPlan, RobotModel, Trajectory]:
    from planner.path.plan import plan_drawing
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    robot = robot_for(cell)
    drawing = Drawing(
        cell.canvas.width, cell.canvas.height, tuple(Stroke(p, 0.002) for p in strokes)
    )
    plan = plan_drawing(drawing, cell)
    return plan, robot, retime(plan, robot, RetimeSettings())


def _valid(plan: JointPlan, traj: Trajectory) -> None:
    from planner.check import ValidationSettings, validate_plan

    report = validate_plan(traj, plan, ValidationSettings())
    assert report.ok, [str(v) for v in report.violations[:3]]


def _painted_speed(
    robot: RobotModel, traj: Trajectory, stroke: int, settings: RetimeSettings
) -> np.ndarray:
    """TCP speed over the stroke's paint segment, without the ramps at its ends
    (``v / a_tcp`` long, four times for margin); the stroke lands and lifts off once."""
    m = np.flatnonzero(traj.stroke == stroke)
    assert np.all(np.diff(m) == 1), "one touch-down and one lift-off"
    (span,) = [g for g in traj.segments if g.kind == "paint" and g.stroke == stroke]
    ramp = 4 * settings.tcp_speed / settings.tcp_acceleration + 2 * settings.dt
    inside = (traj.t > span.t_start + ramp) & (traj.t < span.t_end - ramp)
    return _tcp_speed(robot, traj.q[inside], traj.qd[inside])


def test_straight_stroke_lands_once_paints_at_constant_speed_and_lifts_once() -> None:
    plan, robot, traj = _planned([STRAIGHT])
    _valid(plan, traj)
    s = RetimeSettings()
    speed = _painted_speed(robot, traj, 0, s)
    assert len(speed) > 50
    np.testing.assert_allclose(speed, s.tcp_speed, rtol=0.01)  # no stop, no slow-down


KINK = np.array([[0.06, 0.08], [0.14, 0.08], [0.22, 0.08 + 0.08 * np.tan(np.radians(5.0))]])
RIGHT = np.array([[0.08, 0.06], [0.16, 0.06], [0.16, 0.14]])


def test_small_kink_is_painted_through_and_a_true_corner_stops() -> None:
    s = RetimeSettings()
    plan, robot, traj = _planned([KINK, RIGHT])
    _valid(plan, traj)  # within the tracking tolerance
    kink = _painted_speed(robot, traj, 0, s)
    assert kink.min() > 0.8 * s.tcp_speed
    corner = _painted_speed(robot, traj, 1, s)
    # rests on the 90 deg corner: a sample lands up to dt/2 from the rest, where the speed
    # is a_tcp dt / 2 = 4 mm/s (8 % of the paint speed); a blend passed within the 60 um
    # budget would keep v = sqrt(a_tcp r) ~ 14 mm/s (28 %)
    assert corner.min() < 0.1 * s.tcp_speed
    assert np.sum(corner < 0.2 * s.tcp_speed) < 0.2 * len(corner)


def test_transition_between_near_strokes_stays_low_and_never_rests_mid_air() -> None:
    from planner.settings import PlanSettings

    a = np.array([[0.08, 0.08], [0.20, 0.08]])
    plan, robot, traj = _planned([a, (a + [0.0, 0.005])[::-1]])
    _valid(plan, traj)
    T = plan.cell.base_T_canvas
    m0, m1 = np.flatnonzero(traj.stroke == 0), np.flatnonzero(traj.stroke == 1)
    air = np.arange(m0[-1] + 1, m1[0])
    tip = np.array([fk(robot, q)[:3, 3] for q in traj.q[air]])
    height = (tip - T[:3, 3]) @ T[:3, 2]
    assert height.max() < PlanSettings().hover_height  # lower than the old hover lift
    # 5 mm apart, the hop stays inside the contact zone (it rose 4.6 mm when it left and
    # joined the vertical moves at the zone's top, 2.6 mm with the lowest tangents 1.0)
    assert height.max() < RetimeSettings().contact_zone
    speed = np.linalg.norm(traj.qd[air], axis=1)
    assert speed.min() > 1e-3  # moving at every air sample: no rest between the strokes
    moves = [seg.kind for seg in plan.segments]
    assert moves.count("travel") >= 1


@pytest.mark.parametrize("speed", [0.5])
def test_limits_hold_at_samples_and_between_gridpoints_when_fast(speed: float) -> None:
    # Tolerance: 1e-4 relative (refinement stops within ~1e-6); the validator allows 1e-3.
    from planner.path.plan import plan_drawing
    from planner.retime import plan_pieces, retime_piece, segment_constraints
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    robot = robot_for(cell)
    wave = np.column_stack(
        [np.linspace(0.05, 0.25, 60), 0.10 + 0.03 * np.sin(np.linspace(0, 3 * np.pi, 60))]
    )
    drawing = Drawing(cell.canvas.width, cell.canvas.height, (Stroke(wave, 0.002),))
    plan = plan_drawing(drawing, cell)
    settings = RetimeSettings(tcp_speed=speed, tcp_acceleration=20.0)
    v, a, _ = settings.limits(robot)
    traj = retime(plan, robot, settings)
    assert np.max(np.abs(traj.qd) / v) <= 1 + 1e-4
    assert np.max(np.abs(traj.qdd) / a) <= 1 + 1e-4
    common, _, _ = segment_constraints(robot, settings)
    for k, piece in enumerate(plan_pieces(plan, robot, settings)):
        prof = retime_piece(piece, plan, robot, settings, common, k)
        if prof.path is None:
            continue
        t = np.linspace(0.0, prof.duration, 20 * len(prof.grid))
        _, _, qd, qdd = prof.evaluate(t)
        assert np.max(np.abs(qd) / v) <= 1 + 1e-4
        assert np.max(np.abs(qdd) / a) <= 1 + 1e-4
    _valid(plan, traj)


def test_landing_while_moving_stays_within_tolerance() -> None:
    # touchdown="moving": the landing corner is rounded within the tracking budget and
    # passed without a stop (no piece ends there, the sampled speed stays above 2 % of the
    # paint speed); the default lands at rest (a piece, rest to rest, ends where paint
    # starts). The sampled minimum at a rest depends on where the samples fall (up to
    # dt / 2 from it, ~8 mm/s at the press's deceleration), so it is not compared.
    from planner.path.plan import plan_drawing
    from planner.retime import plan_pieces
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    robot = robot_for(cell)
    drawing = Drawing(cell.canvas.width, cell.canvas.height, (Stroke(STRAIGHT, 0.002),))
    plan = plan_drawing(drawing, cell)
    (paint,) = [seg for seg in plan.segments if seg.kind == "paint"]
    for mode in ("rest", "moving"):
        settings = RetimeSettings(touchdown=mode)
        traj = retime(plan, robot, settings)
        _valid(plan, traj)
        starts = [p.q[0] for p in plan_pieces(plan, robot, settings)]
        rests = any(np.abs(q - paint.q[0]).max() < 1e-12 for q in starts)
        assert rests == (mode == "rest")
        if mode == "moving":
            (span,) = [g for g in traj.segments if g.kind == "paint"]
            m = np.abs(traj.t - span.t_start) <= 3 * traj.t[1]
            speed = _tcp_speed(robot, traj.q[m], traj.qd[m])
            assert speed.min() > 0.02 * settings.tcp_speed


# -- grid, press speed, cost per path (issue 13, retiming half) -------------------------------


def _wave_plan() -> tuple[JointPlan, RobotModel]:
    from planner.path.plan import plan_drawing
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    wave = np.column_stack(
        [np.linspace(0.05, 0.25, 60), 0.10 + 0.03 * np.sin(np.linspace(0, 3 * np.pi, 60))]
    )
    drawing = Drawing(cell.canvas.width, cell.canvas.height, (Stroke(wave, 0.002),))
    return plan_drawing(drawing, cell), robot_for(cell)


@pytest.fixture(scope="module")
def wave() -> tuple[JointPlan, RobotModel]:
    return _wave_plan()


def test_overshoot_finds_the_acceleration_peak_between_gridpoints(wave: tuple) -> None:
    # Independent check of the exact (quadratic) peak: a dense evaluation of every interval.
    from planner.retime import _overshoot, plan_pieces, retime_piece, segment_constraints

    plan, robot = wave
    settings = RetimeSettings(grid=GridPolicy(interval=0.03))  # coarse on purpose
    v, a, _ = settings.limits(robot)
    common, _, _ = segment_constraints(robot, settings)
    f = np.linspace(0.0, 1.0, 203)[1:-1]  # interior: at a gridpoint sdd jumps
    peak = 0.0
    for piece in plan_pieces(plan, robot, settings):
        prof = retime_piece(piece, plan, robot, settings, common)
        if prof.path is None:
            continue
        exact = _overshoot(prof, np.full(6, np.inf), a)  # acceleration only
        dt = np.diff(prof.ts)
        t = (prof.ts[:-1, None] + f[None, :] * dt[:, None]).ravel()
        _, _, _, qdd = prof.evaluate(t)
        dense = (np.abs(qdd) / a).max(axis=1).reshape(-1, len(f)).max(axis=1)
        assert np.all(exact >= dense - 1e-9)  # never below what the samples show
        # and the peak, not a loose bound: qdd densely in s, ends included, with each
        # interval's own sdd (at a gridpoint the next interval's sdd takes over in time)
        fs = np.linspace(0.0, 1.0, 1001)
        ds = np.diff(prof.grid)
        sv = (prof.grid[:-1, None] + fs * ds[:, None]).ravel()
        u = np.repeat(prof.sdd, len(fs))
        x = np.repeat(prof.sd[:-1] ** 2, len(fs)) + 2.0 * u * (
            sv - np.repeat(prof.grid[:-1], len(fs))
        )
        q2 = prof.path(sv, 1) * u[:, None] + prof.path(sv, 2) * x[:, None]
        brute = (np.abs(q2) / a).max(axis=1).reshape(-1, len(fs)).max(axis=1)
        np.testing.assert_allclose(exact, brute, atol=1e-6)
        peak = max(peak, float(dense.max()))
    assert peak > 0.9  # the air moves do use their acceleration limits


def test_coarse_time_grid_keeps_the_limits_between_gridpoints(wave: tuple) -> None:
    # Tolerance 1e-4 relative, as for the fine grid; checked 40 times per grid interval.
    from planner.retime import plan_pieces, retime_piece, segment_constraints

    plan, robot = wave
    fine = RetimeSettings(grid=GridPolicy(interval=None), tcp_speed=0.2)
    coarse = replace(fine, grid=GridPolicy(interval=0.02))
    v, a, _ = fine.limits(robot)
    counts = {}
    for label, settings in (("fine", fine), ("coarse", coarse)):
        common, _, _ = segment_constraints(robot, settings)
        counts[label] = 0
        for piece in plan_pieces(plan, robot, settings):
            prof = retime_piece(piece, plan, robot, settings, common)
            if prof.path is None:
                continue
            counts[label] += len(prof.grid)
            t = np.linspace(0.0, prof.duration, 40 * len(prof.grid))
            _, _, qd, qdd = prof.evaluate(t)
            assert np.max(np.abs(qd) / v) <= 1 + 1e-4
            assert np.max(np.abs(qdd) / a) <= 1 + 1e-4
    assert counts["coarse"] < counts["fine"]


def test_time_grid_spacing_follows_the_speed(setup: tuple) -> None:
    # One gridpoint per `interval` of motion at the speed the limits allow: a slow paint
    # segment gets more gridpoints per radian than a fast travel move.
    plan, robot, _, _ = setup
    policy = GridPolicy(interval=0.01, per_waypoint=0.0)
    v, a, _ = RetimeSettings().limits(robot)
    travel = next(s for s in plan.segments if s.kind == "travel")
    path, knots, _ = joint_path(travel.q)
    assert path is not None
    g = policy.gridpoints(path, knots, (v, a))
    g_capped = policy.gridpoints(path, knots, (v, a), np.full(len(knots) - 1, 0.1))
    with np.errstate(divide="ignore"):
        sd_v = np.min(v / np.abs(path(knots, 1)), axis=1)  # velocity-limited sd per knot
    assert np.max(np.diff(g)) <= 0.01 * sd_v.max() * (1 + 1e-9)
    np.testing.assert_allclose(np.diff(g_capped), knots[-1] / (len(g_capped) - 1), rtol=1e-6)
    assert len(g_capped) - 1 == int(np.ceil(knots[-1] / (0.01 * 0.1) - 1e-9))


def test_press_and_landing_speeds() -> None:
    # Below the paper the TCP is held to press_speed, in the landing zone to contact_speed.
    plan, robot, traj = _planned([STRAIGHT])
    s = RetimeSettings()
    T = plan.cell.base_T_canvas
    tip = np.array([fk(robot, q)[:3, 3] for q in traj.q])
    height = (tip - T[:3, 3]) @ T[:3, 2]
    speed = _tcp_speed(robot, traj.q, traj.qd)
    kinds = np.full(len(traj.t), "", dtype=object)
    for g in traj.segments:
        kinds[(traj.t >= g.t_start) & (traj.t < g.t_end)] = g.kind
    below = (height < -1e-4) & (kinds != "paint")
    landing = (kinds == "approach") & (height > 1e-4) & (height < s.contact_zone - 1e-4)
    assert below.any() and landing.any()
    assert speed[below].max() <= s.press_speed * 1.01
    assert speed[landing].max() <= s.contact_speed * 1.01
    # Anywhere in the zone off paint and dips: at most press_speed, and sinking toward
    # the paper at most contact_speed along its normal; a hop leans (faster along the
    # canvas than contact_speed, which the old TCP rule would not allow).
    zone = (height > 1e-4) & (height < s.contact_zone - 1e-4) & (kinds != "paint")
    zone &= kinds != "dip"
    # sinking rate over each controller step with both ends in the zone (a chord: at
    # most the largest rate inside the step)
    rate = np.diff(height) / np.diff(traj.t)
    step = zone[:-1] & zone[1:]
    sinking = np.flatnonzero(step & (rate < 0))
    assert speed[zone].max() <= s.press_speed * 1.01
    assert len(sinking) and -rate[sinking].min() <= s.contact_speed * 1.01
    # (the old TCP rule: at most 1.01 contact_speed; this hop from the travel height leans
    # its steepest at the zone's top, 1.18x there)
    assert speed[sinking].max() > 1.1 * s.contact_speed
    slow = retime(plan, robot, replace(s, press_speed=s.contact_speed))
    assert slow.duration > traj.duration  # the press is faster than the old contact crawl
    # Dips: contact speed in the paint (below the rim, dip_depth above the dip's bottom)
    # and over the contact zone above it; free above that.
    from planner.settings import PlanSettings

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


def test_pieces_are_the_problems_and_a_pool_gives_the_same_timing(wave: tuple) -> None:
    # Cost per path: one TOPP-RA problem per piece (plus refinement re-solves of that piece),
    # fewer pieces than segments; a process pool retimes the same pieces to the same result.
    import planner.retime as rt

    plan, robot = wave
    settings = RetimeSettings(workers=1, solver="seidel")  # toppra, the previous path
    pieces = rt.plan_pieces(plan, robot, settings)
    assert len(pieces) < len(plan.segments)
    solves = []
    original = rt.talgo.TOPPRA

    def counting(*args: object, **kw: object) -> object:
        solves.append(1)
        return original(*args, **kw)

    rt.talgo.TOPPRA = counting  # type: ignore[assignment]
    try:
        serial = retime(plan, robot, settings)
    finally:
        rt.talgo.TOPPRA = original
    assert len(pieces) <= len(solves) <= len(pieces) * (rt._REFINE_ROUNDS + 1)
    old = rt.POOL_MIN_PIECES
    rt.POOL_MIN_PIECES = 1
    try:
        assert rt.workers_for(replace(settings, workers=2), len(pieces)) == 2
        pooled = retime(plan, robot, replace(settings, workers=2))
    finally:
        rt.POOL_MIN_PIECES = old
    np.testing.assert_array_equal(pooled.q, serial.q)
    np.testing.assert_array_equal(pooled.t, serial.t)


def test_cached_torque_constraint_matches_toppra_and_grows_with_the_grid(wave: tuple) -> None:
    # Independent check: toppra's own JointTorqueConstraint on the same path and grid.
    import toppra.constraint as tcon

    from planner.retime import _GridCache, _torque_constraint
    from robot.dynamics import rnea

    plan, robot = wave
    paint = next(s for s in plan.segments if s.kind == "paint")
    path, knots, _ = joint_path(paint.q)
    assert path is not None
    _, _, tau = RetimeSettings().limits(robot)
    reference = tcon.JointTorqueConstraint(
        lambda q, qd, qdd: rnea(robot, q, qd, qdd),
        np.column_stack([-tau, tau]),
        np.zeros(6),
        tcon.DiscretizationType.Interpolation,
    )
    cache = _GridCache(path, robot)
    coarse = np.linspace(0.0, knots[-1], 9)
    cache.at(coarse)
    fine = np.union1d(coarse, np.linspace(0.0, knots[-1], 31))  # a refinement round
    ours = _torque_constraint(cache, fine, tau).compute_constraint_params(path, fine)
    theirs = reference.compute_constraint_params(path, fine)
    for x, y in zip(ours, theirs, strict=True):
        if x is None:
            assert y is None
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    assert len(cache.s) == len(fine)  # the coarse points were not computed twice


def _workers_in_child(n_pieces: int) -> int:
    from planner.retime import workers_for

    return workers_for(RetimeSettings(), n_pieces)


def test_no_pool_inside_a_child_process() -> None:
    # paintplan batch plans in worker processes: the retiming there stays in one process.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from planner.retime import workers_for

    assert workers_for(RetimeSettings(workers=2), 10_000) == 2
    assert workers_for(RetimeSettings(workers=2), 3) == 1  # too few pieces for a pool
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        assert pool.submit(_workers_in_child, 10_000).result() == 1


@pytest.mark.parametrize(("excess", "level"), [(5e-4, "INFO"), (2e-3, "WARNING")])
def test_between_gridpoint_excess_warns_only_beyond_the_validator_tolerance(
    setup: tuple[JointPlan, RobotModel, RetimeSettings, Trajectory],
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    excess: float,
    level: str,
) -> None:
    """An excess the refinement cannot remove is logged; a warning only above the validator's
    default limit tolerance (1e-3), below it a note (the samples are validated anyway)."""
    import logging

    import planner.retime as rt

    plan, robot, settings, _ = setup
    monkeypatch.setattr(rt, "_REFINE_ROUNDS", 0)
    monkeypatch.setattr(
        rt, "_overshoot", lambda prof, v, a: np.full(len(prof.grid) - 1, 1 + excess)
    )
    with caplog.at_level(logging.INFO, logger="planner.retime"):
        retime_segment(plan.segments[1], robot, settings, 1)
    records = [r for r in caplog.records if "between TOPP-RA gridpoints" in r.getMessage()]
    assert [r.levelname for r in records] == [level]
    assert "segment 1" in records[0].getMessage()
