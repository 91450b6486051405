r"""``hatch``: tone as parallel lines whose density follows darkness.

With darkness :math:`d = 1 - g` (grey g blurred at half the line spacing), a first family
of lines at the hatch angle :math:`\theta` covers the light half of the tones and a
second, cross family at :math:`\theta + 90^\circ` the dark half:

.. math::
    f_1 = \mathrm{clip}(d / d_c, 0, 1), \qquad
    f_2 = \mathrm{clip}((d - d_c) / (1 - d_c), 0, 1)

with :math:`d_c` = ``options["cross"]`` (default 0.5). Candidate lines of a family lie
at the base spacing s (``spacing``, default twice the brush width); line k is inked
where :math:`f > t_k`, with :math:`t_k` the van der Corput sequence (bit-reversed k).
So a fraction f of the lines is drawn, spread evenly: the local spacing is about
:math:`s / f`, and regions darker than :math:`d_c` are cross-hatched.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from ..errors import NothingToDrawError
from ..picture import Picture
from ..types import Stroke
from .base import ModeParams, place

__all__ = ["run", "van_der_corput"]


def van_der_corput(count: int) -> NDArray[np.float64]:
    """First ``count`` terms of the base-2 van der Corput sequence, offset to bin centres."""
    k = np.arange(count, dtype=np.int64)
    out = np.zeros(count)
    denom = 1.0
    while np.any(k):
        denom *= 2.0
        out += (k & 1) / denom
        k >>= 1
    return out + 0.5 / max(denom, 2.0 ** math.ceil(math.log2(max(count, 2))))


def _family(
    f: NDArray[np.float64], theta_img: float, spacing: float, min_run: float
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Runs of inked samples along parallel lines at image angle ``theta_img`` [rad]."""
    h, w = f.shape
    direction = np.array([math.cos(theta_img), math.sin(theta_img)])  # (u, v)
    normal = np.array([-direction[1], direction[0]])
    centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    half = 0.5 * math.hypot(w, h) + 1.0
    lines = int(math.ceil(half / spacing))
    offsets = (np.arange(-lines, lines + 1) + 0.5) * spacing
    samples = np.arange(-half, half + 0.5, 0.5)
    u = centre[0] + offsets[:, None] * normal[0] + samples[None, :] * direction[0]
    v = centre[1] + offsets[:, None] * normal[1] + samples[None, :] * direction[1]
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    values = ndimage.map_coordinates(f, [v.ravel(), u.ravel()], order=1, mode="nearest")
    values = values.reshape(u.shape)
    thresholds = van_der_corput(offsets.size)  # line k is inked where f > t_k
    ink = inside & (values > thresholds[:, None])
    gap = max(1, int(round(min_run)))
    ink = ndimage.binary_closing(ink, structure=np.ones((1, gap * 2 + 1), bool)) & inside
    padded = np.pad(ink, ((0, 0), (1, 1)))
    change = np.diff(padded.astype(np.int8), axis=1)
    r0, c0 = np.nonzero(change == 1)
    _, c1 = np.nonzero(change == -1)
    out = []
    for row, a, b in zip(r0, c0, c1 - 1, strict=True):
        if (b - a) * 0.5 < min_run:
            continue
        out.append((np.array([u[row, a], v[row, a]]), np.array([u[row, b], v[row, b]])))
    return out


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Hatch strokes for the picture's tones, in canvas metres."""
    placement = place(picture.box, params)
    spacing_m = params.spacing if params.spacing is not None else 2.0 * params.brush
    spacing = placement.length_to_source(spacing_m)
    brush_px = placement.length_to_source(params.brush)
    cross = float(params.option("cross", 0.5))
    dark = 1.0 - np.asarray(picture.grey, dtype=np.float64)
    dark = ndimage.gaussian_filter(dark, sigma=max(0.5, 0.5 * spacing))
    f1 = np.clip(dark / cross, 0.0, 1.0)
    f2 = np.clip((dark - cross) / (1.0 - cross), 0.0, 1.0)
    min_run = max(1.0, brush_px)
    strokes: list[Stroke] = []
    # canvas y is up and image v is down: a canvas angle theta is -theta in the image
    for f, theta in ((f1, params.angle), (f2, params.angle + math.pi / 2)):
        if not np.any(f > 0.02):
            continue
        for a, b in _family(f, -theta, spacing, min_run):
            pts = placement.to_canvas(np.vstack([a, b]))
            strokes.append(Stroke(pts, params.brush, "#000000", 0))
    if not strokes:
        raise NothingToDrawError("picture too light to hatch", picture.path)
    return strokes
