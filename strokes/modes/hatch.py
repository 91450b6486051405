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

With ``spacing`` = w there is one family on a lattice of one line width; it shows only
0, 1/2 and 1 without gaps a line wide repeating at 3 w or more (stripes through the 2 mm
blur), so there darkness from :data:`SOLID_TONE` up is painted solid and darkness within
:data:`HALF_TONE_BAND` of 1/2 as every other line.

A length budget (mode option ``length`` [m]) holds the total line length to at most that:
below the full length the filled shapes lose their contour and their fill lines reach
the (sub-pixel) edge instead, ``A / w`` being the least length that covers an area A;
as a gain g falls from 1 the tone lines stand :math:`1 / g^{3/4}` farther apart (in
darks that leaves hairlines the blur hides; leaving lines out of a lattice leaves
stripes), the paper is left where the darkness is below :math:`1 - g^{1/4} (1 -
d_{paper})`, and the fill lines stand ``1 / g`` farther apart; the largest g in [0, 1]
that fits is found by bisection. It is for comparing at equal length (benchmarks.
fidelity's *@ hatched length*, at ``spacing`` = w; ``benchmarks/results/fidelity.md``).

Filled shapes (:func:`solid_shapes`: ink components at least :data:`SOLID_DARKNESS` dark on
:data:`SOLID_SHARE` of their area, a black silhouette) are painted as a draughtsman fills
them: a contour half a line width inside the edge (:func:`solid_contours`, the level w/2 of
the signed distance to the edge), so its mark fills the band from the edge to w inside it
(hatch lines end up to w short of an edge at a slant), and fill lines at
:data:`FILL_SPACING` line widths whose centres stay w/2 inside the edge, their ends not
shortened (the caps then reach the edge at most). The tone families stay out of them.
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
    "SOLID_TONE",
    "HALF_TONE_BAND",
]

