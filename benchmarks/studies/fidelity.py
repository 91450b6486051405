r"""``python -m benchmarks.studies.fidelity``: how much the painting looks like the picture.

For every tone case the painting rendered from the strokes (:func:`strokes.render`, the
brush's round footprint at each stroke's width) and, for the cases small enough to plan in
seconds, the painting rendered from the timed trajectory the planner exports
(:func:`planner.view.preview.painted_image`, what ``preview.png`` shows: the brush tip's
path by FK, its press depth giving the width) are compared with the input placed on the
canvas the same way, at 0.5 mm pixels:

- **SSIM**: grey (ITU-R 601) SSIM after a Gaussian blur of :math:`\sigma` = 2 mm on both,
  so hatching and brush texture read as tone;
- **dE**: mean CIEDE2000 between the two blurred colour images, over the picture's area.

Beside it: the picture posterised to the cell's pots plus the paper in CIELAB (the
reference a painter with these pots could reach) and the peers where installed:
``hatched`` (pip, in the ``bench`` extra) for hatch mode at the same 2 mm line, the same
picture posterised to the pots with each colour then hatched by ``hatched`` (paint cases),
and potrace
(Debian package ``potrace``) for outline smoothness (direction changes over 8 deg per
100 mm, :func:`strokes.geometry.direction_changes`). Writes ``benchmarks/results/
fidelity.md``, ``fidelity.json`` and the contact sheet ``fidelity.png`` (input | strokes |
painted from the strokes | painted from the trajectory, where planned; for hatch cases a
second row at ``hatched``'s line length: input | strokes | painted | ``hatched``'s).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont
from skimage import data as skdata
from skimage import transform

import strokes
from benchmarks.studies.fidelity_report import markdown
from benchmarks.studies.likeness import (
    CANVAS,
    MARGIN,
    PX_PER_M,
    SUPERSAMPLE,
    area,
    edge_f1,
    rendered,
    tone_scores,
)
from benchmarks.studies.painting import (
    BUDGET_CASES,
    PAINT_CASES,
    budget_curve,
    paint_line,
    plot_budget,
    run_paint_case,
)
from strokes.canvas import to_linear, to_srgb
from strokes.geometry import direction_changes, fit_placement
from strokes.palette import DEFAULT_POTS, hex_to_rgb, posterize, posterized_rgb, to_lab
from strokes.picture import read_picture
from strokes.render import place_picture, render
from strokes.types import Drawing, Stroke

__all__ = ["tone_scores", "main", "CASES"]

RESULTS = Path(__file__).resolve().parents[1] / "results"
FArray = NDArray[np.float64]


@dataclass(frozen=True)
class Case:
    """A picture, the mode it is painted in, and the options."""

    name: str
    picture: Callable[[Path], Path]
    mode: str
    options: dict[str, Any]
    #: also plan it (IK, retiming, validation) and score the painting of the trajectory
    planned: bool = False


def _save(array: NDArray[Any], path: Path, side: int = 400) -> Path:
    img = np.asarray(array)
    scale = side / max(img.shape[:2])
    out = transform.rescale(
        img.astype(np.float64) / (255.0 if img.dtype != bool else 1.0),
        scale,
        channel_axis=2 if img.ndim == 3 else None,
        anti_aliasing=True,
    )
    Image.fromarray((np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)).save(path)
    return path


def _sample(name: str, grey: bool = False) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        image = getattr(skdata, name)()
        if name == "horse":  # True is the background: a black horse on white
            image = np.where(image, 255, 0).astype(np.uint8)
        if grey and image.ndim == 3:  # ITU-R 601 luma, as strokes reads pictures
            image = (image[..., :3] @ np.array([0.299, 0.587, 0.114]) + 0.5).astype(np.uint8)
        return _save(image, folder / f"{name}{'_grey' if grey else ''}.png")

    return make


def _ramp(folder: Path) -> Path:
    ramp = np.tile(np.linspace(0, 255, 400), (200, 1)).astype(np.uint8)
    path = folder / "ramp.png"
    Image.fromarray(ramp).save(path)
    return path


#: the grey and line cases (the paint cases are :data:`benchmarks.studies.painting.PAINT_CASES`)
CASES = (
    Case("camera hatch", _sample("camera"), "hatch", {}, planned=True),
    Case("horse hatch", _sample("horse"), "hatch", {}, planned=True),
    Case("ramp hatch", _ramp, "hatch", {}, planned=True),
    # contours + tone (sketch) against its parts, outline and hatch
    Case("camera outline", _sample("camera"), "outline", {}, planned=True),
    Case("camera sketch", _sample("camera"), "sketch", {}, planned=True),
    Case("horse outline", _sample("horse"), "outline", {}, planned=True),
    Case("horse sketch", _sample("horse"), "sketch", {}, planned=True),
    Case("astronaut grey outline", _sample("astronaut", grey=True), "outline", {}, planned=True),
    Case("astronaut grey hatch", _sample("astronaut", grey=True), "hatch", {}, planned=True),
    Case("astronaut grey sketch", _sample("astronaut", grey=True), "sketch", {}, planned=True),
)


#: a contact sheet row: its caption and its panels ((H, W, 3) images in [0, 1], up to 4)
Row = tuple[str, list[FArray]]


#: the box each contact sheet panel is fitted into [px]
PANEL = (390, 290)


def _image(panel: FArray) -> Image.Image:
    """A panel fitted into :data:`PANEL`, averaged down in linear light (the canvas model:
    a pixel shows the mix of the marks in it, as the eye would see them)."""
    h, w = panel.shape[:2]
    scale = min(PANEL[0] / w, PANEL[1] / h)
    shape = (max(1, round(h * scale)), max(1, round(w * scale)), 3)
    light = transform.resize(to_linear(panel), shape, anti_aliasing=scale < 1)
    return Image.fromarray((to_srgb(light) * 255 + 0.5).astype(np.uint8))


def _strokes_rows(
    name: str, placed: FArray, drawing: Drawing, last: FArray | None, planned: bool
) -> Row:
    """input | strokes (thin lines) | painted from the strokes | ``last`` (the planned
    trajectory's painting, or ``hatched``'s at equal length)."""
    thin = Drawing(
        drawing.width,
        drawing.height,
        tuple(Stroke(s.points, 0.3e-3, s.color, s.layer) for s in drawing.strokes),
    )
    panels = [placed, np.asarray(render(thin, PX_PER_M), float) / 255, rendered(drawing)]
    if last is not None:
        panels.append(last)
    label = name + ("   (not planned)" if last is None and planned else "")
    return label, panels


def _contact(rows: list[Row], path: Path) -> None:
    """One row per case, its caption above it: grey and line cases input | strokes | painted
    from the strokes | painted from the planned trajectory (or ``hatched``'s painting at
    equal length); paint cases, the picture's area only, input | posterised | today's
    paint mode | new paint mode."""
    font = ImageFont.load_default(size=13)
    gap, top = 10, 40
    tiles = []
    for label, panels in rows:
        row = Image.new("RGB", (4 * (PANEL[0] + gap), PANEL[1] + top), "white")
        for i, panel in enumerate(panels):
            image = _image(panel)
            row.paste(image, (i * (PANEL[0] + gap), top + (PANEL[1] - image.height) // 2))
        words, lines = label.split(" "), [""]
        for word in words:  # two lines at most
            if font.getlength(lines[-1] + " " + word) > row.width - 8 and len(lines) < 2:
                lines.append("")
            lines[-1] = (lines[-1] + " " + word).strip()
        ImageDraw.Draw(row).multiline_text((4, 3), "\n".join(lines), fill="black", font=font)
        tiles.append(row)
    sheet = Image.new("RGB", (tiles[0].width, sum(t.height for t in tiles)), "white")
    y = 0
    for t in tiles:
        sheet.paste(t, (0, y))
        y += t.height
    # 256 colours, dithered: pots, paper, their optical mixes and photos, in a small file
    sheet.quantize(256).save(path, optimize=True)


def planned_painting(
    source: Path, mode: str, options: dict[str, Any]
) -> tuple[FArray, dict[str, Any]]:
    """Plan ``source`` as ``paintplan plan`` does on the default cell (strokes, ordering,
    IK tracking, TOPP-RA retiming, validation; no files written) and render the painting
    of the timed trajectory. Returns the (H, W, 3) image in [0, 1] and the plan's figures."""
    from planner.check import validate_plan
    from planner.job import PlanJob, StrokeOptions
    from planner.path.plan import plan_drawing
    from planner.pipeline import load_drawing
    from planner.retime import retime
    from planner.view.preview import painted_image
    from robot.cell import default_cell
    from robot.model import RobotModel

    cell = default_cell()
    job = PlanJob(source, source.parent / "unused", cell, StrokeOptions(mode=mode, **options))
    t0 = time.perf_counter()
    drawing = load_drawing(source, cell, job.strokes, job.plan.brush)
    plan = plan_drawing(drawing, cell, job.plan)
    trajectory = retime(plan, RobotModel.for_cell(cell), job.retime)
    report = validate_plan(trajectory, plan, job.checks)
    seconds = time.perf_counter() - t0
    image = painted_image(trajectory, drawing, cell, job.plan.brush, PX_PER_M, SUPERSAMPLE)
    figures = {
        "plan_seconds": seconds,
        "complete": plan.complete,
        "valid": report.ok,
        "duration_s": trajectory.duration,
        "skipped_parts": len(plan.skipped),
    }
    return np.asarray(image, dtype=np.float64) / 255, figures


