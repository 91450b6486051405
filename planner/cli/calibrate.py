"""``paintplan calibrate canvas|brush``: fit the cell to the real canvas and brush."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from planner.calibrate.canvas import CanvasTolerances
from planner.cli.common import EXIT_BY_STATUS, EXIT_INVALID, error, warn
from planner.errors import SettingsError
from strokes.units import parse_length

CANVAS_HELP = """\
Fit the canvas' pose (and, from nine or more points, its surface) to points touched with
the brush tip, and write the cell file.

What to touch: jog the brush tip (the TCP of tBrush) onto points of the canvas whose
canvas coordinates you know (canvas frame: origin at the bottom-left corner as the painter
sees it, x along the width, y along the height, in mm) and note the TCP position the
FlexPendant shows in the base frame (wobj0). One row per point in POINTS.csv:

  canvas_x_mm,canvas_y_mm,base_x_mm,base_y_mm,base_z_mm
  10,10,265.2,138.1,5.1

How many, in which order: three (the origin corner, a point along x, a point along y, as
ABB's 3-point user frame) fix the pose but check nothing; four to eight check each other;
nine or more spread over the board (a 3 x 3 or 4 x 4 grid, corners included) also fit its
surface height map. Touch the origin, x and y points first, then the rest; the order does
not matter to the fit (each row names its canvas point). Touch lightly, the bristles just
bending.

The residuals are each point's distance from the fitted canvas, along it (dx, dy) and
along its normal (dz): under about 0.1 mm for good touches. A point beyond the
tolerances (1 mm along, 0.3 mm across by default) is refused as mistyped or mis-touched; a
board bowed beyond 0.3 mm needs nine points for its surface. Every other key of the base
file (--config, else the built-in cell) is kept."""

BRUSH_HELP = """\
Without SCAN: write the brush test sheet, a plan folder (-o DIR) like any other: short
strokes at six press depths, each three times, and four registration crosses with a dash
beside the origin's. Paint it on a clean sheet on the canvas.

With SCAN (a photo or scan of the painted sheet, the whole sheet in view, evenly lit, 0.25
mm a pixel or finer): find the crosses, measure each stroke's width over its middle, fit
the brush model w = tip_width + slope * depth, and write it into the cell file (-o
cell.toml) with the fit's residual. Strokes that are missing, smudged or far off the fit
are left out and named. Use the same --config for both steps."""


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("calibrate", help="fit the cell to the real canvas and brush")
    sub = p.add_subparsers(dest="what", required=True, metavar="canvas|brush")
    c = sub.add_parser(
        "canvas",
        help="canvas pose and surface from touched points",
        description=CANVAS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("points", metavar="POINTS.csv", help="touched points (see above)")
    c.add_argument("-o", "--output", required=True, metavar="TOML", help="cell file to write")
    c.add_argument("--config", metavar="TOML", help="base cell file (default: built-in cell)")
    c.add_argument("--force", action="store_true", help="replace an existing cell file")
    c.add_argument(
        "--tolerance", default="1mm", help="largest residual along the canvas (default 1mm)"
    )
    c.add_argument(
        "--height-tolerance", default="0.3mm", help="largest residual across it (default 0.3mm)"
    )
    c.set_defaults(func=_canvas)
    b = sub.add_parser(
        "brush",
        help="brush width model: write the test sheet, or fit it to a scan of the sheet",
        description=BRUSH_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    b.add_argument("scan", nargs="?", metavar="SCAN", help="photo or scan of the painted sheet")
    b.add_argument(
        "-o", "--output", required=True, metavar="OUT", help="sheet plan folder / cell file"
    )
    b.add_argument("--config", metavar="TOML", help="cell file (default: built-in cell)")
    b.add_argument("--force", action="store_true", help="replace an existing output")
    b.add_argument("--paint-speed", default="50mm/s", help="sheet's paint speed (default 50mm/s)")
    b.set_defaults(func=_brush)


def _positive_length(option: str, text: str) -> float:
    value = parse_length(text)
    if not (math.isfinite(value) and value > 0):
        raise SettingsError(f"{option}: must be a positive length, got {text!r}")
    return value


def _canvas(args: argparse.Namespace) -> int:
    from planner.calibrate import calibrate_canvas

    tol = CanvasTolerances(
        in_plane=_positive_length("--tolerance", args.tolerance),
        normal=_positive_length("--height-tolerance", args.height_tolerance),
    )
    config = Path(args.config) if args.config else None
    result = calibrate_canvas(Path(args.points), Path(args.output), config, args.force, tol)
    fit = result.fit
    T = result.cell.base_T_canvas
    rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)
    s = fit.surface
    lines = [
        f"points            {len(fit.lines)}"
        + ("" if s.flat else f" (surface: degree {s.degree} polynomial)"),
        "pose              origin {:.3f}, {:.3f}, {:.3f} mm; rpy {:.4f}, {:.4f}, {:.4f} deg".format(
            *(T[:3, 3] * 1e3), *rpy
        ),
        f"residuals         rms {fit.rms * 1e3:.3f} mm; max {fit.in_plane.max() * 1e3:.3f} mm "
        f"along the canvas, {np.abs(fit.normal).max() * 1e3:.3f} mm along its normal",
        "  line  canvas x  canvas y     dx     dy     dz  [mm]",
    ]
    for k, line in enumerate(fit.lines):
        dx, dy, dz = fit.residuals[k] * 1e3
        x, y = fit.xy[k] * 1e3
        lines.append(f"  {line:4d}  {x:8.1f}  {y:8.1f}  {dx:+.3f} {dy:+.3f} {dz:+.3f}")
    if not s.flat:
        h, slope = s.extremes()
        lines.append(
            f"surface           within +-{h * 1e3:.2f} mm of the canvas plane, slope up to "
            f"{math.degrees(math.atan(slope)):.2f} deg"
        )
    if not args.quiet:
        print("\n".join(lines))
    for note in fit.notes:
        warn(note)
    if not args.quiet:
        print(f"wrote {result.out}")
    return 0


def _brush(args: argparse.Namespace) -> int:
    config = Path(args.config) if args.config else None
    if args.scan is None:
        return _sheet(args, config)
    from planner.calibrate import calibrate_brush

    result = calibrate_brush(Path(args.scan), Path(args.output), config, args.force)
    fit = result.fit
    m = fit.model
    lines = [
        f"sheet             {result.scan.pixel * 1e3:.3f} mm a pixel; registration "
        f"checked to {result.scan.key_error * 1e3:.2f} mm",
        f"brush model       w = {m.tip_width * 1e3:.3f} mm + {m.slope:.3f} x depth "
        f"({m.width_at_depth(0) * 1e3:.2f} .. {m.width_at_depth(m.max_depth) * 1e3:.2f} mm "
        f"over 0 .. {m.max_depth * 1e3:g} mm)",
        f"residual          rms {fit.rms * 1e3:.3f} mm over {fit.used} strokes",
        "  stroke  depth  width   fit  [mm]",
    ]
    for st in result.scan.strokes:
        if st.index in fit.residuals and st.width is not None:
            lines.append(
                f"  {st.index + 1:6d}  {st.depth * 1e3:5.2f}  {st.width * 1e3:5.2f} "
                f"{(st.width - fit.residuals[st.index]) * 1e3:5.2f}"
            )
    if not args.quiet:
        print("\n".join(lines))
    for index, depth, reason in fit.left_out:
        warn(f"stroke {index + 1} (depth {depth * 1e3:.2f} mm) left out: {reason}")
    if not args.quiet:
        print(f"wrote {result.out}")
    return 0


def _sheet(args: argparse.Namespace, config: Path | None) -> int:
    from planner.calibrate import write_brush_sheet
    from planner.cli.plan import _rate
    from planner.retime import RetimeSettings
    from robot.cell_file import load_cell

    cell = load_cell(config)
    retime = RetimeSettings(tcp_speed=_rate("--paint-speed", args.paint_speed, "/s", "50mm/s"))
    result = write_brush_sheet(Path(args.output), cell, args.force, retime)
    s = result.summary()
    if not args.quiet:
        print(f"strokes           {s['strokes']} (9 of them registration marks)")
        print(f"duration          {s['duration']:.1f} s")
    for w in result.warnings:
        warn(w)
    status = result.status
    if result.out is None:
        first = "; ".join(str(v) for v in result.report.violations[:3])
        error(f"the test sheet failed validation, nothing written: {first}")
        return EXIT_INVALID
    if not args.quiet:
        print(f"wrote {result.out}: run it, then photograph or scan the sheet")
    return EXIT_BY_STATUS[status]
