"""Export speed: ``python -m benchmarks.micro.export [--cache DIR] [--repeats N]``.

Times every file :func:`planner.pipeline` writes into a plan folder, one writer at a time, on
a big timed plan: the cached 2,053-stroke paint plan (``benchmarks.studies.motion``'s
``paint_2000``, about 300k samples, 20 minutes of cycle) retimed once and pickled into
``--cache`` (``/tmp/export_cache``; the joint plan itself comes from ``--plans``,
``/tmp/shared_cache``, or is planned anew: ~9 min). Then the whole
:func:`planner.io.export.write_plan_folder` with the pipeline's extra files, as ``paintplan
plan`` calls it.

Prints per step the median wall and CPU time of ``--repeats`` runs [s], each run in a fresh
Python process (``--warm``: all in this one), as ``paintplan plan`` writes a folder once (CPU
time is the steadier figure on a shared machine: every writer runs on one core), its size [MB],
the total, the export time per 100k samples and the folder size per minute of cycle, as JSON on the
last line. The validation report handed to the writer is a stand-in (no violations): the
export does not validate, it only records the report's metrics in plan.json.
"""

from __future__ import annotations

import argparse
import json
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from planner.check import ValidationReport
from planner.settings import BrushModel
from planner.types import JointPlan, Trajectory

CASE = "paint_2000"


def timed_plan(cache: Path, plans: Path) -> tuple[JointPlan, Trajectory]:
    """The paint_2000 joint plan and its trajectory (retimed once, pickled in ``cache``)."""
    path = cache / f"{CASE}_timed.pkl"
    if path.exists():
        with path.open("rb") as f:
            d = pickle.load(f)
        return d["plan"], d["trajectory"]
    from benchmarks.studies.motion import CASES, joint_plan
    from planner.retime import RetimeSettings, retime
    from robot.model import RobotModel

    case = next(c for c in CASES if c.name == CASE)
    plan = joint_plan(case, plans)
    trajectory = retime(plan, RobotModel.for_cell(plan.cell), RetimeSettings())
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with tmp.open("wb") as f:
        pickle.dump({"plan": plan, "trajectory": trajectory}, f)
    tmp.replace(path)
    return plan, trajectory


def steps(plan: JointPlan, tr: Trajectory) -> dict[str, tuple[str, Callable[[Path], object]]]:
    """``step -> (file name, writer(folder))``: each file of the plan folder on its own."""
    from planner.io.egm import EGM_MODULE, write_egm_module
    from planner.io.export import write_program
    from planner.io.plan import plan_document, write_plan_json
    from planner.io.trajectory import write_trajectory_csv, write_trajectory_npz
    from planner.view.plots import plot_joints
    from planner.view.preview import write_preview
    from planner.view.replay import write_replay_arrays

    cell, drawing = plan.cell, plan.drawing
    report = ValidationReport(n_samples=len(tr.t), duration=tr.duration)
    settings = _settings(plan)

    def plan_json(d: Path) -> None:
        from planner.check import JointLimits

        metrics = {"travel_length": plan.travel_length}
        doc = plan_document(
            tr, drawing, cell, limits=JointLimits.irb120(), report=report, metrics=metrics,
            settings=settings,
        )  # fmt: skip
        write_plan_json(d / "plan.json", doc)

    return {
        "trajectory.csv": ("trajectory.csv", lambda d: write_trajectory_csv(d / "x.csv", tr)),
        "trajectory.npz": ("trajectory.npz", lambda d: write_trajectory_npz(d / "x.npz", tr)),
        "plan.json": ("plan.json", plan_json),
        "program (cartesian)": (
            "program",
            lambda d: write_program(d, tr, cell, "cartesian", settings),
        ),
        "program (joint)": ("program", lambda d: write_program(d, tr, cell, "joint", settings)),
        "egm.mod": ("egm.mod", lambda d: write_egm_module(d / EGM_MODULE, tr)),
        "preview.png": (
            "preview.png",
            lambda d: write_preview(d / "preview.png", tr, drawing, cell, BrushModel()),
        ),
        "joints.png": ("joints.png", lambda d: plot_joints(tr, d / "joints.png")),
        "replay.html": (
            "replay.html",
            lambda d: write_replay_arrays(d / "replay.html", tr, drawing, cell),
        ),
    }


def _settings(plan: JointPlan) -> dict[str, Any]:
    """The recorded settings the program writer reads (the tracking tolerance); a plan
    pickled on an older tree holds its settings as a dict."""
    s: Any = plan.settings
    tol = s["tracking_tolerance"] if isinstance(s, dict) else s.tracking_tolerance
    return {"plan": {"tracking_tolerance": float(tol)}}