def run_case(case: Case, folder: Path) -> tuple[dict[str, Any], list[Row]]:
    """Score one case: paintplan (strokes, and the planned trajectory when the case says
    so), the posterised reference, and what peers are installed. Returns the figures and
    the case's contact sheet rows."""
    source = case.picture(folder)
    picture = read_picture(source)
    rows, cols = area(picture)
    placed = place_picture(picture, CANVAS, MARGIN, PX_PER_M)
    t0 = time.perf_counter()
    drawing = strokes.load(source, case.mode, canvas=CANVAS, margin=MARGIN, **case.options)
    seconds = time.perf_counter() - t0
    painted = rendered(drawing)
    ssim, de = tone_scores(painted[rows, cols], placed[rows, cols])
    edges = edge_f1(painted[rows, cols], placed[rows, cols])
    pots = DEFAULT_POTS if case.mode == "paint" else ("#000000",)
    poster = posterized_rgb(placed[rows, cols], pots)
    ref_ssim, ref_de = tone_scores(poster, placed[rows, cols])
    result: dict[str, Any] = {
        "case": case.name,
        "mode": case.mode,
        "ssim": ssim,
        "de": de,
        "edge_f1": edges,
        "reference_ssim": ref_ssim,
        "reference_de": ref_de,
        "strokes": len(drawing),
        "paint_length_m": drawing.paint_length(),
        "seconds": seconds,
    }
    image: FArray | None = None
    extra: list[Row] = []
    if case.planned:
        image, figures = planned_painting(source, case.mode, case.options)
        t_ssim, t_de = tone_scores(image[rows, cols], placed[rows, cols])
        result["trajectory_edge_f1"] = edge_f1(image[rows, cols], placed[rows, cols])
        # the motion stack's own error: trajectory painting vs strokes painting
        s_ssim, _ = tone_scores(image[rows, cols], painted[rows, cols])
        result.update(
            trajectory_ssim=t_ssim, trajectory_de=t_de, trajectory_vs_strokes_ssim=s_ssim, **figures
        )
    peer = _hatched(source, drawing) if case.mode == "hatch" else None
    if peer is not None:
        p_ssim, p_de = tone_scores(rendered(peer)[rows, cols], placed[rows, cols])
        result.update(hatched_ssim=p_ssim, hatched_de=p_de, hatched_length_m=peer.paint_length())
        # equal length the other way round: paintplan held to hatched's line length (its
        # one-family spacing, no cross-hatch overlap; see strokes.modes.hatch's budget)
        options = {**case.options, "spacing": 2e-3}
        options["options"] = {**options.get("options", {}), "length": peer.paint_length()}
        budget = strokes.load(source, case.mode, canvas=CANVAS, margin=MARGIN, **options)
        b_ssim, b_de = tone_scores(rendered(budget)[rows, cols], placed[rows, cols])
        result.update(
            at_hatched_length_ssim=b_ssim,
            at_hatched_length_de=b_de,
            at_hatched_length_m=budget.paint_length(),
        )
        label = (
            f"{case.name} @ hatched length {peer.paint_length():.2f} m:"
            f" paintplan (3rd, {b_ssim:.3f} / {b_de:.2f})"
            f" | hatched (4th, {p_ssim:.3f} / {p_de:.2f})"
        )
        extra.append(_strokes_rows(label, placed, budget, rendered(peer), False))
    return result, [_strokes_rows(case.name, placed, drawing, image, True), *extra]


