"""``paintplan simulate PLAN_DIR``: run a plan folder's trajectory in closed loop.

Computed-torque + PD control on pinocchio forward dynamics at 1 kHz (``planner.simulate``),
optionally with the plant's masses off by a factor, and report how closely the arm and the
brush tip follow the planned trajectory, with a verdict: does the simulated brush paint
within the plan's tracking tolerance of its strokes (in the canvas plane) and of the
planned press depth (along its normal, which sets the mark's width)?

Exit codes: 0 it holds the tolerance; 1 it does not (or the simulation diverged); 2 bad
input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import PlanFormatError, SettingsError

#: --mass-error bounds: a plant half as heavy to twice as heavy as the model.
MASS_ERROR_RANGE = (-0.5, 1.0)
#: --tolerance bounds [m].
TOLERANCE_RANGE = (1e-6, 0.01)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    lo, hi = (f"{100 * v:+g}%" for v in MASS_ERROR_RANGE)
    p = subparsers.add_parser(
        "simulate",
        help="closed-loop simulation of a plan folder",
        description="Simulate the arm following the plan (computed torque + PD, 1 kHz) and say "
        "whether the brush stays within the tracking tolerance of its strokes. Exit codes: "
        "0 it does, 1 it does not, 2 bad input.",
    )
    p.add_argument("plan_dir", metavar="PLAN_DIR")
    p.add_argument(
        "--mass-error",
        default="0%",
        help=f"plant masses off by this much, {lo} to {hi}, e.g. 10%% (default 0%%)",
    )
    p.add_argument(
        "--tolerance",
        default=None,
        help="tracking tolerance to hold (default: the plan's, from plan.json)",
    )
    p.add_argument("--json", action="store_true", help="print the errors and verdict as JSON")
    p.set_defaults(func=run)


def _percent(text: str) -> float:
    t = text.strip()
    try:
        value = float(t[:-1]) / 100.0 if t.endswith("%") else float(t)
    except ValueError:
        raise SettingsError(f"--mass-error: expected e.g. 10% or 0.1, got {text!r}") from None
    lo, hi = MASS_ERROR_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SettingsError(
            f"--mass-error: must be {100 * lo:+g}% to {100 * hi:+g}% (the plant's masses "
            f"off by that much), got {text}"
        )
    return value


def _tolerance(args: argparse.Namespace, doc: dict[str, Any]) -> float:
    """The tolerance to hold [m]: --tolerance, else the plan's (plan.json settings)."""
    from strokes.units import parse_length

    value: Any
    if args.tolerance is not None:
        value = parse_length(args.tolerance)
        where = "--tolerance"
    else:
        value = doc
        for key in ("settings", "plan", "tracking_tolerance"):
            value = value.get(key) if isinstance(value, dict) else None
        value = 1e-4 if value is None else value
        where = "plan.json settings.plan.tracking_tolerance"
    lo, hi = TOLERANCE_RANGE
    if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
        raise SettingsError(f"{where}: must be {lo * 1e3:g} to {hi * 1e3:g} mm, got {value!r}")
    return float(value)


def run(args: argparse.Namespace) -> int:
    from planner.io.export import cell_from_plan, drawing_from_plan, read_plan_folder
    from planner.simulate import SimSettings, simulate, stroke_error
    from robot.model import RobotModel

    scale = 1.0 + _percent(args.mass_error)
    doc, trajectory = read_plan_folder(Path(args.plan_dir))
    tolerance = _tolerance(args, doc)
    for name in ("t", "q", "qd", "qdd", "tau"):
        values = np.asarray(getattr(trajectory, name), dtype=float)
        if not np.all(np.isfinite(values)):
            row = int(np.flatnonzero(~np.isfinite(values.reshape(len(values), -1)).all(axis=1))[0])
            raise PlanFormatError(
                f"{Path(args.plan_dir) / 'trajectory.csv'}: non-finite {name} in sample {row}"
            )
    cell = cell_from_plan(doc)
    drawing = drawing_from_plan(doc)
    robot = RobotModel.for_cell(cell)
    rep = simulate(trajectory, robot, SimSettings(mass_scale=scale))
    off = stroke_error(rep, trajectory, drawing, cell)
    holds = bool(
        np.isfinite(rep.tcp_error_max)
        and off.max_distance <= tolerance
        and off.max_depth_error <= tolerance
    )
    if args.json:
        out = {
            "mass_scale": scale,
            "joint_error_max_rad": rep.joint_error_max.tolist(),
            "joint_error_rms_rad": rep.joint_error_rms.tolist(),
            "tcp_error_max_m": rep.tcp_error_max,
            "tcp_error_rms_m": rep.tcp_error_rms,
            "saturated_fraction": rep.saturated_fraction,
            "stroke_error_max_m": off.max_distance,
            "stroke_error_at": {"sample": off.index, "stroke": off.stroke},
            "depth_error_max_m": off.max_depth_error,
            "depth_error_at": {"sample": off.depth_index},
            "tracking_tolerance_m": tolerance,
            "holds_tolerance": holds,
        }
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
        return 0 if holds else 1
    print(f"plant masses x{scale:.3f}, {trajectory.duration:.1f} s simulated at 1 kHz")
    print("joint error max [mrad]  " + " ".join(f"{v * 1e3:7.3f}" for v in rep.joint_error_max))
    print("joint error rms [mrad]  " + " ".join(f"{v * 1e3:7.3f}" for v in rep.joint_error_rms))
    print(
        f"TCP error max {rep.tcp_error_max * 1e3:.3f} mm, rms {rep.tcp_error_rms * 1e3:.3f} mm "
        "(from the planned TCP, whole run)"
    )
    print(f"torque saturated in {100 * rep.saturated_fraction:.2f} % of the steps")
    at = ""
    if off.index >= 0:
        at = f" (stroke {off.stroke}, t = {float(trajectory.t[off.index]):.3f} s)"
    depth_at = ""
    if off.depth_index >= 0:
        depth_at = f" (t = {float(trajectory.t[off.depth_index]):.3f} s)"
    verdict = "holds" if holds else "does NOT hold"
    print(
        f"{verdict} the {tolerance * 1e3:g} mm tracking tolerance while painting: up to "
        f"{off.max_distance * 1e3:.3f} mm off its stroke{at}, the press depth off by up to "
        f"{off.max_depth_error * 1e3:.3f} mm{depth_at}"
    )
    return 0 if holds else 1
