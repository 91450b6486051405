"""Geometry the planner's stages share (the tracker, the refinement, the retiming, the
export's decimation). The validator (:mod:`planner.check`) keeps its own, so that a fault
here cannot hide from the check of what the planner made with it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["segment_distance"]


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> Any:
    """Distance of points ``p`` to the segments from ``a`` to ``b`` (``(..., d)`` each, the
    last axis the coordinates; broadcast) [units of ``p``]: ``|a + u (b - a) - p|`` with
    ``u = clip((p - a) . (b - a) / max(|b - a|^2, 1e-30), 0, 1)``. Returns ``(...)``; for one
    point and one segment (1-D arrays) a float, computed with floats (the tracker asks for
    it at every step; the same formula, equal to the rows' value to the last bit or so).
    """
    ab = b - a
    if p.ndim == a.ndim == b.ndim == 1:
        u = min(max(float((p - a) @ ab) / max(float(ab @ ab), 1e-30), 0.0), 1.0)
        r = a + u * ab - p
        return math.sqrt(float(r.dot(r)))
    u = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-30), 0.0, 1.0)
    r = a + u[..., None] * ab - p
    return np.sqrt((r * r).sum(-1))
