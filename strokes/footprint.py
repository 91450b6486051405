r"""The brush's footprint on a raster: the pixels a round footprint covers as it sweeps a path.

One exact rasteriser for every place that paints strokes onto pixels (the drawing's
rendering :func:`strokes.render`, the painting of the planned trajectory in
``preview.png``, the canvases paint and sketch modes place strokes against), so that
a stroke and the trajectory that paints it render alike and at the width the brush
paints (PIL's ``ImageDraw`` does not: its wide lines are thinner at oblique angles and its
ellipses a pixel wider than their box; ``tests/strokes/test_render.py``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .canvas import to_linear, to_srgb
from .kernels import logged

__all__ = ["sweep_pixels", "paint_sweep", "paint_segments", "downsample", "MIN_RADIUS_PX"]

#: pixel tests per vectorised chunk in :func:`sweep_pixels` (memory ~ 40 bytes each)
_BUDGET = 1_000_000


Pixels = tuple[NDArray[np.intp], NDArray[np.intp]]


def sweep_pixels(
    shape: tuple[int, int],
    uv: NDArray[np.float64],
    radius: NDArray[np.float64] | float,
    compiled: bool = False,
) -> Pixels:
    r"""The pixels a round footprint covers as it sweeps along a polyline.

    ``uv``: (N, 2) points in pixel units (u right, v down; pixel (i, j) is the square
    :math:`[j, j+1) \times [i, i+1)`, its centre at :math:`(j + 1/2, i + 1/2)`);
    ``radius``: (N,) footprint radius at each point [px], linear in between. A pixel is
    painted when its centre :math:`p` lies within the footprint of some point of the path:
    on a segment :math:`a + t (b - a)`, :math:`t \in [0, 1]`, with :math:`t^*` the
    projection of :math:`p`, :math:`|p - a - t^* (b - a)| \le r(t^*)`, or within the end
    discs :math:`|p - a| \le r_a`, :math:`|p - b| \le r_b` (exact for a constant width:
    a capsule per segment, round joints and caps).

    Returns ``(rows, cols)``: the covered pixels of the ``shape`` = (H, W) canvas (a
    pixel may appear more than once), for ``canvas[rows, cols] = ...``.

    ``compiled``: test the pixels with the numba kernel (:func:`_chunk_compiled`) rather than
    numpy's arrays (:func:`_chunk_numpy`): the same pixels in the same order (the same
    floating-point operations on each pixel), faster on large jobs; numba's first use in a
    process has a start-up cost (its typing context, loading the cached kernel), so it pays
    only on large jobs or where numba already ran.
    """
    chunk = _chunk_compiled if compiled else _chunk_numpy
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(pts),)).astype(np.float64)
    none = (np.zeros(0, np.intp), np.zeros(0, np.intp))
    if len(pts) == 0:
        return none
    if len(pts) == 1:
        pts, rad = np.repeat(pts, 2, axis=0), np.repeat(rad, 2)
    rmax = float(rad.max())
    h, w = shape
    c0 = max(int(math.floor(pts[:, 0].min() - rmax)) - 1, 0)
    r0 = max(int(math.floor(pts[:, 1].min() - rmax)) - 1, 0)
    c1 = min(int(math.ceil(pts[:, 0].max() + rmax)) + 1, w)
    r1 = min(int(math.ceil(pts[:, 1].max() + rmax)) + 1, h)
    if c1 <= c0 or r1 <= r0:
        return none
    found_rows: list[NDArray[np.intp]] = []
    found_cols: list[NDArray[np.intp]] = []
    # long segments are cut into pieces about a footprint long, so that each piece's
    # bounding box stays small (work ~ length x width, not length^2)
    a, b, ra, rb = pts[:-1], pts[1:], rad[:-1], rad[1:]
    piece = max(2.0 * rmax, 2.0)
    n = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / piece), 1).astype(int)
    seg = np.repeat(np.arange(len(a)), n)
    frac = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    t0, t1 = frac / n[seg], (frac + 1) / n[seg]
    d = b[seg] - a[seg]
    pa, pb = a[seg] + t0[:, None] * d, a[seg] + t1[:, None] * d
    qa = ra[seg] + t0 * (rb[seg] - ra[seg])
    qb = ra[seg] + t1 * (rb[seg] - ra[seg])
    # pieces sorted by box size, processed in chunks of about _BUDGET pixel tests
    size = np.ceil(np.abs(pb - pa).max(axis=1) + 2 * np.maximum(qa, qb)).astype(int) + 2
    order = np.argsort(size, kind="stable")
    sizes = size[order]
    start = 0
    while start < len(order):
        count = max(1, min(len(order) - start, _BUDGET // int(sizes[start]) ** 2))
        while count > 1 and count * int(sizes[start + count - 1]) ** 2 > _BUDGET:
            count //= 2
        idx = order[start : start + count]
        s = int(sizes[start + count - 1])
        start += count
        A, B, RA, RB = pa[idx], pb[idx], qa[idx], qb[idx]
        lo = np.floor(np.minimum(A, B) - np.maximum(RA, RB)[:, None]).astype(int)
        rows, cols = chunk(A, B, RA, RB, lo, s, h, w)
        found_rows.append(rows)
        found_cols.append(cols)
    return np.concatenate(found_rows), np.concatenate(found_cols)


def _chunk_numpy(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    RA: NDArray[np.float64],
    RB: NDArray[np.float64],
    lo: NDArray[np.intp],
    s: int,
    h: int,
    w: int,
) -> Pixels:
    """The pixels of the ``s`` x ``s`` boxes from ``lo`` (P, 2) that pieces ``A -> B`` with
    radii ``RA -> RB`` cover, in piece, row, column order; inside the ``(h, w)`` canvas."""
    grid = np.arange(s) + 0.5
    px = (lo[:, 0, None] + grid)[:, None, :]  # (P, 1, s) pixel centre u
    py = (lo[:, 1, None] + grid)[:, :, None]  # (P, s, 1) pixel centre v
    D = B - A
    L2 = np.maximum((D**2).sum(axis=1), 1e-12)[:, None, None]
    dx, dy = px - A[:, 0, None, None], py - A[:, 1, None, None]
    t = np.clip((dx * D[:, 0, None, None] + dy * D[:, 1, None, None]) / L2, 0.0, 1.0)
    r = RA[:, None, None] + t * (RB - RA)[:, None, None]
    ex, ey = dx - t * D[:, 0, None, None], dy - t * D[:, 1, None, None]
    inside = ex * ex + ey * ey <= r * r
    inside |= dx * dx + dy * dy <= (RA * RA)[:, None, None]
    fx, fy = px - B[:, 0, None, None], py - B[:, 1, None, None]
    inside |= fx * fx + fy * fy <= (RB * RB)[:, None, None]
    k, i, j = np.nonzero(inside)
    rows, cols = lo[k, 1] + i, lo[k, 0] + j
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    return rows[ok], cols[ok]


def _chunk_compiled(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    RA: NDArray[np.float64],
    RB: NDArray[np.float64],
    lo: NDArray[np.intp],
    s: int,
    h: int,
    w: int,
) -> Pixels:
    """:func:`_chunk_numpy` pixel by pixel in compiled code (one count pass, one fill)."""
    kernel = _kernel()
    args = (
        np.ascontiguousarray(A, np.float64),
        np.ascontiguousarray(B, np.float64),
        np.ascontiguousarray(RA, np.float64),
        np.ascontiguousarray(RB, np.float64),
        np.ascontiguousarray(lo, np.int64),
        s,
        h,
        w,
    )
    n = kernel(*args, np.zeros(0, np.intp), np.zeros(0, np.intp))
    rows, cols = np.empty(n, np.intp), np.empty(n, np.intp)
    kernel(*args, rows, cols)
    return rows, cols


@functools.cache
def _kernel() -> Callable[..., int]:
    """The compiled pixel test (numba, cached on disk; imported on first use). No fast-math:
    each operation rounds as numpy's does, so the tests agree bit for bit."""
    import numba as nb

    @nb.njit(cache=True, nogil=True)
    def kernel(A, B, RA, RB, lo, s, h, w, rows, cols):
        fill = len(rows) > 0
        n = 0
        for k in range(A.shape[0]):
            a0, a1, b0, b1 = A[k, 0], A[k, 1], B[k, 0], B[k, 1]
            ra, rb = RA[k], RB[k]
            d0, d1 = b0 - a0, b1 - a1
            L2 = max(d0 * d0 + d1 * d1, 1e-12)
            dr, ra2, rb2 = rb - ra, ra * ra, rb * rb
            for i in range(s):
                py = lo[k, 1] + (i + 0.5)
                row = lo[k, 1] + i
                for j in range(s):
                    px = lo[k, 0] + (j + 0.5)
                    dx, dy = px - a0, py - a1
                    t = min(max((dx * d0 + dy * d1) / L2, 0.0), 1.0)
                    r = ra + t * dr
                    ex, ey = dx - t * d0, dy - t * d1
                    inside = ex * ex + ey * ey <= r * r
                    if not inside:
                        inside = dx * dx + dy * dy <= ra2
                    if not inside:
                        fx, fy = px - b0, py - b1
                        inside = fx * fx + fy * fy <= rb2
                    col = lo[k, 0] + j
                    if inside and row >= 0 and row < h and col >= 0 and col < w:
                        if fill:
                            rows[n] = row
                            cols[n] = col
                        n += 1
        return n

    return logged(kernel, "strokes.footprint: the pixel test")