def _patch_hatched() -> Any:
    """Import ``hatched`` and make 0.2.0 run on shapely 2.2 + numpy 2.4.

    It builds ``MultiLineString(np.empty((0, 2, 2)))`` (refused by shapely 2.2) and wraps
    intersections that may be a LineString or a GeometryCollection; the module's
    ``MultiLineString`` is replaced by a function that turns those into (empty)
    MultiLineStrings and passes everything else on. Returns the module, None if absent.
    """
    try:
        import hatched
        import hatched.hatched as impl
        from shapely.geometry import GeometryCollection, LineString
        from shapely.geometry import MultiLineString as Mls
    except ImportError:
        return None

    def multilinestring(lines: Any = None) -> Mls:
        if lines is None or (isinstance(lines, np.ndarray) and lines.size == 0):
            return Mls()
        if isinstance(lines, Mls):
            return lines
        if isinstance(lines, LineString):
            return Mls([lines]) if not lines.is_empty else Mls()
        if isinstance(lines, GeometryCollection):
            parts: list[Any] = []
            for g in lines.geoms:
                parts.extend(
                    g.geoms if isinstance(g, Mls) else [g] if isinstance(g, LineString) else []
                )
            # shapely 2.2 refuses empty parts ("Can't create MultiLineString with empty
            # component"); hatched then printed the error and lost that level's lines
            return Mls([g for g in parts if not g.is_empty])
        return Mls(lines)

    impl.MultiLineString = multilinestring
    return hatched


