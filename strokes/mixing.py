r"""Optical mixing: which shares of the pots and the paper look like a given colour.

With the canvas model of :mod:`strokes.canvas`, area shares :math:`a \in \Delta` (the
simplex: :math:`a_i \ge 0`, :math:`\sum a_i = 1`) of the palette colours :math:`P` (paper
first, then the pots, linear light, rows) look like :math:`P^T a`. For a target
:math:`t` the shares are

.. math::
    a^* = \arg\min_{a \in \Delta,\ |supp(a) \setminus \{paper\}| \le 3}
          (P^T a - t)^T W_t (P^T a - t), \qquad W_t = J_t^T J_t,

with :math:`J_t` the Jacobian of CIELAB with respect to linear RGB at the target, so the
error is the CIE76 distance to first order (perceptual, not linear light). The minimum
over the simplex lies inside one face, so every face (the pots of up to three, with or
without the paper) is solved as an equality-constrained least squares and the feasible
solutions (all shares >= 0) compared; a colour outside the pots' gamut gets its nearest
mixable colour.

Inside the gamut most colours can be mixed exactly in several ways. Of those within
:data:`EXACT` of the best, the one with the least luminance variance
:math:`\sum_i a_i (Y_i - Y_t)^2` is chosen, the minimum brightness variation rule of
colour halftoning (Shaked, Arad, Fitzhugh, Sobel 1999, "Color diffusion: error diffusion
for color halftones"): its marks differ least in lightness from their mix, so their
texture is the least visible, and a light colour is mixed from light pots and the paper.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from .canvas import to_linear, to_srgb
from .palette import to_lab

__all__ = ["mixtures", "mixture_map", "layer_coverages", "lab_jacobian", "EXACT", "MAX_POTS"]

FArray = NDArray[np.float64]

#: solutions whose squared first-order CIELAB error is within this of the best count as
#: equally good (0.5 dE apart)
EXACT = 2.0
POT_COST = 0.03
VARIANCE = "lum"
#: most pots mixed at one place (besides the paper)
MAX_POTS = 3
#: luminance weights of linear sRGB (Rec. 709)
_Y = np.array([0.2126, 0.7152, 0.0722])
#: bits per channel of the colour bins :func:`mixture_map` solves once each
_BITS = 6


def lab_jacobian(linear: FArray, step: float = 1e-4) -> FArray:
    """d CIELAB / d linear RGB at each of the (N, 3) linear colours: (N, 3, 3), by central
    differences of :func:`strokes.palette.to_lab` (colours kept ``step`` inside [0, 1])."""
    t = np.clip(np.asarray(linear, dtype=np.float64).reshape(-1, 3), step, 1 - step)
    out = np.empty((len(t), 3, 3))
    for c in range(3):
        up, down = t.copy(), t.copy()
        up[:, c] += step
        down[:, c] -= step
        out[:, :, c] = (to_lab(to_srgb(up)) - to_lab(to_srgb(down))) / (2 * step)
    return out


def _faces(count: int, max_pots: int) -> list[tuple[int, ...]]:
    """Index sets of the simplex faces searched: up to ``max_pots`` of the pots 1..count-1,
    with and without the paper (0), and the paper alone."""
    out: list[tuple[int, ...]] = [(0,)]
    for k in range(1, min(max_pots, count - 1) + 1):
        for pots in itertools.combinations(range(1, count), k):
            out += [pots, (0, *pots)]
    return out


def mixtures(rgb: FArray, colours: FArray, max_pots: int = MAX_POTS) -> FArray:
    """Area shares (N, K) of the K palette ``colours`` (sRGB (K, 3), paper first) whose
    optical mix looks most like each of the (N, 3) sRGB ``rgb``; rows sum to 1.

    See the module docstring for the rule. ``max_pots``: most pots with a share > 0.
    """
    target = to_linear(np.asarray(rgb, dtype=np.float64).reshape(-1, 3))
    prim = to_linear(np.asarray(colours, dtype=np.float64).reshape(-1, 3))
    n, k = len(target), len(prim)
    jac = lab_jacobian(target)
    weight = np.einsum("nki,nkj->nij", jac, jac)
    lum, lum_t = prim @ _Y, target @ _Y
    if VARIANCE == "lab":
        spread = np.sum((to_lab(colours)[None, :, :] - to_lab(rgb)[:, None, :]) ** 2, axis=2) / 1e4
    else:
        spread = (lum[None, :] - lum_t[:, None]) ** 2
    best = np.full(n, np.inf)
    errors, variances, shares = [], [], []
    for face in _faces(k, max_pots):
        a = np.zeros((n, k))
        base = prim[face[0]] - target  # (N, 3)
        if len(face) == 1:
            a[:, face[0]] = 1.0
        else:
            d = (prim[list(face[1:])] - prim[face[0]]).T  # (3, s - 1)
            h = np.einsum("ij,nik,kl->njl", d, weight, d)
            g = np.einsum("ij,nik,nk->nj", d, weight, base)
            h += 1e-12 * np.eye(len(face) - 1)
            z = -np.linalg.solve(h, g[..., None])[..., 0]
            a[:, face[0]] = 1.0 - z.sum(axis=1)
            a[:, list(face[1:])] = z
        ok = np.all(a >= -1e-9, axis=1)
        e = a @ prim - target
        err = np.where(ok, np.einsum("ni,nij,nj->n", e, weight, e), np.inf)
        best = np.minimum(best, err)
        errors.append(err)
        pots = len(face) - (face[0] == 0)
        variances.append(np.sum(a * spread, axis=1) + POT_COST * pots)
        shares.append(np.clip(a, 0.0, None))
    err_all = np.stack(errors)
    key = np.where(err_all <= best + EXACT, np.stack(variances), np.inf)
    pick = np.argmin(key, axis=0)
    out = np.stack(shares)[pick, np.arange(n)]
    return out / out.sum(axis=1, keepdims=True)


def mixture_map(rgb: NDArray[np.floating], colours: FArray, max_pots: int = MAX_POTS) -> FArray:
    """:func:`mixtures` of every pixel of an (H, W, 3) sRGB image: (H, W, K). Pixels are
    binned to 2^6 levels a channel (at most ~1 CIEDE2000 apart) and each bin solved once."""
    img = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    top = (1 << _BITS) - 1
    q = np.rint(img.reshape(-1, 3) * top).astype(np.int64)
    code = (q[:, 0] << (2 * _BITS)) | (q[:, 1] << _BITS) | q[:, 2]
    bins, inverse = np.unique(code, return_inverse=True)
    centres = np.column_stack([bins >> (2 * _BITS), (bins >> _BITS) & top, bins & top]) / top
    shares = mixtures(centres, colours, max_pots)
    return shares[inverse.reshape(-1)].reshape(*img.shape[:2], -1)


def layer_coverages(shares: FArray, order: list[int]) -> FArray:
    r"""The share of the paper each pot's layer must cover so that the layers, painted in
    ``order`` (palette indices, first = bottom) as crossing screens, show ``shares``
    (..., K) (index 0 the paper). A layer covers a share :math:`c_j` of what lies under it,
    independently of the others (screens at different angles), so pot j shows where it
    lies and no later layer does, and from the top down

    .. math::
        c_j = \min\Big(1, \frac{a_j}{\prod_{i \text{ above } j} (1 - c_i)}\Big),

    0 where the layers above already cover everything. Returns (len(order), ...).
    """
    a = np.asarray(shares, dtype=np.float64)
    free = np.ones(a.shape[:-1])
    out = np.zeros((len(order), *a.shape[:-1]))
    for n in range(len(order) - 1, -1, -1):
        want = a[..., order[n]]
        c = np.where(free > 1e-6, want / np.maximum(free, 1e-6), 0.0)
        out[n] = np.clip(c, 0.0, 1.0)
        free = free * (1.0 - out[n])
    return out
