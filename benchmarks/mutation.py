"""``python -m benchmarks.mutation``: plant known faults in a copy of the tree, one at a time,
run the tests that should notice, and count the faults they kill.

Each fault is a :class:`Mutant`: one file, an exact ``old`` snippet that must occur there
exactly once, its ``new`` replacement, and the tests to run. A snippet that no longer
matches (the code moved) is reported as ``not applied``, never counted as killed, so the list
has to follow the code. Outcomes:

* ``killed``: some selected test failed (pytest exit 1); the first failing test is named;
* ``survived``: every selected test passed (exit 0): the suite cannot see this fault;
* ``error``: pytest could not run the selection (exit 2-5: e.g. the patch broke imports);
* ``timeout``; ``not applied`` (see above); ``no tests`` (none of the listed paths exist).

Score = killed / (killed + survived + error + timeout): the share of the faults that could be
planted and were caught.

The copy is made in a temporary directory: the working tree's files (tracked and untracked,
not ignored; ``--ref REV`` takes a commit's tree instead, e.g. ``--ref main`` for the score
before a change), optionally with ``--overlay REV:PATH`` pieces of other branches on top
(``git archive``; the repository itself is only read). Tests run there with
``PYTHONPATH`` at the copy, so the copy's packages shadow an editable install; a sanity run
checks that and that the unmutated selection passes (tests failing on the unmutated copy
are deselected for every mutant, and listed).

Usage::

    python -m benchmarks.mutation                 # all mutants on the working tree
    python -m benchmarks.mutation --ref main      # on main's committed tree
    python -m benchmarks.mutation --only period_5ms --only order_without_2opt
    python -m benchmarks.mutation --check         # only: does every patch still apply?
    python -m benchmarks.mutation --json benchmarks/results/mutation.json

Exit status: 0 when every planted mutant was killed, 1 otherwise (or when a patch does not
apply with ``--check``).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Per-mutant pytest timeout [s].
TIMEOUT = 1200


@dataclass(frozen=True)
class Mutant:
    """One planted fault: replace ``old`` (exactly once in ``file``) by ``new``; run ``tests``
    (paths or node ids relative to the tree, fastest killers first: pytest stops at the
    first failure)."""

    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    why: str


MUTANTS: tuple[Mutant, ...] = (
    # --- the table --------------------------------------------------------------------
    Mutant(
        "validator_lower_joint_range",
        "planner/check/checks.py",
        '        out.runs("position", below, q[:, j], lo, JOINTS[j])\n',
        "",
        ("tests/planner/check",),
        "the validator's lower joint-range check removed",
    ),
    Mutant(
        "validator_velocity_acceleration",
        "planner/check/checks.py",
        "    for j in range(6):\n        out.runs(kind, ratio[:, j] > 1.0 + s.limit_tolerance,",
        '    for j in range(6 if kind == "torque" else 0):\n'
        "        out.runs(kind, ratio[:, j] > 1.0 + s.limit_tolerance,",
        ("tests/planner/check",),
        "the validator's velocity and acceleration checks removed (ratios still reported)",
    ),
    Mutant(
        "joint1_range_175",
        "robot/irb120.py",
        "[[-165, 165], [-110, 110],",
        "[[-175, 175], [-110, 110],",
        ("tests/robot/test_datasheet.py", "tests/robot", "tests/planner/check"),
        "joint 1 range +-175 deg instead of the datasheet's +-165 deg",
    ),
    Mutant(
        "tracker_midpoint_10x",
        "planner/ik/track.py",
        "if segment_distance(p_mid, p_prev, target) <= 0.5 * tol:",
        "if segment_distance(p_mid, p_prev, target) <= 5.0 * tol:",
        (
            "tests/planner/path/test_plan_binding.py",
            "tests/planner/ik",
            "tests/planner/path/test_plan.py",
        ),
        "the tracker's midpoint subdivision at 10x the tolerance",
    ),
    Mutant(
        "order_without_2opt",
        "strokes/order.py",
        "gain = candidate.two_opt(deadline) if reverse else 0.0",
        "gain = 0.0",
        ("tests/strokes/test_order_binding.py", "tests/strokes/test_order.py"),
        "stroke ordering without 2-opt",
    ),
    Mutant(
        "retime_without_torque",
        "planner/retime/settings.py",
        "        tau = np.asarray(robot.model.effortLimit, dtype=float) * self.torque_scale\n",
        "        tau = np.asarray(robot.model.effortLimit, dtype=float)"
        " * self.torque_scale * 1e9\n",
        ("tests/planner/retime/test_binding.py", "tests/planner/retime/test_timing.py"),
        "retiming without the torque constraint (the retimer's torque limits made 1e9 times wider)",
    ),
    Mutant(
        "period_5ms",
        "planner/retime/settings.py",
        "    dt: float = 0.004\n",
        "    dt: float = 0.005\n",
        (
            "tests/planner/test_controller_period.py",
            "tests/planner/retime/test_sample.py",
            "tests/planner/cli/test_cli_plan.py",
        ),
        "5 ms sample period instead of 4 ms",
    ),
    Mutant(
        "damper_rows_zero",
        "planner/ik/limits/collision.py",
        "            rows.append(row)\n",
        "            rows.append(0.0 * row)\n",
        (
            "tests/planner/path/test_plan_binding.py",
            "tests/planner/path/test_plan.py",
            "tests/planner/ik",
        ),
        "collision damper rows all zero",
    ),
    # --- a few more -----------------------------------------------------------------------------
    Mutant(
        "speed_axis4_360",
        "robot/irb120.py",
        "VELOCITY_LIMITS = np.array([250, 250, 250, 320, 320, 420]",
        "VELOCITY_LIMITS = np.array([250, 250, 250, 360, 320, 420]",
        ("tests/robot/test_datasheet.py", "tests/robot"),
        "axis 4 max speed 360 deg/s instead of the datasheet's 320",
    ),
    Mutant(
        "dh_d4_310",
        "robot/irb120.py",
        "DH_D = np.array([0.290, 0.0, 0.0, 0.302, 0.0, 0.072])",
        "DH_D = np.array([0.290, 0.0, 0.0, 0.310, 0.0, 0.072])",
        ("tests/robot/test_datasheet.py", "tests/robot"),
        "DH d4 310 mm instead of the thesis' 302 mm",
    ),
    Mutant(
        "capsule_link4_halved",
        "robot/irb120.py",
        '"link_4": Capsule(0.080,',
        '"link_4": Capsule(0.040,',
        ("tests/robot/test_datasheet.py", "tests/robot"),
        "forearm capsule radius 40 mm instead of 80 mm (no longer encloses the link)",
    ),
    Mutant(
        "torque_limit_axis2_widened",
        "robot/irb120.py",
        "TORQUE_LIMITS = np.array([50.0, 120.5,",
        "TORQUE_LIMITS = np.array([50.0, 180.0,",
        ("tests/robot/test_dynamics.py", "tests/robot"),
        "axis 2 torque limit widened from 120.5 to 180 N m (beyond its derivation)",
    ),
    Mutant(
        "payload_ignored",
        "robot/model.py",
        "    if payload_mass > 0.0:\n",
        "    if payload_mass > 1e9:\n",
        ("tests/robot", "tests/planner/retime/test_binding.py"),
        "the payload never added to the pinocchio model",
    ),
    Mutant(
        "retime_without_acceleration",
        "planner/retime/solvers/toppra.py",
        "JointAccelerationConstraint(np.column_stack([-a_lim, a_lim]), interp)",
        "JointAccelerationConstraint(np.column_stack([-a_lim, a_lim]) * 1e9, interp)",
        ("tests/planner/retime/test_timing.py", "tests/planner/retime/test_binding.py"),
        "retiming without the joint acceleration constraint",
    ),
    Mutant(
        "tracker_converge_100x",
        "planner/ik/track.py",
        "self.converge = 0.1 * settings.tracking_tolerance",
        "self.converge = 10.0 * settings.tracking_tolerance",
        (
            "tests/planner/path/test_plan_binding.py",
            "tests/planner/ik",
            "tests/planner/path/test_plan.py",
        ),
        "the tracker accepts a target 1 mm away (convergence 100x looser)",
    ),
)


@dataclass
class Outcome:
    name: str
    outcome: str
    seconds: float
    killer: str | None
    tests: list[str]
    why: str


# ---------------------------------------------------------------------------------------------
# The copy


def _git(*args: str, cwd: Path = ROOT) -> bytes:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True).stdout


def _extract(rev: str, dest: Path, paths: Sequence[str] = ()) -> None:
    """``git archive rev [paths]`` unpacked into ``dest`` (read-only on the repository)."""
    data = _git("archive", "--format=tar", rev, *paths)
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")


def make_copy(dest: Path, ref: str | None, overlays: Iterable[str] = ()) -> None:
    """Fill ``dest`` with the tree to mutate: the working tree's files, or ``ref``'s tree,
    then each overlay ``REV:PATH`` on top (its files under PATH replace the copy's)."""
    if ref is None:
        names = _git("ls-files", "-z", "--cached", "--others", "--exclude-standard").split(b"\0")
        for raw in names:
            if not raw:
                continue
            rel = raw.decode()
            src = ROOT / rel
            if src.is_file():
                (dest / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dest / rel)
    else:
        _extract(ref, dest)
    for spec in overlays:
        rev, _, path = spec.partition(":")
        if not path:
            raise SystemExit(f"--overlay wants REV:PATH, got {spec!r}")
        shutil.rmtree(dest / path, ignore_errors=True)
        _extract(rev, dest, [path])


# ---------------------------------------------------------------------------------------------
# Running


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTEST_ADDOPTS", None)
    return env


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.MULTILINE)


