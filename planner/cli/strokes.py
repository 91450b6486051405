"""``paintplan strokes``: a picture or SVG to ``strokes.json``.

The main ``paintplan`` CLI registers this subcommand with :func:`add_parser`. Units are
parsed here and only here (see :mod:`strokes.units`). User mistakes print one line
``paintplan: error: <message>`` to stderr and return exit code 2, with nothing written.
"""

from __future__ import annotations

import argparse
import errno
import logging
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import safeio
from planner.cli import bounds as B
from planner.errors import SettingsError
from strokes.api import default_mode, load
from strokes.brush import DEFAULT_BRUSH
from strokes.errors import StrokesError
from strokes.io import atomic_write_bytes, write_strokes_json
from strokes.mixing import suggest_pots
from strokes.modes import MODES
from strokes.order import order
from strokes.palette import DEFAULT_POTS, parse_palette
from strokes.picture import read_picture
from strokes.render import render_png
from strokes.units import parse_angle, parse_canvas, parse_length

__all__ = ["add_parser", "run", "main", "EXIT_USAGE"]

log = logging.getLogger(__name__)

#: exit code of a user mistake (as argparse uses)
EXIT_USAGE = 2

_EPILOG = """\
default mode: 'svg' for .svg input, else 'sketch' (contours plus tone).
lengths take a unit: mm, cm, m, in, pt (e.g. 10mm, 0.5cm); angles deg or rad.
canvas: A3, A4, A5 (landscape; A4P for portrait) or WxH, e.g. 297x210mm, 0.3x0.2m.
"""


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Register the ``strokes`` subcommand on ``subparsers`` (from ``add_subparsers()``)."""
    p = subparsers.add_parser(
        "strokes",
        help="turn a picture or SVG into brush strokes (strokes.json)",
        description="Turn a picture (PNG, JPEG, BMP, TIFF) or an SVG into brush strokes.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", metavar="INPUT", help="picture or SVG file")
    p.add_argument("-o", "--output", metavar="FILE", help="strokes.json to write")
    p.add_argument(
        "--palette",
        default=None,
        metavar="COLOURS",
        help="pot colours to paint with, e.g. '#000000,#d62728' (default: the default cell's)",
    )
    p.add_argument(
        "--suggest-pots",
        type=int,
        default=None,
        metavar="K",
        help=f"print cell TOML [[pots]] for K paint colours that suit the picture ({B.COLORS}), "
        "and exit",
    )
    p.add_argument("--mode", choices=sorted(MODES), default=None, help="stroke mode")
    p.add_argument(
        "--canvas",
        default="A4",
        help=f"canvas size, each side {B.CANVAS_SIDE} (default A4 landscape)",
    )
    p.add_argument(
        "--margin",
        default="10mm",
        help="free border on each side, 0 to under half the short side (default 10mm)",
    )
    p.add_argument(
        "--colors", type=int, default=4, metavar="K", help=f"paint colours, {B.COLORS} (default 4)"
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
        "--spacing",
        default=None,
        help=f"hatch spacing at full darkness, up to {B.SPACING.show(B.SPACING.hi)} "
        "(default 2x width)",
    )
    p.add_argument(
        "--width",
        default=None,
        help=f"brush width, {_WIDTHS} (default 2mm; svg: its own; paint: the narrowest mark, "
        "default the brush's tip)",
    )
    p.add_argument("--angle", default="45deg", help=f"hatch angle, {B.ANGLE} (default 45deg)")
    p.add_argument(
        "--step",
        default="1mm",
        help=f"resampling step along strokes, {B.STEP}, or 0: the simplified vertices "
        "(default 1mm)",
    )
    p.add_argument(
        "--max-length",
        default="250mm",
        help=f"longest stroke per paint dip, {B.MAX_LENGTH}, or 'none' (default 250mm)",
    )
    p.add_argument("--no-fit", action="store_true", help="keep an SVG's physical size")
    p.add_argument("--no-order", action="store_true", help="keep the mode's stroke order")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help=f"random seed of the pixel sample pots are suggested from, {B.SEED}",
    )
    p.add_argument("--preview", default=None, metavar="PNG", help="also write a rendering")
    p.set_defaults(func=run)


def _options(
    args: argparse.Namespace,
) -> tuple[tuple[float, float], float, float | None, float | None, float, float, float | None]:
    """(canvas, margin, width, spacing, angle, step, max_length) in SI, each in its range.

    Raises:
        SettingsError, UnitsError: a value that does not parse or lies outside its range.
    """
    canvas = parse_canvas(args.canvas)
    for side in canvas:
        B.CANVAS_SIDE.check("--canvas", side)
    margin = parse_length(args.margin)
    if not math.isfinite(margin) or margin < 0:
        raise SettingsError(f"--margin: must not be negative, got {args.margin}")
    width = None if args.width is None else _WIDTHS.check("--width", parse_length(args.width))
    spacing = None if args.spacing is None else parse_length(args.spacing)
    if spacing is not None:
        B.SPACING.check("--spacing", spacing)
    angle = B.ANGLE.check("--angle", parse_angle(args.angle))
    step = 0.0 if str(args.step).strip() == "0" else parse_length(args.step)
    if step != 0:
        B.STEP.check("--step", step)
    max_length = (
        None
        if str(args.max_length).lower() == "none"
        else B.MAX_LENGTH.check("--max-length", parse_length(args.max_length))
    )
    B.integer("--colors", args.colors, B.COLORS)
    B.integer("--seed", args.seed, B.SEED)
    if args.budget is not None:
        B.integer("--budget", args.budget, B.BUDGET)
    return canvas, margin, width, spacing, angle, step, max_length


#: the widths the default brush paints (strokes.brush.DEFAULT_BRUSH)
_WIDTHS = B.Range(DEFAULT_BRUSH.min_width, DEFAULT_BRUSH.max_width, "mm", B.MM)


def _check_writable(path: Path) -> None:
    """Before any work: ``path`` is a regular file or missing, and its folder takes a new
    file (a probe file is made and removed: permission bits do not tell a read-only or
    virtual file system such as ``/proc``).

    Raises:
        OSError: named after ``path``.
    """
    safeio.check_output_file(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
    try:
        fd, probe = tempfile.mkstemp(prefix=".paintplan-probe-", dir=path.parent)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write it ({exc.strerror})", str(path)) from None
    os.close(fd)
    os.unlink(probe)


def _error(message: str) -> int:
    print(f"paintplan: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run(args: argparse.Namespace) -> int:
    """Run ``paintplan strokes``; returns the exit code (0, or 2 on a user mistake)."""
    try:
        if args.suggest_pots is not None:
            k = B.integer("--suggest-pots", args.suggest_pots, B.COLORS)
            return _suggest(args.input, k, B.integer("--seed", args.seed, B.SEED))
        if not args.output:
            return _error("the following arguments are required: -o/--output")
        t0 = time.perf_counter()
        palette = DEFAULT_POTS if args.palette is None else parse_palette(args.palette)
        canvas, margin, width, spacing, angle, step, max_length = _options(args)
        output = Path(args.output)
        if not output.parent.is_dir():
            return _error(f"output folder does not exist: {output.parent}")
        preview = None if args.preview is None else Path(args.preview)
        if preview is not None and not preview.parent.is_dir():
            return _error(f"preview folder does not exist: {preview.parent}")
        for target in (output, preview):
            if target is not None:
                _check_writable(target)
        mode = args.mode or default_mode(args.input)
        if args.budget is not None and mode != "paint":
            return _error("--budget is for paint mode only (--mode paint)")
        drawing = load(
            args.input,
            mode,
            canvas=canvas,
            margin=margin,
            width=width,
            spacing=spacing,
            angle=angle,
            colors=args.colors,
            fit=not args.no_fit,
            seed=args.seed,
            step=step,
            max_length=max_length,
            palette=palette,
            options=None if args.budget is None else {"strokes": args.budget},
        )
        t1 = time.perf_counter()
        if not args.no_order:
            drawing, report = order(drawing)
            log.info("travel %.3f m -> %.3f m", report.travel_before, report.travel_after)
        t2 = time.perf_counter()
        png = None if preview is None else render_png(drawing)
        # The preview first: when it cannot be written, strokes.json is not written either.
        if preview is not None and png is not None:
            try:
                atomic_write_bytes(preview, png)
            except OSError as exc:
                return _error(f"{preview}: cannot write the preview ({exc.strerror or exc})")
        try:
            write_strokes_json(drawing, output)
        except BaseException:
            if preview is not None:
                preview.unlink(missing_ok=True)
            raise
        log.info(
            "%s: %d strokes (%s), load %.2f s, order %.2f s, write %.2f s",
            output,
            len(drawing),
            mode,
            t1 - t0,
            t2 - t1,
            time.perf_counter() - t2,
        )
    except (StrokesError, SettingsError) as error:
        return _error(str(error))
    except OSError as error:  # e.g. output not writable
        return _error(
            f"{getattr(error, 'filename', '') or ''}: {error.strerror or error}".lstrip(": ")
        )
    return 0


def _suggest(path: str, k: int, seed: int = 0) -> int:
    """Print ``k`` suggested pots as cell TOML, at the default cell's pot places."""
    from robot.cell import default_cell

    picture = read_picture(path)
    colours = suggest_pots(np.asarray(picture.rgb), k, seed)
    bases = [p.base for p in default_cell().pots if p.color != "rinse"]
    lines = [
        f"# {len(colours)} pot colours for {path} (the pots that mix it best with the white "
        "paper, as the paint mode mixes them)"
    ]
    for i, colour in enumerate(colours):
        lines += ["[[pots]]", f'color = "{colour}"']
        if i < len(bases):
            lines.append(f"base = [{', '.join(f'{v:g}' for v in bases[i])}]")
        else:
            lines.append("base = [0.0, 0.0, 0.0]  # TODO: where this pot stands [m]")
        lines.append("")
    print("\n".join(lines).rstrip())
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m planner.cli.strokes``) for use without ``paintplan``."""
    parser = argparse.ArgumentParser(prog="paintplan")
    parser.add_argument("-v", "--verbose", action="store_true", help="log per-stage timing")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s"
    )
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
