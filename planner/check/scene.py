"""The scene a trajectory is checked in: canvas pose, tool, brush, limits and the fixed
obstacles (table, canvas board, pots, boxes) as convex shapes in the base frame."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from planner.check.limits import JointLimits
from planner.check.surface import SurfaceMap
from planner.errors import PlanFormatError
from robot.cell import Cell
from robot.tool import Brush

__all__ = ["Shape", "ValidationScene"]


@dataclass(frozen=True)
class Shape:
    """A fixed convex obstacle in the base frame.

    ``kind`` "box" (``size`` = full edge lengths along its axes) or "cylinder" (``size`` =
    (radius, height, 0), axis along its z); ``base_T_shape`` puts its centre (4x4).
    """

    name: str
    kind: str
    base_T_shape: np.ndarray
    size: tuple[float, float, float]


@dataclass(frozen=True)
class ValidationScene:
    """Everything around the trajectory that the checks need, from a Cell or plan.json.

    Attributes:
        base_T_canvas: canvas frame in the base frame (4x4).
        canvas_size: (width, height) [m].
        flange_T_tcp: TCP in the flange frame (4x4).
        brush: the brush (capsule, and mass for the dynamics).
        payload_mass: point mass at the TCP [kg].
        limits: joint limits.
        shapes: fixed obstacles (table, canvas board, pots, obstacles).
        clearance: minimum distance of every checked pair [m].
        surface: the painted surface's heights above the canvas plane (flat by default).
    """

    base_T_canvas: np.ndarray
    canvas_size: tuple[float, float]
    flange_T_tcp: np.ndarray
    brush: Brush
    payload_mass: float
    limits: JointLimits
    shapes: tuple[Shape, ...]
    clearance: float
    surface: SurfaceMap = SurfaceMap()

    @classmethod
    def from_cell(cls, cell: Cell, limits: JointLimits | None = None) -> ValidationScene:
        """The scene of a :class:`robot.cell.Cell` (limits default to the IRB120's)."""
        c = cell.canvas
        return cls._build(
            cell.base_T_canvas,
            (c.width, c.height),
            cell.brush.flange_T_tcp,
            cell.brush,
            cell.payload_mass,
            limits or JointLimits.irb120(),
            c.board_thickness,
            (cell.table.center, cell.table.size),
            [(p.base, p.radius, p.height) for p in cell.pots],
            [(o.name, o.center, o.size) for o in cell.obstacles],
            cell.clearance,
            SurfaceMap.from_coefficients(
                cell.surface.degree, cell.surface.coefficients, cell.surface.bounds
            ),
        )

    @classmethod
    def from_plan(cls, plan: Mapping[str, Any]) -> ValidationScene:
        """Rebuild the scene from a ``plan.json`` document alone.

        Raises:
            PlanFormatError: a key is missing or malformed (the message names it).
        """
        try:
            cell = plan["cell"]
            brush = Brush(**{f.name: float(cell["brush"][f.name]) for f in fields(Brush)})
            canvas = plan["canvas"]
            return cls._build(
                np.asarray(canvas["base_T_canvas"], float).reshape(4, 4),
                (float(canvas["width"]), float(canvas["height"])),
                np.asarray(plan["tool"]["flange_T_tcp"], float).reshape(4, 4),
                brush,
                float(cell["payload_mass"]),
                JointLimits.from_dict(plan["robot"]),
                float(cell["canvas"]["board_thickness"]),
                (tuple(cell["table"]["center"]), tuple(cell["table"]["size"])),
                [(tuple(p["base"]), float(p["radius"]), float(p["height"])) for p in cell["pots"]],
                [(str(o["name"]), tuple(o["center"]), tuple(o["size"])) for o in cell["obstacles"]],
                float(cell["clearance"]),
                SurfaceMap.from_table(cell.get("surface")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFormatError(f"plan.json: malformed robot/tool/canvas/cell: {exc!r}") from exc

    @classmethod
    def _build(
        cls,
        base_T_canvas: np.ndarray,
        canvas_size: tuple[float, float],
        flange_T_tcp: np.ndarray,
        brush: Brush,
        payload_mass: float,
        limits: JointLimits,
        board_thickness: float,
        table: tuple[Sequence[float], Sequence[float]],
        pots: Sequence[tuple[Sequence[float], float, float]],
        boxes: Sequence[tuple[str, Sequence[float], Sequence[float]]],
        clearance: float,
        surface: SurfaceMap,
    ) -> ValidationScene:
        def box(name: str, center: Sequence[float], size: Sequence[float]) -> Shape:
            T = np.eye(4)
            T[:3, 3] = np.asarray(center, float)
            sx, sy, sz = (float(s) for s in size)
            return Shape(name, "box", T, (sx, sy, sz))

        shapes = [box("table", *table)]
        w, h = canvas_size
        canvas_T_board = np.eye(4)
        canvas_T_board[:3, 3] = [w / 2, h / 2, -board_thickness / 2]
        shapes.append(
            Shape("canvas", "box", base_T_canvas @ canvas_T_board, (w, h, board_thickness))
        )
        for i, (base, radius, height) in enumerate(pots):
            T = np.eye(4)
            T[:3, 3] = [float(base[0]), float(base[1]), float(base[2]) + height / 2]
            shapes.append(Shape(f"pot_{i}", "cylinder", T, (radius, height, 0.0)))
        shapes += [box(name, center, size) for name, center, size in boxes]
        return cls(
            np.asarray(base_T_canvas, float),
            (float(w), float(h)),
            np.asarray(flange_T_tcp, float),
            brush,
            float(payload_mass),
            limits,
            tuple(shapes),
            float(clearance),
            surface,
        )
