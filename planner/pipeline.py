"""The whole job: input file -> strokes -> joint path -> timed, validated, exported plan.

``run(PlanJob(...))`` is what ``paintplan plan`` calls; it works without the CLI. It returns
a :class:`PlanResult` whose ``status`` says what happened (:class:`planner.job.Status`) and
raises the typed errors of :mod:`planner.errors` (and of strokes/robot) for bad input.
"""

from __future__ import annotations

import logging
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

import safeio
import strokes
from planner.check import ValidationReport, validate_plan
from planner.errors import InputMismatchError, InputTooLargeError, OutputExistsError, PlannerError
from planner.job import ExportOptions, PlanJob, Progress, Status, StrokeOptions, file_hash
from planner.path.plan import plan_drawing
from planner.retime import RetimeSettings, retime
from planner.settings import MAX_SAMPLES, MAX_STROKES, BrushModel
from planner.types import JointPlan, Trajectory
from planner.view.preview import write_preview
from robot.cell import Box, Cell
from robot.model import RobotModel
from strokes.types import Drawing

__all__ = [
    "ExportOptions",
    "PlanJob",
    "PlanResult",
    "Status",
    "StrokeOptions",
    "check_output",
    "demo_input",
    "file_hash",
    "load_drawing",
    "run",
]

log = logging.getLogger(__name__)

T = TypeVar("T")


def demo_input() -> Path:
    """The picture bundled with the package (planned when no input is given)."""
    return Path(str(resources.files("planner").joinpath("data/demo.png")))


@dataclass
class PlanResult:
    """What a job produced: ``out`` is None unless exported (``status`` not INVALID)."""

    out: Path | None
    drawing: Drawing
    plan: JointPlan
    trajectory: Trajectory
    report: ValidationReport
    timings: dict[str, float]
    status: Status
    warnings: tuple[str, ...] = ()  #: what the user should know (the job's and the planner's)

    def summary(self) -> dict[str, Any]:
        r = self.report
        paint = sum(s.t_end - s.t_start for s in self.trajectory.segments if s.kind == "paint")
        return {
            "strokes": len(self.drawing.strokes),
            "skipped_parts": len(self.plan.skipped),
            "duration": self.trajectory.duration,
            "paint_time": paint,
            "max_tracking_error": r.max_tracking_error,
            "min_clearance": r.min_clearance,
            "max_torque_ratio": r.max_torque_ratio,
            "planning_time": self.timings.get("total", 0.0),
            "valid": r.ok,
        }


def stroke_palette(cell: Cell, chosen: tuple[str, ...] | None) -> tuple[str, ...] | None:
    """The paint pots' colours (``chosen``: a subset of them, in that order); None when
    the cell has no paint pot (strokes then uses its default palette)."""
    pots = tuple(p.color for p in cell.pots if p.color != "rinse")
    if chosen is None:
        return pots or None
    missing = [c for c in chosen if c not in pots]
    if missing:
        raise InputMismatchError(
            f"palette colour {', '.join(missing)} is not a pot of the cell ({', '.join(pots)})"
        )
    return chosen


def load_drawing(
    path: Path, cell: Cell, opts: StrokeOptions, brush: BrushModel | None = None
) -> Drawing:
    """A picture, SVG or strokes.json as a Drawing on the cell's canvas, in painting order,
    in the cell's paints and the widths ``brush`` can paint."""
    if not path.exists():
        raise strokes.InputError(f"{path}: no such file")
    if path.is_dir():
        raise strokes.InputError(f"{path}: is a directory, expected a picture, SVG or strokes.json")
    c, b = cell.canvas, brush or BrushModel()
    if path.suffix.lower() == ".json":
        drawing = strokes.read_strokes_json(path)
        if abs(drawing.width - c.width) > 1e-6 or abs(drawing.height - c.height) > 1e-6:
            raise InputMismatchError(
                f"{path}: canvas {drawing.width * 1e3:.0f} x {drawing.height * 1e3:.0f} mm "
                f"does not match the cell's {c.width * 1e3:.0f} x {c.height * 1e3:.0f} mm",
                path,
            )
        return drawing
    drawing = strokes.load(
        path,
        opts.mode,
        canvas=(c.width, c.height),
        margin=opts.margin,
        width=opts.width,
        spacing=opts.spacing,
        angle=opts.angle,
        colors=opts.colors,
        max_length=opts.max_length,
        palette=stroke_palette(cell, opts.palette) or strokes.DEFAULT_POTS,
        brush=strokes.BrushSpec(b.tip_width, b.width_at_depth(b.max_depth)),
        options=None if opts.budget is None else {"strokes": opts.budget},
    )
    ordered, report = strokes.order(drawing)
    log.info("ordering: pen-up travel %.3f m -> %.3f m", report.travel_before, report.travel_after)
    return ordered


