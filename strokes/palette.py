r"""The paints the robot has: pot colours plus the paper, and pictures quantised to them.

Colours are compared in CIELAB with CIEDE2000 (:func:`skimage.color.deltaE_ciede2000`),
the perceptual distance, not in RGB: a brown is nearer a dark red than a bright one,
a pale grey wall nearer the paper than a saturated blue. Label 0 of a palette is always the
paper (white, never painted); labels 1.. are the pots in the order given.

- :func:`posterize` maps every pixel to its nearest palette colour (the reference a
  painter with these pots could reach).
- :func:`choose_posterising_pots` picks the K pots of a larger set that posterise a picture
  best (greedy: each step adds the pot that lowers the mean CIEDE2000 most).
- :func:`cluster_colours` finds the K main colours of a picture: k-means in CIELAB over
  the pixels that are not near the paper.

Pots chosen or proposed for painting with optical mixing: :mod:`strokes.mixing`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.cluster.vq import kmeans2
from skimage import color as skcolor

from .errors import ModeError
from .types import normalize_color

__all__ = [
    "PAPER",
    "DEFAULT_POTS",
    "hex_to_rgb",
    "rgb_to_hex",
    "to_lab",
    "delta_e",
    "nearest",
    "posterize",
    "choose_posterising_pots",
    "cluster_colours",
    "parse_palette",
    "posterized_rgb",
    "sample_pixels",
]

FArray = NDArray[np.float64]

#: the paper's colour: label 0 of every palette, left unpainted
PAPER = "#ffffff"
#: the paints of the default cell (black, red, blue, yellow) when the caller names none
DEFAULT_POTS = ("#000000", "#d62728", "#1f77b4", "#ffbf00")
#: bits per channel of the colour lookup table (64 levels: at most ~1 CIEDE2000 apart)
_BITS = 6


def hex_to_rgb(colors: Sequence[str]) -> FArray:
    """(K, 3) RGB in [0, 1] of ``"#rrggbb"`` colours."""
    out = []
    for c in colors:
        h = normalize_color(c)
        out.append([int(h[i : i + 2], 16) / 255.0 for i in (1, 3, 5)])
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def rgb_to_hex(rgb: FArray) -> str:
    """``"#rrggbb"`` of one RGB triple in [0, 1]."""
    r, g, b = (int(round(float(c) * 255)) for c in np.clip(rgb, 0, 1))
    return f"#{r:02x}{g:02x}{b:02x}"


def to_lab(rgb: FArray) -> FArray:
    """CIELAB (D65) of sRGB values in [0, 1], any leading shape (..., 3)."""
    arr = np.asarray(rgb, dtype=np.float64)
    return np.asarray(skcolor.rgb2lab(arr.reshape(-1, 1, 3)).reshape(arr.shape))


def delta_e(lab_a: FArray, lab_b: FArray) -> FArray:
    """CIEDE2000 between broadcastable CIELAB arrays (..., 3)."""
    a, b = np.broadcast_arrays(np.asarray(lab_a, float), np.asarray(lab_b, float))
    return np.asarray(skcolor.deltaE_ciede2000(a, b, channel_axis=-1))


def _palette_lab(pots: Sequence[str]) -> FArray:
    return to_lab(hex_to_rgb([PAPER, *pots]))


def nearest(lab: FArray, palette_lab: FArray) -> tuple[NDArray[np.int64], FArray]:
    """Index of the nearest palette colour (CIEDE2000) of every Lab value (N, 3), and the
    distance to it."""
    d = np.stack([delta_e(lab, p[None, :]) for p in palette_lab], axis=1)
    idx = np.argmin(d, axis=1)
    return idx.astype(np.int64), d[np.arange(len(d)), idx]


def _lookup(rgb: FArray) -> tuple[NDArray[np.int64], FArray]:
    """Pixels binned to 2^_BITS levels per channel: (inverse index per pixel, bin RGBs)."""
    top = (1 << _BITS) - 1
    q = np.rint(np.clip(rgb.reshape(-1, 3), 0, 1) * top).astype(np.int64)
    code = (q[:, 0] << (2 * _BITS)) | (q[:, 1] << _BITS) | q[:, 2]
    bins, inverse = np.unique(code, return_inverse=True)
    centres = np.column_stack([bins >> (2 * _BITS), (bins >> _BITS) & top, bins & top]) / top
    return inverse.reshape(-1), centres


def posterize(
    rgb: FArray, pots: Sequence[str], smooth: float = 1.0, clean: bool = True
) -> NDArray[np.int64]:
    """Label map (H, W) of the nearest palette colour: 0 = paper, k = ``pots[k - 1]``.

    The picture is blurred by ``smooth`` px first and the labels cleaned by a 3x3
    majority vote, so single-pixel specks do not become strokes.
    """
    img = np.asarray(rgb, dtype=np.float64)
    if smooth > 0:
        img = ndimage.gaussian_filter(img, sigma=(smooth, smooth, 0))
    inverse, centres = _lookup(img)
    idx, _ = nearest(to_lab(centres), _palette_lab(pots))
    labels = idx[inverse].reshape(img.shape[:2])
    if clean and len(pots) > 0:
        votes = np.stack(
            [
                ndimage.uniform_filter((labels == k).astype(np.float32), 3)
                for k in range(len(pots) + 1)
            ]
        )
        labels = np.argmax(votes, axis=0)
    return labels.astype(np.int64)


def posterized_rgb(rgb: FArray, pots: Sequence[str]) -> FArray:
    """The picture painted in the palette's colours (H, W, 3), paper white."""
    return hex_to_rgb([PAPER, *pots])[posterize(rgb, pots)]


