"""QP-only against QP + NLP refinement, side by side: ``python -m benchmarks.micro.refine``.

Drawings (default cell): the bundled ``planner/data/demo.png`` (``strokes.load`` +
``strokes.order``), a hatch of scikit-image's camera picture, seeded random smooth curves,
and a small arcs-and-corner drawing. For each, both variants are retimed
(:func:`planner.retime.retime`) and validated (:func:`planner.check.validate_plan`), and
per variant the report gives:

* ``valid``: the validator passed; ``max_tracking_error`` [m] (validator, in-plane);
* ``cycle_time`` [s] after retiming; ``jerk_integral`` ``int ||dddq||^2 dt`` [rad^2/s^5]
  (:func:`planner.path.choose.jerk_integral`);
* ``curvature_cost``: ``sum ||q_{k+1} - 2 q_k + q_{k-1}||^2`` over all paint segments [rad^2];
* ``planning_time`` [s]: the QP plan, plus for the refined variant the refinement (median
  of ``--repeats`` runs, solvers warm); ``refine_build_time`` is the one-off solver building
  of the first run (solvers are cached per process and reused by later drawings);

and which plan :func:`planner.path.choose.choose_plan` keeps. Prints JSON (medians where timing)
and a side-by-side table; exits non-zero if the plan kept fails validation where the QP
plan passes.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import strokes
from planner.path.choose import PlanScore, choose_plan
from planner.path.plan import plan_drawing
from planner.path.refine import RefineResult, curvature_cost, refine_plan
from planner.pipeline import demo_input
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import Cell, default_cell
from robot.model import RobotModel
from strokes.types import Drawing, Stroke

logger = logging.getLogger(__name__)

#: Canvas margin of the picture cases [m] (the pipeline's default).
MARGIN = 0.010


def picture_drawing(path: Path, cell: Cell, mode: str | None) -> Drawing:
    """A picture as an ordered Drawing on the cell's canvas (the pipeline's defaults)."""
    c = cell.canvas
    drawing = strokes.load(path, mode, canvas=(c.width, c.height), margin=MARGIN, max_length=0.25)
    ordered, _ = strokes.order(drawing)
    return ordered


def demo_drawing(cell: Cell) -> Drawing:
    return picture_drawing(demo_input(), cell, None)


def camera_drawing(cell: Cell) -> Drawing:
    """scikit-image's 512 x 512 camera picture, hatched."""
    import skimage.data
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "camera.png"
        Image.fromarray(skimage.data.camera()).save(path)
        return picture_drawing(path, cell, "hatch")


def random_curves_drawing(cell: Cell, n: int = 12, seed: int = 1) -> Drawing:
    """``n`` seeded smooth random curves (heading a random walk; 4-12 cm, 1 mm vertices)."""
    rng = np.random.default_rng(seed)
    c = cell.canvas
    lo, hi = np.array([0.03, 0.03]), np.array([c.width - 0.03, c.height - 0.03])
    out = []
    for _ in range(n):
        length = rng.uniform(0.04, 0.12)
        steps = int(length / 1e-3)
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0.0, 0.08, steps))
        p = np.cumsum(1e-3 * np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)
        p = p - p.min(axis=0)
        span = np.maximum(p.max(axis=0), 1e-9)
        origin = lo + rng.uniform(0, 1, 2) * np.maximum(hi - lo - span, 0.0)
        out.append(Stroke(origin + np.minimum(p, hi - lo), float(rng.uniform(0.0015, 0.004))))
    ordered, _ = strokes.order(Drawing(c.width, c.height, tuple(out)))
    return ordered


def arcs_drawing(cell: Cell) -> Drawing:
    """A half ellipse, an L with a right-angle corner and a full ellipse (the planner tests')."""
    c = cell.canvas
    t = np.linspace(0, np.pi, 30)
    t2 = np.linspace(0, 2 * np.pi, 40)
    return Drawing(
        c.width,
        c.height,
        (
            Stroke(np.column_stack([0.15 + 0.06 * np.cos(t), 0.1 + 0.04 * np.sin(t)]), 0.002),
            Stroke(np.array([[0.02, 0.03], [0.27, 0.03], [0.27, 0.18]]), 0.003),
            Stroke(np.column_stack([0.15 + 0.08 * np.cos(t2), 0.105 + 0.06 * np.sin(t2)]), 0.002),
        ),
    )


CASES: dict[str, Callable[[Cell], Drawing]] = {
    "demo": demo_drawing,
    "camera_hatch": camera_drawing,
    "random_curves": random_curves_drawing,
    "arcs": arcs_drawing,
}


