"""preview.png: the input, the strokes, and the painting the timed trajectory would make.

The painted panel is rendered from the trajectory itself: at every sample whose brush tip
is at or below the canvas surface, the tip position (FK, canvas frame) and press depth give
a footprint of width ``brush.width_at_depth(depth)``, swept from sample to sample (the
same exact sweep as :func:`strokes.render`), in the colour of the pot the brush was
dipped in, on subpixels averaged in linear light. That and the last panel, a painting in
several pots seen at the viewing scale, are the canvas model of :mod:`strokes.canvas`
(opaque paint, marks too fine to resolve mixing their light), the one the paint mode aims
with and the fidelity benchmark judges by.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageColor, ImageDraw

from planner.settings import BrushModel
from planner.types import Trajectory
from robot.cell import Cell
from strokes.io import atomic_write_bytes
from strokes.types import Drawing

PX_PER_M = 2000.0  # 0.5 mm per pixel
#: subpixels a side of the painted panel's pixels (a 1 mm mark is 2 pixels wide)
PREVIEW_SUPERSAMPLE = 2
#: Fewest samples for which the painted panel is swept by the compiled kernel
#: (``strokes.footprint.sweep_pixels(compiled=True)``: the same pixels; numba's start in a
#: process where it did not run yet pays only on long trajectories).
COMPILED_SWEEP_SAMPLES = 50_000


def painted_image(
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    brush: BrushModel,
    px_per_m: float = PX_PER_M,
    supersample: int = 1,
) -> Image.Image:
    """Rasterise what the brush paints along ``trajectory`` (canvas frame, y up).

    Each run of samples pressed on one stroke is a polyline of tip positions whose
    footprint radius at each sample is ``brush.width_at_depth(depth) / 2``, the depth below
    the cell's surface (``h(x, y) - z``, the canvas z on a flat canvas), swept by
    :func:`strokes.footprint.sweep_pixels` (the renderer of :func:`strokes.render`, so a
    stroke and the trajectory that paints it render alike). ``supersample`` as there.
    """
    from strokes.footprint import downsample, paint_sweep

    k = px_per_m * supersample
    w = max(int(np.ceil(drawing.width * px_per_m)), 1) * supersample
    h = max(int(np.ceil(drawing.height * px_per_m)), 1) * supersample
    canvas = np.full((h, w, 3), 255, dtype=np.uint8)
    tips = canvas_tips(trajectory, cell)
    compiled = len(trajectory.t) >= COMPILED_SWEEP_SAMPLES
    # The brush carries the paint of the pot it was dipped in (nearest colour), not the
    # picture's exact colour.
    from planner.path.plan import pot_for

    pots = [pot_for(cell, s.color) for s in drawing.strokes]
    colors = [
        p.color if p is not None else s.color for p, s in zip(pots, drawing.strokes, strict=True)
    ]
    label = np.asarray(trajectory.stroke)
    cuts = np.flatnonzero(np.diff(label) != 0) + 1
    for run in np.split(np.arange(len(label)), cuts):
        stroke = int(label[run[0]])
        if stroke < 0:
            continue
        tip = tips[run]
        # the depth below the painted surface (a calibrated board's, else the plane)
        depth = -tip[:, 2] if cell.surface.flat else cell.surface.height(tip[:, :2]) - tip[:, 2]
        radius = brush.widths_at_depths(depth) * (0.5 * k)
        uv = np.column_stack([tip[:, 0] * k, (drawing.height - tip[:, 1]) * k])
        rgb = ImageColor.getrgb(colors[stroke])
        paint_sweep(canvas, uv, radius, (rgb[0], rgb[1], rgb[2]), compiled)
    return Image.fromarray(downsample(canvas, supersample), "RGB")


def canvas_tips(trajectory: Trajectory, cell: Cell, chunk: int = 8192) -> np.ndarray:
    """The brush tip (TCP) in the canvas frame (N, 3) at every sample that paints
    (``stroke >= 0``; NaN elsewhere): DH forward kinematics of those samples at once, in
    chunks (:func:`robot.kinematics.fk_batch`, the chain pinocchio's model is built from).
    """
    from robot.kinematics import fk_batch

    q = np.asarray(trajectory.q, float)
    tips = np.full((len(q), 3), np.nan)
    idx = np.flatnonzero(np.asarray(trajectory.stroke) >= 0)
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    tcp = cell.brush.flange_T_tcp
    for c in range(0, len(idx), chunk):
        k = idx[c : c + chunk]
        T = fk_batch(q[k])[5]
        base = T[:, :3, :3] @ tcp[:3, 3] + T[:, :3, 3]
        tips[k] = base @ canvas_T_base[:3, :3].T + canvas_T_base[:3, 3]
    return tips


def side_by_side(panels: list[tuple[str, Image.Image]], height: int = 420) -> Image.Image:
    """Panels scaled to one height, labelled, on a white strip."""
    scaled = []
    for label, im in panels:
        s = height / im.height
        scaled.append((label, im.convert("RGB").resize((max(int(im.width * s), 1), height))))
    gap, top = 16, 28
    W = sum(im.width for _, im in scaled) + gap * (len(scaled) + 1)
    out = Image.new("RGB", (W, height + top + gap), "white")
    d = ImageDraw.Draw(out)
    x = gap
    for label, im in scaled:
        out.paste(im, (x, top))
        d.rectangle([x - 1, top - 1, x + im.width, top + im.height], outline="#999999")
        d.text((x, 8), label, fill="black")
        x += im.width + gap
    return out


def preview_image(
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    brush: BrushModel,
    picture: Path | None = None,
    margin: float = 0.0,
) -> Image.Image:
    """The preview: [the input picture placed on the canvas,] the strokes, the painting.

    ``picture``: the input file; shown only when it is a raster picture (not SVG or
    strokes.json), placed with ``margin`` [m] as :func:`strokes.place_picture` does.
    """
    import strokes

    panels = []
    if picture is not None and picture.suffix.lower() not in (".json", ".svg"):
        placed = strokes.place_picture(
            strokes.read_picture(picture), (drawing.width, drawing.height), margin, 1000.0
        )
        panels.append(("input", Image.fromarray((np.clip(placed, 0, 1) * 255).astype(np.uint8))))
    panels.append(("strokes", strokes.render(drawing, PX_PER_M)))
    painted = painted_image(
        trajectory, drawing, cell, brush, PX_PER_M, supersample=PREVIEW_SUPERSAMPLE
    )
    panels.append(("painted (from the trajectory)", painted))
    if len({s.color for s in drawing.strokes}) > 1:
        from strokes.canvas import VIEW_SIGMA, viewed

        seen = viewed(np.asarray(painted, dtype=np.float64) / 255.0, VIEW_SIGMA * PX_PER_M)
        image = Image.fromarray((seen * 255 + 0.5).astype(np.uint8))
        panels.append(("painted, seen from afar (pots mix in the eye)", image))
    return side_by_side(panels)


def write_preview(
    path: str | os.PathLike[str],
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    brush: BrushModel,
    picture: Path | None = None,
    margin: float = 0.0,
) -> Path:
    """Write :func:`preview_image` as ``preview.png`` (atomically)."""
    return write_png(preview_image(trajectory, drawing, cell, brush, picture, margin), path)


def write_png(image: Image.Image, path: str | os.PathLike[str]) -> Path:
    """Write a PNG atomically (temporary file in the same folder, then rename)."""
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return atomic_write_bytes(Path(path), buf.getvalue())
