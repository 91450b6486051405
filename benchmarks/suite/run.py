"""Run the cases: paintplan's pipeline, then every baseline, all through one validator.

Each case runs in a fresh worker process (one at a time, so timings do not compete), which
makes its peak-memory figure meaningful: ``memory_mb`` is the growth of the worker's
``resource.getrusage(RUSAGE_SELF).ru_maxrss`` (peak resident set size) over paintplan's
stages, measured before any baseline runs. Stage times are medians of ``repeats`` runs
(fewer for stages slower than :data:`REPEAT_BUDGET`); ratios are baseline / paintplan from
the same worker.
"""

from __future__ import annotations

import logging
import multiprocessing
import resource
import statistics
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from benchmarks.studies.timing_baselines import constant_speed
from benchmarks.suite.baselines import (
    BaselineRun,
    has_pink,
    run_closed_form,
    run_cvxpy,
    run_dls,
    run_pink,
)
from benchmarks.suite.cases import Case, case_by_name
from benchmarks.suite.metrics import painting_similarity, quality_metrics
from planner.check import ValidationReport, ValidationSettings, validate_plan
from planner.path.plan import plan_drawing
from planner.retime import RetimeSettings, retime
from planner.types import JointPlan, Trajectory
from robot.model import RobotModel

__all__ = ["REPEAT_BUDGET", "run_case", "run_cases", "RATIO_KEYS"]

log = logging.getLogger(__name__)

#: A stage whose first run took longer than this [s] is not repeated.
REPEAT_BUDGET = 3.0
#: Figures compared as baseline / paintplan.
RATIO_KEYS = ("max_tracking_error", "min_clearance", "cycle_time", "planning_time")

T = TypeVar("T")


def _median_run(fn: Callable[[], T], repeats: int) -> tuple[T, float, int]:
    """The result, median wall time [s] and number of runs of ``fn``."""
    t0 = time.perf_counter()
    out = fn()
    times = [time.perf_counter() - t0]
    while len(times) < repeats and times[0] < REPEAT_BUDGET:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), len(times)


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _validation(case: Case) -> ValidationSettings:
    return ValidationSettings(
        tracking_tolerance=case.plan.tracking_tolerance, tilt_tolerance=case.plan.tilt_tolerance
    )


def _evaluate(
    case: Case,
    plan: JointPlan,
    trajectory: Trajectory,
    picture: Path | None,
    report: ValidationReport | None = None,
) -> tuple[dict[str, Any], float]:
    """Validate (unless given) and measure; returns the figures and the validation time."""
    t0 = time.perf_counter()
    if report is None:
        report = validate_plan(trajectory, plan, _validation(case))
    t_validate = time.perf_counter() - t0
    out = quality_metrics(trajectory, plan, report).to_dict()
    out["similarity"] = painting_similarity(
        trajectory, plan.drawing, case.cell, case.plan.brush, picture, case.metric, case.margin
    )
    out["first_violations"] = [str(v) for v in report.violations[:3]]
    return out, t_validate


def _baseline_entry(
    case: Case, run: BaselineRun, picture: Path | None, reference: dict[str, Any]
) -> dict[str, Any]:
    figures, t_validate = _evaluate(case, run.plan, run.trajectory, picture)
    timings = dict(run.timings, validate=t_validate)
    figures["timings"] = timings
    figures["planning_time"] = timings["plan"] + timings["retime"]
    figures["notes"] = run.notes
    figures["ratios"] = {k: _ratio(figures[k], reference[k]) for k in RATIO_KEYS if k in reference}
    return figures


def _ratio(a: float, b: float) -> float | None:
    if b == 0 or not (abs(a) < float("inf") and abs(b) < float("inf")):
        return None
    return float(a / b)


