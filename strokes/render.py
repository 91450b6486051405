r"""Rasterise drawings and score them against the input picture.

A drawing is rendered at ``px_per_m`` pixels per metre onto white, each stroke as its
polyline swept by a round brush footprint of its width
(:func:`strokes.footprint.sweep_pixels`: every pixel whose centre lies within half the width
of the path; round joints and caps), in painting order. Row 0 is the canvas top
(y = height). The same sweep renders the painting of the planned trajectory
(:func:`planner.view.preview.painted_image`), so the two agree.

Similarity, so that modes can be compared by number:

- ``edges`` (line modes): Canny edges E_r of the rendering and E_p of the picture placed
  on the canvas as the strokes were; with :math:`\delta` the tolerance,
  precision :math:`P = |\{e \in E_r : d(e, E_p) \le \delta\}| / |E_r|`, recall
  :math:`R` likewise from E_p to E_r, score :math:`F = 2PR / (P + R)`.
- ``tone`` (hatch, paint): mean SSIM of the two images over the picture's area, both
  blurred with a Gaussian of :math:`\sigma` = ``blur`` so that hatching reads as tone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage
from skimage import feature
from skimage.metrics import structural_similarity

from .errors import ModeError
from .footprint import downsample, paint_sweep
from .geometry import fit_placement
from .io import atomic_write_bytes
from .modes.base import DEFAULT_MARGIN
from .picture import Picture, picture_from_array, read_picture
from .types import Drawing

__all__ = [
    "render",
    "render_png",
    "save_png",
    "place_picture",
    "similarity",
    "Similarity",
    "DEFAULT_PX_PER_M",
]

#: default rendering resolution [px/m] (4 px per mm)
DEFAULT_PX_PER_M = 4000.0


def _hex_rgb(color: str) -> tuple[int, int, int]:
    return (int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16))


def render(
    drawing: Drawing,
    px_per_m: float = DEFAULT_PX_PER_M,
    background: str = "#ffffff",
    supersample: int = 1,
) -> Image.Image:
    """Paint the drawing into an RGB image of ceil(W k) x ceil(H k) px (k = ``px_per_m``).

    Each stroke is its polyline swept by a round footprint of the stroke's width
    (:func:`strokes.footprint.sweep_pixels`: a pixel is painted when its centre is within
    half the width of the path), in painting order. ``supersample`` = s renders at s k
    and averages s x s blocks: the grey edge pixels then carry the covered fraction of
    their area.
    """
    k = px_per_m * supersample
    w = max(1, int(math.ceil(drawing.width * px_per_m))) * supersample
    h = max(1, int(math.ceil(drawing.height * px_per_m))) * supersample
    canvas = np.empty((h, w, 3), dtype=np.uint8)
    canvas[:] = _hex_rgb(background)
    for stroke in drawing.strokes:
        pts = np.asarray(stroke.points)
        uv = np.column_stack([pts[:, 0] * k, (drawing.height - pts[:, 1]) * k])
        paint_sweep(canvas, uv, 0.5 * stroke.width * k, _hex_rgb(stroke.color))
    return Image.fromarray(downsample(canvas, supersample), "RGB")


def render_png(drawing: Drawing, px_per_m: float = DEFAULT_PX_PER_M) -> bytes:
    """The rendering as PNG file bytes."""
    import io as _io

    buffer = _io.BytesIO()
    render(drawing, px_per_m).save(buffer, format="PNG")
    return buffer.getvalue()


def save_png(drawing: Drawing, path: str | Path, px_per_m: float = DEFAULT_PX_PER_M) -> Path:
    """Render and write a PNG atomically."""
    return atomic_write_bytes(path, render_png(drawing, px_per_m))


def place_picture(
    picture: Picture,
    canvas: tuple[float, float],
    margin: float = DEFAULT_MARGIN,
    px_per_m: float = DEFAULT_PX_PER_M,
) -> NDArray[np.float64]:
    """The picture as the raster modes place it on the canvas (fitted within the margins,
    centred, white around), as an (H, W, 3) float image at ``px_per_m``."""
    placement = fit_placement(picture.box, canvas, margin)
    w = max(1, int(math.ceil(canvas[0] * px_per_m)))
    h = max(1, int(math.ceil(canvas[1] * px_per_m)))
    out = Image.new("RGB", (w, h), "white")
    pw, ph = picture.shape[1], picture.shape[0]
    size = (
        max(1, int(round(pw * placement.scale * px_per_m))),
        max(1, int(round(ph * placement.scale * px_per_m))),
    )
    src = Image.fromarray((np.asarray(picture.rgb) * 255 + 0.5).astype(np.uint8), "RGB")
    src = src.resize(size, Image.Resampling.LANCZOS)
    x0 = int(round(placement.origin[0] * px_per_m))
    y_top = canvas[1] - placement.origin[1] - ph * placement.scale
    out.paste(src, (x0, int(round(y_top * px_per_m))))
    return np.asarray(out, dtype=np.float64) / 255.0


@dataclass(frozen=True)
class Similarity:
    """A similarity score in [0, 1] (1 = same) and how it was made.

    Attributes:
        score: F-score for ``edges``, SSIM clipped to [0, 1] for ``tone``.
        metric: ``"edges"`` or ``"tone"``.
        precision: ``edges`` only: share of drawn edges near a picture edge.
        recall: ``edges`` only: share of picture edges near a drawn edge.
    """

    score: float
    metric: str
    precision: float | None = None
    recall: float | None = None


def _edges(grey: NDArray[np.float64], sigma: float) -> NDArray[np.bool_]:
    return np.asarray(feature.canny(grey, sigma=sigma), dtype=bool)


def similarity(
    drawing: Drawing,
    picture: Picture | str | Path | NDArray[np.generic],
    *,
    metric: str = "edges",
    margin: float = DEFAULT_MARGIN,
    px_per_m: float = 2000.0,
    tolerance: float = 2e-3,
    blur: float = 2e-3,
) -> Similarity:
    """Score how well ``drawing`` renders ``picture`` (placed with the same ``margin``).

    Args:
        metric: ``"edges"`` for line modes, ``"tone"`` for hatch and paint.
        px_per_m: comparison resolution [px/m].
        tolerance: edge distance counted as a match [m] (``edges``).
        blur: Gaussian sigma applied to both images [m] (``tone``).
    """
    if not isinstance(picture, Picture):
        picture = (
            read_picture(picture)
            if isinstance(picture, str | Path)
            else picture_from_array(picture)
        )
    ref = place_picture(picture, drawing.size, margin, px_per_m)
    out = np.asarray(render(drawing, px_per_m), dtype=np.float64) / 255.0
    weights = np.array([0.299, 0.587, 0.114])
    if metric == "edges":
        sigma = 1.0
        er, ep = _edges(out @ weights, sigma), _edges(ref @ weights, sigma)
        if not er.any() or not ep.any():
            return Similarity(0.0, metric, 0.0, 0.0)
        tol_px = tolerance * px_per_m
        dist_to_p = ndimage.distance_transform_edt(~ep)
        dist_to_r = ndimage.distance_transform_edt(~er)
        precision = float(np.mean(dist_to_p[er] <= tol_px))
        recall = float(np.mean(dist_to_r[ep] <= tol_px))
        f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
        return Similarity(f, metric, precision, recall)
    if metric == "tone":
        sigma = blur * px_per_m
        a = ndimage.gaussian_filter(out, sigma=(sigma, sigma, 0))
        b = ndimage.gaussian_filter(ref, sigma=(sigma, sigma, 0))
        # compare where the picture lies, not the blank margins around it
        placement = fit_placement(picture.box, drawing.size, margin)
        h, w = picture.shape
        x0 = int(round(placement.origin[0] * px_per_m))
        top = int(round((drawing.height - placement.origin[1] - h * placement.scale) * px_per_m))
        cols = max(7, int(round(w * placement.scale * px_per_m)))
        rows = max(7, int(round(h * placement.scale * px_per_m)))
        a = a[top : top + rows, x0 : x0 + cols]
        b = b[top : top + rows, x0 : x0 + cols]
        s = structural_similarity(a, b, channel_axis=2, data_range=1.0)
        return Similarity(float(np.clip(s, 0.0, 1.0)), metric)
    raise ModeError(f"similarity metric must be 'edges' or 'tone', got {metric!r}")