def check_size(drawing: Drawing, source: Path, limit: int = MAX_STROKES) -> None:
    """Refuse a drawing of more than ``limit`` strokes before minutes of planning start.

    Raises:
        InputTooLargeError: too many strokes.
    """
    if len(drawing.strokes) > limit:
        raise InputTooLargeError(
            f"{source}: {len(drawing.strokes)} strokes, more than the {limit} a plan supports "
            "(about a minute of planning per 1,000); split the drawing or use a coarser mode",
            source,
        )


def check_duration(drawing: Drawing, source: Path, settings: RetimeSettings) -> None:
    """Refuse a drawing whose painting alone (its length at the paint speed) takes more
    samples than a trajectory may have (``planner.settings.MAX_SAMPLES``), before planning.

    Raises:
        InputTooLargeError: the painting would take too long.
    """
    length = drawing.paint_length()
    speed = settings.tcp_speed * settings.speed_scale  # (slowed by --speed-scale)
    seconds = length / speed
    if not seconds / settings.dt < MAX_SAMPLES:
        raise InputTooLargeError(
            f"{source}: painting {length:.4g} m of strokes at "
            f"{speed * 1e3:g} mm/s takes {seconds / 3600:.3g} h, more than the "
            f"{MAX_SAMPLES * settings.dt / 3600:.3g} h ({MAX_SAMPLES:,} samples at "
            f"{settings.dt * 1e3:g} ms) a plan supports; paint fewer strokes or faster",
            source,
        )


def check_on_canvas(drawing: Drawing, source: Path, tolerance: float = 1e-6) -> None:
    """Refuse strokes that leave the canvas: paint is never planned where there is no canvas.

    Raises:
        InputMismatchError: a point is not finite, or lies more than ``tolerance`` [m]
            outside ``[0, width] x [0, height]``; the message names the stroke and how far.
    """
    size = np.array([drawing.width, drawing.height])
    for index, stroke in enumerate(drawing.strokes):
        p = np.asarray(stroke.points, dtype=float)
        if not np.all(np.isfinite(p)):
            raise InputMismatchError(f"{source}: stroke {index} has non-finite points", source)
        beyond = np.maximum(-p, p - size).max(axis=1)  # per point: distance past an edge
        k = int(np.argmax(beyond))
        if beyond[k] > tolerance:
            # Python floats: a point near the float range reads "inf mm", without a warning.
            x, y = (float(v) * 1e3 for v in p[k])
            raise InputMismatchError(
                f"{source}: stroke {index} leaves the canvas by {float(beyond[k]) * 1e3:.1f} mm "
                f"(point {x:.1f}, {y:.1f} mm; canvas {size[0] * 1e3:.0f} x {size[1] * 1e3:.0f} mm)",
                source,
            )