def run_case(
    case: Case, baselines: Iterable[str] = ("dls", "cvxpy", "closed_form", "pink"), repeats: int = 3
) -> dict[str, Any]:
    """paintplan and the named baselines on one case, as JSON-able data."""
    rss0 = _maxrss_mb()
    result: dict[str, Any] = {"case": case.name, "kind": case.kind, "cell": case.cell.name}
    result["expect_complete"] = case.expect_complete
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (drawing, picture), t_strokes, n_strokes = _median_run(lambda: case.make(folder), repeats)
        plan, t_plan, n_plan = _median_run(
            lambda: plan_drawing(drawing, case.cell, case.plan), repeats
        )
        robot = RobotModel.for_cell(case.cell)
        rs = RetimeSettings()
        trajectory, t_retime, n_retime = _median_run(lambda: retime(plan, robot, rs), repeats)
        report, t_validate, n_validate = _median_run(
            lambda: validate_plan(trajectory, plan, _validation(case)), repeats
        )
        memory = _maxrss_mb() - rss0
        figures, _ = _evaluate(case, plan, trajectory, picture, report)
        timings = {
            "strokes": t_strokes,
            "plan": t_plan,
            "retime": t_retime,
            "validate": t_validate,
        }
        figures["timings"] = timings
        figures["timing_runs"] = {
            "strokes": n_strokes, "plan": n_plan, "retime": n_retime, "validate": n_validate,
        }  # fmt: skip
        figures["planning_time"] = t_plan + t_retime
        figures["memory_mb"] = memory
        # The feasible constant-speed trapezoid on paintplan's own path: TOPP-RA's bound.
        figures["constant_speed_ramps_cycle_time"] = constant_speed(
            plan, robot, rs, ramps=True
        ).duration
        figures["qp_steps"] = plan.timings.get("qp_steps", 0.0)
        figures["waypoints"] = int(sum(len(s.q) for s in plan.segments))
        figures["skipped_part_list"] = [
            dict(stroke=p.stroke, start=p.start, end=p.end, reason=p.reason, detail=p.detail)
            for p in plan.skipped
        ]
        result["strokes"] = len(drawing.strokes)
        result["paintplan"] = figures
        result["baselines"] = {}
        for name in baselines:
            try:
                run: BaselineRun | None
                if name == "dls":
                    run = run_dls(plan, rs)
                elif name == "closed_form":
                    run = run_closed_form(plan, rs)
                elif name == "cvxpy":
                    run = run_cvxpy(drawing, case.cell, case.plan, rs)
                elif name == "pink":
                    run = run_pink(plan, rs) if has_pink() else None
                else:
                    raise ValueError(f"unknown baseline {name!r}")
                if run is None:
                    print(f"note: pin-pink is not installed: baseline 'pink' skipped ({case.name})")
                    result["baselines"][name] = {"unavailable": "pin-pink not installed"}
                    continue
                result["baselines"][name] = _baseline_entry(case, run, picture, figures)
            except Exception as exc:  # a baseline failing is a result, not a crash
                log.debug("baseline %s failed on %s", name, case.name, exc_info=True)
                result["baselines"][name] = {
                    "error": f"{type(exc).__name__}: {exc}",
                    "success": False,
                    "trace": traceback.format_exc(limit=3).splitlines()[-3:],
                }
    return result


def _run_named(name: str, baselines: tuple[str, ...], repeats: int) -> dict[str, Any]:
    return run_case(case_by_name(name), baselines, repeats)


def run_cases(
    jobs: list[tuple[str, tuple[str, ...]]],
    repeats: int = 3,
    isolate: bool = True,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``(case name, baselines)`` jobs, each in a fresh worker process (``isolate``)."""
    results = []
    for name, baselines in jobs:
        t0 = time.perf_counter()
        if isolate:
            ctx = multiprocessing.get_context("fork")
            with ProcessPoolExecutor(1, mp_context=ctx) as pool:
                res = pool.submit(_run_named, name, baselines, repeats).result()
        else:
            res = _run_named(name, baselines, repeats)
        res["wall_time"] = time.perf_counter() - t0
        results.append(res)
        if progress is not None:
            progress(res)
    return results
