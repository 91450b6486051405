"""``paintplan batch INPUT... -o OUTDIR``: many inputs, one plan folder each.

Parses the shared job options once into a :class:`planner.job.PlanJob` template (a typo'd
config fails the batch, not each input), runs :func:`planner.batch.run_batch`, draws its
progress and prints the table. Exit code: the worst input's, as ``plan`` would give it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from planner.batch import BatchItem, items_for, run_batch
from planner.cli import bounds as B
from planner.cli.common import EXIT_BY_BATCH_STATUS, EXIT_OK
from planner.cli.plan import add_job_options, job_from_args
from planner.cli.stream import seconds
from planner.errors import SettingsError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("batch", help="plan many inputs, one plan folder each")
    p.add_argument(
        "inputs", nargs="+", metavar="INPUT", help="pictures, SVGs or strokes.json files"
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="OUTDIR", help="folder for the plan folders"
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="local worker processes, 1 to the cores this process may use "
        f"({B.usable_cores()} here) (default 1)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (tcp://host:port); the workers need paintplan "
        "installed, not this machine's files (inputs go to them, plan folders come back)",
    )
    p.add_argument(
        "--wait-workers",
        default="60",
        metavar="S",
        help="seconds to wait for a Dask worker, 1 to 3600 (default 60)",
    )
    add_job_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cores = B.usable_cores()
    B.integer("--jobs", args.jobs, B.Range(1, cores), why="the cores this process may use")
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise SettingsError(f"{outdir}: exists and is not a folder")
    wait_workers = seconds("--wait-workers", args.wait_workers, (1.0, 3600.0))
    template = job_from_args(args, None, outdir)
    items = items_for(args.inputs, outdir)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True, quiet=args.quiet)
    with Progress(
        TextColumn("[bold]planning"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as progress:
        task = progress.add_task("batch", total=len(items))
        doc = run_batch(
            items,
            template,
            outdir,
            args.jobs,
            args.scheduler,
            on_done=lambda rec: progress.advance(task),
            wait_workers=wait_workers,
            notify=lambda message: console.print(f"paintplan: {message}", markup=False),
        )
    if not args.quiet:
        _print_table(doc, items, outdir)
    return max((EXIT_BY_BATCH_STATUS[r["status"]] for r in doc["inputs"].values()), default=EXIT_OK)


def _print_table(doc: dict[str, Any], items: list[BatchItem], outdir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"batch: {len(items)} inputs -> {outdir}")
    for col in ("input", "status", "strokes", "duration [s]", "planning [s]", "note"):
        table.add_column(col)
    for item in items:
        rec = doc["inputs"][item.input]
        s = rec.get("summary", {})
        table.add_row(
            item.input,
            rec["status"] + (" (kept)" if rec.get("resumed") else ""),
            str(s.get("strokes", "")),
            f"{s['duration']:.1f}" if "duration" in s else "",
            f"{s['planning_time']:.2f}" if "planning_time" in s else "",
            rec.get("error", rec.get("note", "")),
        )
    Console().print(table)
