"""The planner's state between strokes: where the arm is, what it has planned, the paint
left; what planning one stroke added (a record, to join runs planned in parallel)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.types import PathSegment, SkippedPart

__all__ = ["paint_loads"]


@dataclass
class _State:
    q: np.ndarray
    segments: list[PathSegment] = field(default_factory=list)
    skipped: list[SkippedPart] = field(default_factory=list)
    paint_left: float = 0.0
    color: str | None = None


@dataclass(frozen=True)
class _Stroke:
    """A stroke prepared for planning: press depth [m], waypoints (base frame [m]), their
    arc length along the stroke [m], colour."""

    depth: float
    targets: np.ndarray
    arc: np.ndarray
    color: str


@dataclass(frozen=True)
class _Record:
    """What planning one stroke added (segments, skipped parts, notes) and the state after."""

    segments: list[PathSegment]
    skipped: list[SkippedPart]
    notes: list[tuple[str, bool]]
    q: np.ndarray
    paint_left: float
    color: str | None


def _needs_refill(color_now: str | None, left: float, color: str, length: float) -> bool:
    """Whether a stroke of ``color`` and ``length`` [m] needs a dip first: no paint yet, a
    colour change, or less load left than its length."""
    return color_now is None or color_now != color or left < length


def paint_loads(
    strokes: Sequence[_Stroke], full: float, carried: str | None = None
) -> list[tuple[str | None, float]]:
    """(colour, load left [m]) before each stroke, as :meth:`Planner._refill` leaves them
    (``full``: the load after a dip; ``carried``: the paint on the brush at the start; the
    same float operations in the same order)."""
    color: str | None = carried
    left = 0.0
    out = []
    for s in strokes:
        out.append((color, left))
        length = float(s.arc[-1])
        if _needs_refill(color, left, s.color, length):
            color, left = s.color, full
        left -= length
    return out


def _same_state(st: _State, rec: _Record) -> bool:
    """Whether ``st`` is bit-equal to the state ``rec`` left (from there on the plans are
    the same computation)."""
    return np.array_equal(st.q, rec.q) and st.paint_left == rec.paint_left and st.color == rec.color
