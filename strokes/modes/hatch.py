r"""``hatch``: tone as parallel lines whose coverage equals darkness, down to solid black.

A line of width w (the brush's real mark) repeated at spacing s covers :math:`w / s` of
the paper. With darkness :math:`d = 1 - g` (grey g, lightly blurred), a first family of
lines at the hatch angle :math:`\theta`, base spacing :math:`s_1` (``spacing``, default
2w, so it covers at most :math:`c_1^{max} = w / s_1`), takes the light tones, and a
second, cross family at :math:`\theta + 90^\circ` with base spacing :math:`s_2 = w`
(neighbours touch: all its lines together are solid paint) the rest, so that the
union covers d:

.. math::
    c_1 = \min(d, c_1^{max}), \qquad
    c_2 = \frac{d - c_1}{1 - c_1}, \qquad 1 - (1 - c_1)(1 - c_2) = d .

A family with base spacing s draws the fraction :math:`f = c\,s / w` of its candidate
lines: line k is inked where :math:`f > t_k`, with :math:`t_k` the van der Corput sequence
(bit-reversed k), so the drawn lines are spread evenly at local spacing about
:math:`s / f`. Each inked run is shortened by w/2 at both ends, so that the round cap of
the brush ends where the tone does; a line's centre must also lie where the unblurred
picture is dark, so its footprint reaches at most half a line width past a region's edge.
Darkness below :data:`PAPER_DARKNESS` is left to the paper.

A length budget (mode option ``length`` [m]) holds the total line length to at most that:
below the full length the filled shapes' contours go first (the fill lines' caps still
reach the edge: horse at 7.0 m SSIM 0.765 -> 0.963), and as a gain g falls from 1 the
paper is left on more of the light tones (darkness below
:math:`1 - g (1 - d_{paper})`) and the fill lines stand ``1 / g`` farther apart; the
largest g in [0, 1] that fits is found by bisection. It is for comparing at equal length
(benchmarks.fidelity's *@ hatched length*). (Thinning every tone family by g instead
lightened every tone: astronaut grey at 7.8 m SSIM / dE 0.602 / 8.89 vs 0.668 / 8.56.)

Filled shapes (:func:`solid_shapes`: ink components at least :data:`SOLID_DARKNESS` dark on
:data:`SOLID_SHARE` of their area, a black silhouette) are painted as a draughtsman fills
them: a contour half a line width inside the edge (:func:`solid_contours`, the level w/2 of
the signed distance to the edge), so its mark fills the band from the edge to w inside it
(hatch lines end up to w short of an edge at a slant), and fill lines at
:data:`FILL_SPACING` line widths whose centres stay w/2 inside the edge, their ends not
shortened (the caps then reach the edge at most). The tone families stay out of them. On
scikit-image's horse: coverage 91.7 % -> 98.8 %, SSIM 0.931 -> 0.996, dE 2.13 -> 0.38,
9.4 -> 8.1 m of line (``hatched``: 0.991 / 0.53 at 7.0 m).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import measure

from ..errors import NothingToDrawError
from ..picture import Picture
from ..types import Stroke
from ._raster import remove_small
from .base import ModeParams, place, to_strokes

__all__ = [
    "run",
    "van_der_corput",
    "solid_shapes",
    "signed_distance",
    "solid_contours",
    "PAPER_DARKNESS",
]

#: darkness below which the paper is left bare. Measured on scikit-image's camera
#: (benchmarks.fidelity): 0 -> SSIM 0.465 / dE 7.1, 0.2 -> 0.559 / 8.0, 0.25 -> 0.639 /
#: 9.1, 0.35 -> 0.674 / 13.9; 0.25 is where SSIM passes ``hatched``'s at little dE cost.
PAPER_DARKNESS = 0.25
#: a filled shape is this dark ...
SOLID_DARKNESS = 0.9
#: ... on this share of its area
SOLID_SHARE = 0.9
#: spacing of a filled shape's fill lines [line widths]: 0.1 mm overlap at 2 mm, the
#: planner's tracking tolerance (at 1.0, SSIM 0.991 on the horse: hairlines)
FILL_SPACING = 0.95

log = logging.getLogger(__name__)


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
    f: NDArray[np.float64],
    f_raw: NDArray[np.float64],
    theta_img: float,
    spacing: float,
    min_run: float,
    inset: float,
    keep_ends: NDArray[np.bool_] | None = None,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Runs of inked samples along parallel lines at image angle ``theta_img`` [rad], each
    shortened by ``inset`` [px] at both ends (the brush's round cap), except ends that lie
    in ``keep_ends`` (filled shapes: their contour paints the band along the edge, and
    the clipping to the picture eroded by w/2 already keeps the cap inside). A sample is
    inked where the blurred line fraction ``f`` exceeds the line's threshold and the
    unblurred one ``f_raw`` half of it, so that the blur's tail does not carry lines past
    an edge."""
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
    raw = ndimage.map_coordinates(f_raw, [v.ravel(), u.ravel()], order=1, mode="nearest")
    thresholds = van_der_corput(offsets.size)[:, None]  # line k is inked where f > t_k
    ink = inside & (values > thresholds) & (raw.reshape(u.shape) > 0.5 * thresholds)
    gap = max(1, int(round(0.5 * min_run)))  # samples are 0.5 px apart
    ink = ndimage.binary_closing(ink, structure=np.ones((1, gap * 2 + 1), bool)) & inside
    padded = np.pad(ink, ((0, 0), (1, 1)))
    change = np.diff(padded.astype(np.int8), axis=1)
    r0, c0 = np.nonzero(change == 1)
    _, c1 = np.nonzero(change == -1)
    out = []
    cut = int(math.ceil(2 * inset))  # samples are 0.5 px apart
    for row, a, b in zip(r0, c0, c1 - 1, strict=True):
        if (b - a) * 0.5 < min_run:
            continue
        mid = (a + b) // 2
        if keep_ends is None or not _at(keep_ends, u[row, a], v[row, a]):
            a = min(a + cut, mid)
        if keep_ends is None or not _at(keep_ends, u[row, b], v[row, b]):
            b = max(b - cut, mid + 1)
        out.append((np.array([u[row, a], v[row, a]]), np.array([u[row, b], v[row, b]])))
    return out


