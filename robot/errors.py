"""Errors raised by the robot package, rooted in :class:`RobotError`."""

from __future__ import annotations


class RobotError(Exception):
    """Root of every error the robot package raises on purpose."""


class ConfigError(RobotError):
    """A cell configuration is malformed; the message names the offending key."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key


class UnreachableError(RobotError):
    """A pose has no inverse-kinematics solution within the joint limits."""
