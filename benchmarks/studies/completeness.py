"""Completeness reference: is every part the planner skipped truly unpaintable?

``python -m benchmarks.studies.completeness [--case boundary --case clamp ...]`` plans each
case and,
over every skipped part, runs an exhaustive ladder-graph search under the planner's own
rules (:class:`robot.reach.Margins`: joint margin, wrist margin, clearance plus the dampers'
buffer; continuity ``max |dq| <= planner.path.seed.MAX_JUMP`` between rungs):

* rungs: the part's points every ``spacing`` (2 mm) along the stroke, at press depth;
* nodes of a rung: every closed-form IK branch of every pose with the tool axis upright or
  tilted by ``tilts`` (0.5 and 1.0 of the tilt tolerance) in ``directions`` (8) lean
  directions, spun by each of ``spins`` (72) angles about the axis, that keeps the margins;
* edges: node pairs of consecutive rungs within ``MAX_JUMP`` of each other (axis 6 taken
  modulo 2 pi: its +-400 deg range leaves a turn to spare).

An interval between rungs with no edge cannot be painted by any continuous motion under
those rules: their total is the part's *truly unpaintable* length, reported beside the
skipped length. :func:`fewest_parts` also gives the fewest lift-offs that paint the rest
(dynamic programming over the ladder), checked against brute-force enumeration in the tests.
The reference ignores the approach from hover height and the tracker's subdivision, so it
is an upper bound on what can be painted: skipped minus unpaintable is what the planner
leaves on the table at most.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from planner.ik.track import densify, plan_margins
from planner.path.seed import MAX_JUMP, spun_pose, tilted_axis, tool_pose
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import Cell
from robot.collision import CollisionModel
from robot.ik import ToolIK, ik_flange_all
from robot.model import RobotModel
from robot.reach import Margins

__all__ = ["Ladder", "fewest_parts", "part_reference", "run"]

#: Rung spacing along a part [m].
SPACING = 0.002


@dataclass(frozen=True)
class Rules:
    """The search grid and the rules a node must keep."""

    margins: Margins
    tilt_tolerance: float
    spins: int = 72
    tilts: tuple[float, ...] = (0.5, 1.0)
    directions: int = 8

    def axes(self, axis: np.ndarray, reference: np.ndarray) -> list[np.ndarray]:
        out = [axis / np.linalg.norm(axis)]
        for f in self.tilts:
            for k in range(self.directions):
                lean = 2 * np.pi * k / self.directions
                out.append(tilted_axis(axis, reference, f * self.tilt_tolerance, lean))
        return out


class Ladder:
    """Nodes per rung and edges between consecutive rungs, for one cell and rule set."""

    def __init__(self, robot: RobotModel, collision: CollisionModel, rules: Rules) -> None:
        self.robot = robot
        self.collision = collision
        self.rules = rules
        self.ik = ToolIK(robot.brush.flange_T_tcp)
        self.lo, self.hi = rules.margins.joint_range(robot)

    def nodes(self, point: np.ndarray, axis: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Every configuration (k, 6) at TCP ``point`` keeping the rules (axis 6 wrapped)."""
        m = self.rules.margins
        spins = 2 * np.pi * np.arange(self.rules.spins) / self.rules.spins
        out = []
        for a in self.rules.axes(axis, reference):
            T = tool_pose(point, a, reference)
            for spin in spins:
                for q in ik_flange_all(spun_pose(T, float(spin)) @ self.ik.tcp_T_flange):
                    qa = np.array(q)
                    # Axis 6 spans +-400 deg: every wrapped angle is inside with its margin.
                    if np.any(qa[:5] < self.lo[:5]) or np.any(qa[:5] > self.hi[:5]):
                        continue
                    if abs(np.sin(qa[4])) < m.min_sin_q5:
                        continue
                    out.append(qa)
        keep = [
            qa for qa in out if float(self.collision.query(qa).distance.min()) >= m.safe_distance
        ]
        return np.array(keep).reshape(-1, 6)

    @staticmethod
    def edges(a: np.ndarray, b: np.ndarray) -> list[list[int]]:
        """For each node of ``a``, the nodes of ``b`` within ``MAX_JUMP`` (max norm, axis 6
        modulo 2 pi)."""
        if len(a) == 0 or len(b) == 0:
            return [[] for _ in range(len(a))]
        shifts = [np.array([0, 0, 0, 0, 0, s]) for s in (-2 * np.pi, 0.0, 2 * np.pi)]
        tb = np.vstack([b + s for s in shifts])
        tree = cKDTree(tb)
        hits = tree.query_ball_point(a, MAX_JUMP, p=np.inf)
        return [sorted({j % len(b) for j in h}) for h in hits]

    def rungs(
        self, points: np.ndarray, axis: np.ndarray, reference: np.ndarray
    ) -> tuple[list[np.ndarray], list[list[list[int]]]]:
        """Nodes of every rung and the edges between consecutive rungs."""
        nodes = [self.nodes(p, axis, reference) for p in points]
        edges = [self.edges(nodes[i], nodes[i + 1]) for i in range(len(nodes) - 1)]
        return nodes, edges


def unpaintable_intervals(edges: Sequence[Sequence[Sequence[int]]]) -> np.ndarray:
    """(n_rungs - 1,) bool: True where no edge joins the two rungs."""
    return np.array([not any(row for row in e) for e in edges], dtype=bool)


