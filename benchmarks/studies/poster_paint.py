r"""``paint``: colour strokes in the cell's paints, placed against the rendered canvas,
after Hertzmann (1998), "Painterly rendering with curved brush strokes of multiple
sizes", SIGGRAPH.

1. The target: the picture posterised to the pots plus the paper in CIELAB
   (:func:`strokes.palette.posterize`, CIEDE2000), a label map :math:`\ell(p)`, 0 = paper.
   Only the pots are painted; near-white areas are left to the paper. Colours are painted
   light under dark: each pot has a rank by CIELAB lightness and the painted canvas is the
   rank map :math:`C(p) = \max` rank of the strokes covering p (a later, darker layer
   covers an earlier one), which does not depend on the order strokes are placed in.
2. The per-pixel error is the CIEDE2000 between target and canvas colours,
   :math:`E(p) = \Delta E_{00}(c_{\ell(p)}, c_{C(p)})` (a table of the palette's pairwise
   distances). A stroke of colour k may cover region k and regions of darker colours
   (painted later, over it) but never lighter ones or the paper: its centre keeps a
   distance :math:`\rho_k(p) \ge f R` from them (Euclidean distance transform), f = 1 for
   every brush but the finest (f = 1/2 there, so thin features still get paint).
3. Brush widths come from the brush model (:class:`strokes.brush.BrushSpec`): the widest
   press, halving down to the finest (``width``, default :data:`PAINT_WIDTH`); no width
   outside the brush's range is ever asked. Coarse to fine, on a grid of step R (strokes
   overlap by half a footprint), every cell whose mean error exceeds T starts a stroke at
   its worst pixel.
4. A stroke grows in steps of R normal to the luminance gradient (structure tensor
   :math:`J = G_{R/2} * (\nabla L \nabla L^T)`,
   :math:`\phi = \tfrac12 \operatorname{atan2}(2 J_{uv}, J_{uu} - J_{vv})`, Hertzmann's
   curved strokes), its direction low-pass filtered, until ``max_steps``, leaving what it
   may cover, or, past ``min_steps``, reaching canvas that already has its colour.
5. Each candidate is scored on the canvas it would change: the share of its centre line
   where the canvas is still wrong. Strokes below :attr:`PaintStyle.min_gain` change
   little and are dropped; the rest are rendered into the canvas as the brush paints
   them (round footprint of the stroke's width). A level stops the loop when the error
   left is under :attr:`PaintStyle.stop_error`, or the stroke budget is spent.

Layers are colours, lightest first; within a layer strokes go coarse to fine, so the robot
washes its brush once per colour.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from strokes.errors import ModeError, NothingToDrawError
from strokes.footprint import MIN_RADIUS_PX, sweep_pixels
from strokes.geometry import smooth
from strokes.modes.base import ModeParams, place
from strokes.palette import (
    PAPER,
    choose_posterising_pots,
    delta_e,
    hex_to_rgb,
    posterize,
    to_lab,
)
from strokes.picture import Picture, resampled
from strokes.types import Stroke

__all__ = ["run", "PaintStyle", "PAINT_WIDTH"]

#: finest brush of the paint mode when no width is given [m]
PAINT_WIDTH = 2e-3

log = logging.getLogger(__name__)

FArray = NDArray[np.float64]
IArray = NDArray[np.int64]


class PaintStyle:
    """Style constants (Hertzmann's "impressionist" ones, T in CIEDE2000 units)."""

    error_threshold = 4.0  # T: mean CIEDE2000 of a grid cell that starts a stroke
    blur_factor = 0.5  # f_sigma
    curvature = 1.0  # f_c
    min_steps = 3
    max_steps = 16
    min_gain = 0.3  # share of the centre line that must still be wrong
    stop_error = 0.5  # mean CIEDE2000 left at which the loop stops
    max_strokes = 8000  # stroke budget


def _starts(diff: FArray, grid: int, threshold: float) -> NDArray[np.int64]:
    """Worst pixel (v, u) of every grid cell whose mean error exceeds ``threshold``."""
    h, w = diff.shape
    gh, gw = math.ceil(h / grid), math.ceil(w / grid)
    padded = np.zeros((gh * grid, gw * grid))
    padded[:h, :w] = diff
    cells = padded.reshape(gh, grid, gw, grid).transpose(0, 2, 1, 3).reshape(gh, gw, grid * grid)
    area = np.zeros((gh * grid, gw * grid))
    area[:h, :w] = 1.0
    counts = area.reshape(gh, grid, gw, grid).sum(axis=(1, 3))
    mean = cells.sum(axis=2) / np.maximum(counts, 1)
    ci, cj = np.nonzero(mean > threshold)
    worst = np.argmax(cells[ci, cj], axis=1)
    return np.column_stack([ci * grid + worst // grid, cj * grid + worst % grid])


def _tangents(lum: FArray, radius: float) -> tuple[FArray, FArray, FArray]:
    """Stroke tangent field (u, v components) and its strength from the structure tensor
    :math:`J = G_{R/2} * (\\nabla L \\nabla L^T)`: the major eigenvector is the gradient
    orientation, defined at ridges too (a thin line's middle); strokes go across it."""
    lum32 = lum.astype(np.float32)
    gu = ndimage.sobel(lum32, axis=1)
    gv = ndimage.sobel(lum32, axis=0)
    sigma = max(1.0, 0.5 * radius)
    juu = ndimage.gaussian_filter(gu * gu, sigma, truncate=3.0)
    juv = ndimage.gaussian_filter(gu * gv, sigma, truncate=3.0)
    jvv = ndimage.gaussian_filter(gv * gv, sigma, truncate=3.0)
    theta = 0.5 * np.arctan2(2 * juv, juu - jvv)
    strength = np.sqrt(np.hypot(juu - jvv, 2 * juv))  # lambda_1 - lambda_2
    return -np.sin(theta), np.cos(theta), strength


def _grow(
    starts: IArray,
    labels: IArray,
    room: FArray,
    rank: IArray,
    canvas: IArray,
    field: tuple[FArray, FArray, FArray],
    radius: float,
    fit: float,
    default_dir: FArray,
    style: type[PaintStyle],
) -> tuple[FArray, IArray]:
    """Grow all strokes at once. ``room[k]`` is how far colour k's footprint centre may be
    from what it must not cover. Returns control points (steps+1, N, 2) as (u, v) and the
    number of points of each stroke."""
    tan_u, tan_v, strength = field
    h, w = labels.shape
    n = len(starts)
    label = labels[starts[:, 0], starts[:, 1]]
    pos = starts[:, ::-1].astype(np.float64)  # (u, v)
    pts = np.empty((style.max_steps + 1, n, 2))
    pts[0] = pos
    count = np.ones(n, dtype=np.int64)
    last = np.tile(default_dir, (n, 1))
    has_last = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    for i in range(1, style.max_steps + 1):
        iu = np.clip(np.rint(pos[:, 0]).astype(np.int64), 0, w - 1)
        iv = np.clip(np.rint(pos[:, 1]).astype(np.int64), 0, h - 1)
        if i > style.min_steps:
            # Hertzmann's stop: the canvas here already shows this colour (or a darker
            # one that will cover it)
            active &= canvas[iv, iu] < rank[label]
        if not active.any():
            break
        d = np.column_stack([tan_u[iv, iu], tan_v[iv, iu]])
        flat = strength[iv, iu] < 1e-4
        d[flat] = last[flat]
        flip = has_last & (np.sum(d * last, axis=1) < 0)
        d[flip] *= -1
        d = style.curvature * d + (1 - style.curvature) * last
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        nxt = pos + radius * d
        inside = (nxt[:, 0] >= 0) & (nxt[:, 0] <= w - 1) & (nxt[:, 1] >= 0) & (nxt[:, 1] <= h - 1)
        ni = np.clip(np.rint(nxt[:, 1]).astype(np.int64), 0, h - 1)
        nj = np.clip(np.rint(nxt[:, 0]).astype(np.int64), 0, w - 1)
        inside &= (labels[ni, nj] == label) & (room[label, ni, nj] >= fit)
        active &= inside
        pos = np.where(active[:, None], nxt, pos)
        last = np.where(active[:, None], d, last)
        has_last |= active
        pts[i] = pos
        count += active
    return pts, count


def _wrong_share(line: FArray, canvas: IArray, want: int) -> float:
    """Share of the stroke's centre line (sampled every pixel) where the canvas does not
    yet show colour rank ``want`` or darker: what painting the stroke would still fix."""
    seg = np.diff(line, axis=0)
    n = max(2, int(np.ceil(np.sum(np.hypot(seg[:, 0], seg[:, 1])))) + 1)
    t = np.linspace(0.0, len(line) - 1.0, n)
    i = np.minimum(t.astype(np.int64), len(line) - 2)
    p = line[i] + (t - i)[:, None] * (line[i + 1] - line[i])
    h, w = canvas.shape
    u = np.clip(np.rint(p[:, 0]).astype(np.int64), 0, w - 1)
    v = np.clip(np.rint(p[:, 1]).astype(np.int64), 0, h - 1)
    return float(np.mean(canvas[v, u] < want))


def _paint_level(canvas: IArray, lines: list[tuple[int, FArray]], radius: float) -> IArray:
    """The canvas after painting ``lines`` (rank, (u, v) points) with round footprints of
    the given radius, as the brush paints them; a pixel keeps the darkest rank on it."""
    out = canvas.copy()
    for rank, line in lines:
        # lines are in pixel-centre coordinates; the sweep puts pixel edges at integers
        hit = sweep_pixels(out.shape, line + 0.5, max(radius, MIN_RADIUS_PX))
        out[hit] = np.maximum(out[hit], rank)
    return out


def _working_copy(picture: Picture, params: ModeParams, finest: float) -> Picture:
    """The picture resampled so that a pixel is about a quarter of the finest brush on
    the canvas (finer detail than that cannot be painted; a 1024 px photo on A4 has
    0.27 mm pixels, 7 per 2 mm brush), never upsampled."""
    scale = place(picture.box, params).scale  # canvas metres per picture pixel
    factor = scale / (0.25 * finest)
    if factor >= 0.8:
        return picture
    return resampled(picture, factor)


def _widths(params: ModeParams) -> tuple[float, ...]:
    spec = params.brush_spec
    given = params.option("widths", None)
    if given is None:
        finest = PAINT_WIDTH if params.width is None else params.width
        return spec.ladder(spec.check(finest, "paint width"))
    widths = tuple(sorted((float(x) for x in given), reverse=True))
    if not widths:
        raise ModeError("paint widths must not be empty")
    return tuple(spec.check(x, "paint width") for x in widths)


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Colour strokes in the palette's pots, in canvas metres."""
    widths = _widths(params)
    picture = _working_copy(picture, params, widths[-1])
    placement = place(picture.box, params)
    style = PaintStyle
    source = np.asarray(picture.rgb, dtype=np.float64)
    pots = choose_posterising_pots(source, params.palette, params.colors)
    labels = posterize(source, pots)
    colours = [PAPER, *pots]
    lab = to_lab(hex_to_rgb(colours))
    # paint order light -> dark; rank 0 is the paper, never painted
    by_light = [0] + sorted(range(1, len(colours)), key=lambda k: -lab[k, 0])
    rank = np.empty(len(colours), dtype=np.int64)
    rank[by_light] = np.arange(len(colours))
    colour_of_rank = np.array(by_light)
    dist = delta_e(lab[:, None, :], lab[None, :, :])  # (K+1, K+1) CIEDE2000 table
    target_rank = rank[labels]
    # room[k]: distance to the nearest pixel colour k must not cover (lighter or paper)
    room = np.stack(
        [
            ndimage.distance_transform_edt(target_rank >= rank[k]).astype(np.float32)
            if k
            else np.zeros(labels.shape, np.float32)
            for k in range(len(colours))
        ]
    )
    lum_src = (source @ np.array([0.299, 0.587, 0.114])).astype(np.float32)
    canvas = np.zeros(labels.shape, dtype=np.int64)  # rank map, 0 = paper
    theta = -params.angle
    default_dir = np.array([math.cos(theta), math.sin(theta)])
    made: list[tuple[int, float, FArray]] = []  # (palette index, width [m], points (u, v))
    for level, width in enumerate(widths):
        error = dist[labels, colour_of_rank[canvas]]
        if error.mean() < style.stop_error or len(made) >= style.max_strokes:
            break
        radius = max(0.75, 0.5 * placement.length_to_source(width))
        fit = (0.5 if level == len(widths) - 1 else 1.0) * radius
        error[np.take_along_axis(room, labels[None], 0)[0] < fit] = 0.0
        starts = _starts(error, max(1, int(round(radius))), style.error_threshold)
        starts = starts[error[starts[:, 0], starts[:, 1]] > 0]
        if len(starts) == 0:
            continue
        # worst first, so the budget goes where the error is
        starts = starts[np.argsort(-error[starts[:, 0], starts[:, 1]], kind="stable")]
        starts = starts[: style.max_strokes - len(made)]
        lum = ndimage.gaussian_filter(lum_src, sigma=style.blur_factor * radius, truncate=3.0)
        field = _tangents(lum, radius)
        pts, count = _grow(
            starts, labels, room, rank, canvas, field, radius, fit, default_dir, style
        )
        index = labels[starts[:, 0], starts[:, 1]]
        kept: list[tuple[int, FArray]] = []
        for k in range(len(starts)):
            line = pts[: count[k], k]
            want = int(rank[index[k]])
            if count[k] >= 2 and _wrong_share(line, canvas, want) >= style.min_gain:
                kept.append((want, line))
                made.append((int(index[k]), width, line))
        canvas = _paint_level(canvas, kept, radius)
        log.debug(
            "paint: width %.1f mm, %d of %d strokes, mean error %.2f -> %.2f",
            width * 1e3,
            len(kept),
            len(starts),
            float(error.mean()),
            float(dist[labels, colour_of_rank[canvas]].mean()),
        )
    if not made:
        raise NothingToDrawError("nothing to paint (picture is paper-white)", picture.path)
    used = sorted({int(rank[i]) for i, _, _ in made})
    layer_of = {r: n for n, r in enumerate(used)}  # consecutive layers, light to dark
    strokes = [
        Stroke(placement.to_canvas(smooth(line, 1)), width, colours[i], layer_of[int(rank[i])])
        for i, width, line in made
    ]
    strokes.sort(key=lambda s: (s.layer, -s.width))
    return strokes
