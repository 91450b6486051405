"""``paintplan resume PLAN_DIR --from-stroke N -o DIR``: the strokes left after a stop as a
plan folder of their own (:func:`planner.resume.resume`).

The plan starts from the rest pose with a dip (a rinse first when the brush may carry
another paint), paints stroke ``N`` (plan.json's ``index``) again from its start and goes
on to the end; it is validated and written like ``paintplan plan``'s, with the same exit
codes. Its strokes are numbered from 0; plan.json's ``settings.origin`` keeps each one's
index in the first plan (``original_index``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.cli import bounds as B
from planner.cli.common import progress_bar
from planner.errors import SettingsError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "resume",
        help="after a stop: the strokes left (from --from-stroke on) as a validated plan folder",
        description="Plan stroke N (plan.json's index) to the end of PLAN_DIR again, from the "
        "rest pose with a dip first, and write it as a validated plan folder.",
    )
    p.add_argument("plan_dir", metavar="PLAN_DIR", help="the plan folder that was stopped")
    p.add_argument(
        "--from-stroke",
        required=True,
        metavar="N",
        help=f"the first stroke not painted to its end (the program's nStroke), "
        f"{B.FROM_STROKE} and one of the plan's",
    )
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="plan folder to write")
    p.add_argument("--force", action="store_true", help="replace an existing plan folder")
    p.set_defaults(func=run)


def stroke_number(text: str) -> int:
    """``--from-stroke``'s value as an integer in :data:`planner.cli.bounds.FROM_STROKE`
    (whether the plan has that stroke is :func:`planner.resume.resume_job`'s to check).

    Raises:
        SettingsError: not an integer, or outside the range.
    """
    try:
        n = int(text, 10)
    except ValueError:
        raise SettingsError(f"--from-stroke: expected a stroke index, got {text!r}") from None
    return B.integer("--from-stroke", n, B.FROM_STROKE)


def run(args: argparse.Namespace) -> int:
    from planner.cli.plan import report
    from planner.pipeline import run as run_job
    from planner.resume import resume_job

    n = stroke_number(args.from_stroke)
    job, drawing = resume_job(Path(args.plan_dir), n, Path(args.output), force=args.force)
    quiet = getattr(args, "quiet", False)
    if not quiet:
        first = job.origin["original_index"][0] if job.origin else n
        print(
            f"resuming {args.plan_dir} at stroke {n} (stroke {first} of the first plan): "
            f"{len(drawing.strokes)} strokes left, numbered from 0"
        )
    with progress_bar(quiet) as progress:
        result = run_job(job, progress, drawing=drawing)
    return report(result, quiet)
