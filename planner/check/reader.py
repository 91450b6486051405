"""The checker's own reader of a plan folder (``plan.json`` and ``trajectory.csv``).

It does not reuse :mod:`planner.io`: a checker that read files through the writer's code
would share its mistakes. Only what the checks need is read; every malformed part raises
:class:`planner.errors.PlanFormatError` naming the file and the part.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import safeio
from planner.errors import PlanFormatError
from planner.types import SkippedPart, Trajectory
from strokes.types import Stroke

__all__ = [
    "PLAN_FORMAT",
    "WidthModel",
    "read_plan",
    "read_skipped",
    "read_strokes",
    "read_trajectory",
    "read_width_model",
]

PLAN_FORMAT = "paintplan.plan/1"
_COLUMNS = (
    ["t"] + [f"{name}{i}" for name in ("q", "qd", "qdd", "tau") for i in range(1, 7)] + ["stroke"]
)
_REQUIRED = ("format", "robot", "tool", "canvas", "strokes", "cell")
#: the largest plan.json and trajectory.csv read [bytes]: the checker's own (it imports
#: nothing of planner.io), the writer's limits of planner.io.limits
MAX_PLAN_BYTES = 200_000_000
MAX_CSV_BYTES = 2_000_000_000


def read_plan(path: str | os.PathLike[str]) -> dict[str, Any]:
    """``plan.json`` as a dict; the format tag and the keys the checker reads are checked."""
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


def read_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """``trajectory.csv``: a header row of the 26 columns, then one row a sample."""
    p = Path(path)
    try:
        text = safeio.read_text(p, MAX_CSV_BYTES, "trajectory.csv", encoding="ascii")
    except FileNotFoundError:
        raise PlanFormatError(f"{p}: missing trajectory file") from None
    except safeio.RefusedFileError as exc:
        raise PlanFormatError(f"{p}: {exc.strerror}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFormatError(f"{p}: cannot read ({exc})") from None
    lines = text.splitlines()
    if not lines or [c.strip() for c in lines[0].split(",")] != _COLUMNS:
        head = lines[0] if lines else ""
        raise PlanFormatError(f"{p}: header must be {','.join(_COLUMNS)}, got {head!r}")
    body = [ln for ln in lines[1:] if ln.strip()]
    for k, ln in enumerate(body, start=2):
        if ln.count(",") != len(_COLUMNS) - 1:
            raise PlanFormatError(f"{p}:{k}: expected {len(_COLUMNS)} columns")
    if not body:
        raise PlanFormatError(f"{p}: no samples")
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", ndmin=2, dtype=float)
    except ValueError as exc:
        raise PlanFormatError(f"{p}: not a number ({exc})") from None
    stroke = data[:, -1]
    whole = np.isfinite(stroke) & (np.rint(stroke) == stroke)
    if not whole.all():
        k = int(np.flatnonzero(~whole)[0])
        raise PlanFormatError(f"{p}:{k + 2}: stroke must be an integer, got {stroke[k]!r}")
    return Trajectory(
        data[:, 0].copy(),
        data[:, 1:7].copy(),
        data[:, 7:13].copy(),
        data[:, 13:19].copy(),
        data[:, 19:25].copy(),
        stroke.astype(int),
        (),
    )


def read_strokes(plan: Mapping[str, Any]) -> list[Stroke]:
    """The strokes of ``plan.json`` in index order (indices must be 0..n-1)."""
    try:
        entries = sorted(plan["strokes"], key=lambda e: int(e["index"]))
        if [int(e["index"]) for e in entries] != list(range(len(entries))):
            raise PlanFormatError("plan.json: stroke indices must be 0..n-1")
        return [Stroke.from_dict(e) for e in entries]
    except PlanFormatError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed strokes: {exc!r}") from exc


def read_skipped(plan: Mapping[str, Any]) -> list[SkippedPart]:
    """The stroke parts ``plan.json`` declares skipped (empty when absent)."""
    try:
        return [
            SkippedPart(int(k["stroke"]), float(k["start"]), float(k["end"]), str(k["reason"]))
            for k in plan.get("skipped", [])
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed skipped: {exc!r}") from exc


@dataclass(frozen=True)
class WidthModel:
    """The brush's mark width against press depth, ``w = tip_width + slope * depth`` for
    ``0 <= depth <= max_depth`` [m]."""

    tip_width: float
    slope: float
    max_depth: float

    def depth(self, width: float) -> float:
        """The press depth [m] that paints ``width`` [m], clipped to ``[0, max_depth]``."""
        return min(max((width - self.tip_width) / self.slope, 0.0), self.max_depth)


def read_width_model(plan: Mapping[str, Any]) -> WidthModel | None:
    """The width model plan.json's ``settings.plan.brush`` records (None when it records
    none: then press depths are not checked).

    Raises:
        PlanFormatError: the model is not three finite numbers with ``slope > 0`` and
            ``max_depth >= 0``.
    """
    try:
        brush = plan["settings"]["plan"]["brush"]
    except (KeyError, TypeError):
        return None
    try:
        model = WidthModel(
            float(brush["tip_width"]), float(brush["slope"]), float(brush["max_depth"])
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed settings.plan.brush: {exc!r}") from exc
    values = (model.tip_width, model.slope, model.max_depth)
    if not all(math.isfinite(v) for v in values) or model.slope <= 0 or model.max_depth < 0:
        raise PlanFormatError(f"plan.json: settings.plan.brush is not a width model: {brush}")
    return model
