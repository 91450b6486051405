"""Plans the retiming tests share."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.micro.retime import robot_for
from planner.types import JointPlan
from robot.cell import default_cell
from robot.model import RobotModel


def wave_plan() -> tuple[JointPlan, RobotModel]:
    """A 20 cm sine stroke, planned on the default cell (paint, lift-off, travel,
    touch-down, dips)."""
    from planner.path.plan import plan_drawing
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    wave = np.column_stack(
        [np.linspace(0.05, 0.25, 60), 0.10 + 0.03 * np.sin(np.linspace(0, 3 * np.pi, 60))]
    )
    drawing = Drawing(cell.canvas.width, cell.canvas.height, (Stroke(wave, 0.002),))
    return plan_drawing(drawing, cell), robot_for(cell)


def planned(strokes: list[np.ndarray], width: float = 0.002) -> tuple[JointPlan, RobotModel]:
    """``strokes`` (canvas frame) planned on the default cell."""
    from planner.path.plan import plan_drawing
    from strokes.types import Drawing, Stroke

    cell = default_cell()
    drawing = Drawing(
        cell.canvas.width, cell.canvas.height, tuple(Stroke(p, width) for p in strokes)
    )
    return plan_drawing(drawing, cell), robot_for(cell)


@pytest.fixture(scope="session")
def wave() -> tuple[JointPlan, RobotModel]:
    return wave_plan()
