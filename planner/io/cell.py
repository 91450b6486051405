"""The cell as plain data: the ``cell`` section of plan.json and back.

The only cell-to-dict (:func:`cell_to_dict`) and dict-to-cell (:func:`cell_from_dict`) of
the plan files; the replay page embeds the same dict.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from planner.errors import PlanFormatError
from robot.calibration import surface_table
from robot.cell import Box, Canvas, Cell, Pot
from robot.surface import CanvasSurface
from robot.tool import Brush

__all__ = ["cell_to_dict", "cell_from_dict", "cell_from_plan"]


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


def _vec3(v: Any) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def cell_from_dict(d: Mapping[str, Any], width: float, height: float) -> Cell:
    """The :class:`Cell` of a :func:`cell_to_dict` dict on a ``width`` x ``height`` canvas.

    Raises:
        PlanFormatError: a key is missing or malformed.
    """
    try:
        return Cell(
            name=str(d["name"]),
            canvas=Canvas(
                width=float(width),
                height=float(height),
                origin=_vec3(d["canvas"]["origin"]),
                rpy_deg=_vec3(d["canvas"]["rpy_deg"]),
                board_thickness=float(d["canvas"]["board_thickness"]),
            ),
            table=Box("table", _vec3(d["table"]["center"]), _vec3(d["table"]["size"])),
            pots=tuple(
                Pot(str(p["color"]), _vec3(p["base"]), float(p["radius"]), float(p["height"]))
                for p in d["pots"]
            ),
            obstacles=tuple(
                Box(str(o["name"]), _vec3(o["center"]), _vec3(o["size"])) for o in d["obstacles"]
            ),
            brush=Brush(**{f.name: float(d["brush"][f.name]) for f in fields(Brush)}),
            payload_mass=float(d["payload_mass"]),
            clearance=float(d["clearance"]),
            surface=_surface(d.get("surface")),
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise PlanFormatError(f"plan.json: malformed cell: {exc!r}") from exc


def _surface(d: Any) -> CanvasSurface:
    """The ``surface`` of a :func:`cell_to_dict` dict (flat when absent)."""
    if d is None:
        return CanvasSurface()
    return CanvasSurface(
        int(d["degree"]),
        tuple(float(c) for c in d["coefficients"]),
        (
            float(d["bounds"][0]),
            float(d["bounds"][1]),
            float(d["bounds"][2]),
            float(d["bounds"][3]),
        ),
    )


def cell_from_plan(plan: Mapping[str, Any]) -> Cell:
    """Rebuild the :class:`robot.cell.Cell` recorded in ``plan.json``."""
    try:
        d, canvas = plan["cell"], plan["canvas"]
        width, height = canvas["width"], canvas["height"]
    except (KeyError, TypeError) as exc:
        raise PlanFormatError(f"plan.json: malformed cell: {exc!r}") from exc
    return cell_from_dict(d, width, height)
