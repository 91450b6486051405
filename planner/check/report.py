"""What a validation asks and what it answers: tolerances, violations, the report.

A failed check at a run of consecutive failing samples is one :class:`Violation`, reported at
its worst sample; :class:`Collector` gathers them (capped per kind) for the report.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from planner.errors import ValidationError

__all__ = ["ValidationSettings", "Violation", "ValidationReport", "Collector"]


@dataclass(frozen=True)
class ValidationSettings:
    """Tolerances of the checks (SI; angles in radians). See the module docstring.

    Attributes:
        tracking_tolerance: in-plane TCP distance to its stroke [m].
        tilt_tolerance: brush axis to canvas normal on painting samples [rad].
        clearance: minimum pair distance [m]; ``None`` takes the cell's.
        limit_tolerance: relative slack on velocity, acceleration and torque limits.
        position_tolerance: slack on the joint ranges [rad].
        torque_model_tolerance: allowed |tau - ID(q, qd, qdd)| as a fraction of tau_max.
        jump_tolerance: relative slack of the per-step continuity bounds.
        period: controller period [s]; ``None`` takes ``t[1] - t[0]``.
        period_tolerance: allowed deviation of a step from the period [s].
        contact_tolerance: how far below the surface an unlabelled sample may be [m].
        max_lift: how far above the surface a labelled sample may be [m].
        coverage_gap: largest unpainted stretch along a stroke [m].
        coverage_end_tolerance: how near each stroke end a painted sample must come [m].
        max_violations_per_kind: violations kept per kind (the rest are only counted).
        compile_dynamics: compile the Lagrangian to C for speed on long trajectories
            (:data:`planner.check.dynamics.COMPILE_MIN_SAMPLES` samples or more; ``cc -O1``,
            once, cached by source hash in ``$PAINTPLAN_CACHE`` or ``~/.cache/paintplan``);
            else, or when no compiler works, casadi's virtual machine (the same values).
    """

    tracking_tolerance: float = 1e-4
    tilt_tolerance: float = math.radians(5.0)
    clearance: float | None = None
    limit_tolerance: float = 1e-3
    position_tolerance: float = 1e-6
    torque_model_tolerance: float = 0.01
    jump_tolerance: float = 0.01
    period: float | None = None
    period_tolerance: float = 1e-6
    contact_tolerance: float = 1e-6
    max_lift: float = 1e-3
    coverage_gap: float = 2e-3
    coverage_end_tolerance: float = 5e-4
    max_violations_per_kind: int = 50
    compile_dynamics: bool = True

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ValidationSettings:
        """Settings from a dict (e.g. plan.json ``settings.validation``); unknown keys ignored."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


@dataclass(frozen=True)
class Violation:
    """One failed check, at the worst sample of a run of consecutive failing samples.

    Attributes:
        kind: the check ("position", "velocity", "acceleration", "torque", "torque_model",
            "jump", "velocity_jump", "derivative", "time", "period", "nonfinite",
            "stroke_index", "contact", "lifted", "tracking", "press_depth", "tilt",
            "clearance", "coverage";
            from a plan folder also "robot", "robot_limits", "tool", "scene", "tolerance",
            "program" (the exported RAPID and egm.mod against the samples),
            "trajectory_npz", "replay" (those files against the samples), "speed_scale"
            (a recorded speed override the samples exceed): plan.json disagreeing with the
            sources the checker trusts).
        time: sample time [s] (nan when not tied to a sample, e.g. a stroke never painted).
        index: sample index (-1 when not tied to a sample).
        joint_or_pair: "joint_3", "link_4/table", "stroke 7", or None.
        value: the offending value (SI: m, rad, rad/s, N m, s).
        limit: the bound it broke.
        count: samples in the run (for coverage: 1).
        detail: what went wrong, in words, where the numbers do not say it.
    """

    kind: str
    time: float
    index: int
    joint_or_pair: str | None
    value: float
    limit: float
    count: int = 1
    detail: str = ""

    def __str__(self) -> str:
        where = f" {self.joint_or_pair}" if self.joint_or_pair else ""
        at = f"t={self.time:.3f} s (#{self.index})" if self.index >= 0 else "-"
        runs = f" x{self.count}" if self.count > 1 else ""
        why = f" ({self.detail})" if self.detail else ""
        if math.isnan(self.value) and math.isnan(self.limit):  # a finding, not a number
            return f"{self.kind}{where}{why}"
        text = f"{self.kind}{where} at {at}: {self.value:.6g} vs limit {self.limit:.6g}{runs}"
        return text + why