def job_warnings(job: PlanJob, drawing: Drawing) -> list[str]:
    """What would otherwise surprise silently: no paint pots, strokes wider than the brush
    can paint (painted at its widest), obstacles over the canvas."""
    warnings = []
    pots = job.cell.pots
    if not pots:
        warnings.append("the cell has no pots: the brush is never dipped")
    elif all(p.color == "rinse" for p in pots):
        warnings.append("the cell has only a rinse pot: the brush is never loaded with paint")
    brush = job.plan.brush
    widest = brush.width_at_depth(brush.max_depth)
    wide = [s.width for s in drawing.strokes if s.width > widest + 1e-9]
    if wide:
        warnings.append(
            f"{len(wide)} strokes wider than the brush paints ({max(wide) * 1e3:.1f} mm at "
            f"most, brush {widest * 1e3:.1f} mm): painted {widest * 1e3:.1f} mm wide"
        )
    for box in job.cell.obstacles:
        covered = _over_canvas(box, job.cell)
        if covered is not None:
            x0, x1, y0, y1 = (v * 1e3 for v in covered)
            warnings.append(
                f"obstacle {box.name!r} lies over the canvas (x {x0:.0f}..{x1:.0f} mm, "
                f"y {y0:.0f}..{y1:.0f} mm): strokes under it cannot be painted"
            )
    return warnings


def _over_canvas(box: Box, cell: Cell, height: float = 0.3) -> tuple[float, ...] | None:
    """The canvas rectangle (x0, x1, y0, y1) [m] under ``box`` when it stands within
    ``height`` above the surface, else None (bounding box of its corners, canvas frame)."""
    half = np.asarray(box.size) / 2
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = np.asarray(box.center) + signs * half
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    p = corners @ canvas_T_base[:3, :3].T + canvas_T_base[:3, 3]
    lo, hi = p.min(axis=0), p.max(axis=0)
    c = cell.canvas
    x0, x1 = max(lo[0], 0.0), min(hi[0], c.width)
    y0, y1 = max(lo[1], 0.0), min(hi[1], c.height)
    if x0 >= x1 or y0 >= y1 or hi[2] <= 1e-4 or lo[2] >= height:
        return None
    return (x0, x1, y0, y1)


class _Stages:
    """Times each stage into ``timings`` and tells ``progress`` when one starts
    (``done = 0``, ``total`` None) and ends (``done = total``: its count, or 1 of 1)."""

    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def run(self, name: str, work: Callable[[], T], key: str | None = None) -> T:
        if self.progress is not None:
            self.progress(name, 0, None)
        t = time.perf_counter()
        value = work()
        self.timings[key or name] = time.perf_counter() - t
        self.end(name)
        return value

    def end(self, name: str) -> None:
        """Tell ``progress`` the stage is done (with its count, when it counted)."""
        if self.progress is not None:
            n = self.counts.get(name, 1)
            self.progress(name, n, n)

    def counter(self, name: str) -> Callable[[int, int], None] | None:
        """A ``progress(done, total)`` for a stage that counts its items."""
        progress = self.progress
        if progress is None:
            return None

        def count(done: int, total: int) -> None:
            self.counts[name] = total
            progress(name, done, total)

        return count


def run(
    job: PlanJob, progress: Progress | None = None, drawing: Drawing | None = None
) -> PlanResult:
    """Plan ``job`` end to end and write its plan folder (unless validation fails).

    ``drawing``: plan these strokes (in painting order, as given) instead of reading
    ``job.input``, which then names the file they came from (hashed into the record).
    """
    check_output(job.out, job.export.force, probe=True)
    stages = _Stages(progress)
    t0 = time.perf_counter()
    source = job.input or demo_input()
    given = drawing
    drawing = stages.run(
        "strokes",
        lambda: given or load_drawing(source, job.cell, job.strokes, job.plan.brush),
    )
    if not drawing.strokes:
        raise strokes.NothingToDrawError(f"{source}: nothing to paint")
    check_size(drawing, source)
    check_duration(drawing, source, job.retime)
    check_on_canvas(drawing, source)
    warnings = job_warnings(job, drawing)
    for warning in warnings:
        log.info("warning: %s", warning)
    plan = stages.run(
        "plan", lambda: plan_drawing(drawing, job.cell, job.plan, stages.counter("plan"))
    )
    robot = RobotModel.for_cell(job.cell)

    def validated() -> None:  # after validation, before the export's last files
        stages.timings["total"] = time.perf_counter() - t0
        for stage, seconds in stages.timings.items():
            log.info("stage %-9s %7.3f s", stage, seconds)

    out: Path | None
    if job.plan.refine:
        plan, trajectory, report = _refine(job, plan, robot, stages)
        validated()
        out = None
        if report.ok:
            out = stages.run(
                "export",
                lambda: _export(job, source, drawing, plan, trajectory, report, stages.timings),
            )
    else:
        trajectory = stages.run("retime", lambda: retime(plan, robot, job.retime))
        out, report = _validate_and_export(
            job, source, drawing, plan, trajectory, stages, validated
        )
    status = Status.COMPLETE if plan.complete else Status.INCOMPLETE
    if not report.ok:
        log.info("plan failed validation; not exported (%d violations)", len(report.violations))
        status = Status.INVALID
    warnings += [w for w in plan.warnings if w not in warnings]
    return PlanResult(
        out, drawing, plan, trajectory, report, stages.timings, status, tuple(warnings)
    )


