"""``plan.json`` (format "paintplan.plan/1"): the document, its writer and readers.

Sorted keys, two-space indent, numeric lists inline; floats exact (``repr``), non-finite
values as ``null``. Besides the DESIGN.md keys it carries ``skipped`` and ``cell`` (table,
canvas board, pots, obstacles, brush and its capsule, payload, clearance), enough to rebuild
the obstacles from the file alone.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import safeio
from planner.errors import PlanFormatError
from planner.io.cell import canvas_size, cell_to_dict
from planner.io.jsonfile import dumps_plan, plain
from planner.io.limits import MAX_PLAN_BYTES
from planner.settings import BrushModel
from planner.types import SegmentTiming, SkippedPart, Trajectory
from robot import irb120
from robot.cell import Cell
from strokes.types import Drawing, Stroke

if TYPE_CHECKING:
    from planner.check import JointLimits, ValidationReport

__all__ = [
    "PLAN_FORMAT",
    "plan_document",
    "write_plan_json",
    "read_plan_json",
    "strokes_from_plan",
    "drawing_from_plan",
    "brush_model_from_plan",
    "skipped_from_plan",
    "segments_from_plan",
]

PLAN_FORMAT = "paintplan.plan/1"


def strokes_from_plan(plan: Mapping[str, Any]) -> list[Stroke]:
    """The strokes of ``plan.json``, position = ``index`` (indices must be 0..n-1)."""
    try:
        entries = sorted(plan["strokes"], key=lambda e: int(e["index"]))
        if [int(e["index"]) for e in entries] != list(range(len(entries))):
            raise PlanFormatError("plan.json: stroke indices must be 0..n-1")
        return [Stroke.from_dict(e) for e in entries]
    except PlanFormatError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed strokes: {exc!r}") from exc


def drawing_from_plan(plan: Mapping[str, Any]) -> Drawing:
    """The :class:`Drawing` of ``plan.json`` (canvas size within
    :data:`planner.io.cell.CANVAS_SIDE_RANGE`, and strokes)."""
    try:
        w, h = canvas_size(plan["canvas"]["width"], plan["canvas"]["height"])
    except (KeyError, TypeError) as exc:
        raise PlanFormatError(f"plan.json: malformed canvas: {exc!r}") from exc
    return Drawing(w, h, tuple(strokes_from_plan(plan)))


#: The brush model a plan records (``settings.plan.brush``) and the bounds a reader accepts:
#: key -> (lo, hi) [m, m/m, m].
BRUSH_MODEL_RANGES = {"tip_width": (1e-5, 0.05), "slope": (0.0, 10.0), "max_depth": (0.0, 0.05)}


def brush_model_from_plan(plan: Mapping[str, Any]) -> BrushModel:
    """The :class:`BrushModel` of ``plan.json`` ``settings.plan.brush`` (the defaults when
    absent): only its keys, finite and within :data:`BRUSH_MODEL_RANGES`.

    Raises:
        PlanFormatError: not an object, an unknown key, or a value out of its range.
    """
    brush: Any = plan
    for key in ("settings", "plan", "brush"):
        brush = brush.get(key, {}) if isinstance(brush, dict) else None
    if not isinstance(brush, dict):
        raise PlanFormatError("plan.json: settings.plan.brush must be an object")
    unknown = sorted(set(brush) - set(BRUSH_MODEL_RANGES))
    if unknown:
        raise PlanFormatError(
            f"plan.json: settings.plan.brush.{unknown[0]}: unknown key "
            f"(allowed: {', '.join(BRUSH_MODEL_RANGES)})"
        )
    for key, value in brush.items():
        lo, hi = BRUSH_MODEL_RANGES[key]
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and lo <= value <= hi):
            raise PlanFormatError(
                f"plan.json: settings.plan.brush.{key}: must be a number from {lo:g} to "
                f"{hi:g}, got {value!r}"
            )
    return BrushModel(**{k: float(v) for k, v in brush.items()})


def skipped_from_plan(plan: Mapping[str, Any]) -> list[SkippedPart]:
    """The ``skipped`` stroke parts of ``plan.json`` (empty when absent)."""
    try:
        return [
            SkippedPart(
                int(k["stroke"]),
                float(k["start"]),
                float(k["end"]),
                str(k["reason"]),
                str(k.get("detail", "")),
            )
            for k in plan.get("skipped", [])
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed skipped: {exc!r}") from exc


def segments_from_plan(plan: Mapping[str, Any]) -> tuple[SegmentTiming, ...]:
    """The ``segments`` of a plan.json document as :class:`SegmentTiming` records."""
    try:
        return tuple(
            SegmentTiming(
                str(g["kind"]),
                None if g["stroke"] is None else int(g["stroke"]),
                float(g["t_start"]),
                float(g["t_end"]),
            )
            for g in plan.get("segments", [])
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed segments: {exc!r}") from exc


#: Samples per forward-kinematics block of :func:`_tcp_travel_length`.
_FK_BLOCK = 8192


def _tcp_travel_length(trajectory: Trajectory, flange_T_tcp: np.ndarray) -> float:
    """TCP path length while the brush is clear of the canvas (``stroke == -1``) [m]."""
    from robot.kinematics import fk_batch

    if len(trajectory.t) < 2:
        return 0.0
    q = np.asarray(trajectory.q, float)
    p = np.empty((len(q), 3))
    # Block by block: the flange frames only, never all six frames of every sample (same bits).
    for start in range(0, len(q), _FK_BLOCK):
        part = q[start : start + _FK_BLOCK]
        p[start : start + len(part)] = (fk_batch(part)[5] @ flange_T_tcp)[:, :3, 3]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    clear = np.asarray(trajectory.stroke)[:-1] < 0
    return float(step[clear].sum())


_REPORT_METRICS = (
    "max_tracking_error",
    "max_tilt",
    "min_clearance",
    "max_velocity_ratio",
    "max_torque_ratio",
)


def plan_metrics(
    trajectory: Trajectory,
    cell: Cell,
    report: ValidationReport | None = None,
    metrics: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """plan.json's ``metrics``: ``duration`` and ``paint_time`` from the trajectory, the
    tracking/tilt/clearance/ratios from ``report`` (null without one), ``travel_length`` the
    TCP path length with the brush clear of the canvas; ``metrics`` overrides/extends them
    (``planning_time`` is the caller's, null when not given)."""
    extra = dict(metrics or {})
    t = np.asarray(trajectory.t, float)
    stroke = np.asarray(trajectory.stroke)
    computed: dict[str, Any] = {
        "duration": float(t[-1]) if len(t) else 0.0,
        "paint_time": float(np.sum(np.diff(t)[stroke[:-1] >= 0])) if len(t) > 1 else 0.0,
        **{k: None if report is None else getattr(report, k) for k in _REPORT_METRICS},
        "planning_time": None,
        # FK of every sample: only when the caller has not measured it already.
        "travel_length": extra["travel_length"]
        if "travel_length" in extra
        else _tcp_travel_length(trajectory, cell.brush.flange_T_tcp),
    }
    computed.update(extra)
    return computed


def plan_document(
    trajectory: Trajectory,
    drawing: Drawing,
    cell: Cell,
    *,
    limits: JointLimits | None = None,
    skipped: Sequence[SkippedPart] = (),
    report: ValidationReport | None = None,
    metrics: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``plan.json`` document (plain data) of a timed trajectory (metrics: see
    :func:`plan_metrics`)."""
    from planner.check import JointLimits

    lim = limits or JointLimits.irb120()
    computed = plan_metrics(trajectory, cell, report, metrics)
    doc = {
        "format": PLAN_FORMAT,
        "robot": {"name": irb120.NAME, "joint_names": list(irb120.JOINT_NAMES), **lim.to_dict()},
        "tool": {"flange_T_tcp": cell.brush.flange_T_tcp.tolist()},
        "canvas": {
            "base_T_canvas": cell.base_T_canvas.tolist(),
            "width": drawing.width,
            "height": drawing.height,
        },
        "strokes": [s.to_dict(i) for i, s in enumerate(drawing.strokes)],
        "segments": [
            {"kind": g.kind, "stroke": g.stroke, "t_start": g.t_start, "t_end": g.t_end}
            for g in trajectory.segments
        ],
        "skipped": [
            {
                "stroke": k.stroke,
                "start": k.start,
                "end": k.end,
                "reason": k.reason,
                "detail": k.detail,
            }
            for k in skipped
        ],
        "metrics": computed,
        "settings": dict(settings or {}),
        "cell": cell_to_dict(cell),
    }
    out: dict[str, Any] = plain(doc)
    return out


def write_plan_json(
    path: str | os.PathLike[str], document: Mapping[str, Any], *, clean: bool = True
) -> None:
    """Write ``plan.json`` deterministically (sorted keys, exact floats, LF, final newline).

    ``clean=False``: ``document`` is plain data already (:func:`plan_document`'s), so
    :func:`plain` is not run again (the same bytes).
    """
    doc = plain(document) if clean else document
    Path(path).write_text(dumps_plan(doc) + "\n", encoding="utf-8", newline="\n")


_REQUIRED = ("format", "robot", "tool", "canvas", "strokes", "segments", "metrics", "settings")


def read_plan_json(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read ``plan.json``; checks the format tag and the top-level keys."""
    p = Path(path)
    try:
        data = safeio.parse_json(safeio.read_bytes(p, MAX_PLAN_BYTES, "plan.json"))
    except FileNotFoundError:
        raise PlanFormatError(f"{p}: missing plan file") from None
    except safeio.RefusedFileError as exc:
        raise PlanFormatError(f"{p}: {exc.strerror}") from None
    except OSError as exc:
        raise PlanFormatError(f"{p}: cannot read ({exc})") from None
    except safeio.DocumentError as exc:
        raise PlanFormatError(f"{p}: {exc}") from None
    if not isinstance(data, dict):
        raise PlanFormatError(f"{p}: expected a JSON object")
    if data.get("format") != PLAN_FORMAT:
        raise PlanFormatError(f"{p}: format must be {PLAN_FORMAT!r}, got {data.get('format')!r}")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise PlanFormatError(f"{p}: missing keys {', '.join(missing)}")
    return data
