"""``python -m benchmarks [--quick] [--case NAME ...]``: the plan-quality suite.

Runs every case (or the ``--quick`` subset, or the named ones) through paintplan and the
baselines, the QP step timing and the scaling series, and writes
``benchmarks/results/latest.json``, ``latest.md`` and the plots ``scaling.png`` and
``cycle_time.png`` (``--quick``: ``latest-quick.json``, ``latest-quick.md``, ...);
``--render JSON`` rewrites the Markdown and plots from a results file. With ``--quick`` it
also asserts quality and exits 1 with one line per failed check.
"""

from __future__ import annotations

import argparse
import datetime
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.micro import qp as bench_qp
from benchmarks.micro import scaling
from benchmarks.suite.cases import CASES, QUICK, Case, case_by_name
from benchmarks.suite.report import machine, markdown, plot_cycle_times, plot_scaling, write_json
from benchmarks.suite.run import run_cases

RESULTS = Path(__file__).resolve().parent / "results"
#: The case baseline 2 (cvxpy, slow) runs on in the quick suite.
QUICK_CVXPY_CASE = "text"
#: Cases too big for baseline 2 in the full suite (tens of thousands of cvxpy solves).
NO_CVXPY = ("paint", "hatch", "photo")


def baselines_for(case: Case, quick: bool) -> tuple[str, ...]:
    """Which baselines run on ``case``."""
    names = ["dls", "closed_form", "pink"]
    if (quick and case.name == QUICK_CVXPY_CASE) or (not quick and case.name not in NO_CVXPY):
        names.insert(1, "cvxpy")
    return tuple(names)


def quality_failures(cases: list[dict[str, Any]]) -> list[str]:
    """The quality checks of ``--quick``: one message per failure (empty when all pass)."""
    out = []
    for c in cases:
        name, p = c["case"], c["paintplan"]
        if c["expect_complete"] and not p["success"]:
            out.append(
                f"{name}: not every stroke painted or validation failed "
                f"(skipped {p['skipped_parts']}, violations {p['violations']}: "
                f"{'; '.join(p['first_violations'])})"
            )
        if not c["expect_complete"] and not p["success_reported"]:
            out.append(f"{name}: validation failed ({'; '.join(p['first_violations'])})")
        if p["max_tracking_error"] > 1e-4:
            out.append(f"{name}: max tracking error {p['max_tracking_error'] * 1e3:.3f} mm > 0.1")
        if p["min_clearance"] < c.get("clearance", 0.008) - 1e-9:
            out.append(f"{name}: min clearance {p['min_clearance'] * 1e3:.2f} mm too small")
        cv = c["baselines"].get("cvxpy", {})
        if "planning_time" in cv and p["timings"]["plan"] > cv["timings"]["plan"]:
            out.append(
                f"{name}: paintplan plan time {p['timings']['plan']:.2f} s slower than cvxpy's "
                f"{cv['timings']['plan']:.2f} s"
            )
        dls = c["baselines"].get("dls", {})
        if "cycle_time" in dls:
            # Baseline 1 jumps to speed at every segment end; when that fails validation
            # its cycle time is no bound, and the feasible constant-speed trapezoid on
            # paintplan's own path is used instead.
            if dls["valid"]:
                bound, what = dls["cycle_time"], "the constant-speed baseline's"
            else:
                bound = p["constant_speed_ramps_cycle_time"]
                what = "the feasible constant-speed (trapezoid) timing's"
            if p["cycle_time"] > bound * (1 + 1e-6):
                out.append(
                    f"{name}: cycle time {p['cycle_time']:.2f} s longer than {what} {bound:.2f} s"
                )
    return out


def write_outputs(data: dict[str, Any], out: Path) -> None:
    """latest.md, scaling.png (when scaling ran) and cycle_time.png in ``out`` (each with
    ``-quick`` before the suffix for the quick suite, so it never replaces the full one's)."""
    tag = "-quick" if data["quick"] else ""
    (out / f"latest{tag}.md").write_text(markdown(data))
    if data.get("scaling"):
        plot_scaling(data["scaling"], out / f"scaling{tag}.png")
    plot_cycle_times(data["cases"], out / f"cycle_time{tag}.png")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--quick", action="store_true", help="the < 3 min subset, with asserts")
    parser.add_argument("--case", action="append", help="run only this case (repeatable)")
    parser.add_argument("--repeats", type=int, default=3, help="timing runs per stage (median)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    parser.add_argument("--no-qp", action="store_true", help="skip the QP step timing")
    parser.add_argument("--no-scaling", action="store_true", help="skip the scaling series")
    parser.add_argument(
        "--render", type=Path, metavar="JSON", help="only rewrite latest.md and plots from JSON"
    )
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    if args.render is not None:
        write_outputs(json.loads(args.render.read_text()), args.out)
        return 0
    started = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")
    t0 = time.perf_counter()
    try:
        cases = (
            [case_by_name(n) for n in args.case]
            if args.case
            else list(QUICK if args.quick else CASES)
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    info = machine()
    print(f"machine: {info['cpu']} ({info['cores']} cores), Python {info['python']}")

    def progress(res: dict[str, Any]) -> None:
        p = res["paintplan"]
        print(
            f"  {res['case']:<10} ok={p['success_reported']} cycle={p['cycle_time']:.1f} s "
            f"plan={p['planning_time']:.2f} s  ({res['wall_time']:.0f} s with baselines)",
            flush=True,
        )

    results = run_cases(
        [(c.name, baselines_for(c, args.quick)) for c in cases], args.repeats, progress=progress
    )
    for r, c in zip(results, cases, strict=True):
        r["clearance"] = c.cell.clearance
    data: dict[str, Any] = {
        "format": "paintplan.benchmarks/1",
        "quick": args.quick,
        "started": started,
        "machine": info,
        "cases": results,
    }
    if not args.no_qp:
        print("QP step timing ...", flush=True)
        data["qp_step"] = bench_qp.run(calls=300 if args.quick else 1000)
    if not args.no_scaling:
        print("scaling ...", flush=True)
        data["scaling"] = scaling.run(quick=args.quick)
    failures = quality_failures(results)
    data["failures"] = failures
    data["wall_time"] = time.perf_counter() - t0
    out: Path = args.out
    name = "latest-quick.json" if args.quick else "latest.json"
    write_json(data, out / name)
    write_outputs(data, out)
    print(f"wrote {out / name} and the Markdown and plots beside it ({data['wall_time']:.0f} s)")
    if failures and args.quick:
        print("quality checks FAILED:", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
