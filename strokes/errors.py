"""Errors of the :mod:`strokes` package, rooted in :class:`StrokesError`.

Each error carries its diagnostics as attributes so that callers (the CLI, the planner)
can report them in one line without parsing the message.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "StrokesError",
    "InputError",
    "PictureTooLargeError",
    "NothingToDrawError",
    "FormatError",
    "UnitsError",
    "ModeError",
]


class StrokesError(Exception):
    """Root of every error raised by :mod:`strokes`."""


class InputError(StrokesError):
    """An input file cannot be used: unreadable, truncated, unsupported or unsafe.

    Attributes:
        path: the offending file, if any.
    """

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)


class PictureTooLargeError(InputError):
    """The picture header announces more pixels than :mod:`strokes` will decode.

    Attributes:
        size: (width, height) in pixels from the file header.
        limit: the largest accepted pixel count.
    """

    def __init__(self, size: tuple[int, int], limit: int, path: str | Path | None = None) -> None:
        self.size = size
        self.limit = limit
        w, h = size
        what = f"{w}x{h} px ({w * h / 1e6:.0f} Mpx" if w and h else "(unknown size"
        super().__init__(f"picture too large: {what}, limit {limit / 1e6:.0f} Mpx)", path)


class NothingToDrawError(InputError):
    """The input is readable but yields no strokes (a blank picture, an empty SVG)."""


class FormatError(InputError):
    """A ``strokes.json`` document does not follow the ``paintplan.strokes/1`` format."""


class UnitsError(StrokesError, ValueError):
    """A length, angle or canvas string cannot be parsed.

    Attributes:
        text: the string given.
    """

    def __init__(self, message: str, text: str) -> None:
        self.text = text
        super().__init__(message)


class ModeError(StrokesError, ValueError):
    """An unknown stroke mode or an invalid mode parameter."""