def sample_pixels(rgb: FArray, samples: int, seed: int) -> FArray:
    """At most ``samples`` pixels (N, 3) of an image, drawn without replacement."""
    pixels = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    if len(pixels) > samples:
        rng = np.random.default_rng(seed)
        pixels = pixels[rng.choice(len(pixels), samples, replace=False)]
    return pixels


def choose_posterising_pots(
    rgb: FArray, pots: Sequence[str], k: int, samples: int = 20000
) -> tuple[str, ...]:
    """The ``k`` of ``pots`` that posterise the picture best, in the order given.

    Greedy forward selection on a pixel sample: start from the paper alone and add, each
    step, the pot whose addition lowers the mean CIEDE2000 to the nearest colour most.
    """
    if k < 1:
        raise ModeError(f"colors must be at least 1, got {k}")
    pots = tuple(normalize_color(p) for p in pots)
    if k >= len(pots):
        return pots
    lab = to_lab(sample_pixels(rgb, samples, 0))
    pal = _palette_lab(pots)
    dist = np.stack([delta_e(lab, p[None, :]) for p in pal], axis=1)  # (N, 1 + P)
    best = dist[:, 0].copy()
    chosen: list[int] = []
    for _ in range(k):
        gains = [
            -1.0 if j in chosen else float(np.mean(best - np.minimum(best, dist[:, j + 1])))
            for j in range(len(pots))
        ]
        j = int(np.argmax(gains))
        chosen.append(j)
        best = np.minimum(best, dist[:, j + 1])
    return tuple(pots[j] for j in sorted(chosen))


def cluster_colours(
    rgb: FArray, k: int, seed: int = 0, samples: int = 20000, paper_distance: float = 8.0
) -> tuple[str, ...]:
    """``k`` pot colours for the picture, darkest first: k-means (k-means++ seeding) in
    CIELAB over the pixels farther than ``paper_distance`` (CIEDE2000) from the paper."""
    if k < 1:
        raise ModeError(f"the number of pots must be at least 1, got {k}")
    lab = to_lab(sample_pixels(rgb, samples, seed))
    far = delta_e(lab, _palette_lab(())[0][None, :]) > paper_distance
    ink = lab[far] if np.count_nonzero(far) >= k else lab
    distinct = np.unique(np.round(ink, 1), axis=0)
    if len(distinct) <= k:
        centres = distinct
    else:
        centres, _ = kmeans2(ink, k, minit="++", seed=np.random.default_rng(seed))
    rgb_c = np.clip(skcolor.lab2rgb(centres.reshape(-1, 1, 3)).reshape(-1, 3), 0, 1)
    order = np.argsort(centres[:, 0], kind="stable")
    out: list[str] = []
    for i in order:
        h = rgb_to_hex(rgb_c[i])
        if h not in out:
            out.append(h)
    return tuple(out)


def parse_palette(text: str) -> tuple[str, ...]:
    """Pot colours from a comma-separated list, e.g. ``"#000000,#d62728"``.

    Raises:
        ModeError: an empty list or an entry that is not ``#rrggbb`` / ``#rgb``.
    """
    out: list[str] = []
    for item in text.split(","):
        try:
            colour = normalize_color(item)
        except ValueError as error:
            raise ModeError(f"palette: {error}") from None
        if colour not in out:
            out.append(colour)
    if not out:
        raise ModeError("palette: no colour given")
    return tuple(out)
