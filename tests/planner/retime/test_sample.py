"""Sampling: the batched evaluation against one profile at a time, the controller period,
the torque column, the stroke labels, and the size limit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import toppra

from planner.errors import InputTooLargeError
from planner.retime import RetimeSettings, plan_pieces, retime, retime_pieces, sample_profiles
from planner.retime import sample as sample_module
from planner.retime.zones import STROKE_KINDS
from planner.types import JointPlan, SegmentTiming, Trajectory
from robot.cell import default_cell
from robot.kinematics import fk
from robot.model import RobotModel
from strokes.types import Drawing


def _pressed(prof, s, q, robot, base_T_canvas):  # type: ignore[no-untyped-def]
    """One profile's stroke flags at ``s`` (the batched labels' reference): the waypoint
    flags' interpolant, and in or next to a touch-down or lift-off interval the tip's
    height (pinocchio)."""
    if len(prof.knots) < 2:
        return np.full(len(s), bool(prof.press[-1]))
    value = np.interp(s, prof.knots, prof.press.astype(float))
    out = value >= 1.0 - 1e-12
    near = value > 1e-12
    if len(prof.knots) > 2:
        iv = np.clip(np.searchsorted(prof.knots, s, side="right") - 1, 0, len(prof.knots) - 2)
        p = np.concatenate(([False], prof.press, [False]))
        near |= p[iv] | p[iv + 3]  # knots i - 1 and i + 2
    R, p0 = base_T_canvas[:3, :3], base_T_canvas[:3, 3]
    for i in np.flatnonzero(near & ~out):
        pin.forwardKinematics(robot.model, robot.data, q[i])
        p = pin.updateFramePlacement(robot.model, robot.data, robot.tcp_id).translation
        out[i] = float(R[:, 2] @ (p - p0)) <= 0.0
    return out


def _time_at(prof, s):  # type: ignore[no-untyped-def]
    """Times at which one profile reaches ``s`` (the inverse of ``s(t)``)."""
    i = np.clip(np.searchsorted(prof.grid, s, side="right") - 1, 0, len(prof.sdd) - 1)
    ds = np.maximum(s - prof.grid[i], 0.0)
    root = np.sqrt(np.maximum(prof.sd[i] ** 2 + 2.0 * prof.sdd[i] * ds, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(prof.sd[i] + root > 0, 2.0 * ds / (prof.sd[i] + root), 0.0)
    return np.minimum(prof.ts[i] + tau, prof.ts[i + 1])


def _sample_one_at_a_time(profiles, plan, robot, dt):  # type: ignore[no-untyped-def]
    """The profiles sampled one after the other with scipy's splines (the reference)."""
    t_end = np.cumsum([p.duration for p in profiles])
    t_start = t_end - [p.duration for p in profiles]
    n = int(np.floor(t_end[-1] / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    t = np.append(t, t_end[-1]) if t_end[-1] - t[-1] > 1e-9 else t
    which = np.minimum(np.searchsorted(t_end, t, side="right"), len(profiles) - 1)
    q, qd, qdd = (np.zeros((len(t), 6)) for _ in range(3))
    stroke = np.full(len(t), -1)
    spans = []
    T = plan.cell.base_T_canvas
    for k, prof in enumerate(profiles):
        rows = np.flatnonzero(which == k)
        s, q[rows], qd[rows], qdd[rows] = prof.evaluate(t[rows] - t_start[k])
        flags = _pressed(prof, s, q[rows], robot, T)
        if prof.path is None:
            seg = prof.segment
            if seg.stroke is not None and seg.kind in STROKE_KINDS:
                stroke[rows] = np.where(flags, seg.stroke, -1)
            continue
        j = np.clip(np.searchsorted(prof.knots, s, side="right") - 1, 0, len(prof.owner) - 1)
        segs = plan.segments
        lab = np.array(
            [-1 if g.stroke is None or g.kind not in STROKE_KINDS else g.stroke for g in segs]
        )
        stroke[rows] = np.where(flags, lab[prof.owner[j]], -1)
        change = np.flatnonzero(np.diff(prof.owner)) + 1
        firsts, lasts = np.concatenate(([0], change)), np.concatenate((change, [len(prof.owner)]))
        tt = _time_at(prof, prof.knots[np.concatenate((firsts, lasts))]) + t_start[k]
        ta, tb = tt[: len(firsts)], tt[len(firsts) :]
        ta[0], tb[-1] = t_start[k], t_end[k]
        spans += list(zip(prof.owner[firsts].tolist(), ta.tolist(), tb.tolist(), strict=True))
    return t, q, qd, qdd, stroke, spans


@pytest.mark.parametrize("touchdown", ["rest", "moving"])
@pytest.mark.parametrize("compiled", [False, True])
def test_batched_sampling_equals_one_profile_at_a_time(
    wave: tuple[JointPlan, RobotModel], touchdown: str, compiled: bool
) -> None:
    plan, robot = wave
    settings = RetimeSettings(workers=1, touchdown=touchdown)
    profiles = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)
    traj = sample_profiles(profiles, plan, robot, settings.dt, compiled)
    t, q, qd, qdd, stroke, spans = _sample_one_at_a_time(profiles, plan, robot, settings.dt)
    np.testing.assert_array_equal(traj.t, t)
    np.testing.assert_array_equal(traj.stroke, stroke)
    for ours, ref in ((traj.q, q), (traj.qd, qd), (traj.qdd, qdd)):  # Horner against scipy
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)
    for k, seg in enumerate(traj.segments):
        mine = [(a, b) for j, a, b in spans if j == k]
        if mine:
            assert seg.t_start == min(a for a, _ in mine) and seg.t_end == max(b for _, b in mine)
    assert (traj.stroke >= 0).any() and (traj.stroke < 0).any()


