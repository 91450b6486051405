"""A plan folder's claims checked against the sources the checker trusts.

``plan.json`` carries copies of the robot's limits, the tool, the scene and the tolerances the
plan was asked to meet. None of them is believed: a plan.json that widens a joint range,
loosens a tolerance or deletes a pot must not make its own check pass.

* robot: the limits come from the robot model ``robot.name`` names
  (:data:`planner.check.limits.ROBOT_MODELS`); an unknown name is a violation ("robot"), and
  each copied limit that differs from the model's is one ("robot_limits");
* tool: ``tool.flange_T_tcp`` must be the pose of the brush the cell records ("tool"); the
  checks use the brush's;
* scene: a cell named after a built-in preset is checked in the preset's scene, and any
  difference between plan.json's copy and the preset is a violation ("scene"); a custom
  cell's scene is read from the file, and the report says so in its ``notes``;
* speed override: a plan recording ``settings.retime.speed_scale`` ``k`` (``--speed-scale``)
  must move no faster than it says, ``|qd| <= k v_max`` and ``|qdd| <= k^2 a_max`` (with the
  limits' slack), and ``k`` must be a number in (0, 1] ("speed_scale",
  :func:`speed_claims`);
* tolerances: unless the caller passes settings, each check uses the stricter of the
  default and the recorded tolerance, and a recorded one looser than the default is a
  violation ("tolerance"). Tolerances given explicitly are used as given, each looser one
  noted. Either way ``report.tolerances`` lists plan, default and used values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner.check.limits import JointLimits, limits_of_robot
from planner.check.report import ValidationSettings, Violation
from planner.check.scene import ValidationScene
from planner.errors import PlanFormatError
from robot.cell import PRESETS

__all__ = ["Audit", "audit_plan", "speed_claims", "LOOSER_WHEN_LARGER"]

#: Tolerances where a larger value lets more through.
LOOSER_WHEN_LARGER = (
    "tracking_tolerance",
    "tilt_tolerance",
    "limit_tolerance",
    "position_tolerance",
    "torque_model_tolerance",
    "jump_tolerance",
    "period_tolerance",
    "contact_tolerance",
    "max_lift",
    "coverage_gap",
    "coverage_end_tolerance",
)
_UNITS = {
    "tilt_tolerance": "rad",
    "position_tolerance": "rad",
    "period_tolerance": "s",
    "limit_tolerance": "(relative)",
    "jump_tolerance": "(relative)",
    "torque_model_tolerance": "(of tau_max)",
}
_LIMIT_KEYS = ("position_limits", "velocity_limits", "acceleration_limits", "torque_limits")


@dataclass
class Audit:
    """What the checks of a plan folder use, and what its plan.json got wrong.

    Attributes:
        scene: the scene to check in (the model's limits, the trusted shapes and tool).
        settings: the tolerances to check with.
        violations: plan.json's disagreements with the trusted sources.
        notes: what was taken on trust, and tolerances looser than the defaults.
        tolerances: per tolerance, its ``plan``, ``default`` and ``used`` values.
    """

    scene: ValidationScene
    settings: ValidationSettings
    violations: list[Violation]
    notes: list[str]
    tolerances: dict[str, dict[str, float | None]]


def _violation(kind: str, where: str | None, value: float, limit: float, why: str) -> Violation:
    return Violation(kind, math.nan, -1, where, float(value), float(limit), detail=why)


def audit_plan(plan: Mapping[str, Any], settings: ValidationSettings | None = None) -> Audit:
    """Compare plan.json's robot, tool, scene and tolerances with the trusted sources.

    Args:
        plan: the plan.json document.
        settings: tolerances given by the caller (used as given); ``None`` checks with the
            stricter of the defaults and plan.json's.

    Raises:
        PlanFormatError: a part the checker needs is missing or malformed.
    """
    out: list[Violation] = []
    notes: list[str] = []
    written = ValidationScene.from_plan(plan)
    limits = _robot_limits(plan, written.limits, out)
    scene = _trusted_scene(plan, replace(written, limits=limits), out, notes)
    used, table = _tolerances(plan, settings, scene.clearance, out, notes)
    return Audit(scene, used, out, notes, table)


def _robot_limits(
    plan: Mapping[str, Any], written: JointLimits, out: list[Violation]
) -> JointLimits:
    """The model's limits; every copied limit in plan.json that differs is a violation."""
    name = str(plan["robot"].get("name"))
    model = limits_of_robot(name)
    if model is None:
        out.append(_violation("robot", name, math.nan, math.nan, "no such robot model"))
        return written
    for key, mine, theirs in zip(
        _LIMIT_KEYS,
        (model.position, model.velocity, model.acceleration, model.torque),
        (written.position, written.velocity, written.acceleration, written.torque),
        strict=True,
    ):
        for j in range(6):
            ends = ("lo", "hi") if key == "position_limits" else ("",)
            for e, end in enumerate(ends):
                a = float(np.atleast_1d(mine[j])[e])
                b = float(np.atleast_1d(theirs[j])[e])
                if not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12):
                    where = f"joint_{j + 1} {key}" + (f" {end}" if end else "")
                    why = f"plan.json's copy differs from the {name} model"
                    out.append(_violation("robot_limits", where, b, a, why))
    return model


