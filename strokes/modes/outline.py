r"""``outline``: the edges of the picture as linked polylines.

Two methods, chosen automatically (``options={"method": ...}`` overrides):

- ``threshold`` (line art, i.e. few mid-tones): the ink mask is split by thickness.
  With the Euclidean distance transform :math:`d(p)` of the mask and
  :math:`r = \max(2, 0.75\,w + 0.5, 0.005\,n + 0.5)` px (w the brush width, n the
  longer side of the picture), the *thick* part is the core
  :math:`\{d > r\}` (components smaller than :math:`4r^2`, i.e. line junctions, dropped)
  grown back by r (a morphological opening); its region boundaries
  are traced as closed contours (marching squares on the grey blurred by
  :data:`EDGE_BLUR`, half-way from ink to paper). The remaining *thin* part is drawn
  by its centre line, so a thin line gives one stroke, not two around it.
- ``canny`` (photos): Canny edges of the grey picture at scale
  :math:`\sigma = \max(1, w/2)` px, traced as a graph into polylines.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy import ndimage
from skimage import feature, measure

from ..errors import ModeError, NothingToDrawError
from ..picture import Picture
from ..trace import trace_skeleton
from ..types import Stroke
from ._raster import ink_mask, is_line_art, remove_small
from .base import ModeParams, place, to_strokes
from .centerline import centerlines_px

__all__ = ["run"]

log = logging.getLogger(__name__)

#: blur [px] of the grey before filled shapes' edges are traced. scikit-image's horse
#: (benchmarks.studies.fidelity: direction changes > 8 deg per 100 mm; mean distance to potrace's
#: curve), fit tolerance 0.5 px: the mask 8.8 / 0.17 mm, blur 0.8 px 7.6 / 0.19, 1.0 px
#: 6.7 / 0.19, 1.2 px 7.4 / 0.20; 1.0 px at 0.45 px: 6.9 / 0.17; potrace 8.3
EDGE_BLUR = 1.0


def _threshold_outline(picture: Picture, params: ModeParams, brush_px: float) -> list[np.ndarray]:
    mask = ink_mask(picture, params.threshold, min_area=max(4.0, 0.25 * brush_px**2))
    if not mask.any():
        return []
    # EDT at the middle of a line t px thick is about (t + 1) / 2
    r = max(2.0, 0.75 * brush_px + 0.5, 0.005 * max(mask.shape) + 0.5)
    dist = ndimage.distance_transform_edt(mask)
    # junctions and corners of thin lines have a few deeper pixels: not a thick region
    core = remove_small(dist > r, 4.0 * r * r)
    if core.any():
        thick = mask & (ndimage.distance_transform_edt(~core) <= r + 1.0)
        thick = remove_small(thick, np.pi * r * r)
    else:
        thick = np.zeros_like(mask)
    # thin remainder; the band along thick borders is part of the contour already
    near_thick = ndimage.distance_transform_edt(~thick) <= 1.5 if thick.any() else thick
    thin = remove_small(mask & ~thick & ~near_thick, max(4.0, 2.0 * r * r))
    lines = _edge_contours(picture, params, thick) if thick.any() else []
    lines += centerlines_px(thin, brush_px)
    log.debug("outline: %d contour pieces, thin part %d px", len(lines), int(thin.sum()))
    return lines


def _edge_contours(picture: Picture, params: ModeParams, thick: np.ndarray) -> list[np.ndarray]:
    """Boundaries of the ``thick`` regions, traced where the picture, blurred by
    :data:`EDGE_BLUR`, crosses half-way from ink to paper (marching squares on the grey),
    not on the mask: the grey of an anti-aliased edge places it within a fraction of a
    pixel, and the blur takes the staircase out of a hard-edged one before the curve fit
    (the mask's staircase used up the fit's tolerance). Outside a 2 px band around
    ``thick`` the field is paper, so thin lines and specks are not traced twice."""
    grey = np.asarray(picture.grey, dtype=np.float64)
    # an edge lies half-way between the ink's grey and the paper's
    level = 0.5 * (float(np.median(grey[thick])) + float(np.median(grey[~thick])))
    grey = ndimage.gaussian_filter(grey, EDGE_BLUR)
    band = ndimage.binary_dilation(thick, iterations=2)
    field = np.where(band, grey, 1.0)
    padded = np.pad(field, 1, constant_values=1.0)
    out = []
    for c in measure.find_contours(padded, level):
        pts = np.column_stack([c[:, 1] - 1.0, c[:, 0] - 1.0])
        if len(pts) >= 3:
            if np.hypot(*(pts[-1] - pts[0])) > 1e-9:
                pts = np.vstack([pts, pts[:1]])
            out.append(pts)
    return out


def _canny_outline(picture: Picture, brush_px: float) -> list[np.ndarray]:
    sigma = max(1.0, 0.5 * brush_px)
    edges = feature.canny(np.asarray(picture.grey, dtype=np.float64), sigma=sigma)
    return [p for p in trace_skeleton(edges, spur_length=2.0) if len(p) >= 3]


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Outline strokes of the picture, in canvas metres."""
    placement = place(picture.box, params)
    brush_px = placement.length_to_source(params.brush)
    method = params.option("method", "auto")
    if method == "auto":
        method = "threshold" if is_line_art(picture) else "canny"
    if method == "threshold":
        lines = _threshold_outline(picture, params, brush_px)
    elif method == "canny":
        lines = _canny_outline(picture, brush_px)
    else:
        raise ModeError(f"outline method must be auto, threshold or canny, got {method!r}")
    if not lines:
        raise NothingToDrawError("no edges found in the picture", picture.path)
    return to_strokes(lines, placement, params.brush, params.ink, smoothing=2)
