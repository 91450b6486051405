"""Resume after a stop (issue 27):
``python -m benchmarks.studies.resume [--cache DIR] [--case NAME]``.

For each case (``demo``: the bundled picture; ``paint_2000``: the 384 px astronaut in paint
mode, 4 colours, 3 mm, about 2,000 strokes) the plan is made by the pipeline (cached in
``--cache``), checked by :func:`planner.check.check_folder` (the RAPID restart logic read
back: :mod:`planner.check.restart`), then stopped at several strokes, each in the middle of
its paint: for each stop ``paintplan resume``'s plan (:func:`planner.resume.resume`) is made,
checked the same way, and the painting is rendered from the trajectories
(:func:`planner.view.preview.painted_image`): the original's samples up to the stop, then the
resumed plan's (its strokes renumbered back), against the uninterrupted plan's painting.

Prints per case the check of the original folder (restart points, restart moves, time) and
per stop: the resumed plan's strokes, validation, SSIM of the joined painting against the
whole (the target: >= 0.999) and, for scale, of the painting stopped without resuming;
then one JSON line of every figure. Exits 1 when a resumed plan fails validation, the
restart logic has a violation or an SSIM is below 0.999.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.types import Trajectory

#: Stops, as fractions of the strokes (each in the middle of that stroke's paint).
STOPS = (0.15, 0.4, 0.65, 0.9)
SSIM_TARGET = 0.999


@dataclass(frozen=True)
class Case:
    name: str
    picture: str | None  # None: the bundled demo
    options: dict[str, Any]


CASES = (
    Case("demo", None, {}),
    Case("paint_2000", "astronaut_384", {"mode": "paint", "colors": 4, "width": 0.003}),
)


def _picture(name: str, folder: Path) -> Path:
    from benchmarks.suite.cases import _skimage

    base, side = name.rsplit("_", 1)
    path = folder / f"{name}.png"
    return path if path.exists() else _skimage(base, int(side))(folder)


def plan_case(case: Case, cache: Path) -> Path:
    """The case's plan folder in ``cache`` (planned by the pipeline when missing)."""
    from planner.job import PlanJob, StrokeOptions
    from planner.pipeline import run
    from robot.cell import default_cell

    out = cache / case.name
    if (out / "plan.json").exists():
        return out
    picture = None if case.picture is None else _picture(case.picture, cache)
    job = PlanJob(picture, out, default_cell(), strokes=StrokeOptions(**case.options))
    result = run(job)
    if result.out is None:
        raise SystemExit(f"{case.name}: the plan failed validation")
    return out


def _slice(tr: Trajectory, stop: int, offset: int = 0) -> Trajectory:
    s = np.where(tr.stroke[:stop] >= 0, tr.stroke[:stop] + offset, -1)
    return Trajectory(tr.t[:stop], tr.q[:stop], tr.qd[:stop], tr.qdd[:stop], tr.tau[:stop], s, ())


def _joined(a: Trajectory, b: Trajectory) -> Trajectory:
    """The samples of ``a`` then ``b`` (times made uniform: the renderer does not read them)."""

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(a, name), getattr(b, name)])

    t = np.arange(len(a.t) + len(b.t)) * 0.004
    return Trajectory(t, cat("q"), cat("qd"), cat("qdd"), cat("tau"), cat("stroke"), ())


def _check(folder: Path) -> dict[str, Any]:
    from planner.check import check_folder

    t0 = time.perf_counter()
    report = check_folder(folder).report
    restart = [str(v) for v in report.violations if v.kind == "program"]
    return {
        "ok": report.ok,
        "violations": len(report.violations),
        "program_violations": restart[:3],
        "check_s": time.perf_counter() - t0,
    }


