"""Constraints of the differential-IK QP: box bounds on ``dq`` and rows ``G dq <= h``."""

from planner.limits.collision import CollisionDamper
from planner.limits.joint_position import JointPositionLimit
from planner.limits.joint_velocity import JointVelocityLimit
from planner.limits.limit import Bounds, Constraint

__all__ = ["Bounds", "CollisionDamper", "Constraint", "JointPositionLimit", "JointVelocityLimit"]