#: darkness below which the paper is left bare: where the structural similarity passes
#: ``hatched``'s at little colour-difference cost (benchmarks.studies.fidelity).
PAPER_DARKNESS = 0.25
#: a filled shape is this dark ...
SOLID_DARKNESS = 0.9
#: ... on this share of its area
SOLID_SHARE = 0.9
#: spacing of a filled shape's fill lines [line widths]: 0.1 mm overlap at 2 mm, the
#: planner's tracking tolerance (touching lines leave hairlines)
FILL_SPACING = 0.95
#: one family on a lattice of one line width (``spacing`` = w) shows only the coverages
#: 0, 1/2 and 1 without gaps a line wide at a period of 3 w or more, which the 2 mm blur
#: leaves as stripes (benchmarks.studies.fidelity's ramp); so there darkness from this up is
#: painted solid ...
SOLID_TONE = 0.75
#: ... and darkness within this of 1/2 as every other line (both chosen on the pictures
#: held to ``hatched``'s length, benchmarks.studies.fidelity).
HALF_TONE_BAND = 0.15
#: under a length budget a filled shape's fill lines end this many line widths inside a
#: sub-pixel edge (the caps reach w/2 - this past it) and stand this far apart [line
#: widths] at full gain (1.0 apart leaves hairlines)
BUDGET_FILL_INSET = 0.25
BUDGET_FILL_SPACING = 0.97
#: share of the budget gain g spent on spreading the tone lines (spacing / g^a) rather
#: than on leaving light tones to the paper (g^(1 - a)), the least colour difference of
#: the tried shares (benchmarks.studies.fidelity)
BUDGET_SPREAD = 0.75
#: the sub-pixel edge of a filled shape is found at this many times the picture's
#: resolution (fewer when that would exceed :data:`_FINE_PIXELS`)
FINE_EDGE = 4
_FINE_PIXELS = 4_000_000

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
    raw_scale: int = 1,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Runs of inked samples along parallel lines at image angle ``theta_img`` [rad], each
    shortened by ``inset`` [px] at both ends (the brush's round cap), except ends that lie
    in ``keep_ends`` (filled shapes: their contour paints the band along the edge, and
    the clipping to the picture eroded by w/2 already keeps the cap inside). A sample is
    inked where the blurred line fraction ``f`` exceeds the line's threshold and the
    unblurred one ``f_raw`` half of it, so that the blur's tail does not carry lines past
    an edge. ``f_raw`` may be ``raw_scale`` times finer than ``f`` (same extent)."""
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
    k = raw_scale  # pixel centre j of f is at (j + 1/2) k - 1/2 in f_raw
    raw = ndimage.map_coordinates(
        f_raw, [(v.ravel() + 0.5) * k - 0.5, (u.ravel() + 0.5) * k - 0.5], order=1, mode="nearest"
    )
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
    the first family out above ``c1_max`` would save line, but its lines then stand far
    apart and read as stripes.)"""
    c1 = np.minimum(dark, c1_max)
    c2 = np.clip((dark - c1) / np.maximum(1.0 - c1, 1e-9), 0.0, 1.0)
    return c1, c2


def _length(strokes: list[Stroke]) -> float:
    """Total centre-line length [m]."""
    return float(sum(s.length for s in strokes))


def _within(lines: Callable[[float], list[Stroke]], budget: float) -> list[Stroke]:
    """The strokes ``lines(gain)`` of the largest gain in [0, 1] whose total length is at
    most ``budget`` [m] (bisection to 0.2 % of the gain; the length grows with the gain,
    in steps as lines come in, and not strictly: the lattice changes with the gain; the
    best length found within the budget is kept). Gain 0 draws nothing."""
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


def _line_spacing(params: ModeParams, width: float) -> float:
    """The hatch lines' spacing [m]: the option, or twice the line width; never narrower
    than the line (a warning says so)."""
    s1_m = params.spacing if params.spacing is not None else 2.0 * width
    if s1_m < width:
        log.warning(
            "hatch spacing %.2f mm is narrower than the %.2f mm line: using the line width",
            s1_m * 1e3,
            width * 1e3,
        )
        s1_m = width
    return s1_m


def _tones(
    raw: NDArray[np.float64], w_px: float, s1: float
) -> tuple[NDArray[np.float64], tuple[NDArray[np.float64], ...], tuple[NDArray[np.float64], ...]]:
    """The darkness to hatch (blurred, near-white left to the paper) and the two families'
    coverages of it and of the unblurred darkness ``raw`` (lines ``w_px`` wide, ``s1``
    apart [source px])."""
    # blur just enough that line sampling does not alias the picture's pixels
    dark = ndimage.gaussian_filter(raw, sigma=max(0.5, 0.25 * w_px))
    # near-white is left to the paper: a few lone lines there read as texture, not tone
    dark[dark < PAPER_DARKNESS] = 0.0
    if s1 <= w_px * (1.0 + 1e-9):
        # one family on a lattice of one line width: the stripe-free coverages only
        dark = np.where(dark >= SOLID_TONE, 1.0, dark)
        dark = np.where(np.abs(dark - 0.5) <= HALF_TONE_BAND, 0.5, dark)
    # a line's centre stays where the unblurred darkness is (``_family``'s f_raw test), so
    # its footprint reaches at most w/2 past a region's edge (eroding the darkness by w/2
    # to keep the whole footprint inside would cut every line at each light speck of a
    # photo's texture, and paint the tones too light)
    return dark, _coverages(dark, w_px / s1), _coverages(raw, w_px / s1)


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Hatch strokes for the picture's tones, in canvas metres."""
    placement = place(picture.box, params)
    width = params.brush
    s1_m = _line_spacing(params, width)
    w_px = placement.length_to_source(width)
    s1 = placement.length_to_source(s1_m)
    s2 = w_px
    raw = 1.0 - np.asarray(picture.grey, dtype=np.float64)
    # filled shapes: a contour half a line inside the edge (hatch lines end up to w/2 + a
    # bit short of an edge at any angle: the band along it would stay paper) and fill
    # lines at FILL_SPACING line widths (they overlap: touching lines left hairlines for
    # the least tracking error) whose caps reach the edge; the tone families stay out
    solid = solid_shapes(raw, w_px) if params.option("fill", True) else np.zeros_like(raw, bool)
    signed = signed_distance(solid) if solid.any() else None
    grey_raw = raw
    raw = np.where(solid, 0.0, raw)
    dark, (c1, c2), (r1, r2) = _tones(raw, w_px, s1)
    # canvas y is up and image v is down: a canvas angle theta is -theta in the image
    Family = tuple[NDArray[np.float64], NDArray[np.float64], float, float, NDArray[np.bool_] | None]
    families: list[Family] = [
        (c1 * s1 / w_px, r1 * s1 / w_px, params.angle, s1, None),
        (c2 * s2 / w_px, r2 * s2 / w_px, params.angle + math.pi / 2, s2, None),
    ]
    min_run = max(1.0, 0.5 * w_px)

    def to_line(a: NDArray[np.float64], b: NDArray[np.float64]) -> Stroke:
        return Stroke(placement.to_canvas(np.vstack([a, b])), width, params.ink, 0)

    contours: list[Stroke] = []
    fills: list[Stroke] = []
    budget = params.option("length", None)
    fine, k = np.zeros((0, 0)), 1
    if signed is not None:
        contours = to_strokes(solid_contours(signed, w_px), placement, width, params.ink, 2)
        # a fill line's centre stays w/2 inside the edge (interpolated signed distance)
        inner = np.clip(signed - 0.5 * w_px, 0.0, 1.0)
        runs = _fill(solid, inner, FILL_SPACING * w_px, params.angle, min_run)
        fills = [to_line(a, b) for a, b in runs]
        if budget is not None:
            depth, k = _fine_signed(grey_raw, solid)
            # steep ramp: a budget fill line's centre is inked where the fine depth
            # exceeds the inset, whatever the line's threshold
            fine = np.clip((depth - BUDGET_FILL_INSET * w_px) * 1e3, 0.0, 1.0)

    def lines(gain: float) -> list[Stroke]:
        """Full gain: the filled shapes' contours and fill lines, and the tone. Below it
        (a length budget) the filled shapes lose their contour and their fill lines reach
        the edge instead (centres :data:`BUDGET_FILL_INSET` w inside it, spaced
        :data:`BUDGET_FILL_SPACING` / g), the tone lines stand :math:`1 / g^a` farther
        apart (a = :data:`BUDGET_SPREAD`) and the paper is left where the darkness is
        below :math:`1 - g^{1-a} (1 - d_{paper})`."""
        out: list[Stroke] = []
        solids: list[Stroke] = []
        if gain >= 1.0:
            out, solids = list(contours), fills
            spread, toned = 1.0, dark > 0.0
        else:
            if gain <= 0.0:
                return out
            if signed is not None:
                spacing = BUDGET_FILL_SPACING * w_px / gain
                runs = _fill(solid, fine, spacing, params.angle, min_run, k)
                solids = [to_line(a, b) for a, b in runs]
            spread = gain**BUDGET_SPREAD
            toned = dark >= 1.0 - gain ** (1.0 - BUDGET_SPREAD) * (1.0 - PAPER_DARKNESS)
        for f, f_raw, theta, spacing, _ in families:
            f = np.where(toned, f, 0.0)
            if not np.any(f > 0.02):
                continue
            runs = _family(f, f_raw, -theta, spacing / spread, min_run, 0.5 * w_px)
            out += [to_line(a, b) for a, b in runs]
        return out + solids

    strokes = lines(1.0)
    if budget is not None and _length(strokes) > budget:
        strokes = _within(lines, float(budget))
        if not strokes:
            raise NothingToDrawError(
                f"hatch length budget {float(budget):.3g} m is too small to draw a line",
                picture.path,
            )
    if not strokes:
        raise NothingToDrawError("picture too light to hatch", picture.path)
    return strokes


def _fine_signed(
    dark: NDArray[np.float64], solid: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], int]:
    """Depth inside the filled shapes' edge [source px] found at k times the resolution
    (k = :data:`FINE_EDGE`, fewer for big pictures): the darkness upsampled bilinearly,
    blurred by half a source pixel, at least 1/2, within the (upsampled) shapes. The
    mask's own edge is a staircase of whole pixels, and fill lines ending on it end up to
    half a pixel off at a slant. Inside it equals :func:`signed_distance`; outside it is
    just negative (-1/2 fine pixel): only depths >= 0 are asked for, and one distance
    transform instead of two halves the cost. Returns (depth, k)."""
    k = max(1, min(FINE_EDGE, int(math.sqrt(_FINE_PIXELS / dark.size))))
    if k > 1:
        fine = ndimage.zoom(dark, k, order=1, grid_mode=True, mode="nearest")
        fine = ndimage.gaussian_filter(fine, 0.5 * k)
        mask = (fine >= 0.5) & ndimage.zoom(solid, k, order=0, grid_mode=True, mode="nearest")
    else:
        mask = solid
    return (ndimage.distance_transform_edt(mask) - 0.5) / k, k


def _fill(
    solid: NDArray[np.bool_],
    inner: NDArray[np.float64],
    spacing: float,
    angle: float,
    min_run: float,
    raw_scale: int = 1,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Fill lines of the filled shapes ``solid`` at ``spacing`` [px] at canvas ``angle`` +
    90 deg, their centres where ``inner`` (``raw_scale`` times finer than ``solid``)
    exceeds half the line's threshold, their ends not shortened. Image-space runs."""
    return _family(
        solid.astype(np.float64),
        inner,
        -(angle + math.pi / 2),
        spacing,
        min_run,
        0.0,
        solid,
        raw_scale,
    )
