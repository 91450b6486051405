"""``paintplan check PLAN_DIR``: validate a written plan folder from its files alone.

Exit codes: 0 when every check passes, 1 when there are violations; an unreadable folder
raises :class:`planner.errors.PlanFormatError`, which the main CLI turns into
``paintplan: error: ...`` and exit code 2. plan.json's own tolerances are never loosened
past the defaults; ``--tolerance``, ``--tilt`` and ``--clearance`` set them explicitly.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from planner.check import ValidationReport, ValidationSettings, validate_files
from planner.cli import bounds as B
from planner.io.jsonfile import plain
from strokes.units import parse_angle, parse_length


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``check`` on the main parser's subcommands."""
    p = subparsers.add_parser(
        "check", help="validate a plan folder (plan.json + trajectory.csv) independently"
    )
    p.add_argument("plan_dir", metavar="PLAN_DIR", help="folder written by `paintplan plan`")
    p.add_argument(
        "-n",
        "--max-violations",
        type=int,
        default=10,
        help=f"violations to list, {B.MAX_VIOLATIONS} (default 10)",
    )
    p.add_argument("--json", action="store_true", help="print metrics and violations as JSON")
    p.add_argument(
        "--tolerance", help=f"check with this TCP tracking tolerance, {B.TOLERANCE} (e.g. 0.2mm)"
    )
    p.add_argument("--tilt", help=f"check with this tool tilt tolerance, {B.TILT} (e.g. 8deg)")
    p.add_argument("--clearance", help=f"check with this clearance, {B.CLEARANCE} (e.g. 5mm)")
    p.set_defaults(func=run)


def _fmt(value: Any, unit: str, scale: float = 1.0) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.4g} {unit}".rstrip()


#: Tolerances printed beside the metrics: name, unit, scale from SI.
_SHOWN = (
    ("tracking_tolerance", "mm", 1e3),
    ("tilt_tolerance", "deg", 180.0 / math.pi),
    ("clearance", "mm", 1e3),
)


def format_report(report: ValidationReport, max_violations: int = 10) -> str:
    """A short human-readable table of the metrics and the first violations."""
    m = report.metrics()
    rows = [
        ("samples", f"{report.n_samples} ({_fmt(report.duration, 's')})"),
        ("strokes covered", f"{len(report.covered_strokes)} / {report.n_strokes}"),
        ("max tracking error", _fmt(report.max_tracking_error, "mm", 1e3)),
        ("rms tracking error", _fmt(report.rms_tracking_error, "mm", 1e3)),
        ("max tilt", _fmt(report.max_tilt, "deg", 180.0 / math.pi)),
        ("max press depth error", _fmt(report.max_depth_error, "mm", 1e3)),
        ("min clearance", f"{_fmt(report.min_clearance, 'mm', 1e3)} ({m['min_clearance_pair']})"),
        ("max velocity ratio", _fmt(report.max_velocity_ratio, "")),
        ("max acceleration ratio", _fmt(report.max_acceleration_ratio, "")),
        ("max torque ratio", _fmt(report.max_torque_ratio, "")),
        ("max torque model error", _fmt(report.max_torque_model_error, "N m")),
        ("validation time", _fmt(report.elapsed, "s")),
    ]
    for name, unit, scale in _SHOWN:
        tol = report.tolerances.get(name)
        if tol:
            plan, default, used = (_fmt(tol[k], unit, scale) for k in ("plan", "default", "used"))
            rows.append((name.replace("_", " "), f"{used} (plan {plan}, default {default})"))
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"note: {n}" for n in report.notes]
    n = len(report.violations) + report.dropped
    if report.ok:
        lines.append("OK: every check passed")
    else:
        lines.append(f"FAILED: {n} violations")
        lines += [f"  {v}" for v in report.violations[:max_violations]]
        if n > max_violations:
            lines.append(f"  ... and {n - max_violations} more")
    return "\n".join(lines)


def _settings(args: argparse.Namespace) -> ValidationSettings | None:
    """The tolerances given on the command line (None when none is)."""
    given: dict[str, float] = {}
    if args.tolerance:
        given["tracking_tolerance"] = B.TOLERANCE.check("--tolerance", parse_length(args.tolerance))
    if args.tilt:
        given["tilt_tolerance"] = B.TILT.check("--tilt", parse_angle(args.tilt))
    if args.clearance:
        given["clearance"] = B.CLEARANCE.check("--clearance", parse_length(args.clearance))
    return replace(ValidationSettings(), **given) if given else None  # type: ignore[arg-type]


def _calibration(plan_dir: str) -> str:
    """Which calibration the plan was made with (plan.json ``settings.calibration``)."""
    from planner.calibrate.record import describe_calibration

    try:
        doc = json.loads((Path(plan_dir) / "plan.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return "unknown (plan.json unreadable)"
    return describe_calibration(doc) if isinstance(doc, dict) else "unknown"


def run(args: argparse.Namespace) -> int:
    B.integer("--max-violations", args.max_violations, B.MAX_VIOLATIONS)
    report = validate_files(args.plan_dir, _settings(args))
    calibration = _calibration(args.plan_dir)
    if args.json:
        doc = {
            "ok": report.ok,
            "calibration": calibration,
            "metrics": report.metrics(),
            "tolerances": report.tolerances,
            "notes": report.notes,
            "violations": [vars(v) for v in report.violations[: args.max_violations]],
        }
        sys.stdout.write(json.dumps(plain(doc), indent=2) + "\n")
    else:
        sys.stdout.write(f"calibration  {calibration}\n")
        sys.stdout.write(format_report(report, args.max_violations) + "\n")
    return 0 if report.ok else 1
