r"""Strokes placed against the rendered canvas: each one where it lowers the error most.

:class:`CanvasModel` holds the painting as the canvas model of :mod:`strokes.canvas` sees it:
opaque marks on white in linear light, on a raster ``subpixels`` finer than the picture's
pixels, and its view :math:`V = G_\sigma * C` at the viewing scale. The error to the
picture's view :math:`T` is the CIE76 colour difference to first order,

.. math::
    E = \sum_x r_x^T W_x r_x, \qquad r = T - V, \qquad W_x = J_x^T J_x,

with :math:`J_x` the Jacobian of CIELAB with respect to linear RGB at :math:`T_x`
(:func:`strokes.mixing.lab_jacobian`). A stroke of pot colour :math:`p` covering the share
:math:`\kappa_q` of pixel q replaces what was there, :math:`\delta_q = \kappa_q p - D_q`
(:math:`D_q` the light of the covered part), so the view changes by
:math:`\Delta V = (G * \kappa) p - G * D` and the error by

.. math::
    -\Delta E = 2 \sum_x \Delta V_x^T W_x r_x - \sum_x \Delta V_x^T W_x \Delta V_x,

which is quadratic in :math:`p`: one pass over the stroke's neighbourhood gives the gain of
every pot (:meth:`CanvasModel.gains`). :func:`place_greedily` lays candidate strokes by
lazy greedy selection (Minoux 1978): the candidate of the largest gain per cost is taken
once its gain, evaluated again on the canvas as it now is, still leads; it stops when the
best gain per cost falls below a threshold.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from .footprint import paint_segments
from .mixing import lab_jacobian

__all__ = ["CanvasModel", "Candidate", "Footprint", "place_greedily"]

FArray = NDArray[np.float64]


class CanvasModel:
    """The painting raster, its view and its error to a target (module docstring).

    Args:
        target_view: (H, W, 3) the picture at the viewing scale, linear light.
        sigma: the viewing scale [px].
        subpixels: raster subpixels along a pixel side.
    """

    def __init__(self, target_view: FArray, sigma: float, subpixels: int = 2) -> None:
        self.target = np.asarray(target_view, dtype=np.float64)
        self.shape = (int(self.target.shape[0]), int(self.target.shape[1]))
        self.sigma = float(sigma)
        self.k = int(subpixels)
        h, w = self.shape
        self.fine = np.ones((h * self.k, w * self.k, 3))
        jac = lab_jacobian(self.target.reshape(-1, 3))
        self.weight = np.einsum("nki,nkj->nij", jac, jac).reshape(h, w, 3, 3)
        self.margin = int(math.ceil(3.0 * self.sigma)) + 1
        self.refresh()

    def paint(self, uv: FArray, width: float, colour: FArray) -> None:
        """Paint a polyline ``uv`` (N, 2) [px, pixel centres at integers] of ``width`` px
        in linear ``colour`` over what is there (call :meth:`refresh` after bulk painting)."""
        pts = (np.asarray(uv, dtype=np.float64).reshape(-1, 2) + 0.5) * self.k
        if len(pts) == 1:
            pts = np.repeat(pts, 2, axis=0)
        n = len(pts) - 1
        self.paint_segments(
            pts[:-1] / self.k - 0.5,
            pts[1:] / self.k - 0.5,
            np.full(n, width),
            np.tile(colour, (n, 1)),
        )

    def paint_segments(self, a: FArray, b: FArray, widths: FArray, colours: FArray) -> None:
        """Paint straight strokes ``a`` -> ``b`` (N, 2) [px] of ``widths`` (N,) px in linear
        ``colours`` (N, 3), in order (call :meth:`refresh` after bulk painting)."""
        k = self.k
        paint_segments(
            self.fine,
            (np.asarray(a) + 0.5) * k,
            (np.asarray(b) + 0.5) * k,
            0.5 * np.asarray(widths) * k,
            colours,
        )

    def _low(self, fine: FArray) -> FArray:
        h, w = fine.shape[0] // self.k, fine.shape[1] // self.k
        return np.asarray(fine.reshape(h, self.k, w, self.k, -1).mean(axis=(1, 3)))

    def refresh(self) -> None:
        """Recompute the view, the residual and its weighted form over the whole canvas."""
        low = self._low(self.fine)
        self.view = ndimage.gaussian_filter(
            low, (self.sigma, self.sigma, 0), mode="reflect", truncate=3.0
        )
        self.residual = self.target - self.view
        self.weighted = np.einsum("hwij,hwj->hwi", self.weight, self.residual)
        s = (self.sigma, self.sigma, 0.0)
        self.pull = ndimage.gaussian_filter(self.weighted, s, mode="reflect", truncate=3.0)

    def error(self) -> float:
        """:math:`E` over the canvas (squared first-order CIE76, summed over pixels)."""
        return float(np.sum(self.residual * self.weighted))

    def footprint(self, uv: FArray, width: float) -> Footprint:
        """The pixel window around a stroke, its footprint at subpixels there, the covered
        share of each pixel and that share seen at the viewing scale."""
        h, w = self.shape
        pad = self.margin + int(math.ceil(0.5 * width)) + 1
        r0 = max(int(math.floor(uv[:, 1].min())) - pad, 0)
        r1 = min(int(math.ceil(uv[:, 1].max())) + pad + 1, h)
        c0 = max(int(math.floor(uv[:, 0].min())) - pad, 0)
        c1 = min(int(math.ceil(uv[:, 0].max())) + pad + 1, w)
        k = self.k
        pts = (np.asarray(uv, dtype=np.float64) - np.array([c0, r0]) + 0.5) * k
        if len(pts) == 1:
            pts = np.repeat(pts, 2, axis=0)
        mask = np.zeros(((r1 - r0) * k, (c1 - c0) * k, 1))
        paint_segments(
            mask,
            pts[:-1],
            pts[1:],
            np.full(len(pts) - 1, 0.5 * width * k),
            np.ones((len(pts) - 1, 1)),
        )
        cover = self._low(mask)[..., 0]
        seen = ndimage.gaussian_filter(
            cover, (self.sigma, self.sigma), mode="reflect", truncate=3.0
        )
        return Footprint(slice(r0, r1), slice(c0, c1), mask[..., 0] > 0, cover, seen)

    def bound(self, fp: Footprint, colours: FArray) -> FArray:
        """An upper bound of :meth:`gains` (the linear term alone, the quadratic one being
        >= 0), from the footprint's pixels only: with :math:`H = G * (W r)`,
        :math:`2 \\sum_q \\delta_q^T H_q`."""
        k = self.k
        fine = self.fine[fp.rows.start * k : fp.rows.stop * k, fp.cols.start * k : fp.cols.stop * k]
        under = self._low(fine * fp.mask[..., None])
        pull = self.pull[fp.rows, fp.cols]
        lin1 = np.einsum("hw,hwi->i", fp.cover, pull)
        lin0 = float(np.sum(under * pull))
        return np.asarray(2.0 * (np.asarray(colours) @ lin1 - lin0))

    def _under(self, fp: Footprint) -> FArray:
        """The light the footprint covers, per pixel, seen at the viewing scale."""
        k = self.k
        fine = self.fine[fp.rows.start * k : fp.rows.stop * k, fp.cols.start * k : fp.cols.stop * k]
        under = self._low(fine * fp.mask[..., None])
        s = (self.sigma, self.sigma, 0.0)
        return np.asarray(ndimage.gaussian_filter(under, s, mode="reflect", truncate=3.0))

    def gains(self, fp: Footprint, colours: FArray) -> FArray:
        """Error decrease :math:`-\\Delta E` of painting the footprint in each linear colour
        of ``colours`` (K, 3) on the canvas as it is: (K,)."""
        rs, cs, gc = fp.rows, fp.cols, fp.seen
        gd = self._under(fp)
        wgt = self.weight[rs, cs]
        wr = self.weighted[rs, cs]
        a = np.einsum("hw,hwij->ij", gc * gc, wgt)
        b = np.einsum("hw,hwij,hwj->i", gc, wgt, gd)
        c0 = float(np.einsum("hwi,hwij,hwj->", gd, wgt, gd))
        l1 = np.einsum("hw,hwi->i", gc, wr)
        l0 = float(np.sum(gd * wr))
        p = np.asarray(colours, dtype=np.float64)
        quad = np.einsum("ki,ij,kj->k", p, a, p) - 2.0 * (p @ b) + c0
        return np.asarray(2.0 * (p @ l1 - l0) - quad)

    def apply(self, fp: Footprint, colour: FArray) -> None:
        """Paint the footprint and update the view and residual where it changes them."""
        rs, cs = fp.rows, fp.cols
        change = fp.seen[..., None] * np.asarray(colour)[None, None, :] - self._under(fp)
        k = self.k
        fine = self.fine[rs.start * k : rs.stop * k, cs.start * k : cs.stop * k]
        fine[fp.mask] = colour
        self.view[rs, cs] += change
        self.residual[rs, cs] -= change
        step = np.einsum("hwij,hwj->hwi", self.weight[rs, cs], change)
        self.weighted[rs, cs] -= step
        # the pull changes a margin further out
        h, w = self.shape
        m = self.margin
        r0, r1 = max(rs.start - m, 0), min(rs.stop + m, h)
        c0, c1 = max(cs.start - m, 0), min(cs.stop + m, w)
        wide = np.zeros((r1 - r0, c1 - c0, 3))
        wide[rs.start - r0 : rs.stop - r0, cs.start - c0 : cs.stop - c0] = step
        s = (self.sigma, self.sigma, 0.0)
        self.pull[r0:r1, c0:c1] -= ndimage.gaussian_filter(wide, s, mode="reflect", truncate=3.0)


@dataclass(frozen=True)
class Footprint:
    """Where a stroke paints on a :class:`CanvasModel`: its pixel window, its footprint at
    subpixels there (bool), the share of each pixel it covers (:math:`\\kappa`) and that
    share seen at the viewing scale (:math:`G * \\kappa`)."""

    rows: slice
    cols: slice
    mask: NDArray[np.bool_]
    cover: FArray
    seen: FArray


@dataclass(frozen=True)
class Candidate:
    """A stroke that may be painted: centre line (N, 2) [px], width [px], cost (its
    painting time in any unit the threshold shares: length plus a per-stroke part), and
    which of the colours it may be painted in (all when None)."""

    uv: FArray
    width: float
    cost: float
    allowed: NDArray[np.bool_] | None = None


def place_greedily(
    canvas: CanvasModel,
    candidates: Sequence[Candidate],
    colours: FArray,
    threshold: float,
    budget: int | None = None,
) -> list[tuple[Candidate, int]]:
    """Lay candidates one at a time, the largest error decrease per cost first (lazy
    greedy: a popped candidate is evaluated again and taken only if it still leads),
    each in the pot of ``colours`` (K, 3, linear) that lowers the error most, until the
    best decrease per cost is below ``threshold`` or ``budget`` strokes are laid.
    Returns (candidate, colour index) in the order laid; ``canvas`` is updated."""
    heap: list[tuple[float, int]] = []
    prints: dict[int, Footprint] = {}

    def gains(i: int, fn: Callable[[Footprint, FArray], FArray]) -> FArray:
        g = fn(prints[i], colours)
        allowed = candidates[i].allowed
        return g if allowed is None else np.where(allowed, g, -np.inf)

    for i, cand in enumerate(candidates):
        prints[i] = canvas.footprint(cand.uv, cand.width)
        if float(np.max(gains(i, canvas.bound))) <= threshold * cand.cost:
            continue  # cannot pay for itself
        g = float(np.max(gains(i, canvas.gains))) / cand.cost
        if g > threshold:
            heap.append((-g, i))
    heapq.heapify(heap)
    out: list[tuple[Candidate, int]] = []
    while heap and (budget is None or len(out) < budget):
        _, i = heapq.heappop(heap)
        cand = candidates[i]
        found = gains(i, canvas.gains)
        best = int(np.argmax(found))
        g = float(found[best]) / cand.cost
        if g <= threshold:
            continue
        if heap and g < -heap[0][0]:
            heapq.heappush(heap, (-g, i))  # no longer the best: back in line
            continue
        canvas.apply(prints[i], colours[best])
        out.append((cand, best))
    return out
