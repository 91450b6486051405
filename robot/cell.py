"""The work cell's data: canvas, table, paint pots, obstacles and brush, frozen dataclasses.

Reading cell files (TOML) is :mod:`robot.cell_file`; lengths in metres, orientations as
``rpy_deg`` (roll, pitch, yaw about fixed base axes x, y, z) [deg].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from robot.calibration import BrushWidthModel, CalibrationRecord
from robot.surface import CanvasSurface
from robot.tool import Brush


@dataclass(frozen=True)
class Canvas:
    """The painting surface: a ``width`` x ``height`` rectangle [m] on a board.

    The canvas frame has its origin at the canvas' bottom-left corner as the painter sees it,
    x to the right, y up, z out of the painted surface toward the brush.

    ``origin`` is the bottom-left corner in the base frame [m]; ``rpy_deg`` orients the canvas
    frame in the base frame [deg]; ``board_thickness`` is the board behind the surface [m].
    """

    width: float = 0.297
    height: float = 0.210
    origin: tuple[float, float, float] = (0.25, 0.1485, 0.005)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, -90.0)
    board_thickness: float = 0.005

    @property
    def base_T_canvas(self) -> np.ndarray:
        """Pose of the canvas frame in the base frame (4x4)."""
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        T[:3, 3] = self.origin
        return T


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle: ``center`` and full ``size`` [m] in the base frame."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Pot:
    """A paint (or rinse) pot: an upright cylinder standing on ``base`` [m].

    ``color`` is "#rrggbb" for paint, or "rinse" for the water pot.
    """

    color: str
    base: tuple[float, float, float]
    radius: float = 0.030
    height: float = 0.050

    @property
    def rim_center(self) -> np.ndarray:
        return np.array([self.base[0], self.base[1], self.base[2] + self.height])


@dataclass(frozen=True)
class Cell:
    """Everything around the arm. ``clearance`` is the minimum allowed distance [m].

    ``surface`` is the canvas' measured height map (flat by default), ``brush_model`` the
    brush's calibrated width model (None: the planner's default), ``calibration`` the
    records of where the calibrated values came from (``paintplan calibrate``).
    """

    name: str = "table"
    canvas: Canvas = field(default_factory=Canvas)
    table: Box = field(default_factory=lambda: Box("table", (0.25, 0.0, -0.02), (1.0, 1.0, 0.04)))
    pots: tuple[Pot, ...] = ()
    obstacles: tuple[Box, ...] = ()
    brush: Brush = field(default_factory=Brush)
    payload_mass: float = 0.0
    clearance: float = 0.008
    surface: CanvasSurface = field(default_factory=CanvasSurface)
    brush_model: BrushWidthModel | None = None
    calibration: tuple[CalibrationRecord, ...] = ()

    @property
    def base_T_canvas(self) -> np.ndarray:
        return self.canvas.base_T_canvas

    def summary(self) -> dict[str, Any]:
        """A plain dict for printing and JSON."""
        return {
            "name": self.name,
            "canvas": {
                "width": self.canvas.width,
                "height": self.canvas.height,
                "base_T_canvas": self.base_T_canvas.round(6).tolist(),
            },
            "table_top_z": self.table.center[2] + self.table.size[2] / 2,
            "pots": [p.color for p in self.pots],
            "obstacles": [o.name for o in self.obstacles],
            "brush": {
                "length": self.brush.length,
                "mass": self.brush.mass,
                "radius": self.brush.radius,
            },
            "payload_mass": self.payload_mass,
            "clearance": self.clearance,
        }


def _default_pots() -> tuple[Pot, ...]:
    # Three pots left of the canvas, two (one the rinse water) right of it.
    places = ((0.28, 0.235), (0.35, 0.235), (0.42, 0.235), (0.28, -0.235), (0.35, -0.235))
    colors = ("#000000", "#d62728", "#1f77b4", "#ffbf00", "rinse")
    return tuple(Pot(c, (x, y, 0.0)) for c, (x, y) in zip(colors, places, strict=True))


def default_cell() -> Cell:
    """A4 landscape canvas flat on the table in front of the robot, brush pointing down."""
    return Cell(pots=_default_pots())


def easel_cell() -> Cell:
    """A vertical A4 canvas facing the robot: the brush works horizontally, near q5 = 0."""
    x, z = 0.45, 0.40  # canvas surface plane and bottom edge [m]
    canvas = Canvas(origin=(x, 0.1485, z), rpy_deg=(90.0, 0.0, -90.0), board_thickness=0.01)
    board = Box("easel_board", (x + 0.02, 0.0, z + 0.105), (0.02, 0.36, 0.26))
    return Cell(name="easel", canvas=canvas, pots=_default_pots(), obstacles=(board,))


#: The named cells (``preset = "..."`` in a cell file, ``--preset`` on the command line).
PRESETS: dict[str, Callable[[], Cell]] = {"table": default_cell, "easel": easel_cell}
