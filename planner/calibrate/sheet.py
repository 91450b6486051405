"""The brush test sheet: short straight strokes at a ladder of press depths, and the
registration marks a scan of it is measured from.

The layout depends only on the canvas size and the brush's deepest press, so writing the
sheet and reading its scan agree when both use the same cell file. Canvas frame, metres:

* four crosses (two strokes each) at the corners of the sheet, :data:`MARK_INSET` in from
  the canvas corners, listed counter-clockwise from the canvas origin's;
* a short dash, the key, right of the origin's cross (it tells a scan's orientation);
* :data:`REPEATS` rows of :data:`DEPTHS` strokes along canvas x, one column per depth,
  from shallow to deep (each depth painted :data:`REPEATS` times, in different rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.calibrate.errors import CalibrationError
from planner.settings import BrushModel
from robot.cell import Cell
from strokes.types import Drawing, Stroke

#: Press depths on the sheet, as fractions of the brush's deepest press (the shallowest
#: not zero: a brush that only just touches paints unreliably).
DEPTH_FRACTIONS = tuple(float(f) for f in np.linspace(1.0 / 12.0, 1.0, 6))
DEPTHS = len(DEPTH_FRACTIONS)
#: Rows: each depth painted this many times.
REPEATS = 3
#: Distance of the cross centres from the canvas corners, their half arm length, the
#: width they are painted with, and the key dash's start and length after the origin
#: cross [m].
MARK_INSET = 0.014
MARK_ARM = 0.006
MARK_WIDTH = 0.003
KEY_OFFSET = 0.012
KEY_LENGTH = 0.006
#: Border between the crosses and the test strokes, and the longest test stroke [m].
FIELD_INSET = 0.032
STROKE_LENGTH = 0.025
#: Shortest test stroke that leaves a middle part to measure past its round caps [m].
MIN_STROKE_LENGTH = 0.012


@dataclass(frozen=True)
class SheetStroke:
    """A test stroke: ``start`` and ``end`` (canvas frame [m]) and its press ``depth`` [m]."""

    start: tuple[float, float]
    end: tuple[float, float]
    depth: float


@dataclass(frozen=True)
class BrushSheet:
    """The sheet's layout (canvas frame [m]).

    Attributes:
        width, height: the canvas.
        marks: (4, 2) the crosses' centres, counter-clockwise from the origin's.
        key: (2,) the key dash's middle.
        strokes: the test strokes, in painting order.
        max_depth: the deepest press the ladder reaches [m].
    """

    width: float
    height: float
    marks: np.ndarray
    key: np.ndarray
    strokes: tuple[SheetStroke, ...]
    max_depth: float

    @property
    def stroke_length(self) -> float:
        """Length of every test stroke [m]."""
        s = self.strokes[0]
        return float(np.hypot(s.end[0] - s.start[0], s.end[1] - s.start[1]))


def brush_sheet(width: float, height: float, max_depth: float) -> BrushSheet:
    """The layout on a ``width`` x ``height`` [m] canvas for a brush pressing at most
    ``max_depth`` [m] (its widest mark must fit between the columns).

    Raises:
        CalibrationError: the canvas is too small for the sheet.
    """
    i = MARK_INSET
    marks = np.array([[i, i], [width - i, i], [width - i, height - i], [i, height - i]])
    key = marks[0] + [KEY_OFFSET + KEY_LENGTH / 2, 0.0]
    x0, x1 = FIELD_INSET, width - FIELD_INSET
    y0, y1 = FIELD_INSET, height - FIELD_INSET
    pitch_x = (x1 - x0) / DEPTHS
    pitch_y = (y1 - y0) / REPEATS
    # A column holds the stroke and a gap of at least one widest mark (7 mm by default).
    length = min(STROKE_LENGTH, pitch_x - 0.012)
    if length < MIN_STROKE_LENGTH or pitch_y < 0.015:
        raise CalibrationError(
            f"a {width * 1e3:.0f} x {height * 1e3:.0f} mm canvas is too small for the brush "
            f"test sheet (at least {2 * FIELD_INSET * 1e3 + DEPTHS * 24:.0f} x "
            f"{2 * FIELD_INSET * 1e3 + REPEATS * 15:.0f} mm)"
        )
    strokes = []
    for row in range(REPEATS):
        y = y1 - (row + 0.5) * pitch_y
        columns = range(DEPTHS) if row % 2 == 0 else range(DEPTHS - 1, -1, -1)
        for col in columns:
            # Each row starts one column further along the ladder, so that a depth is
            # painted in different places (a smudge or an uneven board hits one of them).
            level = (col + row) % DEPTHS
            xc = x0 + (col + 0.5) * pitch_x
            strokes.append(
                SheetStroke(
                    (xc - length / 2, y), (xc + length / 2, y), DEPTH_FRACTIONS[level] * max_depth
                )
            )
    return BrushSheet(width, height, marks, key, tuple(strokes), max_depth)


def sheet_for(cell: Cell, brush: BrushModel) -> BrushSheet:
    """:func:`brush_sheet` on the cell's canvas for ``brush``'s deepest press."""
    return brush_sheet(cell.canvas.width, cell.canvas.height, brush.max_depth)


def paint_color(cell: Cell) -> str:
    """The darkest paint pot's colour (black in a cell without paint pots): the marks
    must stand out of the paper in a scan."""
    pots = [p.color for p in cell.pots if p.color != "rinse"]
    if not pots:
        return "#000000"
    rgb = [tuple(int(c[k : k + 2], 16) for k in (1, 3, 5)) for c in pots]
    luma = [0.2126 * r + 0.7152 * g + 0.0722 * b for r, g, b in rgb]
    return pots[int(np.argmin(luma))]


def sheet_drawing(sheet: BrushSheet, brush: BrushModel, color: str) -> Drawing:
    """The sheet as a :class:`Drawing` in painting order: the crosses, the key, the test
    strokes at widths that ``brush`` paints at their depths (so the planner presses each to
    its depth: ``brush.depth_for_width(w) = d``)."""
    mark_width = min(max(MARK_WIDTH, brush.tip_width * 1.5), brush.width_at_depth(brush.max_depth))
    out = []
    for c in sheet.marks:
        for d in ((1.0, 0.0), (0.0, 1.0)):
            a = c - MARK_ARM * np.array(d)
            b = c + MARK_ARM * np.array(d)
            out.append(Stroke(np.array([a, b]), mark_width, color))
    k0 = sheet.marks[0] + [KEY_OFFSET, 0.0]
    out.append(Stroke(np.array([k0, k0 + [KEY_LENGTH, 0.0]]), mark_width, color))
    for s in sheet.strokes:
        out.append(Stroke(np.array([s.start, s.end]), brush.width_at_depth(s.depth), color))
    return Drawing(sheet.width, sheet.height, tuple(out))


#: Strokes of :func:`sheet_drawing` before the test strokes (two a cross, the key).
MARK_STROKES = 9