def _hatched(source: Path, drawing: Drawing) -> Drawing | None:
    """``hatched`` (vpype's author) on the same picture at the same 2 mm line, placed as
    paintplan places it: its densest pitch chosen from 1, 1.5, 2, 3 line widths so that
    its line length is nearest paintplan's. None when it is not installed."""
    module = _patch_hatched()
    if module is None:
        return None
    picture = read_picture(source)
    placement = fit_placement(picture.box, CANVAS, MARGIN)
    width = 2e-3
    best: Drawing | None = None
    for factor in (1.0, 1.5, 2.0, 3.0):
        pitch = factor * width / placement.scale
        mls = module.hatch(
            str(source), hatch_pitch=pitch, blur_radius=3, show_plot=False, save_svg=False
        )
        lines = [np.asarray(g.coords) for g in mls.geoms if len(g.coords) >= 2]
        # hatched pads its contour image by one pixel: its x, y are column + 1, row + 1
        out = tuple(Stroke(placement.to_canvas(np.asarray(pts) - 1.0), width) for pts in lines)
        candidate = Drawing(CANVAS[0], CANVAS[1], out)
        if best is None or abs(candidate.paint_length() - drawing.paint_length()) < abs(
            best.paint_length() - drawing.paint_length()
        ):
            best = candidate
    return best