def run_pytest(
    tree: Path, tests: Sequence[str], extra: Sequence[str] = (), timeout: float = TIMEOUT
) -> tuple[int, str, list[str]]:
    """pytest on ``tests`` in ``tree``; returns (exit code, output tail, failing node ids)."""
    # one process (-n 0): a selection of a few tests, and its failing node ids read back
    cmd = [sys.executable, "-m", "pytest", "-n", "0", "-x", "-q", "-rfE", "-p", "no:cacheprovider"]
    cmd += ["-W", "ignore::DeprecationWarning", *extra, *tests]
    try:
        proc = subprocess.run(
            cmd, cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return -1, "timeout", []
    out = proc.stdout + proc.stderr
    return proc.returncode, out[-3000:], _FAILED.findall(out)


def existing(tree: Path, tests: Iterable[str]) -> list[str]:
    """The test paths (node ids reduced to their file) that exist in ``tree``."""
    return [t for t in tests if (tree / t.split("::")[0]).exists()]


def check_import_location(tree: Path) -> None:
    """Fail unless the copy's own packages are the ones imported there."""
    code = "import robot, planner, strokes; print(robot.__file__, planner.__file__)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env=_env(tree), capture_output=True, text=True
    )
    if out.returncode != 0 or str(tree) not in out.stdout:
        raise SystemExit(f"the copy's packages are not the ones imported: {out.stdout}{out.stderr}")


