"""The motion benchmark's rules floor: its closed forms against numeric integration, the normal
acceleration against the planner's own press path, and floor <= cycle on a real plan."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.studies.motion import (
    lower_bound,
    normal_acceleration,
    press_times,
    ramp_time,
    rules_floor,
)
from planner.path.plan import plan_drawing
from planner.retime import RetimeSettings, retime
from robot import irb120
from robot.cell import default_cell
from robot.model import RobotModel
from strokes.types import Drawing, Stroke


def _optimal(length: float, v: float, a0: float, a1: float, v0: float = 0.0) -> float:
    """``int dx / v_max(x)`` with the speed limit curve ``v_max = min(v, sqrt(v0^2 + 2 a0
    x), sqrt(2 a1 (L - x)))`` (time-optimal in 1-D: the lower of the forward and backward
    reachable speeds), integrated numerically: an independent check of the closed forms."""
    u = np.linspace(0.0, 1.0, 400_001)
    x = 0.5 * length * (1.0 - np.cos(np.pi * u))  # dense at the ends: v_max ~ sqrt there
    mid = 0.5 * (x[1:] + x[:-1])
    vmax = np.minimum(
        v, np.minimum(np.sqrt(v0 * v0 + 2 * a0 * mid), np.sqrt(2 * a1 * (length - mid)))
    )
    return float(np.sum(np.diff(x) / vmax))


@pytest.mark.parametrize(
    ("length", "v", "a0", "a1"),
    [(0.01, 0.05, 2.0, 2.0), (0.0004, 0.05, 2.0, 2.0), (0.003, 0.05, 2.0, 2.83)],
)
def test_ramp_time_is_the_greedy_profile(length: float, v: float, a0: float, a1: float) -> None:
    assert ramp_time(length, v, a0, a1) == pytest.approx(_optimal(length, v, a0, a1), rel=1e-4)
    assert ramp_time(length, v, a0, a1) >= length / v


@pytest.mark.parametrize(("d", "a"), [(0.001, 8.0), (0.00365, 8.0), (0.006, 20.0)])
def test_press_times_are_the_greedy_profiles(d: float, a: float) -> None:
    release, press = press_times(d, a, 0.25, 0.1)
    # release: from rest, any end speed up to press speed: accelerate all the way
    u = np.linspace(0.0, 1.0, 400_001)
    x = 0.5 * d * (1.0 - np.cos(np.pi * u))  # dense at the start: the speed ~ sqrt there
    mid = 0.5 * (x[1:] + x[:-1])
    assert release == pytest.approx(
        float(np.sum(np.diff(x) / np.minimum(0.25, np.sqrt(2 * a * mid)))), rel=1e-4
    )
    assert press == pytest.approx(_optimal(d, 0.25, a, a, v0=0.1), rel=1e-4)


def test_normal_acceleration_follows_the_planned_press_path() -> None:
    """dq/ds from the planner's own straight press (its waypoints' differences) binds the
    same axis at the same acceleration as the Jacobian's J^-1 [n; 0]."""
    cell = default_cell()
    plan = plan_drawing(
        Drawing(0.297, 0.21, (Stroke(np.array([[0.1, 0.1], [0.15, 0.12]]), 0.002),)), cell
    )
    T = cell.base_T_canvas
    (down,) = [s for s in plan.segments if s.kind == "approach"]
    h = (down.tcp - T[:3, 3]) @ T[:3, 2]
    dq = (down.q[-1] - down.q[-2]) / (h[-1] - h[-2])
    with np.errstate(divide="ignore"):
        from_path = float(np.min(irb120.ACCELERATION_LIMITS / np.abs(dq)))
    got = normal_acceleration(down.q[-1], T[:3, 2], cell.brush.flange_T_tcp)
    assert got == pytest.approx(from_path, rel=0.02)


def test_the_floor_lies_between_the_bound_and_the_cycle() -> None:
    cell = default_cell()
    strokes = tuple(
        Stroke(
            np.array([[0.05 + 0.03 * k, 0.05], [0.07 + 0.03 * k, 0.12], [0.09 + 0.03 * k, 0.05]]),
            0.002,
        )
        for k in range(4)
    )
    plan = plan_drawing(Drawing(0.297, 0.21, strokes), cell)
    settings = RetimeSettings()
    robot = RobotModel(brush=cell.brush, payload_mass=cell.payload_mass)
    cycle = retime(plan, robot, settings).duration
    floor = rules_floor(plan, settings)
    assert lower_bound(plan, settings) < floor["floor"] < cycle
    # the V strokes' tips (turns of ~130 deg) are stops: the paint floor charges them
    no_stops = rules_floor(plan, RetimeSettings(stop_angle=np.pi))
    assert no_stops["paint"] < floor["paint"]
