"""``paintplan plan`` and ``paintplan render``: the whole job from the command line."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

from planner.cli import bounds as B
from planner.cli.common import EXIT_BY_STATUS, EXIT_INVALID, error, progress_bar, warn
from planner.errors import SettingsError
from planner.job import ExportOptions, PlanJob, Status, StrokeOptions
from planner.pipeline import PlanResult, run
from planner.retime import MIN_SPEED_SCALE, RetimeSettings
from planner.settings import BrushModel, PlanSettings
from robot.cell_file import load_cell
from strokes.palette import parse_palette
from strokes.units import parse_angle, parse_length

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "plan",
        help="picture, SVG or strokes.json -> validated plan folder",
        description="Plan a painting: strokes, joint path, retiming, validation, export.",
    )
    p.add_argument(
        "input",
        nargs="?",
        metavar="INPUT",
        help="picture, SVG or strokes.json (default: the bundled demo picture)",
    )
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="plan folder to write")
    add_job_options(p)
    p.set_defaults(func=_plan)

    r = subparsers.add_parser("render", help="write the preview images of a plan folder again")
    r.add_argument("plan_dir", metavar="PLAN_DIR")
    r.set_defaults(func=_render)


def job_option_names() -> list[str]:
    """The ``args`` attributes :func:`add_job_options` defines (what a batch job carries)."""
    probe = argparse.ArgumentParser(add_help=False)
    add_job_options(probe)
    return [a.dest for a in probe._actions]


def add_job_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``plan`` and ``batch`` (each number's range in its help)."""
    p.add_argument("--config", metavar="TOML", help="cell file (default: built-in table cell)")
    p.add_argument("--preset", choices=["table", "easel"], help="built-in cell preset")
    p.add_argument(
        "--mode",
        choices=["outline", "centerline", "hatch", "sketch", "paint", "svg"],
        help="stroke mode (default: svg for SVG input, else sketch)",
    )
    p.add_argument(
        "--colors",
        type=int,
        default=4,
        metavar="K",
        help=f"paint colours (paint mode), {B.COLORS} (default 4)",
    )
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help=f"paint mode: at most N strokes, {B.BUDGET} (coarser screens, fewer detail "
        "strokes; default: no limit)",
    )
    p.add_argument(
        "--palette",
        default=None,
        metavar="COLOURS",
        help="pots to paint with, e.g. '#000000,#d62728' (default: every pot of the cell)",
    )
    p.add_argument(
        "--margin",
        default="10mm",
        help="free canvas border, 0 to under half the canvas' short side (default 10mm)",
    )
    p.add_argument("--width", default=None, help=f"brush width, {_brush_widths()} (default 2mm)")
    p.add_argument(
        "--spacing",
        default=None,
        help=f"hatch spacing, a quarter of the width to {B.SPACING.show(B.SPACING.hi)} "
        "(default 2x width)",
    )
    p.add_argument("--angle", default="45deg", help=f"hatch angle, {B.ANGLE} (default 45deg)")
    p.add_argument(
        "--tolerance",
        default="0.1mm",
        help=f"TCP tracking tolerance, {B.TOLERANCE} (default 0.1mm)",
    )
    p.add_argument("--tilt", default="5deg", help=f"tool tilt tolerance, {B.TILT} (default 5deg)")
    p.add_argument("--backend", choices=["daqp", "cvxpy"], default="daqp", help="QP backend")
    p.add_argument(
        "--paint-speed",
        default="50mm/s",
        help=f"TCP speed while painting, from {B.PAINT_SPEED.show(B.PAINT_SPEED.lo)} to what "
        "the arm keeps along the whole canvas (0.78 m/s on the table cell, 0.17 m/s on the "
        "easel) (default 50mm/s)",
    )
    _add_motion_options(p)
    p.add_argument(
        "--speed-scale",
        default="1",
        metavar="K",
        help=f"speed override for first runs on a real arm, {MIN_SPEED_SCALE:g} to 1 (default "
        "1): the validated trajectory itself runs K times as fast (every export, the EGM "
        "stream, the RAPID speeds)",
    )
    p.add_argument(
        "--rapid",
        choices=["cartesian", "joint"],
        default="cartesian",
        help="RAPID program: MoveL robtargets (default) or timed MoveAbsJ",
    )
    p.add_argument(
        "--refine", action="store_true", help="also smooth strokes with the casadi/ipopt NLP"
    )
    p.add_argument("--force", action="store_true", help="replace an existing output folder")


