"""Geometry the planner's stages share (the tracker, the refinement, the retiming, the
export's decimation). The validator (:mod:`planner.check`) keeps its own, so that a fault
here cannot hide from the check of what the planner made with it."""

from __future__ import annotations

import numpy as np

__all__ = ["segment_distance"]


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``p`` to the segments from ``a`` to ``b`` (``(..., d)`` each, the
    last axis the coordinates; broadcast) [units of ``p``]: ``|a + u (b - a) - p|`` with
    ``u = clip((p - a) . (b - a) / |b - a|^2, 0, 1)`` (a segment shorter than 1e-15 is its
    end ``a``). Returns ``(...)``."""
    ab = b - a
    u = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-30), 0.0, 1.0)
    r = a + u[..., None] * ab - p
    return np.sqrt((r * r).sum(-1))
