"""What calibration adds to a cell: the brush's mark width and the records of where the
calibrated values came from (data only; :mod:`robot.calibration_file` reads their tables).

Tables of a cell file (written by ``paintplan calibrate``, checked on load like every key):

* ``[surface]``: the canvas height map (:class:`robot.surface.CanvasSurface`): ``degree``,
  ``coefficients`` [m], ``bounds`` [m];
* ``[brush_model]``: the mark width against press depth (:class:`BrushWidthModel`):
  ``tip_width`` [m], ``slope`` [m/m], ``max_depth`` [m];
* ``[calibration.canvas]``, ``[calibration.brush]``: provenance (:class:`CalibrationRecord`):
  ``source`` (file name), ``sha256``, ``date`` (ISO 8601) and figures of the fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robot.surface import CanvasSurface

#: Kinds of calibration a cell records.
KINDS = ("canvas", "brush")


@dataclass(frozen=True)
class BrushWidthModel:
    """The brush's mark width against press depth, ``w(d) = tip_width + slope * d``
    (clipped to ``[0, max_depth]``), as calibrated; ``planner.settings.BrushModel`` is
    built from it.

    Attributes:
        tip_width: width of the mark when the bristles just touch [m].
        slope: width gained per metre of press depth [m/m].
        max_depth: deepest press the brush allows [m].
    """

    tip_width: float
    slope: float
    max_depth: float


@dataclass(frozen=True)
class CalibrationRecord:
    """Where a calibrated part of the cell came from.

    Attributes:
        kind: "canvas" or "brush".
        source: the data file's name; ``sha256``: its hash (hex); ``date``: ISO 8601.
        figures: the fit's figures, ``(name, value)`` pairs (SI lengths, counts), e.g.
            ``("rms_residual", 4e-5)``.
    """

    kind: str
    source: str
    sha256: str
    date: str
    figures: tuple[tuple[str, float | int | str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The ``[calibration.<kind>]`` table (and plan.json's record)."""
        return {
            "source": self.source,
            "sha256": self.sha256,
            "date": self.date,
            **dict(self.figures),
        }


def surface_table(surface: CanvasSurface) -> dict[str, Any]:
    """The ``[surface]`` table of ``surface`` (not flat)."""
    return {
        "degree": surface.degree,
        "coefficients": list(surface.coefficients),
        "bounds": list(surface.bounds),
    }


def brush_model_table(model: BrushWidthModel) -> dict[str, float]:
    """The ``[brush_model]`` table of ``model``."""
    return {"tip_width": model.tip_width, "slope": model.slope, "max_depth": model.max_depth}
