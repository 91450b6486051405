"""Parse lengths, angles and canvas sizes given as text, e.g. at the CLI edge.

Everything returned is SI: metres and radians. Inside :mod:`strokes` only SI is used.

>>> parse_length("10mm")
0.01
>>> parse_canvas("A4")
(0.297, 0.21)
"""

from __future__ import annotations

import math
import re

from .errors import UnitsError

__all__ = [
    "LENGTH_UNITS",
    "ANGLE_UNITS",
    "PAPER_SIZES",
    "parse_length",
    "parse_angle",
    "parse_canvas",
]

#: metres per unit
LENGTH_UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 1e-2,
    "mm": 1e-3,
    "um": 1e-6,
    "in": 0.0254,
    "inch": 0.0254,
    "pt": 0.0254 / 72.0,
    "px": 0.0254 / 96.0,  # CSS pixel
}

#: radians per unit
ANGLE_UNITS: dict[str, float] = {
    "deg": math.pi / 180.0,
    "rad": 1.0,
    "turn": 2.0 * math.pi,
}

#: ISO 216 sizes, portrait (short side, long side) in metres
PAPER_SIZES: dict[str, tuple[float, float]] = {
    "A2": (0.420, 0.594),
    "A3": (0.297, 0.420),
    "A4": (0.210, 0.297),
    "A5": (0.148, 0.210),
    "A6": (0.105, 0.148),
}

_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*([a-zA-Z]*)\s*$")


def _split(text: str, kind: str) -> tuple[float, str]:
    match = _QUANTITY.match(text)
    if match is None:
        raise UnitsError(f"cannot parse {kind} {text!r}", text)
    value = float(match.group(1))
    if not math.isfinite(value):
        raise UnitsError(f"{kind} {text!r} is not finite", text)
    return value, match.group(2).lower()


def parse_length(text: str, default_unit: str | None = None) -> float:
    """Parse a length such as ``"10mm"``, ``"1cm"``, ``"0.01m"``, ``"2in"`` into metres.

    Args:
        text: number followed by a unit among :data:`LENGTH_UNITS`.
        default_unit: unit assumed when the text is a bare number; ``None`` rejects it.

    Raises:
        UnitsError: unknown or missing unit, or not a number.
    """
    value, unit = _split(text, "length")
    if not unit:
        if default_unit is None:
            raise UnitsError(f"length {text!r} has no unit (use e.g. mm, cm, m, in)", text)
        unit = default_unit
    if unit not in LENGTH_UNITS:
        known = ", ".join(LENGTH_UNITS)
        raise UnitsError(f"unknown length unit {unit!r} in {text!r} (known: {known})", text)
    return value * LENGTH_UNITS[unit]


def parse_angle(text: str) -> float:
    """Parse an angle such as ``"45deg"``, ``"0.5rad"``, ``"0.25turn"`` into radians.

    A bare number is taken as degrees, the unit people type angles in.
    """
    value, unit = _split(text, "angle")
    unit = unit or "deg"
    if unit not in ANGLE_UNITS:
        known = ", ".join(ANGLE_UNITS)
        raise UnitsError(f"unknown angle unit {unit!r} in {text!r} (known: {known})", text)
    return value * ANGLE_UNITS[unit]


def parse_canvas(text: str) -> tuple[float, float]:
    """Parse a canvas size into (width, height) in metres.

    Accepted forms: a paper name (``"A4"`` is landscape, 0.297 x 0.210 m; append
    ``"-portrait"`` or ``"P"`` for portrait, e.g. ``"A4P"``), or ``"WxH<unit>"`` such as
    ``"297x210mm"``, ``"0.3x0.2m"``, or with a unit on each side ``"30cmx20cm"``.

    Raises:
        UnitsError: unknown paper, malformed or non-positive size.
    """
    key = text.strip().upper().replace(" ", "")
    portrait = False
    for suffix in ("-PORTRAIT", "PORTRAIT", "P"):
        if key.endswith(suffix) and key[: -len(suffix)] in PAPER_SIZES:
            key, portrait = key[: -len(suffix)], True
            break
    for suffix in ("-LANDSCAPE", "LANDSCAPE", "L"):
        if key.endswith(suffix) and key[: -len(suffix)] in PAPER_SIZES:
            key = key[: -len(suffix)]
            break
    if key in PAPER_SIZES:
        short, long = PAPER_SIZES[key]
        return (short, long) if portrait else (long, short)
    parts = re.split(r"[xX×]", text.strip())
    if len(parts) != 2:
        raise UnitsError(
            f"cannot parse canvas {text!r} (use A3, A4, A5 or WxH with a unit, e.g. 297x210mm)",
            text,
        )
    w_text, h_text = parts[0].strip(), parts[1].strip()
    _, h_unit = _split(h_text, "canvas height")
    _, w_unit = _split(w_text, "canvas width")
    if not h_unit and not w_unit:
        raise UnitsError(f"canvas {text!r} has no unit (e.g. 297x210mm)", text)
    width = parse_length(w_text, default_unit=h_unit or None)
    height = parse_length(h_text, default_unit=w_unit or None)
    if width <= 0 or height <= 0:
        raise UnitsError(f"canvas {text!r} must have a positive width and height", text)
    return width, height
