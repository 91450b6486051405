"""Per-case plan-quality metrics, from the validator's report and the trajectory arrays.

Everything here reads the timed :class:`~planner.types.Trajectory`, the
:class:`~planner.types.JointPlan` it came from and the validator's
:class:`~planner.check.ValidationReport`; nothing re-plans. SI units throughout.

* ``success``: every stroke painted in full (``plan.complete``) and the validator passes;
  ``success_reported``: the validator passes (skipped parts are excused only when reported),
  the criterion for cases built to have unpaintable parts.
* tracking error (max, RMS), tilt, clearance, torque ratio: the validator's figures.
* cycle time, paint time (samples labelled with a stroke), travel time (the rest).
* pen-up travel: TCP path length over the unlabelled samples [m] (DH FK of the samples).
* joint-space path length: ``sum_k ||q_{k+1} - q_k||`` [rad].
* jerk integral: ``int ||dddq||^2 dt`` with ``dddq`` the finite difference of ``qdd`` at the
  controller period [rad^2/s^5].
* similarity: the as-painted strokes (labelled samples in the canvas frame, width from the
  press depth, as :func:`planner.view.preview.painted_image` sweeps them) scored by
  :func:`strokes.similarity` against the input picture, or, without one (SVG, generated), against
  the rendering of the drawing itself.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import strokes
from planner.check import ValidationReport
from planner.settings import BrushModel
from planner.types import JointPlan, Trajectory
from robot.cell import Cell
from robot.kinematics import fk_batch
from strokes.types import Drawing, Stroke

__all__ = [
    "QualityMetrics",
    "as_painted",
    "jerk_integral",
    "painting_similarity",
    "quality_metrics",
    "tcp_positions",
]


@dataclass(frozen=True)
class QualityMetrics:
    """Plan-quality figures of one trajectory (SI)."""

    success: bool
    success_reported: bool
    complete: bool
    valid: bool
    violations: int
    violation_kinds: tuple[str, ...]
    skipped_parts: int
    strokes: int
    samples: int
    max_tracking_error: float
    rms_tracking_error: float
    max_tilt: float
    min_clearance: float
    min_clearance_pair: str | None
    cycle_time: float
    paint_time: float
    travel_time: float
    pen_up_travel: float
    joint_path_length: float
    max_velocity_ratio: float
    max_acceleration_ratio: float
    max_torque_ratio: float
    jerk_integral: float

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in self.__dict__.items():
            out[k] = list(v) if isinstance(v, tuple) else v
        return out


def tcp_positions(trajectory: Trajectory, cell: Cell) -> np.ndarray:
    """(N, 3) TCP positions in the base frame [m] at every sample (DH FK, batched)."""
    flange = fk_batch(trajectory.q)[5]
    tip = cell.brush.flange_T_tcp[:3, 3]
    return np.einsum("nij,j->ni", flange[:, :3, :3], tip) + flange[:, :3, 3]


def jerk_integral(trajectory: Trajectory) -> float:
    """``int ||dddq||^2 dt`` [rad^2/s^5] from finite differences of ``qdd`` over the samples."""
    dt = np.diff(trajectory.t)
    keep = dt > 1e-12
    if not np.any(keep):
        return 0.0
    jerk = np.diff(trajectory.qdd, axis=0)[keep] / dt[keep, None]
    return float(np.sum(np.sum(jerk**2, axis=1) * dt[keep]))


def quality_metrics(
    trajectory: Trajectory, plan: JointPlan, report: ValidationReport
) -> QualityMetrics:
    """The figures above for one validated trajectory."""
    t, q = trajectory.t, trajectory.q
    dt = np.diff(t)
    painting = trajectory.stroke[:-1] >= 0
    paint_time = float(np.sum(dt[painting]))
    tcp = tcp_positions(trajectory, plan.cell)
    steps = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
    lifted = (trajectory.stroke[:-1] < 0) & (trajectory.stroke[1:] < 0)
    pair = "/".join(report.min_clearance_pair) if report.min_clearance_pair else None
    return QualityMetrics(
        success=plan.complete and report.ok,
        success_reported=report.ok,
        complete=plan.complete,
        valid=report.ok,
        violations=len(report.violations) + report.dropped,
        violation_kinds=tuple(sorted(report.kinds())),
        skipped_parts=len(plan.skipped),
        strokes=len(plan.drawing.strokes),
        samples=len(t),
        max_tracking_error=report.max_tracking_error,
        rms_tracking_error=report.rms_tracking_error,
        max_tilt=report.max_tilt,
        min_clearance=report.min_clearance,
        min_clearance_pair=pair,
        cycle_time=trajectory.duration,
        paint_time=paint_time,
        travel_time=trajectory.duration - paint_time,
        pen_up_travel=float(np.sum(steps[lifted])),
        joint_path_length=float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1))),
        max_velocity_ratio=report.max_velocity_ratio,
        max_acceleration_ratio=report.max_acceleration_ratio,
        max_torque_ratio=report.max_torque_ratio,
        jerk_integral=jerk_integral(trajectory),
    )


def as_painted(trajectory: Trajectory, drawing: Drawing, cell: Cell, brush: BrushModel) -> Drawing:
    """The strokes the trajectory actually paints: each run of samples labelled with one
    stroke becomes a polyline of the TCP's canvas (x, y), its width the brush width at the
    run's median press depth, in the stroke's colour."""
    tcp = tcp_positions(trajectory, cell)
    canvas_T_base = np.linalg.inv(cell.base_T_canvas)
    local = tcp @ canvas_T_base[:3, :3].T + canvas_T_base[:3, 3]
    label = trajectory.stroke
    cuts = np.flatnonzero(np.diff(label) != 0) + 1
    out = []
    for run in np.split(np.arange(len(label)), cuts):
        k = int(label[run[0]])
        if k < 0 or len(run) < 2:
            continue
        pts = local[run, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-7])
        pts = pts[keep]
        if len(pts) < 2:
            continue
        width = brush.width_at_depth(float(np.median(-local[run, 2])))
        src = drawing.strokes[k]
        out.append(Stroke(pts, width, src.color, src.layer))
    return Drawing(drawing.width, drawing.height, tuple(out))


def painting_similarity(
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    brush: BrushModel,
    picture: Path | None,
    metric: str,
    margin: float,
) -> dict[str, float]:
    """Similarity of the simulated painting (``painted``) and of the planned strokes
    (``strokes``, the ceiling) to the input picture (or to the drawing's own rendering)."""
    painted = as_painted(trajectory, drawing, cell, brush)
    with tempfile.TemporaryDirectory() as tmp:
        if picture is None:
            # No raster input: the reference is the drawing itself, placed edge to edge.
            picture = strokes.save_png(drawing, Path(tmp) / "reference.png", 2000.0)
            margin = 0.0
        ref = strokes.similarity(drawing, picture, metric=metric, margin=margin)
        got = (
            strokes.similarity(painted, picture, metric=metric, margin=margin)
            if painted.strokes
            else None
        )
    return {"painted": got.score if got is not None else 0.0, "strokes": ref.score}
