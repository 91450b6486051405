"""How planning time (plan + retime) grows: ``python -m benchmarks.micro.scaling [--quick]``.

Two series of generated hatch drawings on the table cell without paint pots (no dips, so
only tracking, transitions and retiming are measured), waypoint spacing fixed at the default
2 mm:

* against waypoints: 10, 100, 1000 lines of 0.2 m (1k, 10k, 100k paint waypoints, plus
  about a third more for approach, retreat and travel; ``--quick``: 1k and 5k);
* against strokes: the same total length (20 m, about 10k waypoints; ``--quick`` 4 m) cut
  into 10, 100, 1000 serpentine strokes (``--quick``: 10, 100).

The growth exponent ``p`` of ``time ~ n^p`` is the least-squares slope in log-log. Points that
take under a few seconds are medians of 3 runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from typing import Any

import numpy as np

from planner.path.plan import plan_drawing
from planner.retime import RetimeSettings, retime
from planner.settings import PlanSettings
from robot.cell import Cell, default_cell
from robot.model import RobotModel
from strokes.types import Drawing, Stroke

__all__ = ["fit_exponent", "lines_drawing", "run", "serpentine_drawing", "time_plan"]

#: Runs faster than this [s] are repeated (median of 3).
REPEAT_BELOW = 5.0


def fit_exponent(n: list[float], t: list[float]) -> tuple[float, float]:
    """Slope and intercept of ``log t = p log n + b`` (least squares)."""
    p, b = np.polyfit(np.log(np.asarray(n, float)), np.log(np.asarray(t, float)), 1)
    return float(p), float(b)


def lines_drawing(
    count: int, length: float, canvas: tuple[float, float] = (0.297, 0.21)
) -> Drawing:
    """``count`` horizontal lines of ``length`` [m] (at most the canvas width less 2 cm),
    centred, 1.5 mm apart, alternating direction, 2 mm wide; past the top row they start
    again at the bottom, shifted by half a row."""
    w, h = canvas
    length = min(length, w - 0.02)
    gap = 0.0015
    rows = int((h - 0.02) / gap)
    x0 = 0.5 * (w - length)
    out = []
    for k in range(count):
        lap, row = divmod(k, rows)
        y = 0.01 + row * gap + (lap % 2) * 0.5 * gap
        xs = np.array([x0, x0 + length])
        if k % 2:
            xs = xs[::-1]
        out.append(Stroke(np.column_stack([xs, [y, y]]), 0.002))
    return Drawing(w, h, tuple(out))


def serpentine_drawing(
    count: int, length: float, canvas: tuple[float, float] = (0.297, 0.21)
) -> Drawing:
    """``count`` strokes of ``length`` [m] each, every one a serpentine of 0.25 m rows 1.5 mm
    apart (one straight piece when shorter than a row), stacked up the canvas and wrapping."""
    w, h = canvas
    row_w, gap = 0.25, 0.0015
    rows = int((h - 0.02) / gap)
    x0, x1 = 0.5 * (w - row_w), 0.5 * (w + row_w)
    out = []
    row = 0
    for _ in range(count):
        pts = []
        left = length
        forward = True
        while left > 1e-9:
            y = 0.01 + (row % rows) * gap
            run = min(left, row_w)
            a, b = (x0, x0 + run) if forward else (x1, x1 - run)
            pts += [(a, y), (b, y)]
            left -= run
            forward = not forward
            row += 1
        out.append(Stroke(np.array(pts), 0.002))
    return Drawing(w, h, tuple(out))


def scaling_cell() -> Cell:
    """The table cell without pots (no dips)."""
    return dataclasses.replace(default_cell(), pots=())


def time_plan(drawing: Drawing, cell: Cell) -> tuple[float, int]:
    """Median plan + retime time [s] and the number of waypoints planned."""
    robot = RobotModel.for_cell(cell)
    times: list[float] = []
    waypoints = 0
    while True:
        t0 = time.perf_counter()
        plan = plan_drawing(drawing, cell, PlanSettings())
        retime(plan, robot, RetimeSettings())
        times.append(time.perf_counter() - t0)
        waypoints = int(sum(len(s.q) for s in plan.segments))
        if len(times) >= 3 or times[0] >= REPEAT_BELOW:
            break
    return statistics.median(times), waypoints


def _series(drawings: list[Drawing], cell: Cell, label: str) -> dict[str, Any]:
    ns, ts, wps = [], [], []
    for d in drawings:
        t, wp = time_plan(d, cell)
        n = len(d.strokes) if label == "strokes" else wp
        ns.append(float(n))
        ts.append(t)
        wps.append(float(wp))
        print(f"  {label}: {len(d.strokes)} strokes, {wp} waypoints: {t:.2f} s", flush=True)
    p, b = fit_exponent(ns, ts)
    return {"n": ns, "time": ts, "waypoints_of_points": wps, "exponent": p, "intercept": b}


def run(quick: bool = False) -> dict[str, Any]:
    """Both series; see the module docstring."""
    cell = scaling_cell()
    counts = (10, 50) if quick else (10, 100, 1000)
    by_waypoints = [lines_drawing(n, 0.2) for n in counts]
    total = 4.0 if quick else 20.0
    strokes = (10, 100) if quick else (10, 100, 1000)
    by_strokes = [serpentine_drawing(n, total / n) for n in strokes]
    return {
        "spacing": PlanSettings().waypoint_spacing,
        "waypoints": _series(by_waypoints, cell, "waypoints"),
        "strokes": _series(by_strokes, cell, "strokes"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    print(json.dumps(run(args.quick), indent=1))


if __name__ == "__main__":
    main()
