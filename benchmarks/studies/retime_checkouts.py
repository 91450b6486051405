"""``python -m benchmarks.studies.retime_checkouts LABEL=DIR ... [--calls N] [--cache DIR]``:
the retiming time of one joint plan by several checkouts, side by side in one run.

One worker process per checkout (its ``.venv`` when it has one, else this interpreter with
the checkout first on ``PYTHONPATH``) loads the same pickled joint plan
(:func:`benchmarks.studies.motion.joint_plan` of ``--case``, the 1,906-stroke painting by
default) and calls that checkout's ``planner.retime.retime`` on it when told to; the calls
go round robin, one at a time, so the machine's load falls on every checkout alike. Each
worker's first call (numba's cache loading, warm-up) is dropped; the medians of the others
are printed, with each checkout's cycle time (the same plan: they should agree), and written
to ``--out`` (``benchmarks/results/retime_checkouts.md``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.studies.motion import CASES, joint_plan

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results" / "retime_checkouts.md"

#: The worker: retime() of the plan in argv[1] once per line read; prints wall, CPU and the
#: cycle time. Only names every checkout of the retimer has (before and after its split).
_WORKER = """
import pickle, sys, time
from planner.retime import RetimeSettings, retime
from robot.cell import default_cell
from robot.model import RobotModel
with open(sys.argv[1], "rb") as f:
    plan = pickle.load(f)
cell = default_cell()
robot = RobotModel(brush=cell.brush, payload_mass=cell.payload_mass)
print("ready", flush=True)
for _ in sys.stdin:
    t, c = time.perf_counter(), time.process_time()
    traj = retime(plan, robot, RetimeSettings())
    print(time.perf_counter() - t, time.process_time() - c, traj.t[-1], flush=True)
"""


def _start(tree: Path, plan_file: Path) -> subprocess.Popen[str]:
    venv = tree / ".venv" / "bin" / "python"
    python = str(venv) if venv.exists() else sys.executable
    proc = subprocess.Popen(
        [python, "-c", _WORKER, str(plan_file)], cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)}, stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdin is not None and proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise RuntimeError(f"{tree}: the worker did not start")
    return proc


def measure(trees: dict[str, Path], plan_file: Path, calls: int) -> dict[str, list[tuple]]:
    """Per label, ``(wall, cpu, cycle)`` of each call after the first, round robin."""
    workers = {label: _start(tree, plan_file) for label, tree in trees.items()}
    out: dict[str, list[tuple]] = {label: [] for label in trees}
    try:
        for i in range(calls + 1):
            for label, proc in workers.items():
                assert proc.stdin is not None and proc.stdout is not None
                proc.stdin.write("go\n")
                proc.stdin.flush()
                wall, cpu, cycle = map(float, proc.stdout.readline().split())
                print(f"round {i} {label:14} wall {wall:.3f} s  cpu {cpu:.3f} s", flush=True)
                if i:
                    out[label].append((wall, cpu, cycle))
    finally:
        for proc in workers.values():
            if proc.stdin is not None:
                proc.stdin.close()
            proc.wait()
    return out


def report(case: str, trees: dict[str, Path], runs: dict[str, list[tuple]]) -> str:
    """The Markdown table of the medians."""
    lines = [
        f"# retime() of `{case}` by checkout, side by side",
        "",
        f"`python -m benchmarks.studies.retime_checkouts` ({len(next(iter(runs.values())))} "
        "interleaved calls each after a dropped first one; medians).",
        "",
        "| checkout | commit | wall [s] | CPU [s] | cycle [s] |",
        "|---|---|---|---|---|",
    ]
    for label, tree in trees.items():
        commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True).stdout.strip()  # fmt: skip
        wall, cpu, cycle = (statistics.median(r[k] for r in runs[label]) for k in range(3))
        lines.append(f"| {label} | {commit or '?'} | {wall:.2f} | {cpu:.2f} | {cycle:.6f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.studies.retime_checkouts", description=__doc__
    )
    parser.add_argument("trees", nargs="+", metavar="LABEL=DIR", help="checkouts to time")
    parser.add_argument("--calls", type=int, default=8, help="timed calls per checkout")
    parser.add_argument("--case", default="paint_2000", choices=[c.name for c in CASES])
    parser.add_argument("--cache", type=Path, default=None, help="folder of pickled plans")
    parser.add_argument("--out", type=Path, default=RESULTS, help="the Markdown report")
    args = parser.parse_args(argv)
    trees = {}
    for item in args.trees:
        label, sep, tree = item.partition("=")
        if not sep or not Path(tree, "planner").is_dir():
            parser.error(f"{item}: expected LABEL=DIR with DIR a checkout of paintplan")
        trees[label] = Path(tree).resolve()
    case = next(c for c in CASES if c.name == args.case)
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or Path(tmp)
        joint_plan(case, cache)  # (pickled there for the workers)
        runs = measure(trees, cache / f"{case.name}.pkl", args.calls)
    text = report(case.name, trees, runs)
    print(text)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