def _at(mask: NDArray[np.bool_], u: float, v: float) -> bool:
    """``mask`` at the pixel nearest (u, v)."""
    h, w = mask.shape
    return bool(mask[min(max(int(round(v)), 0), h - 1), min(max(int(round(u)), 0), w - 1)])


def _coverages(dark: NDArray[np.float64], c1_max: float) -> tuple[NDArray[np.float64], ...]:
    """Coverage of the first and the cross family that together cover ``dark``. (Fading
    the first family out above ``c1_max`` would save line, but its lines then stand
    8 mm apart and read as stripes: camera SSIM 0.63 -> 0.53.)"""
    c1 = np.minimum(dark, c1_max)
    c2 = np.clip((dark - c1) / np.maximum(1.0 - c1, 1e-9), 0.0, 1.0)
    return c1, c2


def _length(strokes: list[Stroke]) -> float:
    """Total centre-line length [m]."""
    return float(sum(s.length for s in strokes))


def _within(lines: Callable[[float], list[Stroke]], budget: float) -> list[Stroke]:
    """The strokes ``lines(gain)`` of the largest gain in [0, 1] whose total length is at
    most ``budget`` [m] (bisection to 0.2 % of the gain; the length grows with the gain,
    in steps as lines come in). A budget below the contours' length keeps the contours."""
    lo, hi = 0.0, 1.0
    best = lines(0.0)
    while hi - lo > 2e-3:
        mid = 0.5 * (lo + hi)
        candidate = lines(mid)
        if _length(candidate) <= budget:
            lo, best = mid, candidate
        else:
            hi = mid
    return best


def solid_shapes(dark: NDArray[np.float64], width: float) -> NDArray[np.bool_]:
    """Filled shapes: the thick part of the ink (darkness >= 1/2), where a brush of twice
    the line ``width`` [px] fits (the ink's core deeper than w, blobs smaller than a disc
    of radius w dropped, grown back by w: a morphological opening), in 8-connected
    pieces that are :data:`SOLID_DARKNESS` dark on at least :data:`SOLID_SHARE` of their
    area (a black silhouette; not lines about a brush wide, not a photo's mid-tones)."""
    ink = dark >= 0.5
    depth = ndimage.distance_transform_edt(ink)
    core = remove_small(depth > width, math.pi * width * width)
    if not core.any():
        return core
    thick = ink & (ndimage.distance_transform_edt(~core) <= width + 1.0)
    labels, count = ndimage.label(thick, structure=np.ones((3, 3)))
    share = ndimage.mean(dark >= SOLID_DARKNESS, labels, np.arange(1, count + 1))
    keep = np.zeros(count + 1, dtype=bool)
    keep[1:] = np.asarray(share) >= SOLID_SHARE
    return keep[labels]


