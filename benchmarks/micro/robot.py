"""Speed of the robot model's hot calls: ``python -m benchmarks.micro.robot``.

Targets (issue 2): FK + Jacobian < 10 us, closed-form IK (all branches) < 50 us, one full
collision distance query (all pairs) < 200 us per call from Python. Prints medians of 7 runs.
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np

from benchmarks.timing import per_call_us
from robot.cell import default_cell
from robot.collision import CollisionModel
from robot.ik import ToolIK
from robot.kinematics import fk, fk_jacobian
from robot.model import RobotModel


def run(calls: int = 2000) -> dict[str, float]:
    robot = RobotModel()
    rng = np.random.default_rng(0)
    qs = rng.uniform(robot.q_min, robot.q_max, size=(64, 6))
    poses = [fk(robot, q, "tcp") for q in qs]
    coll = CollisionModel(robot, default_cell())
    state = {"k": 0}

    def next_index() -> int:
        state["k"] = (state["k"] + 1) % len(qs)
        return state["k"]

    tcp = robot.tcp_id
    solver = ToolIK(robot.brush.flange_T_tcp)
    results = {}
    results["fk_jacobian_us"], _ = per_call_us(
        lambda: fk_jacobian(robot, qs[next_index()], tcp), calls
    )
    results["ik_all_branches_us"], _ = per_call_us(
        lambda: solver.solve(poses[next_index()], qs[0]), calls
    )
    # Collision-free poses (what a planner queries) and any poses (overlaps cost a second,
    # signed query per overlapping pair).
    free = [
        q
        for q in rng.uniform(robot.q_min, robot.q_max, size=(400, 6))
        if coll.query(q).distance.min() > 0
    ]
    free_qs = free[:64]
    state2 = {"k": 0}

    def next_free() -> np.ndarray:
        state2["k"] = (state2["k"] + 1) % len(free_qs)
        return free_qs[state2["k"]]

    results["collision_query_us"], _ = per_call_us(lambda: coll.query(next_free()), calls // 4)
    results["collision_query_any_pose_us"], _ = per_call_us(
        lambda: coll.query(qs[next_index()]), calls // 4
    )
    results["collision_pairs"] = float(len(coll.pair_names))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    res = run()
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}"
    )
    print(f"FK + Jacobian (tcp)          {res['fk_jacobian_us']:8.2f} us   (target < 10)")
    print(f"IK, all branches, sorted     {res['ik_all_branches_us']:8.2f} us   (target < 50)")
    n = f"{res['collision_pairs']:.0f}"
    t_free, t_any = res["collision_query_us"], res["collision_query_any_pose_us"]
    print(f"collision query, {n} pairs     {t_free:8.2f} us   (target < 200; collision-free poses)")
    print(f"  same, any pose             {t_any:8.2f} us   (overlapping pairs re-queried signed)")


if __name__ == "__main__":
    main()
