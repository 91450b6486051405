"""The paint mode against the picture itself, today's paint mode and the peers.

For every photo (scikit-image's astronaut, coffee cup, cat and rocket launch at night; a
portrait: the astronaut's face cropped to about 160 mm on the canvas, and matplotlib's
photograph of Grace Hopper), as the canvas model sees them (:mod:`benchmarks.studies.likeness`):

- the paint mode (:mod:`strokes.modes.paint`);
- the paint mode up to issue 24 (:mod:`benchmarks.studies.poster_paint`), which aimed at the
  picture posterised to the pots;
- the reference: the picture posterised to the pots plus the paper in CIELAB;
- the peer: that posterised picture with each pot's region hatched by ``hatched``.

With ``cycle``, both paintings are planned on the default cell (ordering, IK tracking,
TOPP-RA retiming, validation; what ``paintplan plan --mode paint`` does) for their cycle
time, and the painting of the timed trajectory is scored too. :func:`budget_curve` holds
both modes to a number of strokes (the new mode's ``strokes`` option; today's mode's
stroke cap) and scores each.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

import strokes
from benchmarks.studies import poster_paint
from benchmarks.studies.likeness import (
    CANVAS,
    MARGIN,
    PX_PER_M,
    area,
    edge_f1,
    rendered,
    tone_scores,
)
from strokes.geometry import GeometryOptions, postprocess
from strokes.modes.base import ModeParams
from strokes.palette import DEFAULT_POTS, posterized_rgb
from strokes.picture import read_picture
from strokes.render import place_picture
from strokes.types import Drawing

__all__ = ["PaintCase", "PAINT_CASES", "run_paint_case", "budget_curve", "plot_budget"]

FArray = NDArray[np.float64]
#: the longest side pictures are saved at (the working copy is 0.5 mm a pixel anyway)
SIDE = 400


@dataclass(frozen=True)
class PaintCase:
    """A photo to paint: its name and how to write it as a PNG into a folder."""

    name: str
    picture: Callable[[Path], Path]


def _save(image: NDArray[Any], path: Path) -> Path:
    pic = Image.fromarray(np.asarray(image, dtype=np.uint8)).convert("RGB")
    scale = SIDE / max(pic.size)
    size = (max(1, round(pic.width * scale)), max(1, round(pic.height * scale)))
    pic.resize(size, Image.Resampling.LANCZOS).save(path)
    return path


def _skimage(name: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        from skimage import data

        return _save(getattr(data, name)(), folder / f"{name}.png")

    return make


def _portrait(folder: Path) -> Path:
    """The astronaut's face: rows 10-230, columns 140-340 of the 512 px picture, so that
    on A4 (190 mm tall) the face from hair to chin is about 150 mm, eyes to mouth 55 mm."""
    from skimage import data

    return _save(data.astronaut()[10:230, 140:340], folder / "portrait.png")


def _hopper(folder: Path) -> Path:
    """Grace Hopper, the photograph in matplotlib's sample data (installed with it)."""
    import matplotlib

    sample = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    return _save(np.asarray(Image.open(sample).convert("RGB")), folder / "hopper.png")


PAINT_CASES = (
    PaintCase("astronaut", _skimage("astronaut")),
    PaintCase("coffee", _skimage("coffee")),
    PaintCase("cat", _skimage("chelsea")),
    PaintCase("rocket at night", _skimage("rocket")),
    PaintCase("portrait", _portrait),
    PaintCase("hopper", _hopper),
)


def new_painting(source: Path, budget: int | None = None) -> Drawing:
    """The paint mode on the default cell's pots and brush (``strokes`` budget if given)."""
    options = None if budget is None else {"strokes": budget}
    return strokes.load(source, "paint", canvas=CANVAS, margin=MARGIN, options=options)


