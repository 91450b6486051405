"""The calibration's own error."""

from __future__ import annotations

from planner.errors import PlannerError


class CalibrationError(PlannerError):
    """Calibration data that cannot be used as given (bad input, exit 2): a malformed
    points file or scan, points that are not a canvas, a fit beyond its tolerance. The
    message names the file, row or stroke at fault."""
