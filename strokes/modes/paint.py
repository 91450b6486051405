r"""``paint``: painterly colour strokes, after Hertzmann (1998), "Painterly rendering
with curved brush strokes of multiple sizes", SIGGRAPH.

1. The picture is quantised to K colours (k-means, seeded): a label map
   :math:`\ell(p)` and its quantised image :math:`Q(p) = c_{\ell(p)}`. Colours close to
   the white canvas are not painted. Each pixel knows its depth
   :math:`\rho(p)` inside its colour region (Euclidean distance transform).
2. For each brush radius :math:`R_1 > R_2 > \dots` (widths ``options["widths"]``,
   default 4, 2 and 1 times the brush width, which defaults to :data:`PAINT_WIDTH`
   here), on a grid of step :math:`f_g R` every cell
   whose mean error :math:`D = \|Q - \mathrm{canvas}\|` exceeds T starts a stroke at its
   worst pixel where the brush fits, :math:`\rho \ge f_\rho R` (no constraint for the
   finest brush), in that pixel's colour c.
3. A stroke grows in steps of R normal to the luminance gradient of the picture blurred
   with :math:`\sigma = f_\sigma R`. The gradient orientation is taken from the
   structure tensor :math:`J = G_{R/2} * (\nabla L \nabla L^T)`,
   :math:`\phi = \tfrac12 \operatorname{atan2}(2 J_{uv}, J_{uu} - J_{vv})`, which is
   Hertzmann's gradient where that is strong and stays defined along the middle of thin
   lines; :math:`d_i = \pm(-\sin\phi, \cos\phi)` with the sign that keeps
   :math:`d_i \cdot d_{i-1} \ge 0`, filtered :math:`d_i \leftarrow f_c d_i + (1 - f_c) d_{i-1}`;
   where the picture is flat it goes on straight. It stops after ``max_steps``, on
   leaving its colour region (or where the brush no longer fits), or, past
   ``min_steps``, where the canvas already has its colour:
   :math:`\|Q - \mathrm{canvas}\| < \|Q - c\|` (Hertzmann's test with Q as reference).
4. All strokes of a size are grown at once (vectorised) against the canvas as it was
   before that size, then painted in random order; the next, finer size corrects it.

Because strokes stay inside their colour's region, colours barely overlap and can be
painted one after the other: layers are colours (lightest first), and within a layer
strokes go coarse to fine, so the robot washes its brush once per colour.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from scipy import ndimage
from scipy.cluster.vq import kmeans2

from ..errors import ModeError, NothingToDrawError
from ..geometry import smooth
from ..picture import Picture
from ..types import Stroke
from .base import ModeParams, place

__all__ = ["run", "quantize", "PaintStyle", "PAINT_WIDTH"]

#: finest brush of the paint mode when no width is given [m]
PAINT_WIDTH = 4e-3

log = logging.getLogger(__name__)

FArray = NDArray[np.float64]


class PaintStyle:
    """Hertzmann's style constants ("impressionist" defaults, T scaled to [0, 1] RGB)."""

    error_threshold = 0.1  # T
    blur_factor = 0.5  # f_sigma
    fit_factor = 0.6  # f_rho
    curvature = 1.0  # f_c
    grid_factor = 1.0  # f_g
    min_steps = 4
    max_steps = 16
    white_distance = 0.08  # colours this close to white are the canvas itself


def _hex(rgb: FArray) -> str:
    r, g, b = (int(round(float(c) * 255)) for c in np.clip(rgb, 0, 1))
    return f"#{r:02x}{g:02x}{b:02x}"