def signed_distance(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Distance to the edge of ``mask`` [px], positive inside: pixel-centre EDT minus half
    a pixel (the edge runs between the last pixel in and the first out)."""
    inside = ndimage.distance_transform_edt(mask) - 0.5
    outside = ndimage.distance_transform_edt(~mask) - 0.5
    return np.where(mask, inside, -outside)


def solid_contours(signed: NDArray[np.float64], width: float) -> list[NDArray[np.float64]]:
    """Closed lines half a line ``width`` [px] inside the edges of a filled shape given by
    its :func:`signed_distance`: the level w/2, so that the brush's mark along them fills
    the band from the edge to w inside it."""
    padded = np.pad(signed, 1, constant_values=-1.0)
    out = []
    for c in measure.find_contours(padded, 0.5 * width):
        if len(c) >= 4:
            out.append(np.column_stack([c[:, 1] - 1.0, c[:, 0] - 1.0]))
    return out


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Hatch strokes for the picture's tones, in canvas metres."""
    placement = place(picture.box, params)
    width = params.brush
    s1_m = params.spacing if params.spacing is not None else 2.0 * width
    if s1_m < width:
        log.warning(
            "hatch spacing %.2f mm is narrower than the %.2f mm line: using the line width",
            s1_m * 1e3,
            width * 1e3,
        )
        s1_m = width
    w_px = placement.length_to_source(width)
    s1 = placement.length_to_source(s1_m)
    s2 = w_px
    raw = 1.0 - np.asarray(picture.grey, dtype=np.float64)
    # filled shapes: a contour half a line inside the edge (hatch lines end up to w/2 + a
    # bit short of an edge at any angle: the band along it would stay paper) and fill
    # lines at FILL_SPACING line widths (they overlap: touching lines leave hairlines for
    # the least tracking error) whose caps reach the edge; the tone families stay out
    solid = solid_shapes(raw, w_px) if params.option("fill", True) else np.zeros_like(raw, bool)
    signed = signed_distance(solid) if solid.any() else None
    raw = np.where(solid, 0.0, raw)
    # blur just enough that line sampling does not alias the picture's pixels
    dark = ndimage.gaussian_filter(raw, sigma=max(0.5, 0.25 * w_px))
    # near-white is left to the paper: a few lone lines there read as texture, not tone
    dark[dark < PAPER_DARKNESS] = 0.0
    c1, c2 = _coverages(dark, w_px / s1)
    # a line's centre stays where the unblurred darkness is (``_family``'s f_raw test),
    # so its footprint reaches at most w/2 past a region's edge. (Eroding the darkness by
    # w/2 to keep the whole footprint inside cut every line at each light speck of a
    # photo's texture: astronaut grey painted 0.07-0.14 too light in every band from 0.4
    # to 0.8 darkness, dE 8.72 vs 7.36 without; camera 8.54 vs 7.95.)
    r1, r2 = _coverages(raw, w_px / s1)
    # canvas y is up and image v is down: a canvas angle theta is -theta in the image
    Family = tuple[NDArray[np.float64], NDArray[np.float64], float, float, NDArray[np.bool_] | None]
    families: list[Family] = [
        (c1 * s1 / w_px, r1 * s1 / w_px, params.angle, s1, None),
        (c2 * s2 / w_px, r2 * s2 / w_px, params.angle + math.pi / 2, s2, None),
    ]
    contours: list[Stroke] = []
    if signed is not None:
        contours = to_strokes(solid_contours(signed, w_px), placement, width, params.ink, 2)
        # a fill line's centre stays w/2 inside the edge (interpolated signed distance)
        inner = np.clip(signed - 0.5 * w_px, 0.0, 1.0)
        fill = (solid.astype(np.float64), inner, params.angle + math.pi / 2, FILL_SPACING * w_px)
        families.append((*fill, solid))

    def lines(gain: float) -> list[Stroke]:
        """The contours (at full gain only) and every family's lines, the paper left
        where the darkness is below :math:`1 - g (1 - d_{paper})` for the gain g (the
        lightest tones first) and the fill lines ``1 / gain`` times farther apart."""
        out = list(contours) if gain >= 1.0 else []
        if gain <= 0.0:
            return out
        toned = dark >= 1.0 - gain * (1.0 - PAPER_DARKNESS)
        for f, f_raw, theta, spacing, keep_ends in families:
            f = f if keep_ends is not None else np.where(toned, f, 0.0)
            if not np.any(f > 0.02):
                continue
            runs = _family(
                f,
                f_raw,
                -theta,
                spacing if keep_ends is None else spacing / gain,
                max(1.0, 0.5 * w_px),
                0.5 * w_px,
                keep_ends,
            )
            for a, b in runs:
                pts = placement.to_canvas(np.vstack([a, b]))
                out.append(Stroke(pts, width, params.ink, 0))
        return out

    strokes = lines(1.0)
    budget = params.option("length", None)
    if budget is not None and _length(strokes) > budget:
        strokes = _within(lines, float(budget))
    if not strokes:
        raise NothingToDrawError("picture too light to hatch", picture.path)
    return strokes
