"""The completeness reference (benchmarks.studies.completeness) against brute force on
small cases."""

from __future__ import annotations

import itertools

import numpy as np

from benchmarks.studies.completeness import (
    Ladder,
    Rules,
    fewest_parts,
    part_reference,
    unpaintable_intervals,
)
from benchmarks.suite.cases import boundary_cell
from planner.ik.track import plan_margins
from planner.path.plan import Planner
from planner.path.seed import MAX_JUMP
from planner.settings import PlanSettings


def _brute_parts(nodes: list[np.ndarray], adj: list[set[tuple[int, int]]]) -> int:
    """Every choice of (arrive, depart) node per rung: a part goes on through rung i only
    if it arrives and departs at the same node; an interval is painted iff its depart ->
    arrive pair is an edge. Fewest parts over the choices painting every paintable one."""
    n = len(nodes)
    paintable = [bool(a) for a in adj]
    best = None
    per_rung = [list(itertools.product(range(len(v)), repeat=2)) for v in nodes]
    for choice in itertools.product(*per_rung):
        painted = [(choice[i][1], choice[i + 1][0]) in adj[i] for i in range(n - 1)]
        if painted != paintable:
            continue
        parts, open_part = 0, False
        for i in range(n - 1):
            if not painted[i]:
                open_part = False
                continue
            if not open_part or choice[i][0] != choice[i][1]:
                parts += 1  # a new part starts at rung i (fresh, or after a lift-off)
            open_part = True
        best = parts if best is None else min(best, parts)
    assert best is not None
    return best


def test_fewest_parts_matches_brute_force_on_random_ladders() -> None:
    rng = np.random.default_rng(3)
    for _ in range(60):
        rungs = int(rng.integers(2, 5))
        nodes = [np.zeros((int(rng.integers(1, 4)), 6)) for _ in range(rungs)]
        edges, adj = [], []
        for i in range(rungs - 1):
            density = rng.choice([0.0, 0.3, 0.6])
            rows = [
                [m for m in range(len(nodes[i + 1])) if rng.random() < density]
                for _ in range(len(nodes[i]))
            ]
            edges.append(rows)
            adj.append({(a, b) for a, row in enumerate(rows) for b in row})
        assert fewest_parts(nodes, edges) == _brute_parts(nodes, adj), edges


def test_ladder_edges_match_a_pairwise_check_near_the_reach_edge() -> None:
    """Real rungs across the boundary case's edge of reach: the k-d tree's edges equal the
    double loop over node pairs (max |dq| <= MAX_JUMP, axis 6 modulo 2 pi)."""
    cell = boundary_cell()
    settings = PlanSettings()
    planner = Planner(cell, settings)
    rules = Rules(plan_margins(cell.clearance, settings), settings.tilt_tolerance, spins=12)
    ladder = Ladder(planner.robot, planner.collision, rules)
    xy = np.column_stack([np.full(5, 0.15), np.linspace(0.184, 0.200, 5)])
    ref = cell.base_T_canvas[:3, 0]
    nodes, edges = ladder.rungs(planner.to_base(xy, -0.001), planner.axis, ref)
    assert len(nodes[0]) > 0 and len(nodes[-1]) == 0  # the stretch crosses the edge
    for i, e in enumerate(edges):
        for a, qa in enumerate(nodes[i]):
            expect = []
            for b, qb in enumerate(nodes[i + 1]):
                d = np.abs(qa - qb)
                d[5] = abs((qa[5] - qb[5] + np.pi) % (2 * np.pi) - np.pi)
                if d.max() <= MAX_JUMP:
                    expect.append(b)
            assert e[a] == expect
    gaps = unpaintable_intervals(edges)
    assert gaps[-1] and not gaps[0]


def test_part_reference_measures_the_unpaintable_stretch() -> None:
    cell = boundary_cell()
    settings = PlanSettings()
    planner = Planner(cell, settings)
    rules = Rules(plan_margins(cell.clearance, settings), settings.tilt_tolerance, spins=12)
    ladder = Ladder(planner.robot, planner.collision, rules)
    xy = np.array([[0.15, 0.15], [0.15, 0.20]])
    ref = part_reference(
        ladder, xy, planner.to_base, 0.001, planner.axis, cell.base_T_canvas[:3, 0], 0.0, 0.05
    )
    assert 0.0 < ref["unpaintable"] < ref["length"] == 0.05
    assert ref["parts_needed"] >= 1
