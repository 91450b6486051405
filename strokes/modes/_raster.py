"""Helpers shared by the raster modes: ink masks and line-art detection."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage import filters

from ..picture import Picture

__all__ = ["ink_threshold", "ink_mask", "is_line_art", "remove_small"]


def ink_threshold(picture: Picture, threshold: float | None) -> float:
    """Grey level below which a pixel is ink: the given one, else Otsu's on the picture."""
    if threshold is not None:
        return float(threshold)
    return float(filters.threshold_otsu(np.asarray(picture.grey)))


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
