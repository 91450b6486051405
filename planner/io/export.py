"""The plan folder: write every file of a plan at once, read it back.

:func:`write_plan_folder` writes trajectory.csv, trajectory.npz, plan.json and program.mod
(plus the caller's extra files) into a temporary sibling folder and renames it into place
only when whole. The formats live in their own modules (:mod:`planner.io.trajectory`,
:mod:`planner.io.plan`, :mod:`planner.io.rapid`, :mod:`planner.io.cell`); their names are
re-exported here so ``from planner.io.export import ...`` keeps working.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.errors import PlanFormatError
from planner.io.cell import cell_from_dict, cell_from_plan, cell_to_dict
from planner.io.egm import EGM_MODULE, write_egm_module
from planner.io.folder import atomic_folder, clear
from planner.io.plan import (
    PLAN_FORMAT,
    drawing_from_plan,
    plan_document,
    read_plan_json,
    segments_from_plan,
    skipped_from_plan,
    strokes_from_plan,
    write_plan_json,
)
from planner.io.rapid import RapidOptions, rapid_targets, read_rapid, write_rapid
from planner.io.rapid_program import read_program, write_cartesian_program
from planner.io.trajectory import (
    CSV_COLUMNS,
    CSV_DECIMALS,
    read_trajectory_csv,
    read_trajectory_npz,
    write_trajectory_csv,
    write_trajectory_npz,
)
from planner.types import SkippedPart, Trajectory
from planner.workers import can_fork
from robot.cell import Cell
from strokes.types import Drawing

if TYPE_CHECKING:
    from planner.check import JointLimits, ValidationReport, ValidationSettings

__all__ = [
    "PLAN_FORMAT",
    "CSV_COLUMNS",
    "CSV_DECIMALS",
    "RapidOptions",
    "write_trajectory_csv",
    "read_trajectory_csv",
    "write_trajectory_npz",
    "read_trajectory_npz",
    "plan_document",
    "write_plan_json",
    "read_plan_json",
    "cell_to_dict",
    "cell_from_dict",
    "cell_from_plan",
    "strokes_from_plan",
    "drawing_from_plan",
    "skipped_from_plan",
    "segments_from_plan",
    "rapid_targets",
    "write_rapid",
    "read_rapid",
    "read_program",
    "write_cartesian_program",
    "write_program",
    "PROGRAMS",
    "write_plan_folder",
    "validate_and_write_plan_folder",
    "read_plan_folder",
    "atomic_folder",
]

log = logging.getLogger(__name__)

Writer = Callable[[Path], object]  # return value ignored


def write_plan_folder(
    out_dir: str | os.PathLike[str],
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    report: ValidationReport,
    limits: JointLimits | None = None,
    skipped: Sequence[SkippedPart] = (),
    validation: ValidationSettings | None = None,
    metrics: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
    program: str = "cartesian",
    rapid: RapidOptions | None = None,
    extra_files: Sequence[tuple[str, Writer]] = (),
    force: bool = False,
    allow_invalid: bool = False,
) -> Path:
    """Write a plan folder: trajectory.csv/npz, plan.json, the RAPID program, the EGM module
    (+ extras).

    Args:
        out_dir: the folder to create.
        trajectory, drawing, cell: what was planned (``drawing`` strokes in canvas metres,
            position = the CSV's stroke index).
        report: the validation report of ``trajectory`` (its metrics go into plan.json).
        limits: joint limits recorded in plan.json (default: the IRB120's).
        skipped: stroke parts the planner could not paint.
        validation: the settings ``report`` was made with, recorded as ``settings.validation``.
        metrics: extra/overriding metrics (e.g. ``planning_time``).
        settings: the planner settings to record (JSON-able).
        program: the RAPID program: "cartesian" (MoveL robtargets, :mod:`.rapid_program`)
            or "joint" (timed MoveAbsJ, :mod:`.rapid`).
        rapid: joint-timed RAPID options.
        extra_files: ``(name, writer)`` pairs; ``writer(path)`` writes ``name`` in the
            temporary folder (preview.png, joints.png...).
        force: replace an existing non-empty ``out_dir``.
        allow_invalid: export even when the report is not ok.

    Raises:
        FileExistsError: ``out_dir`` exists, is not empty and ``force`` is False.
        ValidationError: the report has violations and ``allow_invalid`` is False.
    """
    from planner.check import JointLimits, ValidationSettings

    if program not in PROGRAMS:
        raise ValueError(f"program must be one of {', '.join(PROGRAMS)}, got {program!r}")
    if not report.ok and not allow_invalid:
        report.raise_if_invalid()
    lim = limits or JointLimits.irb120()
    plan_settings = dict(settings or {})
    plan_settings.setdefault("validation", (validation or ValidationSettings()).to_dict())
    doc = plan_document(
        trajectory,
        drawing,
        cell,
        limits=lim,
        skipped=skipped,
        report=report,
        metrics=metrics,
        settings=plan_settings,
    )
    out = Path(out_dir)
    with atomic_folder(out, force) as tmp:
        write_trajectory_csv(tmp / "trajectory.csv", trajectory)
        write_trajectory_npz(tmp / "trajectory.npz", trajectory)
        write_plan_json(tmp / "plan.json", doc)
        colors = [st.color for st in drawing.strokes]
        _write_report_free_files(
            tmp, trajectory, cell, program, plan_settings, rapid, extra_files, colors=colors
        )
    log.info("wrote plan folder %s (%d samples)", out, len(trajectory.t))
    return out


def _write_report_free_files(
    tmp: Path,
    trajectory: Trajectory,
    cell: Cell,
    program: str,
    plan_settings: Mapping[str, Any],
    rapid: RapidOptions | None,
    extra_files: Sequence[tuple[str, Writer]],
    with_trajectory: bool = False,
    colors: Sequence[str] = (),
) -> None:
    """Every file of the folder that does not depend on the validation report (all but
    plan.json); ``with_trajectory`` adds trajectory.csv/npz; ``colors``: every stroke's."""
    writers = _report_free_writers(
        trajectory, cell, program, plan_settings, rapid, extra_files, with_trajectory, colors
    )
    for _, write in writers:
        write(tmp)


FolderWriter = Callable[[Path], object]  #: writes its file(s) into the given folder


def _report_free_writers(
    trajectory: Trajectory,
    cell: Cell,
    program: str,
    plan_settings: Mapping[str, Any],
    rapid: RapidOptions | None,
    extra_files: Sequence[tuple[str, Writer]],
    with_trajectory: bool,
    colors: Sequence[str] = (),
) -> list[tuple[str, FolderWriter]]:
    """``(name, writer(folder))`` of every file but plan.json, in the serial export's order."""
    writers: list[tuple[str, FolderWriter]] = []
    if with_trajectory:
        writers += [
            ("trajectory.csv", lambda d: write_trajectory_csv(d / "trajectory.csv", trajectory)),
            ("trajectory.npz", lambda d: write_trajectory_npz(d / "trajectory.npz", trajectory)),
        ]
    writers += [
        (
            "program",
            lambda d: write_program(d, trajectory, cell, program, plan_settings, rapid, colors),
        ),
        (EGM_MODULE, lambda d: write_egm_module(d / EGM_MODULE, trajectory)),
    ]
    for name, writer in extra_files:

        def extra(d: Path, name: str = name, writer: Writer = writer) -> None:
            if Path(name).name != name:
                raise ValueError(f"extra file name must be a plain file name, got {name!r}")
            writer(d / name)

        writers.append((name, extra))
    return writers


#: Relative cost of each writer (s per 300k samples, ``python -m benchmarks.micro.export``):
#: how the forked writers share the files. Unknown names count 1.
WRITER_COST = {
    "trajectory.csv": 0.9,
    "trajectory.npz": 0.2,
    "program": 12.0,  # 1.0 + the restart paths (planner.path.restart: 11 s CPU on 1,906 strokes)
    EGM_MODULE: 0.01,
    "preview.png": 2.8,
    "joints.png": 1.2,
    "replay.html": 1.3,
}

#: Forked writer processes (2: the validator's two processes share the cores with them;
#: when validation ends first, the writers' rest still runs on both cores).
EXPORT_WRITERS = 2


def share_writers(names: Sequence[str], n: int) -> list[list[int]]:
    """Indices of ``names`` in ``n`` groups of about equal :data:`WRITER_COST` (longest
    first, each to the lightest group; each group in the given order); empty groups dropped."""
    groups: list[list[int]] = [[] for _ in range(max(n, 1))]
    load = [0.0] * len(groups)
    cost = [WRITER_COST.get(name, 1.0) for name in names]
    for i in sorted(range(len(names)), key=lambda i: -cost[i]):
        g = min(range(len(groups)), key=lambda g: load[g])
        groups[g].append(i)
        load[g] += cost[i]
    return [sorted(g) for g in groups if g]


#: Fewest samples for which :func:`validate_and_write_plan_folder` writes in a forked
#: process (below, the fork and the child's own imports cost about what they save).
PARALLEL_EXPORT_SAMPLES = 20_000


def validate_and_write_plan_folder(
    out_dir: str | os.PathLike[str],
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    validate: Callable[[], ValidationReport],
    before_commit: Callable[[], object] = lambda: None,
    parallel: bool | None = None,
    limits: JointLimits | None = None,
    skipped: Sequence[SkippedPart] = (),
    validation: ValidationSettings | None = None,
    metrics: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
    program: str = "cartesian",
    rapid: RapidOptions | None = None,
    extra_files: Sequence[tuple[str, Writer]] = (),
    force: bool = False,
) -> tuple[Path | None, ValidationReport]:
    """``validate()``, then :func:`write_plan_folder` with its report when it is ok; the
    files that do not need the report are written meanwhile by a forked process.

    The same files as validating first and then writing: the child writes everything but
    plan.json into the temporary folder while this process validates; plan.json is written
    here and the folder renamed into place only when the report is ok. A failed child is
    not believed: its files are deleted and written again here, so a writer's error is
    raised here as the serial export raises it. An invalid plan writes nothing (the
    temporary folder is removed; no parent folder is created: the parallel path runs only
    when the parent exists). ``before_commit()`` runs after validation, before plan.json
    (e.g. the pipeline's second output check). ``parallel`` None: from
    :data:`PARALLEL_EXPORT_SAMPLES` samples when :func:`planner.workers.can_fork`.

    Returns:
        (the folder, or None when the report is not ok; the report).
    """
    from planner.check import ValidationSettings

    if program not in PROGRAMS:
        raise ValueError(f"program must be one of {', '.join(PROGRAMS)}, got {program!r}")
    out = Path(out_dir)
    if parallel is None:
        parallel = len(trajectory.t) >= PARALLEL_EXPORT_SAMPLES and can_fork()
    parallel = parallel and out.parent.is_dir()
    folder: dict[str, Any] = dict(
        limits=limits,
        skipped=skipped,
        validation=validation,
        metrics=metrics,
        settings=settings,
        program=program,
        rapid=rapid,
        extra_files=extra_files,
        force=force,
    )
    if not parallel:
        report = validate()
        if not report.ok:
            return None, report
        before_commit()
        return write_plan_folder(out, trajectory, drawing, cell, report=report, **folder), report
    plan_settings = dict(settings or {})
    plan_settings.setdefault("validation", (validation or ValidationSettings()).to_dict())
    try:
        report = _write_while_validating(
            out, trajectory, drawing, cell, validate, before_commit, plan_settings, **folder
        )
    except _Invalid as invalid:
        return None, invalid.report
    log.info("wrote plan folder %s (%d samples)", out, len(trajectory.t))
    return out, report


def _write_while_validating(
    out: Path,
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    validate: Callable[[], ValidationReport],
    before_commit: Callable[[], object],
    plan_settings: Mapping[str, Any],
    *,
    limits: JointLimits | None,
    skipped: Sequence[SkippedPart],
    validation: ValidationSettings | None,
    metrics: Mapping[str, Any] | None,
    settings: Mapping[str, Any] | None,
    program: str,
    rapid: RapidOptions | None,
    extra_files: Sequence[tuple[str, Writer]],
    force: bool,
) -> ValidationReport:
    """The parallel path of :func:`validate_and_write_plan_folder` (raises :class:`_Invalid`)."""
    from planner.check import JointLimits

    with atomic_folder(out, force) as tmp:
        colors = [st.color for st in drawing.strokes]
        writers = _report_free_writers(
            trajectory, cell, program, plan_settings, rapid, extra_files, True, colors
        )
        context = multiprocessing.get_context("fork")
        children = []
        try:
            for group in share_writers([name for name, _ in writers], EXPORT_WRITERS):
                work = [writers[i][1] for i in group]
                child = context.Process(
                    target=_child, args=(work, tmp), name="paintplan-export", daemon=True
                )
                child.start()
                children.append(child)
            report = validate()
            if report.ok:
                before_commit()
        except BaseException:
            _stop(children)
            raise
        if not report.ok:
            _stop(children)
            raise _Invalid(report)  # leaves atomic_folder: the temporary folder goes
        for child in children:
            child.join()
        if any(child.exitcode != 0 for child in children):
            log.debug("forked export failed; writing here")
            clear(tmp)
            for _, write in writers:
                write(tmp)
        doc = plan_document(
            trajectory,
            drawing,
            cell,
            limits=limits or JointLimits.irb120(),
            skipped=skipped,
            report=report,
            metrics=metrics,
            settings=plan_settings,
        )
        write_plan_json(tmp / "plan.json", doc, clean=False)  # plan_document's is plain
    return report


PROGRAMS = ("cartesian", "joint")


class _Invalid(Exception):
    """Raised through :func:`atomic_folder` so that an invalid plan's folder is removed."""

    def __init__(self, report: ValidationReport) -> None:
        super().__init__("plan failed validation")
        self.report = report


def _child(work: Sequence[FolderWriter], folder: Path) -> None:
    """A forked writer: exit 0 when its files are written, 1 on any error (the parent
    writes every file again and raises the error itself, so nothing is reported from here)."""
    try:
        for write in work:
            write(folder)
    except BaseException as exc:  # noqa: BLE001 - the parent repeats the work and raises
        log.debug("forked export: %r", exc)
        raise SystemExit(1) from None


def _stop(children: Sequence[multiprocessing.process.BaseProcess]) -> None:
    """End the forked writers and wait for them (before their folder is removed)."""
    for child in children:
        if child.is_alive():
            child.terminate()
    for child in children:
        child.join()


def write_program(
    folder: Path,
    trajectory: Trajectory,
    cell: Cell,
    program: str,
    settings: Mapping[str, Any],
    rapid: RapidOptions | None = None,
    colors: Sequence[str] = (),
) -> None:
    """Write the RAPID program (``program.mod`` + parts) of ``program`` kind into ``folder``,
    with the restart of every stroke (``colors``: every stroke's, in order; the restart
    paths planned from the recorded plan settings, :func:`planner.path.restart.plan_restarts`);
    the tolerance and speeds come from the recorded plan and retime settings: the speeds
    times ``retime.speed_scale`` ``k`` (the trajectory is slowed by it: the joint-timed
    program's times follow it; the Cartesian program's speeddata are ``k`` times the
    plan's, and with ``k < 1`` its air moves are timed too, see
    :func:`planner.io.rapid_program.write_cartesian_program`)."""
    from planner.path.restart import plan_restarts
    from planner.settings import PlanSettings

    plan, retime = settings.get("plan", {}), settings.get("retime", {})
    plan_settings = PlanSettings.from_dict(plan)
    restarts = plan_restarts(trajectory, cell, colors, plan_settings)
    if program == "joint":
        write_rapid(folder, trajectory, cell, rapid, restarts=restarts, settings=plan_settings)
        return
    k = float(retime.get("speed_scale", 1.0))
    write_cartesian_program(
        folder,
        trajectory,
        cell,
        tracking_tolerance=float(plan.get("tracking_tolerance", 1e-4)),
        paint_speed=k * float(retime.get("tcp_speed", 0.05)),
        contact_speed=k * float(retime.get("contact_speed", 0.1)),
        press_speed=k * float(retime.get("press_speed", retime.get("contact_speed", 0.1))),
        timed_air=k < 1.0,
        restarts=restarts,
        settings=plan_settings,
    )


#: what a plan folder holds (the parts of the Cartesian program: ``program_NNN.mod``)
PLAN_FILES = frozenset(
    {"trajectory.csv", "trajectory.npz", "plan.json", "program.mod", EGM_MODULE,
     "preview.png", "joints.png", "replay.html"}
)  # fmt: skip
_PROGRAM_PART = re.compile(r"program_\d{3,}\.mod")


def foreign_files(folder: Path) -> list[str]:
    """Names in ``folder`` that no plan writes (sorted): what ``force`` must not delete."""
    return sorted(
        p.name
        for p in folder.iterdir()
        if not (p.name in PLAN_FILES or _PROGRAM_PART.fullmatch(p.name))
        or not p.is_file()
        or p.is_symlink()
    )


def read_plan_folder(plan_dir: str | os.PathLike[str]) -> tuple[dict[str, Any], Trajectory]:
    """Read ``plan.json`` and ``trajectory.csv`` of a plan folder (the file a user reads and
    may edit, so the checker checks it).

    Returns the plan document and the :class:`Trajectory` (segments from plan.json).

    Raises:
        PlanFormatError: the folder or a file is missing or malformed.
    """
    d = Path(plan_dir)
    if not d.is_dir():
        raise PlanFormatError(f"{d}: not a plan folder (no such directory)")
    plan = read_plan_json(d / "plan.json")
    tr = read_trajectory_csv(d / "trajectory.csv")
    segments = segments_from_plan(plan)
    return plan, Trajectory(tr.t, tr.q, tr.qd, tr.qdd, tr.tau, tr.stroke, segments)
