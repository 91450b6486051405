"""Calibrating the real cell from data a user takes with the teach pendant and a camera.

* The canvas (:mod:`.canvas`): touched points (canvas point, TCP position) -> the pose
  ``base_T_canvas`` by a least-squares rigid fit (Kabsch), each point's residual, and from
  nine or more points spread over the board the surface height map
  (:class:`robot.surface.CanvasSurface`, a polynomial whose degree the points choose).
* The brush (:mod:`.sheet`, :mod:`.scan`, :mod:`.brushfit`): a test sheet of strokes at a
  ladder of press depths, planned like any painting; its photo, registered by the crosses
  painted on it, measured stroke by stroke; the width model ``w = tip_width + slope *
  depth`` fitted to it, strokes that cannot be measured left out and named.
* The cell file (:mod:`.cellfile`): the base file with the fitted tables set, every other
  key and comment kept, checked to load, written atomically.

:mod:`.commands` runs each end to end. Bad data raise :class:`CalibrationError` (bad input).
"""

from planner.calibrate.commands import (
    BrushCalibration,
    CanvasCalibration,
    calibrate_brush,
    calibrate_canvas,
    write_brush_sheet,
)
from planner.calibrate.errors import CalibrationError

__all__ = [
    "BrushCalibration",
    "CalibrationError",
    "CanvasCalibration",
    "calibrate_brush",
    "calibrate_canvas",
    "write_brush_sheet",
]