@dataclass
class ValidationReport:
    """Result of :func:`validate`: the violations and summary metrics (SI).

    ``min_clearance_pair`` names the closest pair; ``covered_strokes`` lists the strokes
    painted end to end (skipped parts excused); ``dropped`` counts violations beyond
    ``max_violations_per_kind``; ``elapsed`` is the validation time [s]. From a plan folder,
    ``notes`` say what was taken on trust and ``tolerances`` maps each tolerance to its
    ``plan`` (recorded in plan.json), ``default`` and ``used`` values (SI).
    """

    violations: list[Violation] = field(default_factory=list)
    n_samples: int = 0
    duration: float = 0.0
    n_strokes: int = 0
    covered_strokes: tuple[int, ...] = ()
    max_tracking_error: float = 0.0
    rms_tracking_error: float = 0.0
    max_tilt: float = 0.0
    max_depth_error: float = 0.0
    min_clearance: float = math.inf
    min_clearance_pair: tuple[str, str] | None = None
    max_velocity_ratio: float = 0.0
    max_acceleration_ratio: float = 0.0
    max_torque_ratio: float = 0.0
    max_torque_model_error: float = 0.0
    paint_time: float = 0.0
    dropped: int = 0
    elapsed: float = 0.0
    # Provenance (from a plan folder): not results of the checks, so left out of ==.
    notes: list[str] = field(default_factory=list, compare=False)
    tolerances: dict[str, dict[str, float | None]] = field(default_factory=dict, compare=False)

    @property
    def ok(self) -> bool:
        """True when no check failed."""
        return not self.violations and self.dropped == 0

    def kinds(self) -> set[str]:
        """The kinds of the violations found."""
        return {v.kind for v in self.violations}

    def metrics(self) -> dict[str, Any]:
        """The summary metrics as plain JSON-able data (pair as "a/b")."""
        pair = "/".join(self.min_clearance_pair) if self.min_clearance_pair else None
        return {
            "n_samples": self.n_samples,
            "duration": self.duration,
            "paint_time": self.paint_time,
            "n_strokes": self.n_strokes,
            "covered_strokes": len(self.covered_strokes),
            "max_tracking_error": self.max_tracking_error,
            "rms_tracking_error": self.rms_tracking_error,
            "max_tilt": self.max_tilt,
            "max_depth_error": self.max_depth_error,
            "min_clearance": self.min_clearance,
            "min_clearance_pair": pair,
            "max_velocity_ratio": self.max_velocity_ratio,
            "max_acceleration_ratio": self.max_acceleration_ratio,
            "max_torque_ratio": self.max_torque_ratio,
            "max_torque_model_error": self.max_torque_model_error,
            "violations": len(self.violations) + self.dropped,
        }

    def raise_if_invalid(self) -> None:
        """Raise :class:`planner.errors.ValidationError` (carrying this report) unless ok."""
        if not self.ok:
            first = "; ".join(str(v) for v in self.violations[:3])
            n = len(self.violations) + self.dropped
            raise ValidationError(f"trajectory failed validation ({n} violations): {first}", self)


class Collector:
    """Gathers violations, one per run of consecutive failing samples, capped per kind."""

    def __init__(self, t: np.ndarray, cap: int) -> None:
        self.t = t
        self.cap = cap
        self.items: list[Violation] = []
        self.per_kind: dict[str, int] = {}
        self.dropped = 0

    def add(self, v: Violation) -> None:
        n = self.per_kind.get(v.kind, 0)
        if n >= self.cap:
            self.dropped += 1
            return
        self.per_kind[v.kind] = n + 1
        self.items.append(v)

    def runs(
        self,
        kind: str,
        bad: np.ndarray,
        value: np.ndarray,
        limit: np.ndarray | float,
        name: str | None,
        index_offset: int = 0,
        lowest: bool = False,
    ) -> None:
        """Report each run of ``bad`` (N,) at its worst sample: the largest ``|value| / limit``,
        or the lowest ``value`` when ``lowest`` (distances)."""
        idx = np.flatnonzero(bad)
        if len(idx) == 0:
            return
        lim = np.broadcast_to(np.asarray(limit, float), bad.shape)
        splits = np.flatnonzero(np.diff(idx) > 1) + 1
        for run in np.split(idx, splits):
            if lowest:
                k = int(run[np.argmin(np.nan_to_num(value[run], nan=-np.inf))])
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    score = np.abs(value[run]) / np.where(lim[run] != 0, np.abs(lim[run]), 1.0)
                k = int(run[np.argmax(np.nan_to_num(score, nan=np.inf))])
            i = k + index_offset
            self.add(
                Violation(
                    kind,
                    float(self.t[i]) if i < len(self.t) else math.nan,
                    i,
                    name,
                    float(value[k]),
                    float(lim[k]),
                    len(run),
                )
            )
