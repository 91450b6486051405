"""The calibrations end to end, one call each (what ``paintplan calibrate`` runs).

* :func:`calibrate_canvas`: a points file -> the cell file with the fitted pose, surface
  and their record;
* :func:`write_brush_sheet`: the brush test sheet planned, validated and exported as a plan
  folder by the normal pipeline;
* :func:`calibrate_brush`: a scan of the painted sheet -> the cell file with the fitted
  width model and its record.

Nothing is written unless the whole calibration succeeds (see :mod:`.cellfile`).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from planner.calibrate.brushfit import BrushFit, fit_brush
from planner.calibrate.canvas import CanvasFit, CanvasTolerances, fit_canvas, read_points
from planner.calibrate.cellfile import commit, pose_keys, read_base, record, updated_text
from planner.calibrate.scan import WORK_SIDE, SheetScan, measure
from planner.calibrate.sheet import paint_color, sheet_drawing, sheet_for
from planner.job import ExportOptions, PlanJob
from planner.pipeline import PlanResult, run
from planner.retime import RetimeSettings
from planner.settings import BrushModel, PlanSettings
from robot.calibration import (
    BrushWidthModel,
    CalibrationRecord,
    brush_model_table,
    surface_table,
)
from robot.cell import PRESETS, Cell
from strokes.io import write_strokes_json

#: The sheet's strokes file, as the plan folder's ``settings.input`` names it.
SHEET_INPUT = "brush-sheet.strokes.json"


@dataclass(frozen=True)
class CanvasCalibration:
    """A canvas calibration: the fit, the cell as written (loaded back) and its record."""

    fit: CanvasFit
    cell: Cell
    record: CalibrationRecord
    out: Path


@dataclass(frozen=True)
class BrushCalibration:
    """A brush calibration: the scan's measurements, the fit, the cell as written."""

    scan: SheetScan
    fit: BrushFit
    cell: Cell
    record: CalibrationRecord
    out: Path


def _own_name(base: Cell) -> dict[str, str]:
    """A name for the calibrated cell when the base is named after a preset (the checker
    holds a cell with a preset's name to that preset; the loader names a changed preset
    ``<preset>-custom``, :func:`robot.cell_file.cell_from_dict`)."""
    preset = base.name.removesuffix("-custom")
    return {"name": f"{preset}-calibrated"} if preset in PRESETS else {}


def calibrate_canvas(
    points: Path,
    out: Path,
    config: Path | None = None,
    force: bool = False,
    tolerances: CanvasTolerances | None = None,
) -> CanvasCalibration:
    """Fit the canvas of ``config`` (default: the bundled cell) to the touched ``points``
    and write the cell file ``out``: ``canvas.origin`` and ``canvas.rpy_deg`` set, the
    ``[surface]`` table set (or removed: it belonged to the old pose), the record in
    ``[calibration.canvas]``; every other key kept.

    Raises:
        CalibrationError: bad points or a fit that is not a canvas; ConfigError: a bad base
            file. ``out`` is untouched then.
    """
    text, base = read_base(config)
    pts = read_points(points)
    fit = fit_canvas(pts, base.canvas.width, base.canvas.height, tolerances)
    figures: dict[str, float | int | str] = {
        "points": len(pts),
        "rms_residual": round(fit.rms, 9),
        "max_in_plane": round(float(fit.in_plane.max()), 9),
        "max_normal": round(float(abs(fit.normal).max()), 9),
        "surface_degree": 0 if fit.surface.flat else fit.surface.degree,
    }
    rec = record("canvas", points, figures)
    surface = None
    if not fit.surface.flat:
        comment = f"canvas height map fitted by `paintplan calibrate canvas {points.name}`"
        surface = (comment, surface_table(fit.surface))
    new = updated_text(
        text,
        {"": _own_name(base), "canvas": pose_keys(fit.base_T_canvas)},
        {"surface": surface},
        rec,
    )
    cell = commit(out, new, config, force)
    return CanvasCalibration(fit, cell, rec, out)


def write_brush_sheet(
    out: Path, cell: Cell, force: bool = False, retime: RetimeSettings | None = None
) -> PlanResult:
    """Plan the brush test sheet on ``cell`` with its brush model (:meth:`BrushModel.for_cell`)
    and write it as a plan folder ``out`` (:func:`planner.pipeline.run`: validated, exported
    only when valid). Returns the :class:`planner.pipeline.PlanResult`."""
    brush = BrushModel.for_cell(cell)
    drawing = sheet_drawing(sheet_for(cell, brush), brush, paint_color(cell))
    with tempfile.TemporaryDirectory(prefix="paintplan-sheet-") as tmp:
        source = Path(tmp) / SHEET_INPUT
        write_strokes_json(drawing, source)
        job = PlanJob(
            source,
            out,
            cell,
            plan=PlanSettings(brush=brush),
            retime=retime or RetimeSettings(),
            export=ExportOptions(force=force),
        )
        return run(job)


def calibrate_brush(
    scan: Path, out: Path, config: Path | None = None, force: bool = False
) -> BrushCalibration:
    """Fit the width model to a photo or scan of the sheet :func:`write_brush_sheet` wrote
    for the cell of ``config`` and write the cell file ``out``: ``[brush_model]`` set, the
    record in ``[calibration.brush]``; every other key kept.

    Raises:
        CalibrationError: the sheet is not found in the picture, or too few strokes can be
            measured; strokes.InputError: not a picture. ``out`` is untouched then.
    """
    import strokes

    text, base = read_base(config)
    brush = BrushModel.for_cell(base)
    sheet = sheet_for(base, brush)
    picture = strokes.read_picture(scan, max_side=WORK_SIDE)
    widest = 1.5 * brush.width_at_depth(brush.max_depth)
    measured = measure(picture.grey, sheet, widest)
    fit = fit_brush(measured.strokes, brush.max_depth)
    figures: dict[str, float | int | str] = {
        "strokes": fit.used,
        "left_out": len(fit.left_out),
        "rms_residual": round(fit.rms, 9),
        "pixel": round(measured.pixel, 9),
    }
    if fit.left_out:
        figures["left_out_strokes"] = ", ".join(str(i + 1) for i, _, _ in fit.left_out)
    rec = record("brush", scan, figures)
    m = fit.model
    model = BrushWidthModel(round(m.tip_width, 9), round(m.slope, 6), m.max_depth)
    comment = (
        "mark width w = tip_width + slope * depth, fitted by "
        f"`paintplan calibrate brush {scan.name}`"
    )
    new = updated_text(
        text, {"": _own_name(base)}, {"brush_model": (comment, brush_model_table(model))}, rec
    )
    cell = commit(out, new, config, force)
    return BrushCalibration(measured, fit, cell, rec, out)
