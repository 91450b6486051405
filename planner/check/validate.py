"""The validation run: every check of :mod:`planner.check.checks` over one trajectory, in
order, gathered into a :class:`~planner.check.report.ValidationReport`.

On long trajectories (:data:`PARALLEL_FROM` samples) the clearance check, the last one and
about a third of the time, runs in a forked process (its own forward kinematics and
:class:`Collector`) while this one runs the others: the same report, since its violations
are of its own kind and are added last, as in the serial order.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.check import checks
from planner.check.audit import audit_plan, speed_claims
from planner.check.checks import Labels, Pose, Samples
from planner.check.geometry import capsules_of
from planner.check.limits import JointLimits
from planner.check.program import check_program
from planner.check.reader import (
    WidthModel,
    read_plan,
    read_skipped,
    read_strokes,
    read_trajectory,
    read_width_model,
)
from planner.check.report import Collector, ValidationReport, ValidationSettings, Violation
from planner.check.scene import ValidationScene
from planner.check.shipped import check_shipped
from planner.errors import PlanFormatError
from planner.types import JointPlan, SkippedPart, Trajectory
from planner.workers import can_fork
from strokes.types import Drawing, Stroke

__all__ = ["CheckedFolder", "check_folder", "validate", "validate_plan", "validate_files"]

log = logging.getLogger(__name__)

#: Fewest samples for which the clearance check runs in a forked process (below, the fork
#: and its start cost about what they save).
PARALLEL_FROM = 50_000

#: What the forked clearance check reads: (samples, scene, settings); set only while it runs
#: (fork start: the child inherits it, nothing of it is pickled).
_CLEARANCE_JOB: tuple[Samples, ValidationScene, ValidationSettings] | None = None

_ClearanceResult = tuple[tuple[float, tuple[str, str] | None], list[Violation], int]


def _clearance_part(x: Samples, scene: ValidationScene, s: ValidationSettings) -> _ClearanceResult:
    """The clearance check on its own: (least distance, its pair), violations, dropped."""
    out = Collector(x.t, s.max_violations_per_kind)
    # The capsules block by block: the same distances as from tcp_pose's frames, without
    # holding every link's frame (the child's fresh pages of them would cost more).
    best = checks.clearance(None, scene, s, out, capsules_of(x.q_finite, scene))
    return best, out.items, out.dropped


def _forked_clearance(_: int) -> _ClearanceResult:
    assert _CLEARANCE_JOB is not None, "only in a process forked by validate()"
    return _clearance_part(*_CLEARANCE_JOB)


def validate(
    trajectory: Trajectory,
    strokes: Drawing | Sequence[Stroke] | Sequence[np.ndarray],
    scene: ValidationScene,
    settings: ValidationSettings | None = None,
    skipped: Sequence[SkippedPart] = (),
    width_model: WidthModel | None = None,
) -> ValidationReport:
    """Check a sampled trajectory against the strokes, the cell and the robot's limits.

    Args:
        trajectory: the samples (``t``, ``q``, ``qd``, ``qdd``, ``tau``, ``stroke``); its
            ``segments`` are not used.
        strokes: the strokes in the canvas frame, position = index of the ``stroke`` column.
        scene: canvas pose, tool, brush, limits and obstacles (:class:`ValidationScene`).
        settings: tolerances (defaults: :class:`ValidationSettings`).
        skipped: stroke parts the planner declared unpaintable (excused from coverage).
        width_model: the brush's mark width against press depth; with it (and strokes
            that carry a width) each stroke's press depth below the surface is checked.

    Returns:
        The :class:`ValidationReport`; ``.ok`` is True when every check passed.
    """
    started = time.perf_counter()
    s = settings or ValidationSettings()
    x = Samples.of(trajectory)
    polylines = _as_polylines(strokes)
    lim = scene.limits
    out = Collector(x.t, s.max_violations_per_kind)
    report = ValidationReport(n_samples=x.n, duration=float(x.t[-1]) if x.n else 0.0)
    report.n_strokes = len(polylines)
    if x.n == 0:
        out.add(Violation("time", math.nan, -1, None, 0.0, 1.0))
        return _finish(report, out, started)

    global _CLEARANCE_JOB
    pool: ProcessPoolExecutor | None = None
    pending: Future[_ClearanceResult] | None = None
    if x.n >= PARALLEL_FROM and can_fork():
        _CLEARANCE_JOB = (x, scene, s)
        try:
            pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
            pending = pool.submit(_forked_clearance, 0)
        finally:
            _CLEARANCE_JOB = None  # the child has its copy (forked at submit)
    try:
        checks.finite(x, out)
        checks.period(x, s, out)
        checks.position(x.q, lim, s, out)
        report.max_velocity_ratio = checks.rate("velocity", x.qd, lim.velocity, s, out)
        report.max_acceleration_ratio = checks.rate("acceleration", x.qdd, lim.acceleration, s, out)
        report.max_torque_ratio = checks.rate("torque", x.tau, lim.torque, s, out)
        checks.continuity(x, lim, s, out)
        report.max_torque_model_error = checks.torque_model(x, scene, s, out)

        # The clearance (the one check reading every link's frame) runs in the child.
        pose = checks.tcp_pose(x, scene, frames=pending is None)
        labels = checks.stroke_index(x.stroke, len(polylines), out)
        report.paint_time = float(np.sum(x.dt[labels.painting[:-1]])) if x.n >= 2 else 0.0
        checks.contact(pose, labels, scene, s, out)
        checks.lift(pose, labels, s, out)
        max_tilt = checks.tilt(pose, labels, s, out)
        if max_tilt is not None:
            report.max_tilt = max_tilt
        depths = _intended_depths(strokes, width_model)
        _check_strokes(report, pose, labels, polylines, skipped, s, out, depths)
        if pending is None:
            report.min_clearance, report.min_clearance_pair = checks.clearance(pose, scene, s, out)
        else:
            best, items, dropped = pending.result()
            report.min_clearance, report.min_clearance_pair = best
            # Its own kind, added last: what the serial order gives (the cap is per kind).
            for v in items:
                out.add(v)
            out.dropped += dropped
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return _finish(report, out, started)


def _check_strokes(
    report: ValidationReport,
    pose: Pose,
    labels: Labels,
    polylines: list[np.ndarray],
    skipped: Sequence[SkippedPart],
    s: ValidationSettings,
    out: Collector,
    depths: Sequence[float] | None = None,
) -> None:
    """Tracking, coverage and (given ``depths``) press depth, stroke by stroke, with the
    summary figures."""
    n = len(labels.index)
    track = np.zeros(n)
    covered: list[int] = []
    # Painted samples grouped by stroke once (stable sort keeps each group in time order).
    painted = np.flatnonzero(labels.painting)
    by_stroke = painted[np.argsort(labels.index[painted], kind="stable")]
    starts = np.searchsorted(labels.index[by_stroke], np.arange(len(polylines) + 1))
    skipped_by = {i: [k for k in skipped if k.stroke == i] for i in {k.stroke for k in skipped}}
    for i, poly in enumerate(polylines):
        idx = by_stroke[starts[i] : starts[i + 1]]
        xy = pose.p_canvas[idx, :2]
        checks.tracking(i, poly, idx, xy, track, s, out)
        if checks.coverage(i, poly, xy, skipped_by.get(i, []), s, out):
            covered.append(i)
        if depths is not None:
            err = checks.press_depth(i, idx, pose, depths[i], s, out)
            report.max_depth_error = max(report.max_depth_error, err)
    report.covered_strokes = tuple(covered)
    if labels.painting.any():
        report.max_tracking_error = float(track[labels.painting].max())
        report.rms_tracking_error = float(np.sqrt(np.mean(track[labels.painting] ** 2)))


def validate_plan(
    trajectory: Trajectory,
    plan: JointPlan,
    settings: ValidationSettings | None = None,
    limits: JointLimits | None = None,
) -> ValidationReport:
    """:func:`validate` with the drawing, cell and skipped parts of a :class:`JointPlan`."""
    scene = ValidationScene.from_cell(plan.cell, limits)
    b = plan.settings.brush
    model = WidthModel(b.tip_width, b.slope, b.max_depth)
    return validate(
        trajectory, plan.drawing, scene, settings, skipped=plan.skipped, width_model=model
    )


@dataclass(frozen=True)
class CheckedFolder:
    """A plan folder checked from its files: the report, plan.json as read, the CSV's
    trajectory (what the checks ran on) and ``trajectory.npz``'s arrays (checked equal to
    it; None when unreadable), the arrays ``paintplan stream`` sends."""

    report: ValidationReport
    plan: dict[str, Any]
    trajectory: Trajectory
    npz: Trajectory | None


def check_folder(
    plan_dir: str | os.PathLike[str], settings: ValidationSettings | None = None
) -> CheckedFolder:
    """Validate a plan folder from its files, trusting none of them.

    The samples of ``trajectory.csv`` go through every check; the limits come from the
    robot model plan.json names, the scene from the cell preset it names (a custom cell's
    from the file, noted), and every copy in plan.json that disagrees is a violation
    (:mod:`planner.check.audit`). Every other file a controller or a tool reads is checked
    against those samples: the RAPID program (:mod:`planner.check.program`),
    ``trajectory.npz``, ``egm.mod`` and ``replay.html`` (:mod:`planner.check.shipped`).
    ``settings`` (the caller's tolerances) are used as given; without them each tolerance
    is the stricter of the default and plan.json's.

    Raises:
        PlanFormatError: plan.json or trajectory.csv is missing or malformed.
    """
    d = Path(plan_dir)
    if not d.is_dir():
        raise PlanFormatError(f"{d}: not a plan folder (no such directory)")
    plan = read_plan(d / "plan.json")
    trajectory = read_trajectory(d / "trajectory.csv")
    audit = audit_plan(plan, settings)
    report = validate(
        trajectory,
        read_strokes(plan),
        audit.scene,
        audit.settings,
        skipped=read_skipped(plan),
        width_model=read_width_model(plan),
    )
    report.violations[:0] = audit.violations
    # the exported RAPID program, read back from its files, against the samples
    report.violations += check_program(
        d,
        plan,
        audit.scene,
        trajectory.t,
        trajectory.q,
        trajectory.stroke,
        audit.settings.tracking_tolerance,
    )
    report.violations += speed_claims(
        plan, report.max_velocity_ratio, report.max_acceleration_ratio, audit.settings
    )
    shipped = check_shipped(d, trajectory, audit.scene)
    report.violations += shipped.violations
    report.notes = audit.notes
    report.tolerances = audit.tolerances
    return CheckedFolder(report, plan, trajectory, shipped.npz)


def validate_files(
    plan_dir: str | os.PathLike[str], settings: ValidationSettings | None = None
) -> ValidationReport:
    """The report of :func:`check_folder`."""
    return check_folder(plan_dir, settings).report


def _as_polylines(strokes: Drawing | Sequence[Stroke] | Sequence[np.ndarray]) -> list[np.ndarray]:
    items = strokes.strokes if isinstance(strokes, Drawing) else strokes
    return [
        np.asarray(s.points if isinstance(s, Stroke) else s, float).reshape(-1, 2) for s in items
    ]


def _intended_depths(
    strokes: Drawing | Sequence[Stroke] | Sequence[np.ndarray], model: WidthModel | None
) -> list[float] | None:
    """Each stroke's press depth below the surface [m] from its width, or None (no model,
    or strokes without widths)."""
    items = strokes.strokes if isinstance(strokes, Drawing) else strokes
    if model is None or not all(isinstance(s, Stroke) for s in items):
        return None
    return [model.depth(float(s.width)) for s in items if isinstance(s, Stroke)]


def _finish(report: ValidationReport, out: Collector, started: float) -> ValidationReport:
    report.violations = out.items
    report.dropped = out.dropped
    report.elapsed = time.perf_counter() - started
    log.debug(
        "validated %d samples in %.2f s: %d violations",
        report.n_samples,
        report.elapsed,
        len(out.items) + out.dropped,
    )
    return report
