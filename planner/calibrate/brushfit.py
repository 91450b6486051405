r"""Fitting the brush's width model to the measured test strokes.

.. math:: w_k = w_0 + s\, d_k + \varepsilon_k

(``planner.settings.BrushModel``: ``w_0`` the tip width, ``s`` the widening per metre of
press depth) by least squares over the strokes that can be used. A stroke is left out,
and said so, when the scan could not measure it (missing, smudged) or when it stays an
outlier of the fit: its residual beyond :data:`OUTLIER_SIGMAS` robust standard deviations
(1.4826 times the median absolute residual) and :data:`OUTLIER_FLOOR`; the worst one is
left out and the fit repeated until none is.

The tip's lag (the bristles trailing the TCP) is not fitted: the sheet's strokes are
straight and land and lift off at rest, so their ends are where the TCP rested whatever
the lag, and along a straight line a lag only slides the brush along its own mark. It shows
on curves only, as a circle of radius ``R`` painted at radius ``sqrt(R^2 - L^2)``: 0.05 mm
for a 1 mm lag on a 10 mm circle, below what a phone picture of the sheet resolves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.calibrate.errors import CalibrationError
from planner.calibrate.scan import StrokeWidth
from planner.settings import BrushModel

#: Outlier rule: residual beyond this many robust standard deviations ...
OUTLIER_SIGMAS = 4.0
#: ... and beyond this [m] (well-measured strokes scatter by a few hundredths of a mm).
OUTLIER_FLOOR = 0.15e-3
#: Fewest strokes, and distinct depths among them, a fit needs.
MIN_STROKES = 6
MIN_DEPTHS = 3


@dataclass(frozen=True)
class BrushFit:
    """The fitted width model and how it was fitted.

    Attributes:
        model: the brush model (``max_depth`` kept from the sheet's).
        residuals: measured minus fitted width of each stroke used [m], by stroke index.
        left_out: ``(stroke index, depth [m], reason)`` of each stroke left out.
    """

    model: BrushModel
    residuals: dict[int, float]
    left_out: tuple[tuple[int, float, str], ...]

    @property
    def rms(self) -> float:
        """RMS residual of the strokes used [m]."""
        r = np.array(list(self.residuals.values()))
        return float(np.sqrt(np.mean(r**2)))

    @property
    def used(self) -> int:
        return len(self.residuals)


def _line(depth: np.ndarray, width: np.ndarray) -> tuple[float, float]:
    """Least-squares ``(w_0, s)`` of ``width = w_0 + s depth``."""
    A = np.column_stack([np.ones(len(depth)), depth])
    (w0, s), *_ = np.linalg.lstsq(A, width, rcond=None)
    return float(w0), float(s)


def fit_brush(measured: Sequence[StrokeWidth], max_depth: float) -> BrushFit:
    """Fit the width model to ``measured`` strokes (depths up to ``max_depth`` [m]).

    Raises:
        CalibrationError: fewer than :data:`MIN_STROKES` usable strokes or
            :data:`MIN_DEPTHS` depths, or widths that do not grow with depth (not the sheet
            the cell's brush painted).
    """
    left: list[tuple[int, float, str]] = [
        (m.index, m.depth, m.problem) for m in measured if m.problem is not None
    ]
    use = [m for m in measured if m.problem is None and m.width is not None]
    while True:
        depth = np.array([m.depth for m in use])
        width = np.array([m.width for m in use], dtype=float)
        if len(use) < MIN_STROKES or len(np.unique(np.round(depth, 9))) < MIN_DEPTHS:
            why = "; ".join(f"stroke {i + 1}: {r}" for i, _, r in left[:4])
            raise CalibrationError(
                f"only {len(use)} of the sheet's {len(measured)} test strokes can be measured "
                f"(at least {MIN_STROKES} at {MIN_DEPTHS} depths are needed)"
                + (f": {why}" if why else "")
            )
        w0, s = _line(depth, width)
        res = width - (w0 + s * depth)
        sigma = 1.4826 * float(np.median(np.abs(res - np.median(res))))
        k = int(np.argmax(np.abs(res)))
        if abs(res[k]) <= max(OUTLIER_SIGMAS * sigma, OUTLIER_FLOOR):
            break
        m = use.pop(k)
        left.append(
            (m.index, m.depth, f"an outlier: {res[k] * 1e3:+.2f} mm from the fit of the others")
        )
    if s <= 0.0 or w0 <= 0.0:
        raise CalibrationError(
            f"the measured widths do not fit a brush (tip {w0 * 1e3:.2f} mm, widening "
            f"{s:.2f} mm per mm of depth): is this the sheet `paintplan calibrate brush` "
            "wrote for this cell?"
        )
    residuals = {m.index: float(r) for m, r in zip(use, res, strict=True)}
    return BrushFit(BrushModel(w0, s, max_depth), residuals, tuple(sorted(left)))
