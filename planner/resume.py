"""Resume a plan after a stop: the strokes left, planned again as a plan folder of their own.

:func:`resume_job` turns a plan folder and a stroke ``N`` (plan.json's ``index``) into the
:class:`~planner.job.PlanJob` of strokes ``N..n-1``: the strokes from plan.json in their
order, the cell and every setting as recorded there, and
``PlanSettings.brush_paint`` the colour of stroke ``N - 1`` (the paint the brush may carry:
a stroke of another colour rinses first). :func:`resume` runs it through the pipeline
(:func:`planner.pipeline.run`): planned from the rest pose with a dip first, retimed,
validated and exported like any plan, so it passes ``paintplan check``.

Numbering: a plan folder's strokes are always ``0..m-1`` (the format's rule), so the
resumed plan's stroke ``k`` is the source's stroke ``N + k``. Its plan.json records
``settings.origin``: the source folder's name and plan.json sha256, ``from_stroke`` and
``original_index`` (per stroke, its index in the first plan of the chain, composed when a
resumed plan is resumed again), so a second stop can be traced back to the first plan's
numbering; ``--from-stroke`` always takes the numbering of the folder it is given.

Why the stroke is repainted from its start: :mod:`planner.path.restart`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner.check import ValidationSettings
from planner.errors import PlanFormatError, SettingsError
from planner.job import ExportOptions, PlanJob, Progress, StrokeOptions, file_hash
from planner.settings import PlanSettings
from strokes.types import Drawing

__all__ = [
    "resume_job",
    "resume",
    "original_index",
    "next_stroke",
    "program_kind",
    "job_from_plan",
]

log = logging.getLogger(__name__)


def _fields_of(cls: Any, data: Any, where: str) -> dict[str, Any]:
    """``data``'s keys as keyword arguments of dataclass ``cls``; raises PlanFormatError
    naming ``where`` for a non-object or an unknown key."""
    if not isinstance(data, Mapping):
        raise PlanFormatError(f"plan.json: {where} must be an object")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise PlanFormatError(f"plan.json: {where}.{unknown[0]}: unknown setting")
    return dict(data)


def job_from_plan(plan: Mapping[str, Any], plan_dir: Path, out: Path, force: bool) -> PlanJob:
    """The :class:`PlanJob` recorded in ``plan`` (plan.json of ``plan_dir``): its cell and
    every setting, writing to ``out``.

    Raises:
        PlanFormatError: a settings block is missing or malformed.
    """
    from planner.io.cell import cell_from_plan
    from planner.retime import GridPolicy, RetimeSettings

    settings = plan.get("settings")
    if not isinstance(settings, Mapping):
        raise PlanFormatError("plan.json: settings must be an object")
    try:
        st = _fields_of(StrokeOptions, settings.get("strokes", {}), "settings.strokes")
        if st.get("palette") is not None:
            st["palette"] = tuple(st["palette"])
        rt = _fields_of(RetimeSettings, settings.get("retime", {}), "settings.retime")
        if "grid" in rt:
            rt["grid"] = GridPolicy(**_fields_of(GridPolicy, rt["grid"], "settings.retime.grid"))
        va = _fields_of(ValidationSettings, settings.get("validation", {}), "settings.validation")
        return PlanJob(
            input=plan_dir / "plan.json",
            out=out,
            cell=cell_from_plan(plan),
            strokes=StrokeOptions(**st),
            plan=PlanSettings.from_dict(settings.get("plan", {})),
            retime=RetimeSettings(**rt),
            validation=ValidationSettings(**va),
            export=ExportOptions(force=force, rapid=program_kind(plan_dir)),
        )
    except (TypeError, ValueError, SettingsError) as exc:
        raise PlanFormatError(f"plan.json: malformed settings: {exc}") from None


def program_kind(plan_dir: Path) -> str:
    """The RAPID program a plan folder holds: "cartesian" (robtargets) or "joint"."""
    parts = sorted(plan_dir.glob("program_*.mod"))
    text = parts[0].read_text(encoding="ascii", errors="replace") if parts else ""
    return "cartesian" if "robtarget" in text or not parts else "joint"


def original_index(plan: Mapping[str, Any]) -> list[int]:
    """Per stroke of ``plan``, its index in the first plan it was resumed from (itself when
    it was not resumed)."""
    n = len(plan.get("strokes", []))
    origin = plan.get("settings", {}).get("origin")
    index = origin.get("original_index") if isinstance(origin, Mapping) else None
    if not (isinstance(index, list) and len(index) == n and all(isinstance(i, int) for i in index)):
        return list(range(n))
    return list(index)


def resume_job(
    plan_dir: str | os.PathLike[str], from_stroke: int, out: str | os.PathLike[str], *,
    force: bool = False,
) -> tuple[PlanJob, Drawing]:  # fmt: skip
    """The job and strokes of ``plan_dir``'s plan from stroke ``from_stroke`` on (module
    docstring).

    Raises:
        PlanFormatError: ``plan_dir`` is not a readable plan folder.
        SettingsError: ``from_stroke`` is not one of its strokes.
    """
    from planner.io.plan import drawing_from_plan, read_plan_json

    d = Path(plan_dir)
    if not d.is_dir():
        raise PlanFormatError(f"{d}: not a plan folder (no such directory)")
    plan = read_plan_json(d / "plan.json")
    drawing = drawing_from_plan(plan)
    n = len(drawing.strokes)
    if not (isinstance(from_stroke, int) and 0 <= from_stroke < n):
        raise SettingsError(
            f"--from-stroke: {d} has strokes 0 to {n - 1} (plan.json's index), got {from_stroke}"
        )
    job = job_from_plan(plan, d, Path(out), force)
    carried = drawing.strokes[from_stroke - 1].color if from_stroke > 0 else job.plan.brush_paint
    index = original_index(plan)
    origin = {
        "plan": d.resolve().name,
        "plan_sha256": file_hash(d / "plan.json"),
        "from_stroke": from_stroke,
        "original_index": index[from_stroke:],
    }
    job = replace(job, plan=replace(job.plan, brush_paint=carried), origin=origin)
    rest = Drawing(drawing.width, drawing.height, drawing.strokes[from_stroke:], drawing.palette)
    return job, rest


def resume(
    plan_dir: str | os.PathLike[str], from_stroke: int, out: str | os.PathLike[str], *,
    force: bool = False, progress: Progress | None = None,
) -> Any:  # fmt: skip
    """Plan, validate and write ``plan_dir``'s strokes from ``from_stroke`` on as the plan
    folder ``out``: :func:`planner.pipeline.run` of :func:`resume_job` (its PlanResult)."""
    from planner.pipeline import run

    job, drawing = resume_job(plan_dir, from_stroke, out, force=force)
    log.info(
        "resuming %s at stroke %d: %d strokes left", plan_dir, from_stroke, len(drawing.strokes)
    )
    return run(job, progress, drawing=drawing)


def next_stroke(stroke: Sequence[int] | np.ndarray, sent: int) -> int:
    """The stroke to resume from when samples ``0..sent`` of a trajectory with this
    ``stroke`` column have run: the one after the last stroke painted to its end (its last
    labelled sample reached), 0 when none is."""
    s = np.asarray(stroke)
    labels = np.unique(s[s >= 0])
    done = [int(k) for k in labels if int(np.flatnonzero(s == k)[-1]) <= sent]
    return max(done) + 1 if done else 0