def _add_motion_options(p: argparse.ArgumentParser) -> None:
    """The continuous timing's options (a group of their own in --help)."""
    m = p.add_argument_group("motion (the continuous timing)")
    m.add_argument(
        "--contact-zone",
        default="3mm",
        help="height above the paper where the brush sinks at the contact speed, "
        f"{B.CONTACT_ZONE} (default 3mm)",
    )
    m.add_argument(
        "--contact-speed",
        default="100mm/s",
        help="speed along the canvas normal sinking through the contact zone, and in a dip, "
        f"{B.CONTACT_SPEED} (default 100mm/s)",
    )
    m.add_argument(
        "--tcp-accel",
        default="2m/s^2",
        help=f"TCP acceleration limit per axis while painting, {B.TCP_ACCEL} (default 2m/s^2)",
    )
    m.add_argument(
        "--stop-angle",
        default="60deg",
        help=f"a stroke turn above this is a corner the brush stops on, {B.STOP_ANGLE} "
        "(default 60deg)",
    )
    m.add_argument(
        "--touchdown",
        choices=["rest", "moving"],
        default="rest",
        help="the brush lands and lifts off at rest (default) or moving",
    )


def _budget(value: int | None) -> int | None:
    """The ``--budget`` option inside :data:`planner.cli.bounds.BUDGET` (None: no limit)."""
    return None if value is None else B.integer("--budget", value, B.BUDGET)


def job_from_args(args: argparse.Namespace, input_path: Path | None, out: Path) -> PlanJob:
    """The :class:`PlanJob` the options ask for (units parsed here, SI from here on; every
    number checked against its range, :mod:`planner.cli.bounds`)."""
    from robot.reach import paint_speed_limit

    cell = load_cell(args.config, preset=args.preset)
    c = cell.canvas
    margin = parse_length(args.margin)
    room = B.Range(0.0, min(c.width, c.height) / 2, "mm", B.MM)
    if margin >= room.hi:
        raise SettingsError(
            f"--margin: must be under half the canvas' short side ({room.show(room.hi)}), "
            f"got {room.show(margin)}"
        )
    room.check("--margin", margin)
    width = None
    if args.width:
        width = _brush_widths().check("--width", parse_length(args.width), why="what it paints")
    opts = StrokeOptions(
        mode=args.mode,
        margin=margin,
        width=width,
        spacing=B.SPACING.check("--spacing", parse_length(args.spacing)) if args.spacing else None,
        angle=B.ANGLE.check("--angle", parse_angle(args.angle)),
        colors=B.integer("--colors", args.colors, B.COLORS),
        palette=parse_palette(args.palette) if getattr(args, "palette", None) else None,
        budget=_budget(getattr(args, "budget", None)),
    )
    settings = PlanSettings(
        tracking_tolerance=B.TOLERANCE.check("--tolerance", parse_length(args.tolerance)),
        tilt_tolerance=B.TILT.check("--tilt", parse_angle(args.tilt)),
        qp_backend=args.backend,
        refine=bool(getattr(args, "refine", False)),
        brush=BrushModel.for_cell(cell),  # the calibrated brush, when the cell has one
    )
    speed = _rate("--paint-speed", args.paint_speed, "/s", "50mm/s")
    arm = paint_speed_limit(cell)
    retime = RetimeSettings(
        tcp_speed=B.PAINT_SPEED.check(
            "--paint-speed",
            speed,
            arm,
            f"what the arm keeps along the canvas of {cell.name!r}",
        ),
        contact_speed=B.CONTACT_SPEED.check(
            "--contact-speed", _rate("--contact-speed", args.contact_speed, "/s", "100mm/s")
        ),
        tcp_acceleration=B.TCP_ACCEL.check(
            "--tcp-accel", _rate("--tcp-accel", args.tcp_accel, "/s^2", "2m/s^2")
        ),
        contact_zone=B.CONTACT_ZONE.check("--contact-zone", parse_length(args.contact_zone)),
        stop_angle=B.STOP_ANGLE.check("--stop-angle", parse_angle(args.stop_angle)),
        touchdown=args.touchdown,
        speed_scale=_speed_scale(getattr(args, "speed_scale", "1")),
    )
    export = ExportOptions(
        force=bool(getattr(args, "force", False)), rapid=getattr(args, "rapid", "cartesian")
    )
    return PlanJob(input_path, out, cell, opts, settings, retime, export=export)


