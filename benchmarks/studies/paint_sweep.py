"""``python -m benchmarks.studies.paint_sweep [--quick] [--case NAME ...] [--cache DIR]``: every
retimed piece of paint-mode plans against the time its limits imply.

Paint mode makes the most and the shortest pieces (thousands of strokes of a few
millimetres, each with its touch-down, lift-off and hop), so it is where a degenerate
timing turns up first. Per case (a picture at a paint width), the plan is retimed piece by
piece as :func:`planner.retime.retime` does and each profile is compared with
:func:`planner.retime.reference_time`; printed and written to
``results/paint_sweep.{md,json}``:

* ``pieces``: retimed pieces; ``stalls``: interior gridpoints where the path speed fell
  below 5 % of a neighbour's (the artefact :func:`planner.retime.refine.stalls` refines away:
  the arm braking to a stop inside a piece);
* ``worst``: the largest duration / reference ratio, with its piece's duration, and
  ``p99``; :data:`planner.retime.checks.REFERENCE_FACTOR` is where the retiming refuses a piece;
* ``defects``: pieces beyond that (must be 0), ``cycle``: the sum of the profiles [s].

The pictures are scikit-image's photos at their own size (as a user would give them) and
synthetic ones (a colour ramp, rings, seeded blobs); widths 2 mm (the default), 3 and 6
mm. Plans are cached (pickled) in ``--cache``. Exits 1 when a case has a defect or a stall.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from planner.path.plan import plan_drawing
from planner.pipeline import StrokeOptions, load_drawing
from planner.retime import (
    RetimeSettings,
    SegmentProfile,
    plan_pieces,
    reference_time,
    retime_pieces,
)
from planner.retime.checks import REFERENCE_FACTOR, REFERENCE_SLACK
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import default_cell
from robot.model import RobotModel

RESULTS = Path(__file__).resolve().parents[1] / "results"
#: An interior gridpoint slower than this fraction of a neighbour is a stall.
STALL = 0.05
WIDTHS = (0.002, 0.003, 0.006)


@dataclass(frozen=True)
class SweepCase:
    name: str
    picture: Callable[[Path], Path]
    width: float


def skimage_picture(name: str) -> Callable[[Path], Path]:
    """scikit-image's ``data.<name>()`` at its own size, as a PNG."""

    def write(folder: Path) -> Path:
        from skimage import data

        path = folder / f"{name}.png"
        Image.fromarray(getattr(data, name)()).save(path)
        return path

    return write


def synthetic_picture(name: str, side: int = 256) -> Callable[[Path], Path]:
    """A synthetic test picture: ``ramp`` (hue and lightness ramps), ``rings`` (concentric
    colour rings) or ``blobs`` (seeded random discs), ``side`` px square, as a PNG."""

    def write(folder: Path) -> Path:
        y, x = np.mgrid[0:side, 0:side] / (side - 1)
        if name == "ramp":
            rgb = np.stack([x, 1.0 - y, 0.5 * (x + y)], axis=-1)
        elif name == "rings":
            r = np.hypot(x - 0.5, y - 0.5)
            rgb = np.stack([np.cos(40 * r), np.sin(25 * r), np.cos(10 * r)], axis=-1) * 0.5 + 0.5
        elif name == "blobs":
            rng = np.random.default_rng(7)
            rgb = np.ones((side, side, 3))
            for cx, cy, rad, col in zip(
                rng.random(60), rng.random(60), 0.02 + 0.1 * rng.random(60), rng.random((60, 3)),
                strict=True,
            ):  # fmt: skip
                rgb[np.hypot(x - cx, y - cy) < rad] = col
        else:
            raise ValueError(f"unknown synthetic picture {name!r}")
        path = folder / f"{name}.png"
        Image.fromarray((255 * np.clip(rgb, 0, 1)).astype(np.uint8)).save(path)
        return path

    return write


PICTURES: dict[str, Callable[[Path], Path]] = {
    **{
        n: skimage_picture(n)
        for n in ("astronaut", "chelsea", "coffee", "rocket", "immunohistochemistry", "camera")
    },
    **{n: synthetic_picture(n) for n in ("ramp", "rings", "blobs")},
}
CASES = tuple(
    SweepCase(f"{name}_{round(w * 1e3)}mm", pic, w)
    for name, pic in PICTURES.items()
    for w in WIDTHS
)
QUICK = ("chelsea_2mm", "blobs_6mm", "ramp_3mm")


