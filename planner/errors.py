"""Errors raised by the planner, rooted in :class:`PlannerError`.

Each error carries its diagnostics as attributes (the model is pink's
``NoSolutionFound(problem, results)``), so that a caller reports them without parsing the
message. The library never words an error for one front end: the CLI adds its flags.

:data:`BAD_INPUT` is every error that means "the request cannot be planned as given" (a
planner, strokes or robot error, or an unreadable/unwritable file); anything else escaping
the library is a bug.
"""

from __future__ import annotations

from pathlib import Path

from robot.errors import RobotError
from strokes.errors import StrokesError


class PlannerError(Exception):
    """Root of every error the planner raises on purpose."""


class SettingsError(PlannerError):
    """Planner settings are malformed or make no sense; the message names the setting."""


class InputMismatchError(PlannerError):
    """The input does not fit the cell (another canvas size, points off the canvas).

    Attributes:
        path: the input file.
    """

    def __init__(self, message: str, path: Path | None = None) -> None:
        super().__init__(message)
        self.path = path


class InputTooLargeError(InputMismatchError):
    """The input holds more than a plan supports (see ``planner.settings.MAX_STROKES``)."""


class OutputExistsError(PlannerError, FileExistsError):
    """The output folder exists and may not be replaced.

    Attributes:
        path: the folder.
        replaceable: True when replacing was merely not asked for (an empty folder or a plan
            folder); False when it holds something else, which is never replaced.
    """

    def __init__(self, path: Path, reason: str, replaceable: bool) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = path
        self.replaceable = replaceable


class RetimingError(PlannerError):
    """TOPP-RA found no feasible parametrisation of a segment."""


class SegmentRetimingError(RetimingError):
    """TOPP-RA failed on one segment; ``segment`` is its index in the plan, ``kind`` its kind."""

    def __init__(self, segment: int, kind: str, reason: str) -> None:
        super().__init__(f"segment {segment} ({kind}): {reason}")
        self.segment = segment
        self.kind = kind
        self.reason = reason

    def __reduce__(self) -> tuple[type, tuple[int, str, str]]:  # raised in a worker process
        return (type(self), (self.segment, self.kind, self.reason))


class TimingDefectError(RuntimeError):
    """The retiming produced a piece far slower than its length and limits imply: a defect
    of the retimer, not of the input (so not a :class:`PlannerError`: the CLI reports it as
    an internal error).

    Attributes:
        segment: index of the plan segment the piece starts in; ``kind``, ``stroke``: its
            kind and stroke index (None off strokes).
        duration: the piece's time [s]; ``reference``: the time its limits imply [s].
    """

    def __init__(
        self, segment: int, kind: str, stroke: int | None, duration: float, reference: float
    ) -> None:
        where = f"segment {segment} ({kind}" + (")" if stroke is None else f", stroke {stroke})")
        super().__init__(
            f"retiming: the piece starting in {where} takes {duration:.4g} s where its length "
            f"and limits imply {reference:.3g} s"
        )
        self.segment, self.kind, self.stroke = segment, kind, stroke
        self.duration, self.reference = duration, reference

    def __reduce__(self) -> tuple[type, tuple[int, str, int | None, float, float]]:
        return (type(self), (self.segment, self.kind, self.stroke, self.duration, self.reference))


class ValidationError(PlannerError):
    """A trajectory failed validation; ``report`` lists the violations."""

    def __init__(self, message: str, report: object | None = None) -> None:
        super().__init__(message)
        self.report = report


class PlanFormatError(PlannerError):
    """A plan folder (plan.json / trajectory.csv) is missing or malformed."""


#: Errors that mean bad input (not a bug): what the CLI reports in one line with exit code 2.
BAD_INPUT: tuple[type[Exception], ...] = (PlannerError, StrokesError, RobotError, OSError)


def describe(exc: BaseException) -> str:
    """One line for ``exc``: the message, or ``file: reason`` for an OS error."""
    if isinstance(exc, OSError) and not isinstance(exc, PlannerError) and exc.filename:
        return f"{exc.filename}: {exc.strerror}"
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return " ".join(lines) or type(exc).__name__