def _posterised_hatched(
    placed: FArray, area: tuple[slice, slice], folder: Path, width: float = 2e-3
) -> Drawing | None:
    """The peer for paint mode: the placed picture posterised to the pots (+ paper) in
    CIELAB, then each pot's region hatched by ``hatched`` in that pot's colour at the same
    2 mm line and a pitch of one line width (its densest hatching of a solid region),
    lighter pots under darker ones. None when ``hatched`` is not installed."""
    module = _patch_hatched()
    if module is None:
        return None
    rows, cols = area
    labels = posterize(placed[rows, cols], DEFAULT_POTS)
    lightness = to_lab(hex_to_rgb(DEFAULT_POTS))[:, 0]
    order = np.argsort(-lightness)  # light under dark
    px = 1.0 / PX_PER_M
    out: list[Stroke] = []
    for layer, k in enumerate(order):
        region = labels == k + 1
        if region.sum() < 4:
            continue
        path = folder / f"pot{k}.png"
        Image.fromarray(np.where(region, 0, 255).astype(np.uint8)).save(path)
        mls = module.hatch(
            str(path), hatch_pitch=width * PX_PER_M, blur_radius=0, show_plot=False, save_svg=False
        )
        for g in mls.geoms:
            uv = np.asarray(g.coords) - 1.0  # hatched pads by one pixel
            if len(uv) < 2:
                continue
            x = (uv[:, 0] + cols.start + 0.5) * px
            y = CANVAS[1] - (uv[:, 1] + rows.start + 0.5) * px
            out.append(Stroke(np.column_stack([x, y]), width, DEFAULT_POTS[k], layer))
    return Drawing(CANVAS[0], CANVAS[1], tuple(out))


def _potrace(source: Path, folder: Path) -> dict[str, Any] | None:
    """potrace (Debian package) on the picture's ink: its curves' direction changes and
    edge F1, as for paintplan's outline; None when potrace is not installed."""
    exe = shutil.which("potrace")
    if exe is None:
        return None
    picture = read_picture(source)
    ink = np.asarray(picture.grey) < 0.5
    pbm = folder / (source.stem + ".pbm")
    Image.fromarray(~ink).convert("1").save(pbm)
    svg = folder / (source.stem + ".potrace.svg")
    subprocess.run([exe, "-s", "-o", str(svg), str(pbm)], check=True)
    document = strokes.read_svg(svg)
    assert document.size is not None
    placement = fit_placement(picture.box, CANVAS, MARGIN)
    k = picture.shape[1] / document.size[0]  # potrace's page is the bitmap, in pt
    out = tuple(
        Stroke(placement.to_canvas(p.points * k - 0.5), 0.3e-3)
        for p in document.paths
        if len(p.points) >= 2
    )
    drawing = Drawing(CANVAS[0], CANVAS[1], out)
    return {
        "direction_changes": direction_changes([s.points for s in out]),
        "edge_f1": strokes.similarity(drawing, picture, margin=MARGIN).score,
        "curve": [s.points for s in out],
    }


def _dense(lines: list[FArray], step: float = 0.05e-3) -> FArray:
    """Points every ``step`` [m] along the polylines."""
    out = []
    for p in lines:
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        t = np.arange(0.0, s[-1], step)
        out.append(np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])]))
    return np.vstack(out)


def outline_smoothness(name: str, folder: Path) -> dict[str, Any]:
    """paintplan's outline of a sample picture vs potrace's: direction changes over 8 deg
    per 100 mm, and edge F1 against the picture."""
    source = _sample(name)(folder)
    drawing = strokes.load(source, "outline", canvas=CANVAS, margin=MARGIN)
    thin = Drawing(CANVAS[0], CANVAS[1], tuple(Stroke(s.points, 0.3e-3) for s in drawing.strokes))
    result: dict[str, Any] = {
        "case": f"{name} outline",
        "direction_changes": direction_changes([s.points for s in drawing]),
        "edge_f1": strokes.similarity(thin, source, margin=MARGIN).score,
    }
    peer = _potrace(source, folder)
    if peer is not None:
        from scipy.spatial import cKDTree

        # how far paintplan's curve lies from potrace's (mean, 95th percentile) [mm]: equal
        # smoothness is worth little if the curve wanders off the shape
        gap, _ = cKDTree(_dense(peer.pop("curve"))).query(_dense([s.points for s in drawing]))
        result.update({f"potrace_{k}": v for k, v in peer.items()})
        result.update(
            distance_to_potrace_mm=float(np.mean(gap) * 1e3),
            distance_to_potrace_p95_mm=float(np.percentile(gap, 95) * 1e3),
        )
    return result


