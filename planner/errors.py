"""Errors raised by the planner, rooted in :class:`PlannerError`."""

from __future__ import annotations


class PlannerError(Exception):
    """Root of every error the planner raises on purpose."""


class SettingsError(PlannerError):
    """Planner settings are malformed; the message names the setting."""


class RetimingError(PlannerError):
    """TOPP-RA found no feasible parametrisation of a segment."""


class ValidationError(PlannerError):
    """A trajectory failed validation; ``report`` lists the violations."""

    def __init__(self, message: str, report: object | None = None) -> None:
        super().__init__(message)
        self.report = report


class PlanFormatError(PlannerError):
    """A plan folder (plan.json / trajectory.csv) is missing or malformed."""
