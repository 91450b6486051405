r"""``sketch``: contours plus tone in one drawing, the way a draughtsman works.

The picture's contours are drawn first (the smooth outline tracing of
:mod:`strokes.modes.outline`; on photos the Canny edges at a scale of one line width,
:math:`\sigma = w`, twice outline's, so that texture is left to the tone), then the dark
regions are hatched with the tone model of
:mod:`strokes.modes.hatch`, both in the darkest pot. The contour lines already darken the
paper near them, so the hatching is asked only for the darkness they leave: with
:math:`d` the picture's darkness and :math:`c` the contours' coverage, rendered with the
brush's footprint and averaged over the hatch spacing (Gaussian, :math:`\sigma = s_1`),

.. math::
    d' = \frac{\max(d - c, 0)}{1 - c},

so that contours and hatching together cover :math:`1 - (1 - c)(1 - d') = d` (the same
union rule as the two hatch families). On line art, the solid filled shapes are left to
the hatching (their contour half a line inside and fill lines); the contour of a shape that
is not solid is traced half a line width inside it, and a photo's edge line is moved half a
line width to the dark side, so the paint ends at the picture's edge.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import feature

from ..errors import NothingToDrawError
from ..footprint import MIN_RADIUS_PX, sweep_pixels
from ..picture import Picture
from ..trace import trace_skeleton
from ..types import Stroke
from . import hatch, outline
from ._raster import is_line_art
from .base import ModeParams, place, to_strokes

__all__ = ["run", "contours", "coverage"]

#: the contours' coverage raster is supersampled until a line is this many subpixels
#: wide (at most 4x): a 400 px picture on A4 (3 px lines) 3x, a 1024 px photo 2x
_LINE_SUBPIXELS = 8.0


def coverage(lines: list[Stroke], picture: Picture, params: ModeParams) -> NDArray[np.float64]:
    """Share of each picture pixel that ``lines`` paint (brush footprint: round caps and
    joins at each stroke's width, swept as :func:`strokes.render.render` does), (H, W) in
    [0, 1]."""
    placement = place(picture.box, params)
    h, w = picture.shape
    width = placement.length_to_source(params.brush)
    k = int(np.clip(np.ceil(_LINE_SUBPIXELS / max(width, 1e-9)), 1, 4))
    fine = np.zeros((h * k, w * k), dtype=bool)
    for stroke in lines:
        uv = (placement.to_source(stroke.points) + 0.5) * k  # pixel edges at integers
        radius = 0.5 * placement.length_to_source(stroke.width) * k
        fine[sweep_pixels(fine.shape, uv, max(radius, MIN_RADIUS_PX))] = True
    return fine.reshape(h, k, w, k).mean(axis=(1, 3))


def _inset(picture: Picture, width: float) -> Picture:
    """The picture with its filled ink shapes shrunk by half a line width ``width`` [px], so
    that a contour traced on the shrunk shape paints up to the shape's edge, not w/2 past
    it. Filled means what :mod:`strokes.modes.outline` outlines rather than follows: ink
    deeper than its thickness radius r; lines thinner than that are kept as they are."""
    ink = np.asarray(picture.grey) < 0.5
    r = max(2.0, 0.75 * width + 0.5, 0.005 * max(ink.shape) + 0.5)
    dist = ndimage.distance_transform_edt(ink)
    core = dist > r
    if not core.any():
        return picture
    thick = ink & (ndimage.distance_transform_edt(~core) <= r + 1.0)
    grey = np.where(thick & (dist <= 0.5 * width), 1.0, np.asarray(picture.grey))
    return dataclasses.replace(picture, grey=grey)


def contours(picture: Picture, params: ModeParams) -> list[Stroke]:
    r"""The outline of line art; the Canny edges at :math:`\sigma = w` of a photo."""
    placement = place(picture.box, params)
    if is_line_art(picture):
        # filled shapes are left to the hatching, which draws their contour and fills them
        # (:func:`strokes.modes.hatch.solid_shapes`, closer to the picture with less line);
        # the rest (lines, shapes that are not solid) is outlined here
        width = placement.length_to_source(params.brush)
        grey = np.asarray(picture.grey, dtype=np.float64)
        solid = hatch.solid_shapes(1.0 - grey, width)
        rest = dataclasses.replace(picture, grey=np.where(solid, 1.0, grey))
        try:
            return outline.run(_inset(rest, width), params)
        except NothingToDrawError:
            return []
    width = placement.length_to_source(params.brush)
    sigma = max(1.0, width)
    grey = np.asarray(picture.grey, dtype=np.float64)
    edges = feature.canny(grey, sigma=sigma)
    lines = [p for p in trace_skeleton(edges, spur_length=2.0) if len(p) >= 3]
    # a line centred on a step edge paints w/2 onto its light side; move it w/2 towards the
    # dark side (down the smoothed grey gradient) so the painted edge is the picture's
    smooth = ndimage.gaussian_filter(grey, sigma)
    gv, gu = np.gradient(smooth)
    shifted = []
    for uv in lines:
        at = [uv[:, 1], uv[:, 0]]
        g = np.column_stack(
            [ndimage.map_coordinates(gu, at, order=1), ndimage.map_coordinates(gv, at, order=1)]
        )
        norm = np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
        shifted.append(uv - 0.5 * width * g / norm)
    return to_strokes(shifted, placement, params.brush, params.ink, smoothing=2)


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Contour strokes, then hatch strokes for the darkness the contours leave."""
    lines = contours(picture, params)
    placement = place(picture.box, params)
    spacing = params.spacing if params.spacing is not None else 2.0 * params.brush
    c = ndimage.gaussian_filter(
        coverage(lines, picture, params), sigma=placement.length_to_source(spacing)
    )
    dark = 1.0 - np.asarray(picture.grey, dtype=np.float64)
    left = np.clip(dark - c, 0.0, None) / np.maximum(1.0 - c, 1e-9)
    if is_line_art(picture):
        # line art's tone is its filled shapes; what the contours leave of its lines is
        # their fringe, which only hatched stubs would paint (twice the strokes for the
        # same similarity)
        solid = hatch.solid_shapes(dark, placement.length_to_source(params.brush))
        left = np.where(solid, left, 0.0)
    try:
        tone = hatch.run(dataclasses.replace(picture, grey=1.0 - left), params)
    except NothingToDrawError:
        tone = []
    if not lines and not tone:
        raise NothingToDrawError("no edges and nothing dark enough to hatch", picture.path)
    return lines + tone
