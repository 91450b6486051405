"""The timing of a plan: cut it into pieces, build their problems, solve and refine them
(over several processes for the toppra solver), check the durations, sample."""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from planner.retime import refine
from planner.retime.checks import check_durations, check_junctions
from planner.retime.pieces import Piece, plan_pieces
from planner.retime.problem import Problem, build_problem
from planner.retime.profile import SegmentProfile
from planner.retime.sample import sample_profiles
from planner.retime.settings import RetimeSettings, kernels_compiled, solver_for
from planner.retime.solvers import solver
from planner.types import JointPlan, Trajectory
from planner.workers import worker_count
from robot.model import RobotModel

__all__ = ["POOL_MIN_PIECES", "retime", "retime_pieces", "workers_for"]

log = logging.getLogger("planner.retime")

#: Fewest pieces for which the toppra solver uses a process pool (starting one costs about
#: as much as solving a few dozen pieces).
POOL_MIN_PIECES = 64
#: Chunks per worker (contiguous runs of problems; more balance the load, fewer pickle less).
_CHUNKS_PER_WORKER = 8
#: What forked workers solve: (problem, solver name); set only while a pool runs (fork
#: start: the children inherit it, nothing of it is pickled).
_WORK: tuple[Problem, str] | None = None

#: What a worker sends back per problem: (grid, sd, sdd, ts) of its profile.
_Timing = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def workers_for(settings: RetimeSettings, n_pieces: int) -> int:
    """Processes the toppra solver uses for ``n_pieces`` pieces:
    :func:`planner.workers.worker_count` of ``settings.workers``, from
    :data:`POOL_MIN_PIECES` pieces."""
    return worker_count(settings.workers, n_pieces, POOL_MIN_PIECES)


def _solve_range(bounds: tuple[int, int]) -> list[_Timing]:
    assert _WORK is not None, "only in a worker forked by _solve"
    problem, name = _WORK
    profiles = refine.solve(problem, solver(name), np.arange(*bounds))
    return [(p.grid, p.sd, p.sdd, p.ts) for p in profiles]


def _solve(
    problem: Problem, name: str, workers: int, stats: dict[str, float] | None
) -> list[SegmentProfile]:
    """:func:`planner.retime.refine.solve` of every problem, in order; over ``workers``
    processes in chunks (each problem's refinement depends on it alone: the same result)."""
    global _WORK
    if workers == 1 or len(problem) < 2:
        return refine.solve(problem, solver(name), stats=stats)
    cuts = np.linspace(0, len(problem), workers * _CHUNKS_PER_WORKER + 1).astype(int)
    ranges = [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
    _WORK = (problem, name)
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            timings = [t for chunk in pool.map(_solve_range, ranges) for t in chunk]
    finally:
        _WORK = None
    return [
        SegmentProfile(problem.segments[p], problem.paths[p], problem.paths[p].knots,
                       problem.press[p], *timing, problem.owners(p))
        for p, timing in enumerate(timings)
    ]  # fmt: skip


def retime_pieces(
    pieces: list[Piece],
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    stats: dict[str, float] | None = None,
) -> list[SegmentProfile]:
    """The profiles of ``pieces`` (:func:`planner.retime.pieces.plan_pieces` of ``plan``), in
    order: one problem per moving piece (:func:`planner.retime.problem.build_problem`),
    solved by :func:`planner.retime.settings.solver_for`'s solver and refined, the kernels
    compiled or not by :func:`kernels_compiled`. The toppra solver runs over
    :func:`workers_for` processes (``stats``, when given, only without).

    Raises:
        SegmentRetimingError: a piece TOPP-RA cannot parametrise (the first one found).
    """
    name = solver_for(settings, len(pieces))
    problem = build_problem(pieces, plan, robot, settings, kernels_compiled(settings, len(pieces)))
    workers = 1 if name == "compiled" or stats is not None else workers_for(settings, len(pieces))
    solved = iter(_solve(problem, name, workers, stats))
    return [problem.static[k] if k in problem.static else next(solved) for k in range(len(pieces))]


def retime(
    plan: JointPlan, robot: RobotModel, settings: RetimeSettings | None = None
) -> Trajectory:
    """Time-optimal timing of ``plan`` under ``settings`` (limits, zones, grid, solver),
    sampled at ``settings.dt`` (``docs/retime.md``).

    Raises:
        SegmentRetimingError: (a :class:`~planner.errors.RetimingError`) naming the first
            segment that TOPP-RA cannot parametrise, or two segments that do not meet.
        TimingDefectError: a piece far slower than its limits imply (a defect).
        InputTooLargeError: more samples than a plan supports.
    """
    settings = settings or RetimeSettings()
    check_junctions(plan, settings.junction_tol)
    pieces = plan_pieces(plan, robot, settings)
    profiles = retime_pieces(pieces, plan, robot, settings)
    log.debug(
        "retimed %d segments as %d pieces over %d gridpoints",
        len(plan.segments), len(profiles), sum(len(p.grid) for p in profiles),
    )  # fmt: skip
    check_durations(profiles, robot, settings)
    compiled = kernels_compiled(settings, len(pieces))
    return sample_profiles(profiles, plan, robot, settings.dt, compiled, settings.speed_scale)