def fewest_parts(nodes: Sequence[np.ndarray], edges: Sequence[Sequence[Sequence[int]]]) -> int:
    """Fewest continuous parts (lift-off to lift-off) that paint every paintable interval.

    Per run of consecutive paintable intervals, DP over the ladder: ``f[n]`` = fewest parts
    so far with the brush arriving at node ``n`` of the current rung. Leaving a rung, the
    brush either goes on from the node it arrived at or lifts off and starts a new part at
    any node there (+1): ``g[n] = min(f[n], min f + 1)``, then
    ``f'[m] = min_{n -> m} g[n]``.
    """
    gaps = unpaintable_intervals(edges)
    total = 0
    f: np.ndarray | None = None
    for i, e in enumerate(edges):
        if gaps[i]:
            if f is not None:
                total += int(f.min())
            f = None
            continue
        if f is None:
            f = np.ones(len(nodes[i]), dtype=np.int64)  # a run starts: one part
        g = np.minimum(f, f.min() + 1)
        nxt = np.full(len(nodes[i + 1]), np.iinfo(np.int64).max // 2, dtype=np.int64)
        for n, row in enumerate(e):
            for m in row:
                nxt[m] = min(nxt[m], g[n])
        f = nxt
    if f is not None:
        total += int(f.min())
    return total


def part_reference(
    ladder: Ladder,
    xy: np.ndarray,
    to_base: Any,
    depth: float,
    axis: np.ndarray,
    reference: np.ndarray,
    start: float,
    end: float,
    spacing: float = SPACING,
) -> dict[str, float]:
    """Truly unpaintable length [m] of the stretch ``start..end`` (arc lengths) of the
    stroke polyline ``xy`` (canvas frame), and the fewest parts painting the rest."""
    dense = densify(xy, spacing / 4)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    s = np.arange(start, end + 1e-12, spacing)
    if s[-1] < end - 1e-9:
        s = np.append(s, end)
    pts = np.column_stack([np.interp(s, arc, dense[:, 0]), np.interp(s, arc, dense[:, 1])])
    nodes, edges = ladder.rungs(to_base(pts, -depth), axis, reference)
    gaps = unpaintable_intervals(edges)
    return {
        "length": float(end - start),
        "unpaintable": float(np.sum(np.diff(s)[gaps])),
        "parts_needed": float(fewest_parts(nodes, edges)),
    }


def reference_for_plan(
    plan: JointPlan, cell: Cell, settings: PlanSettings, spacing: float = SPACING
) -> list[dict[str, Any]]:
    """The reference over every skipped part of ``plan``."""
    from planner.path.plan import Planner

    planner = Planner(cell, settings)
    rules = Rules(plan_margins(cell.clearance, settings), settings.tilt_tolerance)
    ladder = Ladder(planner.robot, planner.collision, rules)
    out = []
    for p in plan.skipped:
        stroke = plan.drawing.strokes[p.stroke]
        depth = settings.brush.depth_for_width(stroke.width)
        ref = part_reference(
            ladder,
            stroke.points,
            planner.to_base,
            depth,
            planner.axis,
            cell.base_T_canvas[:3, 0],
            p.start,
            p.end,
            spacing,
        )
        out.append({"stroke": p.stroke, "start": p.start, "end": p.end, "reason": p.reason, **ref})
    return out


def run(case_names: Sequence[str]) -> list[dict[str, Any]]:
    """Plan each case and compare its skipped length with the truly unpaintable length."""
    from benchmarks.suite.cases import case_by_name
    from planner.path.plan import plan_drawing

    rows = []
    for name in case_names:
        case = case_by_name(name)
        with tempfile.TemporaryDirectory() as tmp:
            drawing, _ = case.make(Path(tmp))
        t0 = time.perf_counter()
        plan = plan_drawing(drawing, case.cell, case.plan)
        t_plan = time.perf_counter() - t0
        t0 = time.perf_counter()
        parts = reference_for_plan(plan, case.cell, case.plan)
        skipped = sum(r["length"] for r in parts)
        unpaintable = sum(r["unpaintable"] for r in parts)
        rows.append(
            {
                "case": name,
                "skipped_parts": len(parts),
                "skipped_length": skipped,
                "unpaintable_length": unpaintable,
                "excess_per_part": (skipped - unpaintable) / max(len(parts), 1),
                "plan_time": t_plan,
                "reference_time": time.perf_counter() - t0,
                "parts": parts,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.studies.completeness")
    parser.add_argument("--case", action="append", help="case name (repeatable)")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    rows = run(args.case or ["boundary", "clamp"])
    print("| case | skipped parts | skipped [mm] | truly unpaintable [mm] | excess per part [mm] |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['case']} | {r['skipped_parts']} | {r['skipped_length'] * 1e3:.0f} | "
            f"{r['unpaintable_length'] * 1e3:.0f} | {r['excess_per_part'] * 1e3:.1f} |"
        )
    for r in rows:
        for p in r["parts"]:
            print(
                f"  {r['case']} stroke {p['stroke']} {p['start'] * 1e3:.0f}-{p['end'] * 1e3:.0f} mm"
                f" ({p['reason']}): unpaintable {p['unpaintable'] * 1e3:.0f} mm"
            )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