def quantize(rgb: FArray, k: int, seed: int = 0, samples: int = 20000) -> FArray:
    """K representative colours (k-means++ on a seeded pixel sample), near-duplicates
    merged, sorted light to dark by luminance. Returns (K', 3) in [0, 1]."""
    if k < 1:
        raise ModeError(f"colors must be at least 1, got {k}")
    pixels = rgb.reshape(-1, 3).astype(np.float64)
    rng = np.random.default_rng(seed)
    if len(pixels) > samples:
        pixels = pixels[rng.choice(len(pixels), samples, replace=False)]
    distinct = np.unique(np.round(pixels, 3), axis=0)
    if len(distinct) <= k:
        centres = distinct
    else:
        centres, _ = kmeans2(pixels, k, minit="++", seed=rng)
    merged: list[FArray] = []
    for c in centres:
        if all(np.linalg.norm(c - m) > 0.04 for m in merged):
            merged.append(c)
    palette = np.array(merged)
    lum = palette @ np.array([0.299, 0.587, 0.114])
    return palette[np.argsort(-lum, kind="stable")]


def _bilinear(image: FArray, u: FArray, v: FArray) -> FArray:
    """Sample (H, W) or (H, W, C) at float pixel positions, clamped to the border."""
    h, w = image.shape[:2]
    u = np.clip(u, 0, w - 1.001)
    v = np.clip(v, 0, h - 1.001)
    u0, v0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    fu, fv = u - u0, v - v0
    if image.ndim == 3:
        fu, fv = fu[:, None], fv[:, None]
    a = image[v0, u0] * (1 - fu) + image[v0, u0 + 1] * fu
    b = image[v0 + 1, u0] * (1 - fu) + image[v0 + 1, u0 + 1] * fu
    return np.asarray(a * (1 - fv) + b * fv)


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


def _grow(
    starts: NDArray[np.int64],
    labels: NDArray[np.int64],
    depth: FArray,
    colors: FArray,
    lum: FArray,
    canvas: FArray,
    radius: float,
    fit: float,
    default_dir: FArray,
    style: type[PaintStyle],
) -> tuple[FArray, NDArray[np.int64]]:
    """Grow all strokes at once. Returns control points (steps+1, N, 2) as (u, v) and
    the number of points of each stroke."""
    # stroke tangents from the structure tensor J = G * (grad L grad L^T): its major
    # eigenvector is the gradient orientation, defined at ridges too (a thin line's middle)
    lum32 = lum.astype(np.float32)
    gu = ndimage.sobel(lum32, axis=1)
    gv = ndimage.sobel(lum32, axis=0)
    sigma = max(1.0, 0.5 * radius)
    juu = ndimage.gaussian_filter(gu * gu, sigma, truncate=3.0)
    juv = ndimage.gaussian_filter(gu * gv, sigma, truncate=3.0)
    jvv = ndimage.gaussian_filter(gv * gv, sigma, truncate=3.0)
    theta = 0.5 * np.arctan2(2 * juv, juu - jvv)
    strength = np.sqrt(np.hypot(juu - jvv, 2 * juv))  # lambda_1 - lambda_2
    tan_u, tan_v = -np.sin(theta), np.cos(theta)
    h, w = lum.shape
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
        u, v = pos[:, 0], pos[:, 1]
        if i > style.min_steps:
            done = np.linalg.norm(_bilinear(canvas, u, v) - colors, axis=1) < 0.05
            active &= ~done
        if not active.any():
            break
        iu = np.clip(np.rint(u).astype(np.int64), 0, w - 1)
        iv = np.clip(np.rint(v).astype(np.int64), 0, h - 1)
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
        inside &= (labels[ni, nj] == label) & (depth[ni, nj] >= fit)
        active &= inside
        pos = np.where(active[:, None], nxt, pos)
        last = np.where(active[:, None], d, last)
        has_last |= active
        pts[i] = pos
        count += active
    return pts, count