#: the thinnest footprint rendered [px]: a one pixel wide line stays connected
MIN_RADIUS_PX = 0.5


def paint_sweep(
    canvas: NDArray[np.uint8],
    uv: NDArray[np.float64],
    radius: NDArray[np.float64] | float,
    colour: tuple[int, int, int],
    compiled: bool = False,
) -> None:
    """Paint :func:`sweep_pixels` of the polyline into the (H, W, 3) ``canvas`` in place."""
    hit = sweep_pixels(canvas.shape[:2], uv, np.maximum(radius, MIN_RADIUS_PX), compiled)
    canvas[hit] = colour


def paint_segments(
    canvas: NDArray[np.floating],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    radius: NDArray[np.float64],
    values: NDArray[np.floating],
) -> None:
    r"""Paint many straight strokes into a float ``canvas`` (H, W, C) in place, in order:
    stroke i sets ``values[i]`` (C,) on every pixel whose centre lies within ``radius[i]``
    of the segment ``a[i]`` -> ``b[i]`` (pixel units as :func:`sweep_pixels`; the same
    test, a capsule: round caps). Compiled (numba), one pass over each stroke's box, for
    the thousands of screen strokes the paint mode lays and renders."""
    pa = np.ascontiguousarray(np.asarray(a, np.float64).reshape(-1, 2))
    pb = np.ascontiguousarray(np.asarray(b, np.float64).reshape(-1, 2))
    rad = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, np.float64), (len(pa),)))
    val = np.ascontiguousarray(np.asarray(values, canvas.dtype).reshape(len(pa), -1))
    if len(pa):
        _segment_kernel()(canvas, pa, pb, rad, val)