def timing(side: int = 1024, repeats: int = 3) -> dict[str, float]:
    """Median seconds from a ``side`` px photo (astronaut) to strokes, per mode."""
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = _save(skdata.astronaut(), Path(tmp) / "astronaut.png", side)
        for mode in ("outline", "hatch", "sketch", "paint"):
            runs = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                strokes.load(path, mode, canvas=CANVAS, margin=MARGIN)
                runs.append(time.perf_counter() - t0)
            out[mode] = float(np.median(runs))
    return out


def _line(r: dict[str, Any]) -> str:
    """One printed line per case."""
    out = f"{r['case']:22s} strokes SSIM {r['ssim']:.3f} dE {r['de']:5.2f} F1 {r['edge_f1']:.3f}"
    for key, label in (
        ("trajectory", "trajectory"),
        ("reference", "posterised"),
        ("hatched", "hatched"),
        ("at_hatched_length", "@ hatched length"),
    ):
        if f"{key}_ssim" in r:
            out += f"   {label} SSIM {r[f'{key}_ssim']:.3f} dE {r[f'{key}_de']:5.2f}"
            if f"{key}_edge_f1" in r:
                out += f" F1 {r[f'{key}_edge_f1']:.3f}"
    return out + f"   {r['strokes']} strokes {r['seconds']:.2f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.studies.fidelity")
    parser.add_argument("--out", default=str(RESULTS), help="results folder")
    parser.add_argument("--case", action="append", help="only these cases")
    parser.add_argument("--no-timing", action="store_true", help="skip the 1024 px timing")
    parser.add_argument(
        "--cycle",
        action="store_true",
        help="plan the paint cases (both modes) for their cycle times (slow: minutes a case)",
    )
    parser.add_argument(
        "--no-budget", action="store_true", help="skip the quality-per-budget curve"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    sheet: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            if args.case and case.name not in args.case:
                continue
            result, rows = run_case(case, Path(tmp))
            results.append(result)
            sheet += rows
            print(_line(result), flush=True)
        paint = []
        for paint_case in PAINT_CASES:
            if args.case and paint_case.name not in args.case:
                continue
            figures, row = run_paint_case(paint_case, Path(tmp), args.cycle, _posterised_hatched)
            paint.append(figures)
            sheet.append(row)
            print(paint_line(figures), flush=True)
        curve: list[dict[str, Any]] = []
        if not args.no_budget:
            chosen = tuple(c for c in PAINT_CASES if c.name in BUDGET_CASES)
            curve = budget_curve(chosen, Path(tmp))
            plot_budget(curve, out / "fidelity_budget.png")
        smooth = [outline_smoothness(name, Path(tmp)) for name in ("horse",)]
    for r in smooth:
        print(
            f"{r['case']:18s} direction changes {r['direction_changes']:.1f} /100 mm "
            f"(potrace {r.get('potrace_direction_changes', float('nan')):.1f}), edge F1 "
            f"{r['edge_f1']:.3f} (potrace {r.get('potrace_edge_f1', float('nan')):.3f})"
        )
    timed = {} if args.no_timing else timing()
    for mode, sec in timed.items():
        print(f"1024 px photo -> strokes, {mode}: {sec:.2f} s (median of 3)")
    report = {
        "tone": results,
        "paint": paint,
        "budget": curve,
        "outline": smooth,
        "seconds_1024px": timed,
    }
    (out / "fidelity.json").write_text(json.dumps(report, indent=1))
    (out / "fidelity.md").write_text(markdown(results, smooth, timed, paint, curve))
    _contact(sheet, out / "fidelity.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
