"""One differential-IK step, side by side: ``python -m benchmarks.micro.qp [--calls N]``.

Samples are realistic painting configurations: the paint waypoints of the ``clamp`` case
(strokes running past a clamp standing over the canvas edge), keeping those where the
collision velocity dampers are active (a pair within the influence distance). Each sample is
a configuration, the next waypoint as target and the tool axis. Timed (median of 7 batches
of the mean per call):

* ``paintplan_qp_collision_sequence``: the same step as the tracker takes it, waypoint
  after waypoint along one stroke (the damper's distance bounds carry over from step to
  step, so only pairs that may be near are queried exactly);
* ``paintplan_qp_collision``: :meth:`planner.ik.track.Tracker.solve_step` (tasks, joint
  position and velocity bounds, collision dampers from an fcl distance query, DAQP) on a
  prebuilt :class:`planner.ik.configuration.Configuration`;
* ``paintplan_qp_no_collision``: the same QP without the damper rows (no distance query);
* ``cvxpy_qp_collision``: the same QP as the first, re-formulated and solved by cvxpy;
* ``pink_daqp_no_collision``: pink's ``solve_ik`` (FrameTask with the spin free, PostureTask,
  ConfigurationLimit, VelocityLimit; DAQP) on a prebuilt pink Configuration;
* ``closed_form_ik`` and ``dls_ik``: a whole IK solve per waypoint, for scale;
* ``rtb_ik_lm``: Robotics Toolbox's ``ik_LM`` per waypoint (a whole solve) on an IRB120
  built from the same DH table, when ``roboticstoolbox-python`` is installed.
"""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from benchmarks.suite.baselines import PinkIK, dls_ik, has_pink, tool_axes
from benchmarks.suite.cases import _grid_drawing, clamp_cell
from benchmarks.suite.report import machine
from benchmarks.timing import per_call_us
from planner.ik.configuration import Configuration
from planner.ik.limits import JointPositionLimit, JointVelocityLimit
from planner.ik.qp import build_qp, solve_qp
from planner.ik.tasks import PostureTask, TcpPositionTask, ToolAxisTask
from planner.ik.track import Tracker
from planner.path.plan import plan_drawing
from planner.path.seed import tool_pose
from planner.settings import PlanSettings
from robot import irb120
from robot.collision import CollisionModel
from robot.ik import ToolIK
from robot.model import RobotModel

__all__ = ["painting_samples", "rtb_irb120", "run"]


def painting_samples(count: int = 64) -> dict[str, Any]:
    """Paint-waypoint samples of the clamp case with the collision dampers active."""
    cell = clamp_cell()
    settings = PlanSettings()
    plan = plan_drawing(_grid_drawing(), cell, settings)
    robot = RobotModel.for_cell(cell)
    tracker = Tracker(robot, CollisionModel(robot, cell), settings)
    rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    every: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for seg in plan.segments:
        if seg.kind != "paint":
            continue
        axes = tool_axes(seg.q, cell)
        for i in range(len(seg.q) - 1):
            sample = (seg.q[i], seg.tcp[i + 1], axes[i + 1])
            every.append(sample)
            if not tracker.damper.compute_constraint(Configuration(robot, seg.q[i])).inactive:
                rows.append(sample)
    # The longest paint segment's waypoints in order: steps as the tracker takes them, one
    # after the other (the collision damper keeps its distance bounds from step to step).
    longest = max((s for s in plan.segments if s.kind == "paint"), key=lambda s: len(s.q))
    axes_l = tool_axes(longest.q, cell)
    sequence = [
        (longest.q[i], longest.tcp[i + 1], axes_l[i + 1]) for i in range(len(longest.q) - 1)
    ]
    chosen = rows if len(rows) >= 8 else every
    pick = np.linspace(0, len(chosen) - 1, min(count, len(chosen))).astype(int)
    return {
        "cell": cell,
        "robot": robot,
        "tracker": tracker,
        "samples": [chosen[i] for i in pick],
        "sequence": sequence,
        "active_fraction": len(rows) / max(len(every), 1),
    }