def _speed_scale(text: str) -> float:
    try:
        k = float(text)
    except ValueError:
        raise SettingsError(f"--speed-scale: expected a number like 0.25, got {text!r}") from None
    if not (math.isfinite(k) and MIN_SPEED_SCALE <= k <= 1.0):
        raise SettingsError(f"--speed-scale: must be {MIN_SPEED_SCALE:g} to 1, got {text}")
    return k


def _brush_widths() -> B.Range:
    """The widths the planner's brush model paints, tip to deepest press [m]."""
    brush = PlanSettings().brush
    return B.Range(brush.tip_width, brush.width_at_depth(brush.max_depth), "mm", B.MM)


def _rate(option: str, text: str, per: str, example: str) -> float:
    """A speed (``per="/s"``) or acceleration (``"/s^2"``) like ``example`` in SI."""
    text = str(text).strip()
    if not text.endswith(per) or (per == "/s" and text.endswith("/s^2")):
        raise SettingsError(f"{option}: expected a value like {example}, got {text!r}")
    return parse_length(text[: -len(per)])


def _plan(args: argparse.Namespace) -> int:
    out = Path(args.output)
    job = job_from_args(args, Path(args.input) if args.input else None, out)
    quiet = getattr(args, "quiet", False)
    with progress_bar(quiet) as progress:
        result = run(job, progress)
    return report(result, quiet)


def report(result: PlanResult, quiet: bool) -> int:
    """Print a plan's summary, warnings and errors; its exit code (shared with ``resume``)."""
    s = result.summary()
    if not quiet:
        lines = [
            f"strokes           {s['strokes']}"
            + (f"  ({s['skipped_parts']} parts unpaintable)" if s["skipped_parts"] else ""),
            f"duration          {s['duration']:.1f} s (painting {s['paint_time']:.1f} s)",
            f"max tracking err  {s['max_tracking_error'] * 1e3:.3f} mm",
            f"min clearance     {s['min_clearance'] * 1e3:.1f} mm",
            f"max torque ratio  {s['max_torque_ratio']:.2f}",
            f"planning time     {s['planning_time']:.2f} s",
        ]
        print("\n".join(lines))
    for warning in result.warnings:
        warn(warning)
    if result.status is Status.INVALID:
        first = "; ".join(str(v) for v in result.report.violations[:3])
        error(f"plan failed validation, nothing written: {first}")
        return EXIT_INVALID
    for part in result.plan.skipped:
        warn(
            f"stroke {part.stroke} from {part.start * 1e3:.1f} to "
            f"{part.end * 1e3:.1f} mm not painted ({part.detail or part.reason})"
        )
    if not quiet:
        print(f"wrote {result.out}")
    return EXIT_BY_STATUS[result.status]


def _render(args: argparse.Namespace) -> int:
    from planner.io.export import cell_from_plan, drawing_from_plan, read_plan_folder
    from planner.io.plan import brush_model_from_plan
    from planner.view.plots import plot_joints
    from planner.view.preview import write_preview

    plan_dir = Path(args.plan_dir)
    doc, trajectory = read_plan_folder(plan_dir)
    drawing = drawing_from_plan(doc)
    cell = cell_from_plan(doc)
    brush = brush_model_from_plan(doc)
    write_preview(plan_dir / "preview.png", trajectory, drawing, cell, brush)
    plot_joints(trajectory, plan_dir / "joints.png")
    print(f"wrote {plan_dir / 'preview.png'} and {plan_dir / 'joints.png'}")
    return 0
