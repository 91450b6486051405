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
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from .canvas import mix, to_linear, to_srgb
from .errors import ModeError
from .palette import (
    PAPER,
    cluster_colours,
    delta_e,
    hex_to_rgb,
    rgb_to_hex,
    sample_pixels,
    to_lab,
)
from .types import normalize_color

__all__ = [
    "mixtures",
    "mixture_map",
    "layer_coverages",
    "lab_jacobian",
    "mix_error",
    "choose_pots",
    "suggest_pots",
    "EXACT",
    "MAX_POTS",
]

FArray = NDArray[np.float64]

#: solutions whose squared first-order CIELAB error is within this of the best count as
#: equally good (0.5 dE apart)
EXACT = 2.0
POT_COST = 0.03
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


class _Targets:
    """Colours to mix (sRGB (N, 3)) with what every solve for them needs: linear light,
    CIELAB, and the first-order CIELAB metric :math:`W = J^T J` at each."""

    def __init__(self, rgb: FArray) -> None:
        self.rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
        self.linear = to_linear(self.rgb)
        self.lab = to_lab(self.rgb)
        jac = lab_jacobian(self.linear)
        self.weight = np.einsum("nki,nkj->nij", jac, jac)


def mixtures(rgb: FArray, colours: FArray, max_pots: int = MAX_POTS) -> FArray:
    """Area shares (N, K) of the K palette ``colours`` (sRGB (K, 3), paper first) whose
    optical mix looks most like each of the (N, 3) sRGB ``rgb``; rows sum to 1.

    See the module docstring for the rule. ``max_pots``: most pots with a share > 0.
    """
    return _mixtures(_Targets(rgb), colours, max_pots)


def _mixtures(targets: _Targets, colours: FArray, max_pots: int = MAX_POTS) -> FArray:
    target = targets.linear
    prim = to_linear(np.asarray(colours, dtype=np.float64).reshape(-1, 3))
    n, k = len(target), len(prim)
    weight = targets.weight
    lum, lum_t = prim @ _Y, target @ _Y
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
            # a ridge keeps faces of (nearly) collinear colours solvable; their solutions
            # are judged by the error they really leave like any other
            size = np.trace(h, axis1=1, axis2=2)[:, None, None] / (len(face) - 1)
            h += (1e-9 * size + 1e-12) * np.eye(len(face) - 1)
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


def mix_error(rgb: FArray | _Targets, colours: FArray) -> FArray:
    """CIEDE2000 between each of the (N, 3) sRGB ``rgb`` and the optical mix of the palette
    ``colours`` (K, 3, paper first) that looks most like it (:func:`mixtures`): (N,)."""
    targets = rgb if isinstance(rgb, _Targets) else _Targets(rgb)
    mixed = mix(_mixtures(targets, colours), colours)
    return np.asarray(delta_e(to_lab(mixed), targets.lab))


def choose_pots(rgb: FArray, pots: Sequence[str], k: int, samples: int = 2000) -> tuple[str, ...]:
    """The ``k`` of ``pots`` whose optical mixes with the paper paint the picture best,
    in the order given: greedy forward selection on a pixel sample, each step adding the
    pot that lowers the mean :func:`mix_error` most.

    Raises:
        ModeError: ``k`` below 1.
    """
    if k < 1:
        raise ModeError(f"colors must be at least 1, got {k}")
    pots = tuple(normalize_color(p) for p in pots)
    if k >= len(pots):
        return pots
    pixels = _Targets(sample_pixels(rgb, samples, 0))
    chosen: list[int] = []
    for _ in range(k):
        errors = {
            j: float(np.mean(mix_error(pixels, hex_to_rgb([PAPER, *(pots[i] for i in chosen), p]))))
            for j, p in enumerate(pots)
            if j not in chosen
        }
        chosen.append(min(errors, key=lambda j: errors[j]))
    return tuple(pots[j] for j in sorted(chosen))


def _swapped(pixels: _Targets, candidates: Sequence[str], pots: Sequence[str]) -> tuple[str, ...]:
    """``pots`` improved by swapping one for a candidate while that lowers the mean
    :func:`mix_error` (at most two passes)."""
    best = list(pots)

    def error(chosen: Sequence[str]) -> float:
        return float(np.mean(mix_error(pixels, hex_to_rgb([PAPER, *chosen]))))

    score = error(best)
    for _ in range(2):
        improved = False
        for i in range(len(best)):
            for c in candidates:
                if c in best:
                    continue
                trial = [*best[:i], c, *best[i + 1 :]]
                e = error(trial)
                if e < score - 1e-6:
                    best, score, improved = trial, e, True
        if not improved:
            break
    return tuple(best)


#: candidate pots besides the picture's own main colours: black and the corners of the
#: sRGB cube (saturated primaries and secondaries), the usual corners of a mixing gamut
_CORNERS = ("#000000", "#ff0000", "#00ff00", "#0000ff", "#ffff00", "#ff00ff", "#00ffff")


def suggest_pots(
    rgb: FArray, k: int, seed: int = 0, samples: int = 800, evaluations: int = 250
) -> tuple[str, ...]:
    """``k`` pot colours whose optical mixes with the paper paint the picture best,
    darkest first. The best pots to mix from are not the most frequent colours but the
    corners of the colours' spread (a picture of purples is best mixed from a red and a
    blue): from the picture's 2k main colours (:func:`strokes.palette.cluster_colours`),
    black and the saturated corners of the sRGB cube, the k that mix best (:func:`choose_pots`,
    then swaps) are moved by Powell's method to
    lower the mean :func:`mix_error` of a pixel sample further (at most ``evaluations``
    mixes of the sample).

    Raises:
        ModeError: ``k`` below 1.
    """
    if k < 1:
        raise ModeError(f"the number of pots must be at least 1, got {k}")
    sample = sample_pixels(rgb, samples, seed)
    pixels = _Targets(sample)
    candidates = tuple(dict.fromkeys((*_CORNERS, *cluster_colours(rgb, 2 * k, seed))))
    start = _swapped(pixels, candidates, choose_pots(sample, candidates, k))
    x0 = hex_to_rgb(start).ravel()

    def cost(x: FArray) -> float:
        return float(np.mean(mix_error(pixels, np.vstack([hex_to_rgb([PAPER]), x.reshape(-1, 3)]))))

    found = optimize.minimize(
        cost,
        x0,
        method="Powell",
        bounds=[(0.0, 1.0)] * len(x0),
        options={"maxfev": evaluations, "xtol": 1e-3, "ftol": 1e-3},
    )
    best = found.x if found.fun < cost(x0) else x0
    colours = np.clip(best.reshape(-1, 3), 0.0, 1.0)
    order = np.argsort(to_lab(colours)[:, 0], kind="stable")
    out: list[str] = []
    for i in order:
        h = rgb_to_hex(colours[i])
        if h not in out:
            out.append(h)
    return tuple(out)
