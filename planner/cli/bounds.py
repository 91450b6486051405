"""The range of every numeric option, stated once: ``--help`` prints it, the parser checks it.

A value outside its range is one line naming the option and the range, in the units the
user typed (``--paint-speed: must be 5 mm/s to 778 mm/s (what the arm keeps along the
canvas), got 100000 mm/s``), exit 2: nothing that exhausts memory (a 1 um/s paint speed
is 226 million samples), never ends (a 0.00001 mm resampling step) or means nothing (a 1 m
tracking tolerance, a negative clearance) reaches the library.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from planner.errors import SettingsError
from planner.settings import MAX_STROKES


@dataclass(frozen=True)
class Range:
    """A closed range ``[lo, hi]`` in SI, shown in ``unit`` (``scale`` SI per unit)."""

    lo: float
    hi: float
    unit: str = ""
    scale: float = 1.0

    def show(self, value: float) -> str:
        shown = value / self.scale
        if not self.unit and float(shown).is_integer():
            return str(int(shown))
        text = f"{shown:.0f}" if 1e4 <= abs(shown) < 1e9 else f"{shown:.4g}"
        return f"{text} {self.unit}".rstrip()

    def __str__(self) -> str:
        return f"{self.show(self.lo)} to {self.show(self.hi)}"

    def check(self, option: str, value: float, hi: float | None = None, why: str = "") -> float:
        """``value`` when inside (``hi`` replaces the upper bound, ``why`` explains it).

        Raises:
            SettingsError: outside the range, naming ``option`` and the range.
        """
        top = self.hi if hi is None else hi
        if not self.lo <= value <= top:
            shown = f"{self.show(self.lo)} to {self.show(top)}"
            raise SettingsError(
                f"{option}: must be {shown}{f' ({why})' if why else ''}, got {self.show(value)}"
            )
        return value


MM, MM_S = 1e-3, 1e-3
DEG = 3.141592653589793 / 180.0

#: TCP tracking tolerance: the timing blends a stroke's small turns within 60 um
#: (planner.retime.RetimeSettings.blend_tolerance), so a tighter one cannot validate (the
#: demo at 0.01 mm: 56 um off); above 1 mm the brush paints beside a 2 mm line
TOLERANCE = Range(0.07 * MM, 1.0 * MM, "mm", MM)
#: tool tilt tolerance (the planner's own cap: tilted further the brush paints sideways)
TILT = Range(0.5 * DEG, 30.0 * DEG, "deg", DEG)
#: clearance the checker demands (0: touching)
CLEARANCE = Range(0.0, 100 * MM, "mm", MM)
#: paint speed: the upper bound is the arm's, per cell (robot.reach.paint_speed_limit)
PAINT_SPEED = Range(5 * MM_S, 10.0, "mm/s", MM_S)
#: speed along the canvas normal landing, and in a dip: at most the press speed
CONTACT_SPEED = Range(5 * MM_S, 250 * MM_S, "mm/s", MM_S)
#: height of the contact zone: at most the hover height the brush approaches from
CONTACT_ZONE = Range(0.5 * MM, 15 * MM, "mm", MM)
#: TCP acceleration while painting
TCP_ACCEL = Range(0.1, 50.0, "m/s^2")
#: a stroke turn above this is a corner the brush stops on
STOP_ANGLE = Range(1.0 * DEG, 180.0 * DEG, "deg", DEG)
#: hatch angle
ANGLE = Range(-360.0 * DEG, 360.0 * DEG, "deg", DEG)
#: hatch spacing (the lower bound also follows the width: planner.job.MIN_SPACING_RATIO)
SPACING = Range(0.0, 50 * MM, "mm", MM)
#: paint colours (paint mode) and suggested pots
COLORS = Range(1, 32)
#: paint mode's stroke budget (a plan holds at most MAX_STROKES strokes)
BUDGET = Range(1, MAX_STROKES)
#: resampling step along strokes (0: keep the simplified vertices)
STEP = Range(0.1 * MM, 10 * MM, "mm", MM)
#: longest stroke per paint dip ('none': never split)
MAX_LENGTH = Range(10 * MM, 100.0, "mm", MM)
#: canvas sides of ``paintplan strokes``
CANVAS_SIDE = Range(10 * MM, 2.0, "mm", MM)
#: random seed (numpy's generators take 0 .. 2^32 - 1 as a plain seed)
SEED = Range(0, 2**32 - 1)
#: violations listed by ``paintplan check``
MAX_VIOLATIONS = Range(0, 100_000)
#: the stroke ``resume`` and ``stream --from-stroke`` start at (plan.json's ``index``; the
#: upper bound also follows the plan: its last stroke)
FROM_STROKE = Range(0, MAX_STROKES - 1)


def usable_cores() -> int:
    """Cores this process may run on (the upper bound of ``batch --jobs``)."""
    return len(os.sched_getaffinity(0))


def integer(option: str, value: int, bounds: Range, hi: int | None = None, why: str = "") -> int:
    """An integer option inside ``bounds`` (see :meth:`Range.check`)."""
    return int(bounds.check(option, value, None if hi is None else float(hi), why))
