"""The cell as plain data: the ``cell`` section of plan.json and back.

The only cell-to-dict (:func:`cell_to_dict`) and dict-to-cell (:func:`cell_from_dict`) of
the plan files; the replay page embeds the same dict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from planner.errors import PlanFormatError
from robot.calibration import surface_table
from robot.cell import Box, Canvas, Cell, Pot
from robot.surface import CanvasSurface
from robot.tool import Brush

__all__ = ["CANVAS_SIDE_RANGE", "canvas_size", "cell_to_dict", "cell_from_dict", "cell_from_plan"]

#: Canvas sides a plan.json may give [m]: at least 1 mm, at most 2 m (A0 is 0.84 x 1.19 m;
#: the IRB120 reaches 0.58 m, so nothing larger is a canvas it paints).
CANVAS_SIDE_RANGE = (1e-3, 2.0)


def cell_to_dict(cell: Cell) -> dict[str, Any]:
    """The ``plan.json`` ``cell`` section: everything to rebuild the cell's shapes (and its
    canvas surface, when it is not flat)."""
    brush = {f.name: getattr(cell.brush, f.name) for f in fields(Brush)}
    b0, b1 = cell.brush.capsule_segment
    brush["capsule"] = {"radius": cell.brush.radius, "p0": b0.tolist(), "p1": b1.tolist()}
    c = cell.canvas
    surface = {} if cell.surface.flat else {"surface": surface_table(cell.surface)}
    return {
        "name": cell.name,
        "canvas": {
            "origin": list(c.origin),
            "rpy_deg": list(c.rpy_deg),
            "board_thickness": c.board_thickness,
        },
        "table": {"center": list(cell.table.center), "size": list(cell.table.size)},
        "pots": [
            {"color": p.color, "base": list(p.base), "radius": p.radius, "height": p.height}
            for p in cell.pots
        ],
        "obstacles": [
            {"name": o.name, "center": list(o.center), "size": list(o.size)} for o in cell.obstacles
        ],
        "brush": brush,
        "payload_mass": cell.payload_mass,
        "clearance": cell.clearance,
        **surface,
    }


def _num(v: Any) -> float:
    """A finite JSON number (``NaN``/``Infinity`` literals and strings refused)."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v!r}")
    return float(v)


def _vec3(v: Any) -> tuple[float, float, float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 numbers, got {v!r}")
    return (_num(v[0]), _num(v[1]), _num(v[2]))


def canvas_size(width: Any, height: Any) -> tuple[float, float]:
    """``(width, height)`` [m] of a plan's canvas, each within :data:`CANVAS_SIDE_RANGE`.

    Raises:
        PlanFormatError: not finite numbers, or out of the range.
    """
    lo, hi = CANVAS_SIDE_RANGE
    try:
        w, h = _num(width), _num(height)
    except ValueError as exc:
        raise PlanFormatError(f"plan.json: malformed canvas size: {exc}") from None
    if not (lo <= w <= hi and lo <= h <= hi):
        raise PlanFormatError(
            f"plan.json: canvas {w:g} x {h:g} m is not a canvas the arm paints "
            f"(each side {lo * 1e3:g} mm to {hi:g} m)"
        )
    return w, h


def cell_from_dict(d: Mapping[str, Any], width: float, height: float) -> Cell:
    """The :class:`Cell` of a :func:`cell_to_dict` dict on a ``width`` x ``height`` canvas.

    Raises:
        PlanFormatError: a key is missing or malformed.
    """
    width, height = canvas_size(width, height)
    try:
        return Cell(
            name=str(d["name"]),
            canvas=Canvas(
                width=width,
                height=height,
                origin=_vec3(d["canvas"]["origin"]),
                rpy_deg=_vec3(d["canvas"]["rpy_deg"]),
                board_thickness=_num(d["canvas"]["board_thickness"]),
            ),
            table=Box("table", _vec3(d["table"]["center"]), _vec3(d["table"]["size"])),
            pots=tuple(
                Pot(str(p["color"]), _vec3(p["base"]), _num(p["radius"]), _num(p["height"]))
                for p in d["pots"]
            ),
            obstacles=tuple(
                Box(str(o["name"]), _vec3(o["center"]), _vec3(o["size"])) for o in d["obstacles"]
            ),
            brush=Brush(**{f.name: _num(d["brush"][f.name]) for f in fields(Brush)}),
            payload_mass=_num(d["payload_mass"]),
            clearance=_num(d["clearance"]),
            surface=_surface(d.get("surface")),
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise PlanFormatError(f"plan.json: malformed cell: {exc!r}") from exc


def _surface(d: Any) -> CanvasSurface:
    """The ``surface`` of a :func:`cell_to_dict` dict (flat when absent)."""
    if d is None:
        return CanvasSurface()
    degree = d["degree"]
    if isinstance(degree, bool) or not isinstance(degree, int):
        raise ValueError(f"surface degree: expected an integer, got {degree!r}")
    b = d["bounds"]
    if len(b) != 4:
        raise ValueError(f"surface bounds: expected 4 numbers, got {b!r}")
    return CanvasSurface(
        degree,
        tuple(_num(c) for c in d["coefficients"]),
        (_num(b[0]), _num(b[1]), _num(b[2]), _num(b[3])),
    )


def cell_from_plan(plan: Mapping[str, Any]) -> Cell:
    """Rebuild the :class:`robot.cell.Cell` recorded in ``plan.json``."""
    try:
        d, canvas = plan["cell"], plan["canvas"]
        width, height = canvas["width"], canvas["height"]
    except (KeyError, TypeError) as exc:
        raise PlanFormatError(f"plan.json: malformed cell: {exc!r}") from exc
    return cell_from_dict(d, width, height)
