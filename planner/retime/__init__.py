"""Retiming: a joint plan to a time-optimal trajectory under the arm's limits, sampled at the
controller period.

>>> from planner.retime import RetimeSettings, retime
>>> trajectory = retime(plan, robot, RetimeSettings(tcp_speed=0.05))

A plan's waypoints are cut where the arm must rest (:mod:`~planner.retime.pieces`); each
piece is one rest-to-rest TOPP-RA problem over the not-a-knot cubic ``q(s)`` through its
waypoints (:mod:`~planner.retime.spline`), under joint velocity, acceleration and torque
limits (:mod:`~planner.retime.dynamics`) and the TCP speed and acceleration limits of where
the brush is (:mod:`~planner.retime.zones`). The problems are built once
(:mod:`~planner.retime.problem`, first grids by :mod:`~planner.retime.grid`), solved by
either backend over the same constraint rows (:mod:`~planner.retime.solvers`: compiled, or
toppra's), refined where a profile fails between gridpoints (:mod:`~planner.retime.refine`),
checked (:mod:`~planner.retime.checks`) and sampled (:mod:`~planner.retime.sample`). Each
profile has constant path acceleration per grid interval (:mod:`~planner.retime.profile`).
The batched kernels run as numpy, or compiled for big plans (:mod:`~planner.retime.kernels`).

Modules, lowest first (a module imports only those before it; ``tests/test_architecture.py``):
``settings``, ``kernels``, ``spline``, ``dynamics``, ``zones``, ``profile``, ``grid``,
``pieces``, ``problem``, ``refine``, ``solvers``, ``checks``, ``sample``, ``timing``.
The formulation and the rules are in ``docs/retime.md``.
"""

from __future__ import annotations

from planner.errors import SegmentRetimingError
from planner.retime.checks import check_durations, reference_time
from planner.retime.grid import gridpoints
from planner.retime.pieces import Piece, plan_pieces
from planner.retime.problem import Problem, build_problem
from planner.retime.profile import SegmentProfile, times
from planner.retime.sample import sample_profiles
from planner.retime.settings import (
    COMPILED_MIN_PIECES,
    MIN_SPEED_SCALE,
    GridPolicy,
    RetimeSettings,
    solver_for,
)
from planner.retime.spline import Spline, joint_path
from planner.retime.timing import POOL_MIN_PIECES, retime, retime_pieces, workers_for

__all__ = [
    "COMPILED_MIN_PIECES",
    "MIN_SPEED_SCALE",
    "POOL_MIN_PIECES",
    "GridPolicy",
    "Piece",
    "Problem",
    "RetimeSettings",
    "SegmentProfile",
    "SegmentRetimingError",
    "Spline",
    "build_problem",
    "check_durations",
    "gridpoints",
    "joint_path",
    "plan_pieces",
    "reference_time",
    "retime",
    "retime_pieces",
    "sample_profiles",
    "solver_for",
    "times",
    "workers_for",
]