def rtb_irb120(flange_T_tcp: np.ndarray) -> Any:
    """An RTB ``DHRobot`` from :mod:`robot.irb120`'s DH table with the brush as tool."""
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = [
        rtb.RevoluteDH(
            d=float(irb120.DH_D[i]),
            a=float(irb120.DH_A[i]),
            alpha=float(irb120.DH_ALPHA[i]),
            offset=float(irb120.DH_THETA_OFFSET[i]),
            qlim=[float(v) for v in irb120.POSITION_LIMITS[i]],
        )
        for i in range(6)
    ]
    return rtb.DHRobot(links, name="IRB120", tool=SE3(np.asarray(flange_T_tcp)))


def _pink(
    robot: RobotModel, samples: list, nxt: Callable[[], int], dt: float, calls: int
) -> dict[str, Any]:
    """pink's step on the samples (or why there is none)."""
    if not has_pink():
        print("note: pin-pink is not installed: pink step timing skipped")
        return {"unavailable": "pin-pink not installed"}
    import pink

    pk = PinkIK(robot)
    pconfs = [pink.Configuration(robot.model, robot.data, q, copy_data=True) for q, _, _ in samples]
    targets = [pk.target(q, p, z) for q, p, z in samples]

    def pink_step() -> None:
        k = nxt()
        pk.frame.set_target(targets[k])
        pk.posture.set_target(samples[k][0])
        pink.solve_ik(
            pconfs[k], [pk.frame, pk.posture], dt, solver="daqp", limits=pk.limits,
            safety_break=False,
        )  # fmt: skip

    return {
        "what": "pink solve_ik (FrameTask, PostureTask, limits), DAQP, no collisions",
        "us": per_call_us(pink_step, calls)[0],
    }


