"""paintplan.robot: the ABB IRB120 model (kinematics, dynamics, collision) and its cell.

>>> from robot import RobotModel, default_cell, fk, ik
"""

from robot.cell import Cell, default_cell, easel_cell, load_cell
from robot.collision import CollisionModel
from robot.dynamics import gravity, mass_matrix, rnea
from robot.errors import ConfigError, RobotError, UnreachableError
from robot.ik import ToolIK, ik
from robot.kinematics import fk, jacobian, manipulability
from robot.model import RobotModel
from robot.tool import Brush

__all__ = [
    "Brush",
    "Cell",
    "CollisionModel",
    "ConfigError",
    "RobotError",
    "RobotModel",
    "ToolIK",
    "UnreachableError",
    "default_cell",
    "easel_cell",
    "fk",
    "gravity",
    "ik",
    "jacobian",
    "load_cell",
    "manipulability",
    "mass_matrix",
    "rnea",
]
