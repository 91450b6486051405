"""Helpers shared by the raster modes: ink masks and line-art detection."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import filters

from ..picture import Picture

__all__ = ["ink_threshold", "ink_mask", "is_line_art", "remove_small"]


def ink_threshold(picture: Picture, threshold: float | None) -> float:
    """Grey level below which a pixel is ink: the given one, else Otsu's split of the
    picture, placed in the middle of the gap between the two classes.

    skimage returns the centre of the last histogram bin of the dark class (256 bins over
    the picture's range), so grey values in the upper half of that bin belong to the dark
    class but lie above the threshold: a grey of 30 next to one of 10 on white fell on the
    wrong side of ``grey < t``. The class boundary is the bin's upper edge; the threshold
    returned is midway between the darkest grey above it and the lightest below.
    """
    if threshold is not None:
        return float(threshold)
    grey = np.asarray(picture.grey, dtype=np.float64)
    nbins = 256
    centre = float(filters.threshold_otsu(grey, nbins=nbins))
    lo, hi = float(grey.min()), float(grey.max())
    edge = centre + (hi - lo) / nbins / 2
    dark, light = grey[grey < edge], grey[grey >= edge]
    if not dark.size or not light.size:
        return edge
    return (float(dark.max()) + float(light.min())) / 2


def remove_small(mask: NDArray[np.bool_], min_area: float) -> NDArray[np.bool_]:
    """Drop 8-connected components with fewer than ``min_area`` pixels."""
    if min_area <= 1 or not mask.any():
        return mask
    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    keep = sizes >= min_area
    keep[0] = False
    return keep[labels]


def ink_mask(picture: Picture, threshold: float | None, min_area: float) -> NDArray[np.bool_]:
    """Dark pixels of the picture as a boolean mask, specks below ``min_area`` px removed."""
    mask = np.asarray(picture.grey) < ink_threshold(picture, threshold)
    return remove_small(mask, min_area)


def is_line_art(picture: Picture) -> bool:
    """True when almost every pixel is near paper white or near ink: the grey histogram
    has little mass between 0.25 and 0.75 (anti-aliased edges only)."""
    grey = np.asarray(picture.grey)
    mid = np.mean((grey > 0.25) & (grey < 0.75))
    return bool(mid < 0.12)