def _ik_steps(
    robot: RobotModel, samples: list, poses: list, nxt: Callable[[], int], calls: int
) -> dict[str, dict[str, Any]]:
    """The closed-form IK and damped least squares on the samples."""
    ik = ToolIK(robot.brush.flange_T_tcp)

    def closed_form() -> None:
        k = nxt()
        ik.solve(poses[k], samples[k][0])

    def dls() -> None:
        k = nxt()
        q, p, z = samples[k]
        dls_ik(robot, q, p, z)

    return {
        "closed_form_ik": {
            "what": "closed-form IK, all branches, per waypoint",
            "us": per_call_us(closed_form, calls)[0],
        },
        "dls_ik": {
            "what": "damped least squares IK to convergence, per waypoint",
            "us": per_call_us(dls, max(calls // 4, 20))[0],
        },
    }


def _sequence_step(setup: dict[str, Any], dt: float, calls: int) -> dict[str, Any]:
    """``Tracker.solve_step`` along one stroke in order (warm, as the planner steps)."""
    robot: RobotModel = setup["robot"]
    tracker: Tracker = setup["tracker"]
    seq = setup["sequence"]
    seq_confs = [Configuration(robot, q) for q, _, _ in seq]
    seq_tracker = Tracker(robot, tracker.damper.collision, tracker.settings)
    seq_state = {"k": -1}

    def step_in_sequence() -> None:
        # Along the stroke in order; the wrap back to its start is one cold step per lap.
        seq_state["k"] = (seq_state["k"] + 1) % len(seq)
        k = seq_state["k"]
        q, p, z = seq[k]
        seq_tracker.solve_step(seq_confs[k], p, z, q, dt)

    out = {
        "what": (
            f"Tracker.solve_step along one stroke in order ({len(seq)} waypoints), dampers, DAQP"
        ),
        "us": per_call_us(step_in_sequence, calls)[0],
        "exact_pairs_per_step": 0.0,
    }
    out["exact_pairs_per_step"] = seq_tracker.damper.exact_queries / max(seq_tracker.steps, 1)
    return out


def run(calls: int = 1000) -> dict[str, Any]:
    """Median time per call [us] of each method on the same samples, in one run."""
    setup = painting_samples()
    robot: RobotModel = setup["robot"]
    tracker: Tracker = setup["tracker"]
    samples = setup["samples"]
    confs = [Configuration(robot, q) for q, _, _ in samples]
    dt = 0.002 / PlanSettings().nominal_speed
    state = {"k": 0}

    def nxt() -> int:
        state["k"] = (state["k"] + 1) % len(samples)
        return state["k"]

    results: dict[str, dict[str, Any]] = {}

    def step_with(tr: Tracker) -> None:
        k = nxt()
        q, p, z = samples[k]
        tr.solve_step(confs[k], p, z, q, dt)

    def no_collision() -> None:
        k = nxt()
        q, p, z = samples[k]
        s = tracker.settings
        tasks = [
            TcpPositionTask(p, weight=1.0, gain=1.0),
            ToolAxisTask(z, weight=1e-2, gain=1.0),
            PostureTask(q, weight=s.posture_weight, gain=0.01),
        ]
        bounds = [
            JointPositionLimit(robot.q_min, robot.q_max, s.joint_margin).compute_bounds(confs[k]),
            JointVelocityLimit(irb120.VELOCITY_LIMITS, dt).compute_bounds(confs[k]),
        ]
        solve_qp(build_qp(confs[k], tasks, bounds, [], s.damping), "daqp")

    cv_tracker = Tracker(
        robot, tracker.damper.collision, replace(tracker.settings, qp_backend="cvxpy")
    )
    results["paintplan_qp_collision"] = {
        "what": "Tracker.solve_step, collision dampers, DAQP, configurations out of order (cold)",
        "us": per_call_us(lambda: step_with(tracker), calls)[0],
    }
    results["paintplan_qp_collision_sequence"] = _sequence_step(setup, dt, calls)
    results["paintplan_qp_no_collision"] = {
        "what": "the same QP without dampers, DAQP",
        "us": per_call_us(no_collision, calls)[0],
    }
    results["cvxpy_qp_collision"] = {
        "what": "the same QP with dampers, cvxpy (Clarabel) re-solve",
        "us": per_call_us(lambda: step_with(cv_tracker), max(calls // 20, 20), repeats=3)[0],
    }
    results["pink_daqp_no_collision"] = _pink(robot, samples, nxt, dt, calls)
    poses = [
        tool_pose(p, z, c.base_T_tcp[:3, 0]) for (_, p, z), c in zip(samples, confs, strict=True)
    ]
    results.update(_ik_steps(robot, samples, poses, nxt, calls))
    results["rtb_ik_lm"] = _rtb(robot, samples, poses, nxt, calls)
    return {
        "machine": machine(),
        "samples": len(samples),
        "damper_active_fraction": setup["active_fraction"],
        "results": results,
        "note": (
            f"{len(samples)} paint configurations of the clamp case with dampers active "
            f"({setup['active_fraction']:.0%} of its paint waypoints have a pair within the "
            "influence distance); median of 7 batches of the mean per call. QP rows are one "
            "step; IK rows are a whole solve per waypoint."
        ),
    }


def _rtb(
    robot: RobotModel, samples: list[Any], poses: list[np.ndarray], nxt: Any, calls: int
) -> dict[str, Any]:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bot = rtb_irb120(robot.brush.flange_T_tcp)
    except ImportError:
        print("note: roboticstoolbox-python is not installed: ik_LM timing skipped")
        return {"unavailable": "roboticstoolbox-python not installed"}
    q0 = samples[0][0]
    fk_ours = Configuration(robot, q0).base_T_tcp
    if not np.allclose(np.asarray(bot.fkine(q0).A), fk_ours, atol=1e-9):
        return {"unavailable": "RTB model does not match the DH table's FK"}
    mask = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])  # spin about the tool z left free

    def lm() -> None:
        k = nxt()
        bot.ik_LM(poses[k], q0=samples[k][0], mask=mask, joint_limits=True)

    return {
        "what": "RTB ik_LM (C++), whole solve per waypoint, spin masked",
        "us": per_call_us(lm, max(calls // 4, 20))[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=1000)
    args = parser.parse_args()
    print(json.dumps(run(args.calls), indent=1))


if __name__ == "__main__":
    main()