def old_painting(source: Path, budget: int | None = None) -> Drawing:
    """Today's paint mode (before issue 24), its stroke cap at ``budget`` if given, through
    the same clean-up as :func:`strokes.load`."""
    picture = read_picture(source)
    params = ModeParams(canvas=CANVAS, margin=MARGIN)
    cap = poster_paint.PaintStyle.max_strokes
    if budget is not None:
        poster_paint.PaintStyle.max_strokes = budget
    try:
        raw = poster_paint.run(picture, params)
    finally:
        poster_paint.PaintStyle.max_strokes = cap
    cleaned = postprocess(raw, GeometryOptions())
    lo, hi = MARGIN, (CANVAS[0] - MARGIN, CANVAS[1] - MARGIN)
    cleaned = [s.with_points(np.clip(s.points, [lo, lo], hi)) for s in cleaned]
    return Drawing(CANVAS[0], CANVAS[1], tuple(cleaned))


def _scores(painted: FArray, placed: FArray) -> dict[str, float]:
    ssim, de = tone_scores(painted, placed)
    return {"ssim": ssim, "de": de, "edge_f1": edge_f1(painted, placed)}


def plan_figures(drawing: Drawing) -> tuple[dict[str, Any], FArray]:
    """Plan ``drawing`` as ``paintplan plan`` does on the default cell (ordering, IK
    tracking, TOPP-RA retiming, validation; no files): its cycle time and figures, and the
    painting of the timed trajectory at 0.5 mm pixels."""
    from benchmarks.studies.likeness import SUPERSAMPLE
    from planner.check import validate_plan
    from planner.job import PlanJob, StrokeOptions
    from planner.path.plan import plan_drawing
    from planner.retime import retime
    from planner.view.preview import painted_image
    from robot.cell import default_cell
    from robot.model import RobotModel

    cell = default_cell()
    job = PlanJob(Path("unused.png"), Path("unused"), cell, StrokeOptions(mode="paint"))
    t0 = time.perf_counter()
    ordered, _ = strokes.order(drawing)
    plan = plan_drawing(ordered, cell, job.plan)
    trajectory = retime(plan, RobotModel.for_cell(cell), job.retime)
    report = validate_plan(trajectory, plan, job.checks)
    seconds = time.perf_counter() - t0
    image = painted_image(trajectory, ordered, cell, job.plan.brush, PX_PER_M, SUPERSAMPLE)
    figures = {
        "cycle_s": trajectory.duration,
        "plan_seconds": seconds,
        "complete": plan.complete,
        "valid": report.ok,
    }
    return figures, np.asarray(image, dtype=np.float64) / 255


def run_paint_case(
    case: PaintCase, folder: Path, cycle: bool = False, hatched: Any = None
) -> tuple[dict[str, Any], tuple[str, list[FArray]]]:
    """Score one photo: the new and today's paint mode, the posterised reference and (when
    ``hatched`` is given: a function of the placed picture's area returning a drawing or
    None) the posterised-then-hatched peer. Returns the figures and the contact sheet row
    (label; input | posterised | today's | new)."""
    source = case.picture(folder)
    picture = read_picture(source)
    rows, cols = area(picture)
    placed = place_picture(picture, CANVAS, MARGIN, PX_PER_M)
    inside = placed[rows, cols]
    result: dict[str, Any] = {"case": case.name}
    paintings: dict[str, FArray] = {}
    for key, make in (("new", new_painting), ("today", old_painting)):
        t0 = time.perf_counter()
        drawing = make(source)
        seconds = time.perf_counter() - t0
        painted = rendered(drawing)
        paintings[key] = painted
        result[key] = {
            **_scores(painted[rows, cols], inside),
            "strokes": len(drawing),
            "paint_length_m": drawing.paint_length(),
            "seconds": seconds,
        }
        if cycle:
            figures, image = plan_figures(drawing)
            figures.update(
                {f"trajectory_{k}": v for k, v in _scores(image[rows, cols], inside).items()}
            )
            result[key].update(figures)
    poster = posterized_rgb(inside, DEFAULT_POTS)
    result["posterised"] = _scores(poster, inside)
    peer = None if hatched is None else hatched(placed, (rows, cols), folder)
    if peer is not None:
        result["posterised_hatched"] = {
            **_scores(rendered(peer)[rows, cols], inside),
            "paint_length_m": peer.paint_length(),
        }
    label = _label(result)
    panels = [inside, poster, paintings["today"][rows, cols], paintings["new"][rows, cols]]
    return result, (label, panels)