@pytest.fixture(scope="module")
def timed(wave: tuple[JointPlan, RobotModel]) -> Trajectory:
    return retime(wave[0], wave[1], RetimeSettings())


def test_uniform_sampling_at_the_controller_period(timed: Trajectory) -> None:
    dt = RetimeSettings().dt
    dts = np.diff(timed.t)
    assert timed.t[0] == 0.0
    np.testing.assert_allclose(dts[:-1], dt, rtol=0, atol=1e-12)
    assert 0 < dts[-1] <= dt + 1e-12
    assert timed.duration == pytest.approx(timed.segments[-1].t_end)
    for arr in (timed.q, timed.qd, timed.qdd, timed.tau):
        assert arr.shape == (len(timed), 6)


def test_segments_are_contiguous_and_the_ends_at_rest(wave: tuple, timed: Trajectory) -> None:
    plan, _ = wave
    segs = timed.segments
    assert [s.kind for s in segs] == [s.kind for s in plan.segments]
    assert segs[0].t_start == 0.0
    for s0, s1 in zip(segs[:-1], segs[1:], strict=True):
        assert s1.t_start == pytest.approx(s0.t_end)
    np.testing.assert_allclose(timed.qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(timed.q[[0, -1]], [plan.segments[0].q[0], plan.segments[-1].q[-1]])
    assert all(isinstance(s, SegmentTiming) for s in segs)


def test_torque_is_inverse_dynamics(wave: tuple, timed: Trajectory) -> None:
    from robot.dynamics import rnea

    _, robot = wave
    for i in (0, len(timed) // 3, len(timed) - 1):
        np.testing.assert_allclose(timed.tau[i], rnea(robot, timed.q[i], timed.qd[i], timed.qdd[i]))


def test_stroke_labels_match_the_tip_height(wave: tuple, timed: Trajectory) -> None:
    # Every sample with the tip at/below the canvas carries its stroke, and no labelled
    # sample is above it (the touch-down and lift-off intervals decided by the tip).
    plan, robot = wave
    T = plan.cell.base_T_canvas
    z = np.array([(fk(robot, q)[:3, 3] - T[:3, 3]) @ T[:3, 2] for q in timed.q])
    assert np.all(z[timed.stroke < 0] > -1e-6)
    assert np.all(z[timed.stroke >= 0] < 1e-6)
    assert set(np.unique(timed.stroke)) == {-1, 0}


def test_constant_acceleration_matches_toppras_parametrizer(wave: tuple) -> None:
    plan, robot = wave
    settings = RetimeSettings()
    profiles = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)
    prof = max((p for p in profiles if p.path is not None), key=lambda p: p.duration)
    ref = toppra.parametrizer.ParametrizeConstAccel(prof.path, prof.grid, prof.sd)
    ts = np.linspace(0.0, prof.duration, 301)
    _, q, qd, qdd = prof.evaluate(ts)
    assert ref.duration == pytest.approx(prof.duration, rel=1e-12)
    np.testing.assert_allclose(q, ref(ts), atol=1e-10)
    np.testing.assert_allclose(qd, ref(ts, 1), atol=1e-9)
    np.testing.assert_allclose(qdd, ref(ts, 2), atol=1e-7)


def test_sampling_refuses_a_trajectory_beyond_the_limit(
    wave: tuple, monkeypatch: pytest.MonkeyPatch
) -> None:
    plan, robot = wave
    settings = RetimeSettings()
    profiles = retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)
    n = int(sum(p.duration for p in profiles) / settings.dt)
    monkeypatch.setattr(sample_module, "MAX_SAMPLES", n - 1)
    with pytest.raises(InputTooLargeError, match="more than the"):
        sample_profiles(profiles, plan, robot, settings.dt)
    monkeypatch.setattr(sample_module, "MAX_SAMPLES", n + 2)
    assert len(sample_profiles(profiles, plan, robot, settings.dt).t) == n + 2  # k dt, and the end


def test_a_painting_longer_than_a_plan_supports_is_refused_before_planning(
    tmp_path: Path,
) -> None:
    """300 strokes across A4 (89 m of paint) at 8 mm/s: 3.1 h of painting alone, more than
    the 2.8 h (MAX_SAMPLES at 4 ms) a trajectory may hold; refused at once, nothing written."""
    import strokes
    from planner.cli.main import main
    from strokes.types import Stroke

    cell = default_cell()
    y = np.linspace(0.01, 0.2, 300)
    rows = [Stroke(np.array([[0.005, v], [0.292, v]]), 0.002) for v in y]
    src = strokes.write_strokes_json(
        Drawing(cell.canvas.width, cell.canvas.height, tuple(rows)), tmp_path / "long.json"
    )
    out = tmp_path / "out"
    assert main(["-q", "plan", str(src), "-o", str(out), "--paint-speed", "8mm/s"]) == 2
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [src]
