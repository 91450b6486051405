"""Plan- and check-stage time of one drawing: ``python -m benchmarks.micro.stages [options]``.

Plans a drawing (``plan_drawing``'s stages: seeding, tracking, transitions, blending of air
moves) and, with ``--check``, retimes it and runs the independent validator, printing wall
and CPU time per stage and the collision work behind them (QP steps, exact distance queries
of the dampers, rows and pairs the move checks queried). The drawing comes from a case of
:mod:`benchmarks.studies.motion` (``--case``) or from a pickled joint plan (``--drawing-of PKL``,
e.g. ``/tmp/shared_cache/paint_2000.pkl``, whose drawing is planned again); ``--first N``
keeps its first N strokes (a medium case). ``--workers N`` sets ``PlanSettings.workers``
(0: one per core; 1: serial); the CPU time counts the forked processes too, and the stage
split sums their times. ``--profile`` prints cProfile's top functions (this process only).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pickle
import pstats
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from planner.check import validate_plan
from planner.path.plan import Planner
from planner.retime import retime
from planner.settings import PlanSettings
from robot.cell import default_cell
from strokes.types import Drawing

T = TypeVar("T")


def _drawing(args: argparse.Namespace) -> Drawing:
    if args.drawing_of is not None:
        with Path(args.drawing_of).open("rb") as f:
            drawing: Drawing = pickle.load(f).drawing
    else:
        from benchmarks.studies.motion import CASES

        case = next((c for c in CASES if c.name == args.case), None)
        if case is None:
            sys.exit(f"unknown case {args.case!r} (known: {', '.join(c.name for c in CASES)})")
        with tempfile.TemporaryDirectory() as tmp:
            drawing = case.make(Path(tmp))
    if args.first is not None:
        drawing = dataclasses.replace(drawing, strokes=drawing.strokes[: args.first])
    return drawing


def _children_cpu() -> float:
    """CPU time [s] of the finished child processes (the planner's forked runs)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed(fn: Callable[[], T], profile: cProfile.Profile | None) -> tuple[T, float, float]:
    """``fn()`` and its wall and CPU time [s] (this process and the children it waited for)."""
    wall, cpu = time.perf_counter(), time.process_time() + _children_cpu()
    if profile is not None:
        profile.enable()
    try:
        out = fn()
    finally:
        if profile is not None:
            profile.disable()
    return out, time.perf_counter() - wall, time.process_time() + _children_cpu() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="line_art", help="a benchmarks.studies.motion case")
    parser.add_argument("--drawing-of", help="a pickled JointPlan whose drawing is planned")
    parser.add_argument("--first", type=int, help="keep the first N strokes")
    parser.add_argument("--check", action="store_true", help="also retime and validate")
    parser.add_argument("--workers", type=int, default=0, help="PlanSettings.workers (1: serial)")
    parser.add_argument("--profile", action="store_true", help="cProfile top functions")
    args = parser.parse_args()
    drawing = _drawing(args)
    profile = cProfile.Profile() if args.profile else None
    planner = Planner(default_cell(), PlanSettings(workers=args.workers))
    plan, wall, cpu = _timed(lambda: planner.plan(drawing), profile)
    t = plan.timings
    n_seg, n_skip = len(plan.segments), len(plan.skipped)
    print(f"strokes {len(drawing.strokes)}, segments {n_seg}, skipped {n_skip}")
    print(f"plan   wall {wall:6.2f} s  cpu {cpu:6.2f} s")
    print(
        "       " + "  ".join(f"{k} {t[k]:.2f}" for k in ("seed", "track", "transition", "blend"))
    )
    if planner.joins:
        print(f"       forked runs (first stroke, joined at): {planner.joins}")
    coll = planner.collision
    print(
        f"       QP steps {planner.tracker.steps} (all processes), damper pair queries "
        f"{planner.tracker.damper.exact_queries}, move checks: {coll.sweep_queries} rows / "
        f"{coll.sweep_pairs} pairs queried"
    )
    if args.check:
        traj, wall, cpu = _timed(lambda: retime(plan, planner.robot), None)
        print(f"retime wall {wall:6.2f} s  cpu {cpu:6.2f} s  ({len(traj.q)} samples)")
        report, wall, cpu = _timed(lambda: validate_plan(traj, plan), profile)
        print(f"check  wall {wall:6.2f} s  cpu {cpu:6.2f} s  (valid: {report.ok})")
    if profile is not None:
        pstats.Stats(profile).sort_stats("tottime").print_stats(20)


if __name__ == "__main__":
    main()
