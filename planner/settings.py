"""Planner settings: the brush's width model and every tolerance, frozen dataclasses."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.errors import SettingsError

if TYPE_CHECKING:
    from robot.cell import Cell

#: largest tool-axis tilt the planner accepts [rad]: beyond it the bristles paint sideways
MAX_TILT_TOLERANCE = math.radians(30.0)

#: most strokes one plan takes: above the paint mode's own budget (8,000), so a painting the
#: tool makes is never refused by its planner; time and memory grow linearly with the
#: strokes (README "Limits"), and more is refused rather than run for longer
MAX_STROKES = 10_000

#: most controller samples one timed trajectory may have (2 h 46 min at the 4 ms period): a
#: whole plan's memory grows with its samples (its arrays, the validation, the export), so
#: this bounds the largest plan's; the retiming refuses more before it samples
MAX_SAMPLES = 2_500_000


@dataclass(frozen=True)
class BrushModel:
    """Stroke width as a function of press depth: ``w(d) = tip_width + slope * d``.

    Attributes:
        tip_width: width of the mark when the bristles just touch [m].
        slope: width gained per metre of press depth [m/m].
        max_depth: deepest press the brush allows [m].
    """

    tip_width: float = 0.001
    slope: float = 1.0
    max_depth: float = 0.006

    @classmethod
    def for_cell(cls, cell: Cell) -> BrushModel:
        """The cell's calibrated width model (``[brush_model]`` of its file, written by
        ``paintplan calibrate brush``), or the default when it has none."""
        m = cell.brush_model
        return cls() if m is None else cls(m.tip_width, m.slope, m.max_depth)

    def depth_for_width(self, width: float) -> float:
        """Press depth that paints ``width`` [m], clipped to ``[0, max_depth]``."""
        return min(max((width - self.tip_width) / self.slope, 0.0), self.max_depth)

    def width_at_depth(self, depth: float) -> float:
        """Mark width [m] at press ``depth`` [m]: ``w(clip(d, 0, max_depth))``."""
        return float(self.widths_at_depths(np.asarray(depth, dtype=float)))

    def widths_at_depths(self, depth: np.ndarray) -> np.ndarray:
        """:meth:`width_at_depth` of every depth in ``depth`` [m] at once."""
        return self.tip_width + self.slope * np.clip(depth, 0.0, self.max_depth)


@dataclass(frozen=True)
class PlanSettings:
    """What the planner aims for and how hard it tries.

    Lengths in metres, angles in radians.
    """

    tracking_tolerance: float = 1e-4  #: TCP distance to the stroke between samples [m]
    tilt_tolerance: float = math.radians(5.0)  #: tool axis vs canvas -z [rad]
    waypoint_spacing: float = 0.002  #: nominal spacing of tracked waypoints [m]
    hover_height: float = 0.015  #: brush tip above the canvas before pressing [m]
    travel_height: float = 0.04  #: lift for moves between strokes [m]
    joint_margin: float = math.radians(2.0)  #: kept from the joint limits [rad]
    influence_distance: float = 0.04  #: collision pairs closer than this get a damper [m]
    damper_gain: float = 0.5  #: velocity-damper gain (fraction of the gap closed per step)
    paint_load: float = 0.6  #: stroke length painted per dip [m]
    dip_depth: float = 0.010  #: tip below the pot rim when dipping [m]
    nominal_speed: float = 0.05  #: TCP speed used to size per-step joint motion [m/s]
    qp_backend: str = "daqp"  #: "daqp" (fast) or "cvxpy" (reference)
    refine: bool = False  #: also try the casadi/ipopt NLP refinement per stroke
    posture_weight: float = 1e-6  #: pull toward the stroke's start posture (tiny: null space)
    damping: float = 1e-6  #: Levenberg-Marquardt damping on dq
    max_iterations: int = 8  #: QP iterations per waypoint
    brush: BrushModel = field(default_factory=BrushModel)
    #: processes planning runs of strokes (same plan as serial, see planner.path.plan);
    #: 0: one per core this process may use, or 1 in a child process
    workers: int = 0
    #: paint the brush carries when the plan starts ("#rrggbb"; None: a clean brush): a
    #: first stroke of another colour rinses first (a plan resumed after a stop)
    brush_paint: str | None = None

    def __post_init__(self) -> None:
        for name in (
            "tracking_tolerance", "tilt_tolerance", "waypoint_spacing", "hover_height",
            "travel_height", "influence_distance", "paint_load", "nominal_speed",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise SettingsError(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(self.workers, int) and self.workers >= 0):
            raise SettingsError(f"workers: 0 (one per core) or more, got {self.workers!r}")
        if self.qp_backend not in ("daqp", "cvxpy"):
            raise SettingsError(f"qp_backend must be 'daqp' or 'cvxpy', got {self.qp_backend!r}")
        if self.tilt_tolerance > MAX_TILT_TOLERANCE:
            raise SettingsError(
                f"tilt_tolerance must be at most {math.degrees(MAX_TILT_TOLERANCE):.0f} deg "
                f"(a brush tilted further paints with its side), "
                f"got {math.degrees(self.tilt_tolerance):.0f} deg"
            )
        if self.travel_height < self.hover_height:
            raise SettingsError("travel_height must not be below hover_height")
        paint = self.brush_paint
        if paint is not None and not (
            isinstance(paint, str) and re.fullmatch(r"#[0-9a-fA-F]{6}", paint)
        ):
            raise SettingsError(f"brush_paint must be a colour #rrggbb or None, got {paint!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlanSettings:
        """The settings :meth:`to_dict` recorded (missing keys take their defaults).

        Raises:
            SettingsError: an unknown key or a malformed value.
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise SettingsError(f"unknown plan setting {unknown[0]!r}")
        values = dict(data)
        if "brush" in values:
            brush = values["brush"]
            if not isinstance(brush, Mapping) or set(brush) - {f.name for f in fields(BrushModel)}:
                raise SettingsError(f"malformed brush setting {brush!r}")
            values["brush"] = BrushModel(**brush)
        try:
            return cls(**values)
        except TypeError as exc:
            raise SettingsError(f"malformed plan settings: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """Every setting (``brush_paint`` only when set: a clean brush records nothing)."""
        out = asdict(self)
        if out["brush_paint"] is None:
            del out["brush_paint"]
        return out