def joint_plan(case: SweepCase, cache: Path | None) -> JointPlan:
    """The case's joint plan on the default cell (pickled in ``cache`` when given)."""
    path = None if cache is None else cache / f"sweep_{case.name}.pkl"
    if path is not None and path.exists():
        with path.open("rb") as f:
            plan: JointPlan = pickle.load(f)
        return plan
    cell = default_cell()
    with tempfile.TemporaryDirectory() as tmp:
        picture = case.picture(Path(tmp))
        drawing = load_drawing(picture, cell, StrokeOptions(mode="paint", width=case.width))
    plan = plan_drawing(drawing, cell, PlanSettings())
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            pickle.dump(plan, f)
    return plan


def profiles(plan: JointPlan, robot: RobotModel, settings: RetimeSettings) -> list[SegmentProfile]:
    """The continuous timing's profiles of ``plan``, as :func:`planner.retime.retime` makes
    them (its solver choice), before sampling."""
    return retime_pieces(plan_pieces(plan, robot, settings), plan, robot, settings)


def stalls(sd: np.ndarray) -> int:
    """Interior gridpoints slower than :data:`STALL` times a neighbour."""
    if len(sd) < 3:
        return 0
    return int(np.count_nonzero(sd[1:-1] < STALL * np.maximum(sd[:-2], sd[2:])))


def sweep_plan(plan: JointPlan, settings: RetimeSettings | None = None) -> dict[str, Any]:
    """Every piece of ``plan`` retimed and compared with its reference time."""
    settings = settings or RetimeSettings()
    robot = RobotModel.for_cell(plan.cell)
    t0 = time.perf_counter()
    profs = [p for p in profiles(plan, robot, settings) if p.path is not None]
    retime_s = time.perf_counter() - t0
    dur = np.array([p.duration for p in profs])
    ref = np.array([reference_time(p.path, p.grid, robot, settings) for p in profs if p.path])
    ratio = dur / ref
    k = int(np.argmax(ratio))
    return {
        "strokes": len(plan.drawing.strokes),
        "pieces": len(profs),
        "stalls": sum(stalls(p.sd) for p in profs),
        "worst": float(ratio[k]),
        "worst_duration": float(dur[k]),
        "worst_reference": float(ref[k]),
        "p99": float(np.quantile(ratio, 0.99)),
        "defects": int(np.count_nonzero(~(dur <= REFERENCE_FACTOR * ref + REFERENCE_SLACK))),
        "cycle": float(dur.sum()),
        "retime_s": retime_s,
    }


def markdown(rows: dict[str, dict[str, Any]]) -> str:
    lines = [
        "# Paint sweep: retimed pieces against their reference time",
        "",
        "`python -m benchmarks.studies.paint_sweep` (the module docstring says what each "
        "column is). "
        f"A piece beyond {REFERENCE_FACTOR:g} x its reference + {REFERENCE_SLACK:g} s is a "
        "defect the retiming refuses.",
        "",
        "| case | strokes | pieces | stalls | worst ratio (duration / reference) | p99 | defects "
        "| cycle [s] | retime [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['strokes']:,} | {r['pieces']:,} | {r['stalls']} | {r['worst']:.2f} "
            f"({r['worst_duration']:.3g} / {r['worst_reference']:.3g} s) | {r['p99']:.2f} "
            f"| {r['defects']} | {r['cycle']:.1f} | {r['retime_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", action="append", choices=[c.name for c in CASES])
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    parser.add_argument("--cache", type=Path, default=None, help="folder of pickled plans")
    parser.add_argument("--out", type=Path, default=RESULTS, help="where the results go")
    args = parser.parse_args(argv)
    names = args.case or (QUICK if args.quick else [c.name for c in CASES])
    rows: dict[str, dict[str, Any]] = {}
    for case in (c for c in CASES if c.name in names):
        t0 = time.perf_counter()
        rows[case.name] = sweep_plan(joint_plan(case, args.cache))
        r = rows[case.name]
        print(
            f"{case.name:28s} {r['strokes']:5d} strokes {r['pieces']:6d} pieces "
            f"stalls {r['stalls']:3d} worst {r['worst']:.2f} p99 {r['p99']:.2f} "
            f"defects {r['defects']} ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    if not args.case and not args.quick:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "paint_sweep.json").write_text(json.dumps(rows, indent=1) + "\n")
        (args.out / "paint_sweep.md").write_text(markdown(rows))
    bad = [n for n, r in rows.items() if r["defects"] or r["stalls"]]
    for n in bad:
        print(f"paint_sweep: {n}: {rows[n]['defects']} defects, {rows[n]['stalls']} stalls")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