def run(picture: Picture, params: ModeParams) -> list[Stroke]:
    """Painterly strokes in K colours, in canvas metres."""
    placement = place(picture.box, params)
    finest = PAINT_WIDTH if params.width is None else params.width
    default = (4 * finest, 2 * finest, finest)
    widths = tuple(sorted(params.option("widths", default), reverse=True))
    if not widths or min(widths) <= 0:
        raise ModeError(f"paint widths must be positive, got {widths}")
    style = PaintStyle
    rng = np.random.default_rng(params.seed)
    source = np.asarray(picture.rgb, dtype=np.float64)
    palette = quantize(source, params.colors, params.seed)
    paintable = np.linalg.norm(palette - 1.0, axis=1) > style.white_distance
    h, w = source.shape[:2]
    smooth_src = ndimage.gaussian_filter(source.astype(np.float32), sigma=(1.0, 1.0, 0))
    labels = _labels(smooth_src, palette)
    quantised = palette[labels]
    depth = np.zeros((h, w))
    for k in range(len(palette)):
        region = labels == k
        if region.any():
            depth[region] = ndimage.distance_transform_edt(region)[region]
    lum_src = (source @ np.array([0.299, 0.587, 0.114])).astype(np.float32)
    canvas_img = Image.new("RGB", (w, h), "white")
    canvas = np.ones_like(source)
    theta = -params.angle
    default_dir = np.array([math.cos(theta), math.sin(theta)])
    made: list[tuple[int, float, FArray]] = []  # (palette index, width [m], points (u, v))
    for level, width in enumerate(widths):
        radius = max(0.75, 0.5 * placement.length_to_source(width))
        fit = 0.0 if level == len(widths) - 1 else style.fit_factor * radius
        diff = np.linalg.norm(quantised - canvas, axis=2)
        diff[depth < fit] = 0.0  # the brush does not fit there: leave it to finer ones
        diff[~paintable[labels]] = 0.0
        starts = _starts(
            diff, max(1, int(round(style.grid_factor * radius))), style.error_threshold
        )
        if len(starts) == 0:
            continue
        starts = starts[diff[starts[:, 0], starts[:, 1]] > 0]
        if len(starts) == 0:
            continue
        index = labels[starts[:, 0], starts[:, 1]]
        lum = ndimage.gaussian_filter(lum_src, sigma=style.blur_factor * radius, truncate=3.0)
        pts, count = _grow(
            starts, labels, depth, palette[index], lum, canvas, radius, fit, default_dir, style
        )
        order = rng.permutation(len(starts))
        draw = ImageDraw.Draw(canvas_img)
        px_width = max(1, int(round(2 * radius)))
        for k in order:
            line = pts[: count[k], k]
            colour = tuple(int(round(c * 255)) for c in palette[index[k]])
            if count[k] >= 2:
                draw.line([tuple(p) for p in line], fill=colour, width=px_width, joint="curve")
            for p in (line[0], line[-1]):
                draw.ellipse(
                    [p[0] - radius, p[1] - radius, p[0] + radius, p[1] + radius], fill=colour
                )
            if count[k] >= 2:
                made.append((int(index[k]), width, line))
        canvas = np.asarray(canvas_img, dtype=np.float64) / 255.0
        log.debug("paint: width %.1f mm, %d strokes", width * 1e3, len(order))
    if not made:
        raise NothingToDrawError("nothing to paint (picture is canvas-white)", picture.path)
    used = sorted({i for i, _, _ in made})
    layer_of = {i: rank for rank, i in enumerate(used)}
    strokes = []
    for i, width, line in made:
        pts = placement.to_canvas(smooth(line, 1))
        strokes.append(Stroke(pts, width, _hex(palette[i]), layer_of[i]))
    strokes.sort(key=lambda s: (s.layer, -s.width))
    return strokes


def _labels(rgb: FArray, palette: FArray) -> NDArray[np.int64]:
    """Nearest palette colour of every pixel, then a 3x3 majority clean-up."""
    d = ((rgb[:, :, None, :] - palette[None, None]) ** 2).sum(axis=3)
    labels = np.argmin(d, axis=2)
    if len(palette) > 1:
        votes = np.stack(
            [
                ndimage.uniform_filter((labels == k).astype(np.float32), 3)
                for k in range(len(palette))
            ]
        )
        labels = np.argmax(votes, axis=0)
    return labels.astype(np.int64)