def paint_curvature(plan: JointPlan) -> float:
    """Curvature cost summed over the paint segments [rad^2]."""
    return float(sum(curvature_cost(s.q) for s in plan.segments if s.kind == "paint"))


def _variant(score: PlanScore, planning_time: float) -> dict[str, Any]:
    rep = score.report
    return {
        "valid": score.valid,
        "max_tracking_error": rep.max_tracking_error if rep is not None else None,
        "cycle_time": score.duration,
        "jerk_integral": score.jerk,
        "curvature_cost": paint_curvature(score.plan),
        "planning_time": planning_time,
        "error": score.error,
    }


def run_case(
    name: str, drawing: Drawing, cell: Cell, robot: RobotModel, repeats: int
) -> dict[str, Any]:
    """Plan ``drawing`` ``repeats`` times, refine each, score the last pair; medians of time."""
    settings = PlanSettings()
    plan_times, refine_times, build = [], [], 0.0
    results: list[RefineResult] = []
    plan = refined = None
    for i in range(repeats):
        t0 = time.perf_counter()
        plan = plan_drawing(drawing, cell, settings)
        plan_times.append(time.perf_counter() - t0)
        results = []
        t0 = time.perf_counter()
        refined = refine_plan(plan, robot, settings=settings, results=results)
        refine_times.append(time.perf_counter() - t0)
        if i == 0:
            build = sum(r.build_time for r in results)
    assert plan is not None and refined is not None
    t0 = time.perf_counter()
    choice = choose_plan(plan, refined, robot)
    choose_time = time.perf_counter() - t0
    t_plan = statistics.median(plan_times)
    # The first run pays for building solvers; the median of the others is the steady cost.
    warm = refine_times[1:] or [refine_times[0] - build]
    t_refine = statistics.median(warm)
    reasons: dict[str, int] = {}
    for r in results:
        reasons[r.reason] = reasons.get(r.reason, 0) + 1
    return {
        "case": name,
        "strokes": len(drawing.strokes),
        "paint_segments": len(results),
        "waypoints_median": float(np.median([len(r.q) for r in results])) if results else 0.0,
        "refine_accepted": sum(r.accepted for r in results),
        "refine_reasons": reasons,
        "ipopt_solve_time_median": float(np.median([r.solve_time for r in results]))
        if results
        else 0.0,
        "ipopt_iterations_median": float(np.median([r.iterations for r in results]))
        if results
        else 0.0,
        "refine_time": t_refine,
        "refine_build_time": build,
        "choose_time": choose_time,
        "qp": _variant(choice.qp, t_plan),
        "qp_nlp": _variant(choice.refined, t_plan + t_refine),
        "chosen": choice.chosen,
        "chosen_reason": choice.reason,
    }


def run(cases: list[str], repeats: int) -> list[dict[str, Any]]:
    cell = default_cell()
    robot = RobotModel.for_cell(cell)
    out = []
    for name in cases:
        drawing = CASES[name](cell)
        logger.info("case %s: %d strokes", name, len(drawing.strokes))
        out.append(run_case(name, drawing, cell, robot, repeats))
    return out


def table(rows: list[dict[str, Any]]) -> str:
    """Side-by-side text table of the two variants per case."""
    head = (
        f"{'case':<14} {'variant':<7} {'valid':<5} {'track[mm]':>9} {'cycle[s]':>9} "
        f"{'jerk':>10} {'curv':>10} {'plan[s]':>8}  chosen"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        for key in ("qp", "qp_nlp"):
            v = r[key]
            err = v["max_tracking_error"]
            lines.append(
                f"{r['case']:<14} {key:<7} {v['valid']!s:<5} "
                f"{(err * 1e3 if err is not None else float('nan')):>9.4f} "
                f"{v['cycle_time']:>9.3f} {v['jerk_integral']:>10.4g} {v['curvature_cost']:>10.4g} "
                f"{v['planning_time']:>8.2f}  {r['chosen'] if key == 'qp' else r['chosen_reason']}"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    rows = run(args.case or list(CASES), max(args.repeats, 1))
    print(json.dumps({"python": platform.python_version(), "cases": rows}, indent=2))
    print(table(rows))  # the benchmark's report is its output
    # Quality the benchmark asserts: the plan kept validates whenever the QP plan does.
    kept = {"qp": "qp", "refined": "qp_nlp"}
    bad = [r["case"] for r in rows if r["qp"]["valid"] and not r[kept[r["chosen"]]]["valid"]]
    if bad:
        raise SystemExit(f"quality check failed: {', '.join(bad)}")


if __name__ == "__main__":
    main()
