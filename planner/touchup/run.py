"""``touchup(plan_dir, photo, out)``: register, compare, plan the touch-up, write its folder."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner.job import Progress, file_hash
from planner.touchup.compare import Comparison, Intended, compare, intended_painting
from planner.touchup.pieces import touchup_strokes
from planner.touchup.register import (
    PhotoError,
    canvas_homography,
    find_corners,
    flatten_light,
    warp,
)
from strokes.types import Drawing

__all__ = ["Registered", "TouchupResult", "register_photo", "read_photo", "touchup"]

log = logging.getLogger(__name__)

#: Resolution of the comparison [px/m] (0.5 mm, the preview's).
PX_PER_M = 2000.0
#: Resolution the four orientations of found corners are told apart at [px/m].
SEARCH_PX_PER_M = 500.0
#: Least share of the painting the photo must agree with to be a photo of it.
MIN_AGREEMENT = 0.5
#: Most pixels a photo may have (a 50-megapixel camera).
MAX_PIXELS = 60_000_000
#: Largest photo file read [bytes] (an uncompressed 60-megapixel TIFF is 180 MB).
MAX_PHOTO_BYTES = 512_000_000


@dataclass(frozen=True)
class Registered:
    """A photo on the canvas raster: ``rgb`` (float sRGB, light and white balance
    corrected), the corners used (photo px, canvas top-left, top-right, bottom-right,
    bottom-left), the homography photo -> raster, and the comparison."""

    rgb: np.ndarray
    corners: np.ndarray
    homography: np.ndarray
    comparison: Comparison


@dataclass
class TouchupResult:
    """What a touch-up came to: the registration, the touch-up drawing and, per stroke,
    the plan's stroke it repaints; ``plan``: the pipeline's result (None when there is
    nothing to touch up)."""

    registered: Registered
    drawing: Drawing
    source: list[int]
    plan: Any = None


def read_photo(path: Path) -> np.ndarray:
    """The photo as float sRGB (h, w, 3) in [0, 1] (EXIF orientation applied), read through
    :func:`safeio.open_regular` (a regular file of at most :data:`MAX_PHOTO_BYTES`).

    Raises:
        PhotoError: not a regular readable file, too large, not a picture, or more than
            :data:`MAX_PIXELS` pixels.
    """
    from PIL import Image, ImageOps, UnidentifiedImageError

    import safeio

    try:
        fp = safeio.open_regular(path, MAX_PHOTO_BYTES, "photo")
    except OSError as exc:
        raise PhotoError(f"{path}: {safeio.read_error(exc)}") from None
    with fp:
        try:
            with Image.open(fp) as im:
                if im.width * im.height > MAX_PIXELS:
                    raise PhotoError(
                        f"{path}: {im.width} x {im.height} px, more than {MAX_PIXELS:,}"
                    )
                rgb = ImageOps.exif_transpose(im).convert("RGB")
        except (UnidentifiedImageError, Image.DecompressionBombError, OSError, ValueError) as exc:
            raise PhotoError(f"{path}: not a picture ({exc})") from None
    return np.asarray(rgb, float) / 255.0


def _on_canvas(
    photo: np.ndarray, corners: np.ndarray, intended: Intended, size: tuple[float, float]
) -> Registered:
    H = canvas_homography(corners, size, intended.px_per_m)
    warped = warp(photo, H, intended.owner.shape)
    flat = flatten_light(warped, intended.owner < 0)
    return Registered(flat, corners, H, compare(flat, intended))


def register_photo(
    photo: np.ndarray, drawing: Drawing, corners: np.ndarray | None = None
) -> tuple[Registered, Intended]:
    """``photo`` registered to ``drawing``'s canvas: with the ``corners`` given (photo px,
    canvas top-left, top-right, bottom-right, bottom-left), or the sheet's found ones in
    whichever of the four orientations agrees best with the intended painting.

    Raises:
        PhotoError: no sheet found, or the photo agrees with less than
            :data:`MIN_AGREEMENT` of the painting (another painting).
    """
    size = (drawing.width, drawing.height)
    if corners is None:
        found = find_corners(photo)
        coarse = intended_painting(drawing, SEARCH_PX_PER_M)
        tries = [np.roll(found, -k, axis=0) for k in range(4)]
        score = [_on_canvas(photo, c, coarse, size).comparison.agreement for c in tries]
        corners = tries[int(np.argmax(score))]
        log.info("touch-up: orientation agreements %s", [f"{s:.2f}" for s in score])
    intended = intended_painting(drawing, PX_PER_M)
    reg = _on_canvas(photo, np.asarray(corners, float), intended, size)
    if reg.comparison.agreement < MIN_AGREEMENT:
        raise PhotoError(
            f"the photo does not show this plan's painting: only {reg.comparison.agreement:.0%}"
            f" of it matches (at least {MIN_AGREEMENT:.0%}; a photo of another painting?)"
        )
    return reg, intended


def parse_corners(text: str, shape: tuple[int, int]) -> np.ndarray:
    """``x1,y1,...,x4,y4`` (photo px) as (4, 2), each corner inside the photo.

    Raises:
        PhotoError: not eight finite numbers, or a corner outside the photo.
    """
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 8 or not all(math.isfinite(x) for x in v):
        raise PhotoError(
            f"--corners: expected x1,y1,x2,y2,x3,y3,x4,y4 (photo pixels), got {text!r}"
        )
    c = np.array(v).reshape(4, 2)
    h, w = shape
    if np.any(c < -0.5) or np.any(c[:, 0] > w - 0.5) or np.any(c[:, 1] > h - 0.5):
        raise PhotoError(f"--corners: a corner lies outside the {w} x {h} px photo")
    return c


def touchup(
    plan_dir: str | os.PathLike[str],
    photo: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    corners: str | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> TouchupResult:
    """Register ``photo`` to ``plan_dir``'s canvas, find what differs perceptibly from the
    intended painting, and plan the touch-up into the plan folder ``out`` (through
    :func:`planner.pipeline.run`; nothing is written when nothing needs touching up).

    Raises:
        PhotoError: the photo cannot be used (see :func:`register_photo`).
        PlanFormatError: ``plan_dir`` is not a readable plan folder.
    """
    from planner.errors import PlanFormatError
    from planner.io.plan import brush_model_from_plan, drawing_from_plan, read_plan_json
    from planner.pipeline import check_output, run
    from planner.resume import job_from_plan, original_index

    d, photo_path, out_dir = Path(plan_dir), Path(photo), Path(out)
    if not d.is_dir():
        raise PlanFormatError(f"{d}: not a plan folder (no such directory)")
    plan = read_plan_json(d / "plan.json")
    check_output(out_dir, force, probe=True)
    drawing = drawing_from_plan(plan)
    rgb = read_photo(photo_path)
    given = None if corners is None else parse_corners(corners, rgb.shape[:2])
    reg, intended = register_photo(rgb, drawing, given)
    narrowest = brush_model_from_plan(plan).tip_width  # the brush's narrowest mark
    pieces, source = touchup_strokes(drawing, intended, reg.comparison.defect, min_width=narrowest)
    result = TouchupResult(reg, pieces, source)
    if not pieces.strokes:
        return result
    job = job_from_plan(plan, d, out_dir, force)
    index = original_index(plan)
    c = reg.comparison
    origin = {
        "touchup_of": d.resolve().name,
        "plan_sha256": file_hash(d / "plan.json"),
        "photo": photo_path.name,
        "corners": reg.corners.tolist(),
        "agreement": c.agreement,
        "defect_area": float(c.defect.sum()) / PX_PER_M**2,
        "paint_on_paper_area": float(c.on_paper.sum()) / PX_PER_M**2,
        "original_index": [index[i] for i in source],
    }
    job = replace(job, input=photo_path, origin=origin)
    result.plan = run(job, progress, drawing=pieces)
    if result.plan.out is not None:
        write_touchup_preview(
            Path(result.plan.out) / "preview.png", result, job.cell, job.plan.brush
        )
    return result


def _heat(delta_e: np.ndarray, defect: np.ndarray, top: float = 40.0) -> np.ndarray:
    """ΔE as white (0) to red (``top`` and more), the defects' outline in black."""
    from scipy import ndimage

    x = np.clip(delta_e / top, 0.0, 1.0)[..., None]
    img = (1.0 - x) * np.ones(3) + x * np.array([0.85, 0.1, 0.1])
    edge = defect & ~ndimage.binary_erosion(defect)
    img[edge] = 0.0
    return (img * 255).astype(np.uint8)


def write_touchup_preview(path: Path, result: TouchupResult, cell: Any, brush: Any) -> Path:
    """preview.png of a touch-up folder: the registered photo | the difference (ΔE00,
    defects outlined) | the touch-up painted from its trajectory over the photo (faded)."""
    from PIL import Image

    from planner.view.preview import painted_image, side_by_side, write_png

    reg = result.registered
    photo = (np.clip(reg.rgb, 0, 1) * 255).astype(np.uint8)
    trajectory = result.plan.trajectory
    painted = np.asarray(painted_image(trajectory, result.drawing, cell, brush, PX_PER_M))
    over = (0.35 * photo + 0.65 * 255).astype(np.uint8)  # the photo faded, the strokes not
    paint = np.any(painted < 255, axis=2)
    over[paint] = painted[paint]
    panels: Sequence[tuple[str, Image.Image]] = [
        ("photo (registered, light corrected)", Image.fromarray(photo)),
        (
            "difference (CIEDE2000, defects outlined)",
            Image.fromarray(_heat(reg.comparison.delta_e, reg.comparison.defect)),
        ),
        (f"touch-up: {len(result.drawing.strokes)} strokes", Image.fromarray(over)),
    ]
    return write_png(side_by_side(list(panels)), path)