def write_folder(plan: JointPlan, tr: Trajectory, out: Path) -> Path:
    """The whole plan folder as ``paintplan plan`` writes it (its extra files included)."""
    from planner.io.export import write_plan_folder
    from planner.view.plots import plot_joints
    from planner.view.preview import write_preview
    from planner.view.replay import replay_writer

    cell, drawing = plan.cell, plan.drawing
    return write_plan_folder(
        out, tr, drawing, cell,
        report=ValidationReport(n_samples=len(tr.t), duration=tr.duration),
        skipped=plan.skipped,
        metrics={"travel_length": plan.travel_length},
        settings=_settings(plan),
        extra_files=[
            ("preview.png", lambda p: write_preview(p, tr, drawing, cell, BrushModel())),
            ("joints.png", lambda p: plot_joints(tr, p)),
            ("replay.html", replay_writer(tr, drawing, cell, title=out.name)),
        ],
    )  # fmt: skip


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


FOLDER = "write_plan_folder"


def _run_once(plan: JointPlan, tr: Trajectory, name: str) -> dict[str, float]:
    """One run of step ``name`` (or the whole folder) into a fresh temporary folder: wall
    and CPU time [s], bytes written."""
    write = (
        (lambda d: write_folder(plan, tr, d / "plan"))
        if name == FOLDER
        else steps(plan, tr)[name][1]
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        write(Path(tmp))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return {"s": wall, "cpu_s": cpu, "bytes": _size(Path(tmp))}


def _timed(name: str, args: argparse.Namespace, plan: JointPlan, tr: Trajectory) -> dict[str, Any]:
    """Medians over ``--repeats`` runs of step ``name``; each run in a fresh Python process
    (unless ``--warm``), as ``paintplan plan`` writes a folder once: its first touch of new
    memory is part of the cost (page faults of a 100 MB array take ~0.7 s on a loaded VM)."""
    runs = []
    for _ in range(args.repeats):
        if args.warm:
            runs.append(_run_once(plan, tr, name))
            continue
        cmd = [sys.executable, "-m", "benchmarks.micro.export", "--one", name,
               "--cache", str(args.cache), "--plans", str(args.plans)]  # fmt: skip
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    return {
        "s": round(statistics.median(r["s"] for r in runs), 3),
        "cpu_s": round(statistics.median(r["cpu_s"] for r in runs), 3),
        "MB": round(runs[-1]["bytes"] / 1e6, 3),
        "runs_s": [round(r["s"], 3) for r in runs],
    }


def _line(name: str, r: dict[str, Any]) -> str:
    times = f"{r['s']:7.2f} s  cpu {r['cpu_s']:6.2f} s"
    return f"  {name:22s} {times}  {r['MB']:8.2f} MB  runs {r['runs_s']}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.micro.export", description=__doc__)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/export_cache"))
    ap.add_argument("--plans", type=Path, default=Path("/tmp/shared_cache"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--step", action="append", help="only these steps (repeatable)")
    ap.add_argument("--no-folder", action="store_true", help="skip the whole-folder run")
    ap.add_argument("--warm", action="store_true", help="every run in this process")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # a child process: one run of one step
    args = ap.parse_args(argv)

    import planner

    plan, tr = timed_plan(args.cache, args.plans)
    if args.one:
        print(json.dumps(_run_once(plan, tr, args.one)))
        return 0
    n, minutes = len(tr.t), tr.duration / 60.0
    print(f"planner from {Path(planner.__file__).parent}")
    print(f"{CASE}: {n} samples, {tr.duration:.1f} s cycle, {len(plan.drawing.strokes)} strokes")
    print(
        f"medians of {args.repeats} runs, "
        + ("in this process" if args.warm else "each in a fresh process")
    )
    result: dict[str, Any] = {"samples": n, "cycle_s": round(tr.duration, 3), "steps": {}}
    for name in steps(plan, tr):
        if args.step and name not in args.step:
            continue
        result["steps"][name] = r = _timed(name, args, plan, tr)
        print(_line(name, r), flush=True)
    if not args.no_folder:
        r = _timed(FOLDER, args, plan, tr)
        r["s_per_100k_samples"] = round(r["s"] / n * 1e5, 3)
        r["cpu_s_per_100k_samples"] = round(r["cpu_s"] / n * 1e5, 3)
        r["MB_per_min_cycle"] = round(r["MB"] / minutes, 3)
        result["folder"] = r
        print(_line(FOLDER, r))
        print(f"  {r['s_per_100k_samples']:.2f} s ({r['cpu_s_per_100k_samples']:.2f} s CPU) per "
              f"100k samples, {r['MB_per_min_cycle']:.2f} MB per minute of cycle")  # fmt: skip
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
