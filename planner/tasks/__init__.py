"""Cost terms of the differential-IK QP; each returns an :class:`Objective` ``(H, c)``."""

from planner.tasks.posture import PostureTask
from planner.tasks.task import Objective, Task
from planner.tasks.tcp_position import TcpPositionTask
from planner.tasks.tool_axis import ToolAxisTask

__all__ = ["Objective", "PostureTask", "Task", "TcpPositionTask", "ToolAxisTask"]
