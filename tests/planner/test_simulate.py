"""Closed-loop simulation: computed torque + PD tracks a retimed plan.

Bounds (two short strokes with a travel between them, 1 kHz, omega = 40 rad/s):
exact model: TCP error < 0.05 mm, joint error < 0.3 mrad; plant 10 % heavier than the
controller's model: TCP error < 2 mm (the gravity mismatch a PD loop without integral
action leaves), and larger than with the exact model.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.micro.retime import plan_from_strokes, robot_for
from planner.errors import SettingsError
from planner.retime import retime
from planner.simulate import SimSettings, scaled_plant, simulate
from planner.types import Trajectory
from robot.cell import default_cell
from robot.dynamics import gravity, mass_matrix
from robot.model import RobotModel


@pytest.fixture(scope="module")
def timed() -> tuple[Trajectory, RobotModel]:
    cell = default_cell()
    robot = robot_for(cell)
    strokes = [np.array([[0.08, 0.06], [0.11, 0.08]]), np.array([[0.20, 0.15], [0.18, 0.12]])]
    plan = plan_from_strokes(robot, cell, strokes)
    return retime(plan, robot), robot


def test_exact_model_tracks_tightly(timed: tuple) -> None:
    traj, robot = timed
    rep = simulate(traj, robot, SimSettings())
    assert rep.q.shape == traj.q.shape and rep.t.shape == traj.t.shape
    assert rep.tcp_error_max < 5e-5
    assert np.all(rep.joint_error_max < 3e-4)
    assert np.all(rep.joint_error_rms <= rep.joint_error_max)
    assert rep.tcp_error_rms <= rep.tcp_error_max
    np.testing.assert_allclose(rep.q[-1], traj.q[-1], atol=3e-4)


def test_mass_mismatch_tracks_within_looser_bound(timed: tuple) -> None:
    traj, robot = timed
    exact = simulate(traj, robot, SimSettings())
    heavy = simulate(traj, robot, SimSettings(mass_scale=1.1))
    assert heavy.tcp_error_max < 2e-3
    assert heavy.tcp_error_max > 3 * exact.tcp_error_max
    assert heavy.mass_scale == 1.1


def test_commanded_torque_is_saturated(timed: tuple) -> None:
    traj, robot = timed
    tau_max = np.asarray(robot.model.effortLimit)
    # a plant three times heavier than the model drives the feedback into the limits
    rep = simulate(traj, robot, SimSettings(mass_scale=3.0, omega=80.0))
    assert 0.0 < rep.saturated_fraction < 1.0
    assert np.all(np.abs(rep.tau) <= tau_max + 1e-9)


def test_euler_integrator_is_first_order_but_close(timed: tuple) -> None:
    traj, robot = timed
    rk4 = simulate(traj, robot, SimSettings())
    euler = simulate(traj, robot, SimSettings(integrator="euler"))
    assert euler.tcp_error_max < 1e-3
    assert euler.tcp_error_max > rk4.tcp_error_max


def test_scaled_plant_scales_the_dynamics(robot: RobotModel, rng: np.random.Generator) -> None:
    plant = scaled_plant(robot, 1.1)
    q = rng.uniform(robot.q_min, robot.q_max)
    np.testing.assert_allclose(mass_matrix(plant, q), 1.1 * mass_matrix(robot, q), rtol=1e-12)
    np.testing.assert_allclose(gravity(plant, q), 1.1 * gravity(robot, q), rtol=1e-12, atol=1e-12)
    # the nominal model is untouched
    np.testing.assert_allclose(mass_matrix(RobotModel(), q), mass_matrix(robot, q))


@pytest.mark.parametrize("kwargs", [{"dt": 0.0}, {"mass_scale": -1.0}, {"integrator": "rk2"}])
def test_bad_settings(kwargs: dict) -> None:
    with pytest.raises(SettingsError):
        SimSettings(**kwargs)
