"""``paintplan touchup PLAN_DIR PHOTO -o DIR [--corners x1,y1,...]``: touch up a painting from
a photo of it (:func:`planner.touchup.touchup`).

Exit codes as ``paintplan plan``'s: 0 a complete, valid touch-up plan written (or nothing to
touch up: nothing written); 1 it failed validation; 2 bad input (a photo without a whole
sheet on a darker background, of another painting, unreadable; bad corners); 3 some
touch-up strokes unpaintable.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.cli.common import progress_bar


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "touchup",
        help="photo of the painted canvas -> a plan of the strokes that touch it up",
        description="Register a photo of the painted canvas (the whole sheet on a darker "
        "background), compare it with the plan's painting in CIELAB and plan strokes where "
        "the difference is perceptible, as a validated plan folder.",
    )
    p.add_argument("plan_dir", metavar="PLAN_DIR", help="the plan folder that was painted")
    p.add_argument("photo", metavar="PHOTO", help="photo of the painted canvas (PNG, JPEG...)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="plan folder to write")
    p.add_argument(
        "--corners",
        metavar="x1,y1,...,x4,y4",
        help="the canvas corners in the photo [px]: top-left, top-right, bottom-right, "
        "bottom-left as the painter sees the canvas (when they cannot be found)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing plan folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from planner.cli.plan import report
    from planner.touchup import touchup
    from planner.touchup.run import PX_PER_M

    quiet = getattr(args, "quiet", False)
    with progress_bar(quiet) as progress:
        result = touchup(
            Path(args.plan_dir), Path(args.photo), Path(args.output),
            corners=args.corners, force=args.force, progress=progress,
        )  # fmt: skip
    c = result.registered.comparison
    if not quiet:
        print(
            f"photo agrees with {c.agreement:.1%} of the painting; defects on paint "
            f"{c.defect.sum() / PX_PER_M**2 * 1e6:.0f} mm^2, paint on bare paper "
            f"{c.on_paper.sum() / PX_PER_M**2 * 1e6:.0f} mm^2 (no pot covers it)"
        )
    if result.plan is None:
        if not quiet:
            print("nothing to touch up: nothing written")
        return 0
    if not quiet:
        n, over = len(result.drawing.strokes), len(set(result.source))
        print(f"touch-up: {n} strokes over {over} of the plan's")
    return report(result.plan, quiet)