def _label(r: dict[str, Any]) -> str:
    """The contact sheet row's caption: each panel's SSIM / dE / edge F1."""

    def f(key: str) -> str:
        v = r[key]
        return f"{v['ssim']:.3f} / {v['de']:.1f} / F1 {v['edge_f1']:.2f}"

    today, new = r["today"], r["new"]
    times = ""
    if "cycle_s" in new:
        times = f"; cycle {today['cycle_s']:.0f} s -> {new['cycle_s']:.0f} s"
    return (
        f"{r['case']}: input | posterised {f('posterised')} | today's paint mode {f('today')}"
        f" ({today['strokes']} strokes) | new paint mode {f('new')} ({new['strokes']} strokes)"
        f"{times}"
    )


#: the budgets of the quality-per-budget curve [strokes]
BUDGETS = (250, 500, 1000, 2000)


def budget_curve(
    cases: tuple[PaintCase, ...], folder: Path, budgets: tuple[int, ...] = BUDGETS
) -> list[dict[str, Any]]:
    """Both modes held to each stroke budget, and at their defaults, on ``cases``: SSIM,
    dE, edge F1, strokes and paint length per point. A budget a mode cannot meet (the new
    mode's coarsest screens) is recorded with its error."""
    out: list[dict[str, Any]] = []
    for case in cases:
        source = case.picture(folder)
        picture = read_picture(source)
        rows, cols = area(picture)
        inside = place_picture(picture, CANVAS, MARGIN, PX_PER_M)[rows, cols]
        for mode, make in (("new", new_painting), ("today", old_painting)):
            for budget in (*budgets, None):
                point: dict[str, Any] = {"case": case.name, "mode": mode, "budget": budget}
                t0 = time.perf_counter()
                try:
                    drawing = make(source, budget)
                except strokes.StrokesError as error:
                    point["error"] = str(error)
                    out.append(point)
                    continue
                point.update(
                    _scores(rendered(drawing)[rows, cols], inside),
                    strokes=len(drawing),
                    paint_length_m=drawing.paint_length(),
                    seconds=time.perf_counter() - t0,
                )
                out.append(point)
                print(
                    f"budget {case.name:16s} {mode:5s} {str(budget):>5s}: {len(drawing):5d} "
                    f"strokes SSIM {point['ssim']:.3f} dE {point['de']:5.2f} F1 "
                    f"{point['edge_f1']:.3f}",
                    flush=True,
                )
    return out