def _retime_and_validate(
    job: PlanJob, plan: JointPlan, robot: RobotModel, stages: _Stages
) -> tuple[Trajectory, ValidationReport]:
    trajectory = stages.run("retime", lambda: retime(plan, robot, job.retime))
    report = stages.run("validate", lambda: validate_plan(trajectory, plan, job.checks))
    return trajectory, report


def _refine(
    job: PlanJob, plan: JointPlan, robot: RobotModel, stages: _Stages
) -> tuple[JointPlan, Trajectory, ValidationReport]:
    """Smooth each stroke with the NLP, then keep whichever plan validates better.

    Both plans are retimed and validated (:func:`planner.path.choose.choose_plan` states the
    rule); the winner's trajectory and report are reused when the choice kept them.
    """
    from planner.path.choose import choose_plan
    from planner.path.refine import refine_plan

    refined = stages.run("refine", lambda: refine_plan(plan, robot, settings=job.plan))
    choice = stages.run(
        "validate",
        lambda: choose_plan(plan, refined, robot, job.retime, job.checks),
        key="retime+validate both",
    )
    log.info("refinement: kept the %s plan (%s)", choice.chosen, choice.reason)
    best = choice.best
    if best.trajectory is None or best.report is None:
        trajectory, report = _retime_and_validate(job, best.plan, robot, stages)
        return best.plan, trajectory, report
    return best.plan, best.trajectory, best.report


def _validate_and_export(
    job: PlanJob,
    source: Path,
    drawing: Drawing,
    plan: JointPlan,
    trajectory: Trajectory,
    stages: _Stages,
    validated: Callable[[], None],
) -> tuple[Path | None, ValidationReport]:
    """Validate ``trajectory`` and write its plan folder meanwhile (a forked writer, see
    :func:`planner.io.export.validate_and_write_plan_folder`); nothing is written when the
    report is not ok. ``timings["export"]`` is the wall time the export adds after the
    validation (its files were written while it ran)."""
    from planner.io.export import validate_and_write_plan_folder

    planning_time = sum(v for k, v in stages.timings.items() if k not in ("validate", "total"))
    marks: dict[str, float] = {}

    def validate() -> ValidationReport:
        report = stages.run("validate", lambda: validate_plan(trajectory, plan, job.checks))
        validated()
        marks["validated"] = time.perf_counter()
        if report.ok and stages.progress is not None:
            stages.progress("export", 0, None)
        return report

    def before_commit() -> None:
        check_output(job.out, job.export.force)  # again: the folder may have changed meanwhile

    out, report = validate_and_write_plan_folder(
        job.out,
        trajectory,
        drawing,
        job.cell,
        validate=validate,
        before_commit=before_commit,
        **_folder_options(job, source, drawing, plan, trajectory, planning_time),
    )
    if out is not None:
        stages.timings["export"] = time.perf_counter() - marks["validated"]
        stages.end("export")
        log.info("stage %-9s %7.3f s (after validation)", "export", stages.timings["export"])
    return out, report