def _trusted_scene(
    plan: Mapping[str, Any], written: ValidationScene, out: list[Violation], notes: list[str]
) -> ValidationScene:
    """The preset's scene for a cell named after one (differences are violations), else
    plan.json's with a note; the tool always from the recorded brush."""
    flange_T_tcp = written.brush.flange_T_tcp
    if not np.allclose(written.flange_T_tcp, flange_T_tcp, rtol=0.0, atol=1e-9):
        err = float(np.abs(written.flange_T_tcp - flange_T_tcp).max())
        out.append(_violation("tool", "flange_T_tcp", err, 1e-9, "not the recorded brush's pose"))
    scene = replace(written, flange_T_tcp=flange_T_tcp)
    name = str(plan["cell"].get("name"))
    if name not in PRESETS:
        notes.append(
            f"scene read from plan.json: cell {name!r} is not a built-in preset, so its "
            "table, canvas, pots, obstacles and brush are taken as written"
        )
        return scene
    preset = ValidationScene.from_cell(PRESETS[name](), scene.limits)
    for what in _scene_differences(scene, preset):
        why = (
            f"plan.json's cell differs from the built-in {name!r} cell; a cell file must give "
            "its cell a name of its own"
        )
        out.append(_violation("scene", what, math.nan, math.nan, why))
    return preset


def _scene_differences(a: ValidationScene, b: ValidationScene) -> list[str]:
    """Names of the parts where two scenes differ."""
    close = lambda x, y: np.allclose(x, y, rtol=1e-9, atol=1e-9)  # noqa: E731
    diffs = [] if close(a.base_T_canvas, b.base_T_canvas) else ["canvas pose"]
    if not close(a.canvas_size, b.canvas_size):
        diffs.append("canvas size")
    if a.brush != b.brush:
        diffs.append("brush")
    if not close(a.payload_mass, b.payload_mass):
        diffs.append("payload_mass")
    if not close(a.clearance, b.clearance):
        diffs.append("clearance")
    shapes_a = {s.name: s for s in a.shapes}
    shapes_b = {s.name: s for s in b.shapes}
    for key in sorted(shapes_a.keys() | shapes_b.keys()):
        sa, sb = shapes_a.get(key), shapes_b.get(key)
        if sa is None or sb is None:
            diffs.append(f"{key} {'missing' if sa is None else 'added'}")
        elif not (
            sa.kind == sb.kind
            and close(sa.base_T_shape, sb.base_T_shape)
            and close(sa.size, sb.size)
        ):
            diffs.append(f"{key} moved or resized")
    return diffs


def _tolerances(
    plan: Mapping[str, Any],
    given: ValidationSettings | None,
    cell_clearance: float,
    out: list[Violation],
    notes: list[str],
) -> tuple[ValidationSettings, dict[str, dict[str, float | None]]]:
    """The settings to check with and the plan/default/used table (see the module doc)."""
    asked = plan.get("settings", {}).get("validation") or {}
    if not isinstance(asked, dict):
        raise PlanFormatError("plan.json: settings.validation must be an object")
    try:
        recorded = ValidationSettings.from_dict(asked)
    except (TypeError, ValueError) as exc:
        raise PlanFormatError(f"plan.json: malformed settings.validation: {exc!r}") from exc
    default = ValidationSettings()
    strict: dict[str, Any] = {}
    table: dict[str, dict[str, float | None]] = {}
    for name in (*LOOSER_WHEN_LARGER, "clearance"):
        d = _value(default, name, cell_clearance)
        r = _value(recorded, name, cell_clearance) if name in asked else None
        if r is not None and _looser(name, r, d):
            strict[name] = getattr(default, name)
            if given is None:
                why = "plan.json asks for less than the default, which is what is checked"
                out.append(_violation("tolerance", name, r, d, why))
        u = _value(given or replace(recorded, **strict), name, cell_clearance)
        table[name] = {"plan": r, "default": d, "used": u}
        if given is not None and _looser(name, u, d):
            unit = _UNITS.get(name, "m")
            notes.append(
                f"{name} {u:.6g} {unit} is looser than the default {d:.6g} {unit} (as given)"
            )
    return (given if given is not None else replace(recorded, **strict)), table


def _value(s: ValidationSettings, name: str, cell_clearance: float) -> float:
    """A tolerance's value [SI]; the clearance ``None`` means the cell's."""
    v = getattr(s, name)
    return cell_clearance if name == "clearance" and v is None else float(v)


def _looser(name: str, value: float, default: float) -> bool:
    """True when ``value`` lets more through than ``default`` (clearance: when smaller)."""
    return value < default if name == "clearance" else value > default


def speed_claims(
    plan: Mapping[str, Any],
    velocity_ratio: float,
    acceleration_ratio: float,
    settings: ValidationSettings,
) -> list[Violation]:
    """The recorded speed override against the trajectory's largest velocity and
    acceleration ratios (to the trusted limits): ``velocity_ratio <= k``,
    ``acceleration_ratio <= k^2``, each with ``settings.limit_tolerance``."""
    retime = (
        plan.get("settings", {}).get("retime", {}) if isinstance(plan.get("settings"), dict) else {}
    )
    k = retime.get("speed_scale", 1.0) if isinstance(retime, dict) else None
    if isinstance(k, bool) or not isinstance(k, int | float) or not 0 < k <= 1:
        return [_violation("speed_scale", "settings.retime.speed_scale", math.nan, math.nan,
                           f"must be a number in (0, 1], got {k!r}")]  # fmt: skip
    out = []
    slack = 1.0 + settings.limit_tolerance
    for what, ratio, bound in (
        ("velocity", velocity_ratio, k),
        ("acceleration", acceleration_ratio, k * k),
    ):
        if ratio > bound * slack:
            why = f"the plan says it runs at {k:g} of full speed, its {what} reaches {ratio:.4g}"
            out.append(_violation("speed_scale", f"{what} ratio", ratio, bound, why))
    return out
