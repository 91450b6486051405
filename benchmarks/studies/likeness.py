"""How alike a painting and a picture look, as the canvas model sees them.

Both images (H, W, 3) sRGB in [0, 1], the painting rendered from strokes or from the
trajectory at 0.5 mm pixels, the picture placed on the canvas the same way, are seen at
the viewing scale: blurred by 2 mm in linear light (:func:`strokes.canvas.viewed`, the
model the paint mode aims with and the renderer and the preview use: marks too fine to
resolve mix their light, not their sRGB values). Then

- **SSIM**: of the grey (ITU-R 601) of both;
- **dE**: mean CIEDE2000 of the two colour images;
- **edge F1**: Canny edges of both greys; a painting edge is right when a picture edge lies
  within 1 mm (precision), a picture edge is found when a painting edge does (recall).
  Any mode (lines, hatching, paint) is judged by the edges a viewer sees.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import feature
from skimage.metrics import structural_similarity

import strokes
from strokes.canvas import VIEW_SIGMA, viewed
from strokes.geometry import fit_placement
from strokes.palette import delta_e, to_lab
from strokes.render import render
from strokes.types import Drawing

__all__ = [
    "tone_scores",
    "edge_f1",
    "rendered",
    "area",
    "PX_PER_M",
    "BLUR",
    "MARGIN",
    "CANVAS",
    "SUPERSAMPLE",
    "EDGE_TOLERANCE",
]

FArray = NDArray[np.float64]
#: comparison resolution: 0.5 mm pixels
PX_PER_M = 2000.0
#: the viewing scale, Gaussian sigma [m] (:data:`strokes.canvas.VIEW_SIGMA`)
BLUR = VIEW_SIGMA
MARGIN = 10e-3
CANVAS = (0.297, 0.210)
#: edges within this distance of each other match [m]
EDGE_TOLERANCE = 1e-3
#: paintings are rasterised this many times finer, then averaged down to 0.5 mm pixels in
#: linear light, so edge pixels carry their covered fraction (at 0.5 mm a 2 mm line is
#: only 4 pixels)
SUPERSAMPLE = 4
_GREY = np.array([0.299, 0.587, 0.114])


def area(picture: strokes.Picture) -> tuple[slice, slice]:
    """Rows and columns of the 0.5 mm canvas raster that the placed picture covers."""
    placement = fit_placement(picture.box, CANVAS, MARGIN)
    h, w = picture.shape
    x0 = int(round(placement.origin[0] * PX_PER_M))
    top = int(round((CANVAS[1] - placement.origin[1] - h * placement.scale) * PX_PER_M))
    cols = int(round(w * placement.scale * PX_PER_M))
    rows = int(round(h * placement.scale * PX_PER_M))
    return slice(top, top + rows), slice(x0, x0 + cols)


def rendered(drawing: Drawing) -> FArray:
    """The painting of the strokes (brush footprints), at 0.5 mm pixels, sRGB in [0, 1]."""
    return np.asarray(render(drawing, PX_PER_M, supersample=SUPERSAMPLE), dtype=np.float64) / 255


def tone_scores(painted: FArray, reference: FArray) -> tuple[float, float]:
    """(grey SSIM, mean CIEDE2000) of two (H, W, 3) sRGB images as seen at the viewing
    scale."""
    sigma = BLUR * PX_PER_M
    a = viewed(painted, sigma)
    b = viewed(reference, sigma)
    ssim = structural_similarity(a @ _GREY, b @ _GREY, data_range=1.0)
    return float(ssim), float(np.mean(delta_e(to_lab(a), to_lab(b))))


def edge_f1(painted: FArray, reference: FArray) -> float:
    """F1 of the edges of two (H, W, 3) sRGB images as seen at the viewing scale (Canny
    on the viewed greys, matched within :data:`EDGE_TOLERANCE`)."""
    sigma = BLUR * PX_PER_M
    a = feature.canny(viewed(painted, sigma) @ _GREY, sigma=0.0)
    b = feature.canny(viewed(reference, sigma) @ _GREY, sigma=0.0)
    if not a.any() or not b.any():
        return float(a.any() == b.any())
    tol = EDGE_TOLERANCE * PX_PER_M
    precision = float(np.mean(ndimage.distance_transform_edt(~b)[a] <= tol))
    recall = float(np.mean(ndimage.distance_transform_edt(~a)[b] <= tol))
    return 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