def _restart_logic(folder: Path) -> dict[str, Any]:
    """What the check read of the restart logic: restart points, dips, restart moves."""
    import re

    from planner.check.rapid import read_program

    prog = read_program(folder)
    moves = {
        st.move.name
        for name, body in prog.procs.items()
        if name.startswith(("pp_r", "pp_w", "pp_dip"))
        for st in body
        if st.move is not None
    }
    updates = [
        st
        for name, body in prog.procs.items()
        if re.fullmatch(r"pp_s\d+(_\d+)?", name)
        for st in body
        if st.kind == "assign" and st.name == "nStroke"
    ]
    return {
        "strokes": prog.units,
        "restart_procs": sum(1 for p in prog.procs if re.fullmatch(r"pp_r\d+", p)),
        "counter_updates": len(updates),
        "restart_targets": len(moves),
        "modules": len(prog.modules),
    }


def run_case(case: Case, cache: Path) -> dict[str, Any]:
    from skimage.metrics import structural_similarity

    from planner.io.cell import cell_from_plan
    from planner.io.export import read_plan_folder
    from planner.io.plan import brush_model_from_plan, drawing_from_plan
    from planner.resume import resume
    from planner.view.preview import painted_image

    t0 = time.perf_counter()
    folder = plan_case(case, cache)
    plan_s = time.perf_counter() - t0
    doc, tr = read_plan_folder(folder)
    drawing, cell, brush = drawing_from_plan(doc), cell_from_plan(doc), brush_model_from_plan(doc)
    n = len(drawing.strokes)
    whole = np.asarray(painted_image(tr, drawing, cell, brush))
    out: dict[str, Any] = {
        "case": case.name,
        "strokes": n,
        "samples": len(tr.t),
        "duration_s": float(tr.t[-1]),
        "plan_s": plan_s,
        "original": _check(folder),
        "restart_logic": _restart_logic(folder),
        "stops": [],
    }
    print(f"{case.name}: {n} strokes, {tr.t[-1]:.0f} s; check {out['original']}", flush=True)
    print(f"  restart logic read back: {out['restart_logic']}", flush=True)
    for frac in STOPS:
        k = min(int(frac * n), n - 1)
        painted = np.flatnonzero(tr.stroke == k)
        while not len(painted) and k < n - 1:
            k += 1
            painted = np.flatnonzero(tr.stroke == k)
        stop = int(painted[len(painted) // 2])  # in the middle of stroke k
        t1 = time.perf_counter()
        result = resume(folder, k, cache / f"{case.name}_from_{k}", force=True)
        resume_s = time.perf_counter() - t1
        if result.out is None:
            out["stops"].append({"stroke": k, "ok": False})
            continue
        _, rest = read_plan_folder(result.out)
        joined = _joined(_slice(tr, stop), _slice(rest, len(rest.t), offset=k))
        image = np.asarray(painted_image(joined, drawing, cell, brush))
        before = np.asarray(painted_image(_slice(tr, stop), drawing, cell, brush))
        row = {
            "stroke": k,
            "stop_sample": stop,
            "strokes_left": len(result.drawing.strokes),
            "resume_s": resume_s,
            "resumed_duration_s": float(rest.t[-1]),
            **_check(Path(result.out)),
            "ssim": float(structural_similarity(whole, image, channel_axis=2, data_range=255)),
            "ssim_stopped": float(
                structural_similarity(whole, before, channel_axis=2, data_range=255)
            ),
        }
        out["stops"].append(row)
        print(
            f"  stop in stroke {k} (sample {stop}): resumed {row['strokes_left']} strokes, "
            f"{row['resumed_duration_s']:.0f} s, planned in {resume_s:.1f} s, validates "
            f"{row['ok']}, SSIM {row['ssim']:.5f} (stopped without resuming "
            f"{row['ssim_stopped']:.4f})",
            flush=True,
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache", type=Path, help="folder for the plans (default: a temporary one)")
    p.add_argument("--case", action="append", choices=[c.name for c in CASES])
    args = p.parse_args(argv)
    names = args.case or [c.name for c in CASES]
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or Path(tmp)
        cache.mkdir(parents=True, exist_ok=True)
        results = [run_case(c, cache) for c in CASES if c.name in names]
    print(json.dumps(results))
    bad = [
        (r["case"], s.get("stroke"))
        for r in results
        for s in [r["original"], *r["stops"]]
        if not s.get("ok") or s.get("ssim", 1.0) < SSIM_TARGET
    ]
    if bad:
        print(f"FAILED: {bad}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