@functools.cache
def _segment_kernel() -> Callable[..., None]:
    """The compiled capsule painter of :func:`paint_segments` (numba, cached on disk)."""
    import numba as nb

    @nb.njit(cache=True, nogil=True)
    def kernel(canvas, a, b, radius, values):
        h, w = canvas.shape[0], canvas.shape[1]
        for k in range(a.shape[0]):
            a0, a1, b0, b1, r = a[k, 0], a[k, 1], b[k, 0], b[k, 1], radius[k]
            d0, d1 = b0 - a0, b1 - a1
            l2 = max(d0 * d0 + d1 * d1, 1e-12)
            r2 = r * r
            i0 = max(int(np.floor(min(a1, b1) - r)) - 1, 0)
            i1 = min(int(np.ceil(max(a1, b1) + r)) + 1, h)
            j0 = max(int(np.floor(min(a0, b0) - r)) - 1, 0)
            j1 = min(int(np.ceil(max(a0, b0) + r)) + 1, w)
            for i in range(i0, i1):
                py = i + 0.5
                for j in range(j0, j1):
                    px = j + 0.5
                    dx, dy = px - a0, py - a1
                    t = min(max((dx * d0 + dy * d1) / l2, 0.0), 1.0)
                    ex, ey = dx - t * d0, dy - t * d1
                    inside = ex * ex + ey * ey <= r2
                    if not inside:
                        inside = dx * dx + dy * dy <= r2
                    if not inside:
                        fx, fy = px - b0, py - b1
                        inside = fx * fx + fy * fy <= r2
                    if inside:
                        for c in range(canvas.shape[2]):
                            canvas[i, j, c] = values[k, c]

    return logged(kernel, "strokes.footprint: the capsule painter")


def downsample(canvas: NDArray[np.uint8], factor: int) -> NDArray[np.uint8]:
    """Average ``factor`` x ``factor`` blocks in linear light (anti-aliasing of a
    supersampled rendering): a pixel shows the optical mix of what covers it, the canvas
    model of :mod:`strokes.canvas`."""
    if factor == 1:
        return canvas
    h, w = canvas.shape[0] // factor, canvas.shape[1] // factor
    light = _LINEAR[canvas[: h * factor, : w * factor]]
    blocks = light.reshape(h, factor, w, factor, -1).mean(axis=(1, 3))
    return np.asarray(to_srgb(blocks) * 255 + 0.5, dtype=np.uint8)


#: linear light of the 256 sRGB levels of a channel
_LINEAR = to_linear(np.arange(256) / 255.0)