def _folder_options(
    job: PlanJob,
    source: Path,
    drawing: Drawing,
    plan: JointPlan,
    trajectory: Trajectory,
    planning_time: float,
) -> dict[str, Any]:
    """The plan folder's contents but the report (write_plan_folder's keyword arguments)."""
    from planner.view.plots import plot_joints
    from planner.view.replay import replay_writer

    return {
        "skipped": plan.skipped,
        "validation": job.checks,
        "metrics": {"planning_time": planning_time, "travel_length": plan.travel_length},
        "settings": job.record(source),
        "extra_files": [
            ("preview.png", _preview_writer(job, drawing, trajectory, source)),
            ("joints.png", lambda p: plot_joints(trajectory, p)),
            ("replay.html", replay_writer(trajectory, drawing, job.cell, title=job.out.name)),
        ],
        "force": job.export.force,
        "program": job.export.rapid,
    }


def _export(
    job: PlanJob,
    source: Path,
    drawing: Drawing,
    plan: JointPlan,
    trajectory: Trajectory,
    report: ValidationReport,
    timings: dict[str, float],
) -> Path:
    """Write the plan folder (trajectory, plan.json, RAPID, previews, replay)."""
    from planner.io.export import write_plan_folder

    check_output(job.out, job.export.force)  # again: the folder may have changed meanwhile
    planning_time = sum(v for k, v in timings.items() if k not in ("validate", "total"))
    return write_plan_folder(
        job.out,
        trajectory,
        drawing,
        job.cell,
        report=report,
        **_folder_options(job, source, drawing, plan, trajectory, planning_time),
    )


def _preview_writer(
    job: PlanJob, drawing: Drawing, trajectory: Trajectory, source: Path
) -> Callable[[Path], object]:
    return lambda path: write_preview(
        path, trajectory, drawing, job.cell, job.plan.brush, source, job.strokes.margin
    )


def check_output(out: Path, force: bool, probe: bool = False) -> None:
    """Refuse early (before any planning) an output folder that cannot be written.

    ``force`` replaces only a plan folder (its plan.json says ``paintplan.plan/1``) holding
    nothing but the files a plan writes, or an empty folder: a user's other files are never
    deleted. The folder is replaced by a rename, so it can be neither the current folder
    (or one holding it) nor a mount point. ``probe``: also make (and remove) an empty
    folder where the plan's temporary goes, which finds what permission bits do not tell
    (a read-only or virtual file system, such as ``/proc``).

    Raises:
        OutputExistsError: ``out`` is not a folder, holds something other than a plan (the
            message names what), is a non-empty plan folder and ``force`` is False, or is
            the current folder, one of its parents or a mount point.
        PlannerError: no writable parent.
    """
    from planner.io.export import foreign_files

    if out.exists() and not out.is_dir():
        raise OutputExistsError(out, "exists and is not a folder", replaceable=False)
    where = Path(os.path.abspath(out))
    here = Path.cwd()
    if where == here or where in here.parents:
        what = "the current folder" if where == here else "a folder holding the current one"
        raise PlannerError(f"{out}: is {what}, which a plan cannot replace: name a new folder")
    if out.exists() and os.path.ismount(out):
        raise PlannerError(f"{out}: is a mount point, which a plan cannot replace")
    if out.exists() and any(out.iterdir()):
        if not is_plan_folder(out):
            raise OutputExistsError(out, "exists and is not a plan folder", replaceable=False)
        others = foreign_files(out)
        if others:
            more = f" and {len(others) - 5} more" if len(others) > 5 else ""
            raise OutputExistsError(
                out,
                "is a plan folder that also holds files paintplan did not write "
                f"({', '.join(others[:5])}{more}); move them out first",
                replaceable=False,
            )
        if not force:
            raise OutputExistsError(out, "exists and is not empty", replaceable=True)
    parent = where.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise PlannerError(f"{out}: cannot write it ({parent} is not writable)")
    if probe:
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".paintplan-probe-", dir=parent))
        except OSError as exc:
            raise PlannerError(f"{out}: cannot write it ({parent}: {exc.strerror})") from None


def is_plan_folder(path: Path) -> bool:
    """True when ``path/plan.json`` is a JSON object whose ``format`` is the plan format."""
    from planner.io.export import PLAN_FORMAT
    from planner.io.limits import MAX_PLAN_BYTES

    try:
        doc = safeio.parse_json(safeio.read_bytes(path / "plan.json", MAX_PLAN_BYTES))
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("format") == PLAN_FORMAT
