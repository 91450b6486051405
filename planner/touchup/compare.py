"""The registered photo against the intended painting, in CIELAB.

:func:`intended_painting` is the one place the touch-up asks what the canvas should look
like: today the strokes rendered by :func:`strokes.render` (what ``preview.png``'s strokes
panel shows: opaque paint, each stroke covering what lies under it) and, beside it, which
stroke is on top at each pixel (:func:`strokes.footprint.sweep_pixels`, the same sweep).
When paint mode's canvas model becomes an optical mixture of layers (issue 24), this is the
function to switch; the touch-up repaints with the top stroke's pot, so over a layered
mixture it restores the top layer (a glaze over a glaze cannot be matched by one pot).

:func:`compare`: both images to CIELAB (D65, :func:`skimage.color.rgb2lab`), the photo
smoothed over about a pixel (camera noise), and at each pixel the CIEDE2000 difference to
the *nearest* matching intended colour within ``tolerance`` (the smallest difference over
the intended pixels within that radius, of the sharp rendering and of one blurred by
:data:`BLUR_PX`, whose edges hold the blends a blurred photo shows), so a registration error
or a blurred edge below the tolerance is no difference. Defects are found by hysteresis:
cores (after a morphological opening) where even the nearest matching colour differs by
more than ``threshold`` (ΔE00), grown up to :data:`GROW` into the pixels where the colour
at the pixel itself differs by that much, less those smaller than ``min_area`` (a
misregistered edge differs at the pixel but holds no core; a sliver of a missing stroke
beside its core is kept).
On paint (missing strokes, thin coverage, paper showing through, a smudge of another colour)
a defect is a touch-up's job; on bare paper (paint where none should be) no pot can cover
it, and it is only counted. ``agreement`` is the share of the painted pixels without a
defect: a photo of another painting agrees little.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from strokes.types import Drawing

__all__ = ["Intended", "Comparison", "intended_painting", "compare", "to_lab"]

#: ΔE00 above which a difference counts as perceptible in the photo (its noise and blur
#: make 2-3 units of difference everywhere; a missing stroke of a pot colour is 15-80).
THRESHOLD = 10.0
#: Registration and blur forgiven [m].
TOLERANCE = 5e-4
#: Smallest defect kept [m^2].
MIN_AREA = 2e-6
#: Blur of the intended painting compared beside the sharp one [px of the comparison].
BLUR_PX = 1.0
#: How far a defect's core grows into the pixels differing only at the pixel itself [m].
GROW = 1.5e-3


@dataclass(frozen=True)
class Intended:
    """What the canvas should look like at ``px_per_m``: ``rgb`` (H, W, 3) uint8 and
    ``owner`` (H, W): the index of the stroke on top at each pixel (-1: bare paper)."""

    rgb: np.ndarray
    owner: np.ndarray
    px_per_m: float


def intended_painting(drawing: Drawing, px_per_m: float) -> Intended:
    """The painting ``drawing`` should make (see the module docstring: the switch point)."""
    import strokes
    from strokes.footprint import sweep_pixels

    rgb = np.asarray(strokes.render(drawing, px_per_m))
    shape = (int(rgb.shape[0]), int(rgb.shape[1]))
    owner = np.full(shape, -1, dtype=np.int64)
    k = px_per_m
    for i, stroke in enumerate(drawing.strokes):
        pts = np.asarray(stroke.points)
        uv = np.column_stack([pts[:, 0] * k, (drawing.height - pts[:, 1]) * k])
        rows, cols = sweep_pixels(shape, uv, 0.5 * stroke.width * k)
        owner[rows, cols] = i
    return Intended(rgb, owner, px_per_m)


def to_lab(rgb: np.ndarray) -> np.ndarray:
    """sRGB (uint8, or float in [0, 1]) to CIELAB (D65)."""
    from skimage.color import rgb2lab

    x = np.asarray(rgb, float)
    return np.asarray(rgb2lab(x / 255.0 if x.max() > 1.0 + 1e-9 else x))


@dataclass(frozen=True)
class Comparison:
    """The photo against the intended painting, pixel by pixel.

    Attributes:
        delta_e: (H, W) CIEDE2000 to the nearest matching intended colour.
        defect: (H, W) where a touch-up should paint (on intended paint).
        on_paper: (H, W) defects on bare paper (no pot can cover them).
        agreement: share of the intended painted pixels without a defect.
    """

    delta_e: np.ndarray
    defect: np.ndarray
    on_paper: np.ndarray
    agreement: float


def compare(
    photo_rgb: np.ndarray,
    intended: Intended,
    *,
    threshold: float = THRESHOLD,
    tolerance: float = TOLERANCE,
    min_area: float = MIN_AREA,
    blur: float = BLUR_PX,
) -> Comparison:
    """``photo_rgb`` (float sRGB on the canvas raster) against ``intended`` (module doc)."""
    from scipy import ndimage
    from skimage.color import deltaE_ciede2000

    smooth = ndimage.gaussian_filter(np.asarray(photo_rgb, float), sigma=(0.8, 0.8, 0))
    lab_photo = to_lab(smooth)
    # The intended painting sharp and blurred as a photo blurs it: a blurred edge pixel is a
    # blend of its two sides, which only the blurred rendering holds near it.
    sharp = np.asarray(intended.rgb, float) / 255.0
    soft = ndimage.gaussian_filter(sharp, sigma=(blur, blur, 0))
    r = max(int(round(tolerance * intended.px_per_m)), 0)
    rows, cols = lab_photo.shape[:2]
    here = np.full((rows, cols), np.inf)  # to the intended colour at the pixel itself
    near = np.full((rows, cols), np.inf)  # to the nearest within the tolerance
    for want in (to_lab(sharp), to_lab(soft)):
        pad = np.pad(want, ((r, r), (r, r), (0, 0)), mode="edge")
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                if dx * dx + dy * dy > r * r:
                    continue
                shifted = pad[r + dy : r + dy + rows, r + dx : r + dx + cols]
                d = deltaE_ciede2000(lab_photo, shifted)
                near = np.minimum(near, d)
                if dx == dy == 0:
                    here = np.minimum(here, d)
    # Hysteresis: a defect is a region differing at the pixel itself that holds a core
    # differing even from everything within the tolerance (a misregistered edge holds none).
    square = np.ones((3, 3), bool)
    strong = ndimage.binary_opening(near > threshold, structure=square)
    weak = (here > threshold) | strong
    grow = max(int(round(GROW * intended.px_per_m)), 1)
    bad = ndimage.binary_dilation(strong, structure=square, iterations=grow, mask=weak)
    labels, n = ndimage.label(bad)
    if n:
        sizes = np.bincount(labels.ravel())[1:]
        small = np.flatnonzero(sizes < min_area * intended.px_per_m**2) + 1
        bad &= ~np.isin(labels, small)
    best = here
    painted = intended.owner >= 0
    defect = bad & painted
    agreement = float(1.0 - defect.sum() / max(int(painted.sum()), 1))
    return Comparison(best, defect, bad & ~painted, agreement)