def apply(tree: Path, m: Mutant) -> str | None:
    """Plant ``m`` in ``tree``; returns the original text, or None if the patch does not
    apply (file missing, or ``old`` found 0 or several times)."""
    path = tree / m.file
    if not path.is_file():
        return None
    text = path.read_text()
    if text.count(m.old) != 1:
        return None
    path.write_text(text.replace(m.old, m.new))
    return text


def run_mutant(tree: Path, m: Mutant, deselect: Sequence[str]) -> Outcome:
    tests = existing(tree, m.tests)
    if not tests:
        return Outcome(m.name, "no tests", 0.0, None, [], m.why)
    original = apply(tree, m)
    if original is None:
        return Outcome(m.name, "not applied", 0.0, None, tests, m.why)
    t0 = time.perf_counter()
    try:
        extra = [f"--deselect={d}" for d in deselect]
        rc, _, failed = run_pytest(tree, tests, extra)
    finally:
        (tree / m.file).write_text(original)
    seconds = time.perf_counter() - t0
    outcome = {0: "survived", 1: "killed", -1: "timeout"}.get(rc, "error")
    return Outcome(m.name, outcome, seconds, failed[0] if failed else None, tests, m.why)


def score(results: Sequence[Outcome]) -> tuple[int, int]:
    """(killed, planted): planted counts every mutant that could be applied and run."""
    planted = [r for r in results if r.outcome in ("killed", "survived", "error", "timeout")]
    return sum(r.outcome == "killed" for r in planted), len(planted)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.mutation", description=__doc__)
    ap.add_argument("--ref", help="mutate this commit's tree instead of the working tree")
    ap.add_argument("--overlay", action="append", default=[], metavar="REV:PATH")
    ap.add_argument("--only", action="append", default=[], metavar="NAME")
    ap.add_argument("--check", action="store_true", help="only check that every patch applies")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = ap.parse_args(argv)
    mutants = [m for m in MUTANTS if not args.only or m.name in args.only]
    if args.only and len(mutants) != len(set(args.only)):
        known = ", ".join(m.name for m in MUTANTS)
        raise SystemExit(f"unknown mutant in --only; known: {known}")
    if args.list:
        for m in mutants:
            print(f"{m.name:32s} {m.file:34s} {m.why}")
        return 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="paintplan-mutation-") as tmp:
        tree = Path(tmp)
        make_copy(tree, args.ref, args.overlay)
        if args.check:
            bad = [m for m in mutants if apply(tree, m) is None]
            for m in bad:
                print(f"patch does not apply: {m.name} ({m.file})")
            print(f"{len(mutants) - len(bad)}/{len(mutants)} patches apply")
            return 1 if bad else 0
        check_import_location(tree)
        # The unmutated selection must pass: tests failing there cannot judge a mutant.
        selection = sorted({t for m in mutants for t in existing(tree, m.tests)})
        rc, tail, failed = run_pytest(tree, selection, ["--maxfail=1000"])
        deselect = failed
        if rc not in (0, 1):
            print(tail)
            raise SystemExit(f"the unmutated selection does not run (pytest exit {rc})")
        if failed:
            print(f"failing on the unmutated tree (deselected): {', '.join(failed)}")
        baseline = time.perf_counter() - started
        print(f"baseline: {len(selection)} test paths pass unmutated ({baseline:.0f} s)")
        results = []
        for m in mutants:
            r = run_mutant(tree, m, deselect)
            results.append(r)
            who = f" by {r.killer}" if r.killer else ""
            print(f"{r.outcome:12s} {r.name:32s} {r.seconds:6.1f} s{who}", flush=True)
    killed, planted = score(results)
    pct = 100.0 * killed / planted if planted else 0.0
    print(f"mutation score: {killed}/{planted} killed ({pct:.0f} %)", end="")
    rest = {o: sum(r.outcome == o for r in results) for o in ("not applied", "no tests")}
    print("".join(f", {n} {o}" for o, n in rest.items() if n))
    print(f"wall time {time.perf_counter() - started:.0f} s")
    if args.json:
        doc = {
            "tree": args.ref or "working tree",
            "overlays": args.overlay,
            "killed": killed,
            "planted": planted,
            "score": killed / planted if planted else None,
            "deselected_on_baseline": deselect,
            "wall_time": time.perf_counter() - started,
            "results": [asdict(r) for r in results],
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0 if planted and killed == planted else 1


if __name__ == "__main__":
    sys.exit(main())
