"""One plan job: its input, its cell and every setting, typed and frozen.

:class:`PlanJob` is what :func:`planner.pipeline.run` plans and what :mod:`planner.batch`
ships to its workers; :meth:`PlanJob.record` is the ``settings`` block of the plan folder's
``plan.json`` (input hash and every option), which a batch resume compares against.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import safeio
from planner.check import ValidationSettings
from planner.errors import SettingsError
from planner.retime import RetimeSettings
from planner.settings import PlanSettings
from robot import irb120
from robot.cell import Cell
from strokes.modes import DEFAULT_WIDTH

#: ``progress(stage, done, total)``: the library's progress interface. ``stage`` names the
#: running stage ("strokes", "plan", "refine", "retime", "validate", "export"); each stage
#: counts on its own: ``done`` of its ``total`` (None while the amount of work is unknown),
#: and its last call has ``done == total``. Front ends draw it (the CLI: a bar a stage).
Progress = Callable[[str, int, int | None], None]


class Status(enum.Enum):
    """What a plan came to."""

    COMPLETE = "complete"  #: valid, every stroke painted; exported
    INCOMPLETE = "incomplete"  #: valid, some stroke parts unpaintable (listed); exported
    INVALID = "invalid"  #: planned but failed validation; not exported


#: hatch spacing below this fraction of the line width only paints the same band again
MIN_SPACING_RATIO = 0.25


@dataclass(frozen=True)
class StrokeOptions:
    """How a picture becomes strokes (see :func:`strokes.load`); lengths in metres."""

    mode: str | None = None
    margin: float = 0.010
    width: float | None = None
    spacing: float | None = None
    angle: float = math.pi / 4
    colors: int = 4
    max_length: float | None = 0.25
    palette: tuple[str, ...] | None = None  #: pots to paint with (None: all of the cell's)
    budget: int | None = None  #: paint mode: at most this many strokes (None: no limit)

    def __post_init__(self) -> None:
        if self.colors < 1:
            raise SettingsError(f"colors must be at least 1, got {self.colors}")
        if self.budget is not None and self.budget < 1:
            raise SettingsError(f"budget must be at least 1 stroke, got {self.budget}")
        if self.budget is not None and self.mode != "paint":
            raise SettingsError("a stroke budget is for paint mode only (--mode paint)")
        width = DEFAULT_WIDTH if self.width is None else self.width
        if self.spacing is not None and self.spacing < MIN_SPACING_RATIO * width:
            raise SettingsError(
                f"spacing {self.spacing * 1e3:.3g} mm is far below the line width "
                f"{width * 1e3:.3g} mm (at least {MIN_SPACING_RATIO:g} x the width): the lines "
                "would paint over each other many times"
            )


@dataclass(frozen=True)
class ExportOptions:
    """How the plan folder is written.

    Attributes:
        force: replace an existing plan folder (never a folder holding anything else).
        rapid: the RAPID program: "cartesian" (MoveL through robtargets) or "joint"
            (timed MoveAbsJ); see :data:`planner.io.export.PROGRAMS`.
    """

    force: bool = False
    rapid: str = "cartesian"


@dataclass(frozen=True)
class PlanJob:
    """One plan: an input (None: the bundled demo), its output folder, a cell, every setting.

    ``validation`` defaults to the plan's own tracking and tilt tolerances; the refinement
    switch is ``plan.refine``.
    """

    input: Path | None
    out: Path
    cell: Cell
    strokes: StrokeOptions = field(default_factory=StrokeOptions)
    plan: PlanSettings = field(default_factory=PlanSettings)
    retime: RetimeSettings = field(default_factory=RetimeSettings)
    validation: ValidationSettings | None = None
    export: ExportOptions = field(default_factory=ExportOptions)
    #: where the strokes came from when not from ``input``'s picture (a resumed plan: its
    #: source plan and stroke numbering, :func:`planner.resume.resume_job`); JSON-able,
    #: recorded as ``settings.origin``
    origin: Mapping[str, Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        payload = self.cell.payload_mass + self.cell.brush.mass  # the brush is payload too
        if not (math.isfinite(payload) and payload <= irb120.RATED_PAYLOAD):
            raise SettingsError(
                f"payload {payload:g} kg (payload_mass {self.cell.payload_mass:g} kg + brush "
                f"{self.cell.brush.mass:g} kg): the {irb120.NAME} carries at most "
                f"{irb120.RATED_PAYLOAD:g} kg"
            )
        if self.validation is None:
            v = ValidationSettings(
                tracking_tolerance=self.plan.tracking_tolerance,
                tilt_tolerance=self.plan.tilt_tolerance,
            )
            object.__setattr__(self, "validation", v)

    @property
    def checks(self) -> ValidationSettings:
        """The validation settings (always set after construction)."""
        assert self.validation is not None
        return self.validation

    def record(self, source: Path) -> dict[str, Any]:
        """The plan.json ``settings``: the input's name and sha256, the cell (its name and
        the sha256 of its content, :func:`cell_hash`), every option, ``origin`` when set,
        and (for a calibrated cell) ``calibration``: where its canvas and brush came from."""
        origin = {} if self.origin is None else {"origin": dict(self.origin)}
        settings: dict[str, Any] = {
            **origin,
            "input": str(source.name),
            "input_sha256": file_hash(source),
            "cell": self.cell.name,
            "cell_sha256": cell_hash(self.cell),
            "export": {"rapid": self.export.rapid},
            "strokes": asdict(self.strokes),
            "plan": self.plan.to_dict(),
            "retime": {k: v for k, v in asdict(self.retime).items() if _jsonable(v)},
            "validation": self.checks.to_dict(),
        }
        if self.cell.calibration:
            settings["calibration"] = {r.kind: r.to_dict() for r in self.cell.calibration}
        return settings


def cell_hash(cell: Cell) -> str:
    """sha256 of the cell's content (its plan.json ``cell`` section as canonical JSON), hex:
    two cells of the same name but another pot, canvas or brush differ."""
    from planner.io.cell import cell_to_dict
    from planner.io.jsonfile import plain

    text = json.dumps(plain(cell_to_dict(cell)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def file_hash(path: Path) -> str:
    """sha256 of the file's bytes, hex."""
    h = hashlib.sha256()
    with safeio.open_regular(path) as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _jsonable(v: Any) -> bool:
    return isinstance(v, int | float | str | bool | dict | list | type(None))