def plot_budget(curve: list[dict[str, Any]], path: Path) -> None:
    """SSIM and dE against the number of strokes, one line per case and mode (new: solid,
    today's: dashed; the default painting marked with a ring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    cases = list(dict.fromkeys(p["case"] for p in curve))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, case in enumerate(cases):
        for mode, style in (("new", "-"), ("today", "--")):
            pts = [p for p in curve if p["case"] == case and p["mode"] == mode and "ssim" in p]
            pts.sort(key=lambda p: p["strokes"])
            if not pts:
                continue
            x = [p["strokes"] for p in pts]
            for ax, key in zip(axes, ("ssim", "de"), strict=True):
                ax.plot(x, [p[key] for p in pts], style, marker="o", ms=3, color=colours[n])
                for p in pts:
                    if p["budget"] is None:
                        ax.plot(p["strokes"], p[key], "o", ms=9, mfc="none", color=colours[n])
        axes[0].plot([], [], "-", color=colours[n], label=case)
    axes[0].plot([], [], "k-", label="new paint mode")
    axes[0].plot([], [], "k--", label="today's paint mode")
    axes[0].plot([], [], "ko", ms=9, mfc="none", label="default (no budget)")
    for ax, title in zip(axes, ("grey SSIM (higher is better)", "mean CIEDE2000"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel("strokes")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Quality per stroke budget (python -m benchmarks.studies.fidelity --budget)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: the photos the budget curve runs on
BUDGET_CASES = ("astronaut", "portrait", "cat")


def paint_line(r: dict[str, Any]) -> str:
    """One printed line per paint case."""
    out = f"{r['case']:16s}"
    for key in ("new", "today", "posterised", "posterised_hatched"):
        if key in r:
            v = r[key]
            out += f"  {key} {v['ssim']:.3f}/{v['de']:5.2f}/F1 {v['edge_f1']:.3f}"
            if "cycle_s" in v:
                out += f" cycle {v['cycle_s']:.0f} s"
    return out + f"  strokes {r['new']['strokes']} (today {r['today']['strokes']})"


def paint_markdown(paint: list[dict[str, Any]], curve: list[dict[str, Any]]) -> list[str]:
    """The Markdown sections of the paint cases and the budget curve."""
    if not paint:
        return []

    def s3(v: dict[str, Any]) -> str:
        return f"{v['ssim']:.3f} / {v['de']:.2f} / {v['edge_f1']:.3f}"

    lines = [
        "## Paint mode (issue 24)",
        "",
        "SSIM / dE / edge F1 of each painting from its strokes; *today*: the paint mode before "
        "issue 24 (`benchmarks/studies/poster_paint.py`); *posterised*: the reference, the picture "
        "posterised to the pots; *posterised+hatched*: that with each pot's region hatched "
        "by `hatched` (2 mm line and pitch). Ratios are new / posterised (goal SSIM >= 1.05, "
        "dE <= 0.80). *cycle*: the plan's duration on the default cell "
        "(`--cycle`: ordering, IK, TOPP-RA, validation, as `paintplan plan --mode paint`).",
        "",
        "| photo | new | today | posterised | posterised+hatched | SSIM ratio | dE ratio |"
        " strokes new / today | paint m new / today | cycle s new / today |"
        " trajectory new SSIM / dE | strokes s new / today |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in paint:
        new, today, ref = r["new"], r["today"], r["posterised"]
        peer = s3(r["posterised_hatched"]) if "posterised_hatched" in r else "-"
        cycle = f"{new['cycle_s']:.0f} / {today['cycle_s']:.0f}" if "cycle_s" in new else "-"
        traj = (
            f"{new['trajectory_ssim']:.3f} / {new['trajectory_de']:.2f}"
            if "trajectory_ssim" in new
            else "-"
        )
        lines.append(
            f"| {r['case']} | {s3(new)} | {s3(today)} | {s3(ref)} | {peer} | "
            f"{new['ssim'] / ref['ssim']:.2f} | {new['de'] / ref['de']:.2f} | "
            f"{new['strokes']} / {today['strokes']} | "
            f"{new['paint_length_m']:.1f} / {today['paint_length_m']:.1f} | {cycle} | {traj} | "
            f"{new['seconds']:.1f} / {today['seconds']:.1f} |"
        )
    if curve:
        lines += [
            "",
            "## Quality per stroke budget",
            "",
            "Both modes held to a number of strokes (`--budget`; the new mode's `strokes` "
            "option, today's mode's stroke cap), and at their defaults (budget -); plotted in "
            "fidelity_budget.png. SSIM / dE / edge F1 (strokes).",
            "",
            "| photo | mode | " + " | ".join(str(b) for b in BUDGETS) + " | default |",
            "|---|---|" + "---|" * (len(BUDGETS) + 1),
        ]
        for case in dict.fromkeys(p["case"] for p in curve):
            for mode in ("new", "today"):
                cells = []
                for budget in (*BUDGETS, None):
                    pts = [
                        p
                        for p in curve
                        if p["case"] == case and p["mode"] == mode and p["budget"] == budget
                    ]
                    p = pts[0] if pts else {}
                    cells.append(
                        f"{s3(p)} ({p['strokes']})" if "ssim" in p else p.get("error", "-")
                    )
                lines.append(f"| {case} | {mode} | " + " | ".join(cells) + " |")
    return [*lines, ""]
