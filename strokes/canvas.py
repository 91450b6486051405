r"""The canvas model: what strokes of opaque paint on white paper look like from a distance.

A painted canvas is a map of pot colours and bare paper. Paint is opaque: where strokes
overlap, the last one laid is what shows (the renderer paints strokes in order). Seen from
far enough away that single marks are not resolved, the eye receives the light of a patch
averaged over its area, so a patch that shows colours :math:`c_i` on area fractions
:math:`a_i` (:math:`\sum a_i = 1`, paper included) looks like

.. math::
    \bar c = \sum_i a_i \, \mathrm{lin}(c_i)

in linear light (:func:`to_linear`, IEC 61966-2-1 sRGB), the Murray-Davies law of
halftones. Why this model and not Kubelka-Munk: the robot lays one colour at a time with
a wash in between, so pigments are not mixed wet; opaque marks side by side mix only in
the eye, additively. The optical dot gain of halftone print (Yule-Nielsen) comes from
light scattered sideways in the paper over ~0.1 mm, negligible beside 1-7 mm marks.

The viewing scale: a Gaussian blur of :math:`\sigma` = :data:`VIEW_SIGMA` in linear light
(:func:`viewed`) is the painting as it is judged (benchmarks.studies.fidelity) and as the paint
mode aims. It equals the finest default paint mark: detail finer than that cannot be
painted, and a pattern of marks repeating at :math:`p \le 2.5 \sigma` keeps at most
:math:`e^{-2 \pi^2 \sigma^2 / p^2} < 5\,\%` of its contrast after it (no stripes). It is
the blur of the eye (about 1 arcmin) at a distance of some metres; closer, every mark
shows, as in any painting made with 1-7 mm brushes.

Every place that turns strokes into pixels uses this model: :func:`strokes.render` (its
supersampled pixels averaged in linear light, :func:`strokes.footprint.downsample`), the
painting of the planned trajectory in preview.png, the paint mode's canvas, and the
fidelity benchmark.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["VIEW_SIGMA", "to_linear", "to_srgb", "viewed", "mix"]

FArray = NDArray[np.float64]

#: the viewing scale: Gaussian sigma of the eye's blur the painting is seen through [m]
VIEW_SIGMA = 2e-3


def to_linear(srgb: NDArray[np.floating] | float) -> FArray:
    """Linear light of sRGB values in [0, 1] (IEC 61966-2-1), any shape."""
    x = np.clip(np.asarray(srgb, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def to_srgb(linear: NDArray[np.floating] | float) -> FArray:
    """sRGB values in [0, 1] of linear light (the inverse of :func:`to_linear`), any shape."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def viewed(rgb: NDArray[np.floating], sigma_px: float) -> FArray:
    """The (H, W, 3) sRGB image as seen at the viewing scale: blurred by a Gaussian of
    ``sigma_px`` pixels in linear light, returned as sRGB in [0, 1]. Outside the image
    the border is mirrored (``scipy.ndimage`` ``reflect``)."""
    lin = to_linear(rgb)
    if sigma_px > 0:
        lin = ndimage.gaussian_filter(lin, sigma=(sigma_px, sigma_px, 0), mode="reflect")
    return to_srgb(lin)


def mix(fractions: NDArray[np.floating], colours: NDArray[np.floating]) -> FArray:
    r"""The optical mix :math:`\sum_i a_i \mathrm{lin}(c_i)` as sRGB: ``fractions`` (..., K)
    area shares (summing to 1), ``colours`` (K, 3) sRGB in [0, 1]. Returns (..., 3)."""
    return to_srgb(np.asarray(fractions, dtype=np.float64) @ to_linear(colours))
