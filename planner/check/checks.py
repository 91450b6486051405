"""One function a check. Each reads the samples (and what the others derived), adds its
failures to a :class:`~planner.check.report.Collector` and returns its summary figure.

The checks, at every controller sample ``k`` (tolerances: :class:`ValidationSettings`):

* :func:`finite` and :func:`period`: ``t``, ``q``, ``qd``, ``qdd``, ``tau`` finite; ``t_0 = 0``,
  strictly increasing, uniform period ``dt`` (the last step, to the final instant, may be
  shorter, never longer);
* :func:`position`: ``q_lo <= q <= q_hi`` (slack ``position_tolerance``);
* :func:`rate`: ``|qd| <= v_max``, ``|qdd| <= a_max``, ``|tau| <= tau_max`` (relative slack
  ``limit_tolerance``);
* :func:`continuity`: ``|q_{k+1} - q_k| <= v_max dt_k (1 + jump_tolerance)``,
  ``|qd_{k+1} - qd_k| <= a_max dt_k (1 + jump_tolerance)`` and the trapezoid rule
  ``|q_{k+1} - q_k - dt_k (qd_k + qd_{k+1}) / 2| <= a_max dt_k^2`` (four times the worst case
  ``a_max dt^2 / 4`` of an acceleration flip inside a step: ``qd`` is the derivative of ``q``);
* :func:`torque_model`: ``|tau - (M(q) qdd + C(q, qd) qd + g(q))| <= torque_model_tolerance
  tau_max`` with the thesis' Lagrangian;
* :func:`stroke_index`: the ``stroke`` column is ``-1`` or a valid stroke index;
* :func:`contact`: the tip's height above the painted surface (the calibrated height map,
  :mod:`planner.check.surface`, or the plane) ``>= -contact_tolerance`` over the canvas
  rectangle where ``stroke < 0``; :func:`lift`: labelled samples no higher than ``max_lift``;
* :func:`tilt`: on labelled samples, ``acos(-z_tcp . z_canvas) <= tilt_tolerance``;
* :func:`tracking`: on labelled samples, the in-plane distance of the TCP (canvas x, y) to its
  stroke's polyline ``<= tracking_tolerance``;
* :func:`press_depth`: each stroke's deepest painting sample below the surface within
  ``tracking_tolerance`` of the depth its width asks for (given the brush's width model);
* :func:`coverage`: each stroke covered end to end by samples carrying its index (every point
  within ``coverage_gap / 2 + tracking_tolerance`` of one, both ends within
  ``coverage_end_tolerance``); parts declared skipped are excused;
* :func:`clearance`: every checked pair (:func:`planner.check.geometry.clearances`) at least
  ``clearance`` apart.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from planner.check.dynamics import inverse_dynamics_batch
from planner.check.fk import fk_batch, fk_flange
from planner.check.geometry import clearances, point_polyline_distance
from planner.check.limits import JointLimits
from planner.check.report import Collector, ValidationSettings, Violation
from planner.check.scene import ValidationScene
from planner.types import SkippedPart, Trajectory
from robot import irb120

__all__ = [
    "Samples",
    "Pose",
    "Labels",
    "finite",
    "period",
    "position",
    "rate",
    "continuity",
    "torque_model",
    "tcp_pose",
    "stroke_index",
    "contact",
    "lift",
    "tilt",
    "tracking",
    "coverage",
    "clearance",
]

JOINTS = irb120.JOINT_NAMES


@dataclass(frozen=True)
class Samples:
    """The sampled trajectory as float arrays: ``t`` (N,), ``q``, ``qd``, ``qdd``, ``tau``
    (N, 6), ``stroke`` (N,) as given, ``dt`` (N-1,) the steps [s]."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    stroke: np.ndarray
    dt: np.ndarray

    @classmethod
    def of(cls, trajectory: Trajectory) -> Samples:
        """The arrays of ``trajectory``; raises ``ValueError`` on a wrong shape."""
        t = np.asarray(trajectory.t, float).reshape(-1)
        n = len(t)
        arrays = {}
        for name in ("q", "qd", "qdd", "tau"):
            a = np.asarray(getattr(trajectory, name), float)
            if a.shape != (n, 6):
                raise ValueError(f"trajectory.{name} must be ({n}, 6), got {a.shape}")
            arrays[name] = a
        stroke = np.asarray(trajectory.stroke).reshape(-1)
        if len(stroke) != n:
            raise ValueError(f"trajectory.stroke must have {n} entries, got {len(stroke)}")
        return cls(t, stroke=stroke, dt=np.diff(t), **arrays)

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def q_finite(self) -> np.ndarray:
        """``q`` with non-finite entries replaced by 0 (for kinematics and dynamics)."""
        return np.where(np.isfinite(self.q), self.q, 0.0)


@dataclass(frozen=True)
class Pose:
    """Kinematics of every sample: DH ``frames`` (6, N, 4, 4; or (1, N, 4, 4), the flange
    alone, see :func:`tcp_pose`), the TCP position in canvas
    coordinates ``p_canvas`` (N, 3), the tool z axis in canvas axes ``z_tool`` (N, 3) and
    the tip's ``height`` above the painted surface along the canvas normal (N,) [m]:
    ``p_canvas z - h(p_canvas x, y)`` (the canvas z itself on a flat canvas)."""

    frames: np.ndarray
    p_canvas: np.ndarray
    z_tool: np.ndarray
    height: np.ndarray


@dataclass(frozen=True)
class Labels:
    """The stroke column read: ``index`` (N,) as integers, ``valid`` where it is -1 or a
    stroke, ``painting`` where it is a valid stroke."""

    index: np.ndarray
    valid: np.ndarray
    painting: np.ndarray


# ---------------------------------------------------------------------------------------------
# Time


def finite(x: Samples, out: Collector) -> None:
    """Every sample's ``t``, ``q``, ``qd``, ``qdd`` and ``tau`` finite ("nonfinite")."""
    ok = np.isfinite(x.t)
    for a in (x.q, x.qd, x.qdd, x.tau):  # per array: no (N, 24) copy of them all
        ok &= np.isfinite(a).all(axis=1)
    out.runs("nonfinite", ~ok, np.zeros(x.n), 0.0, None)


def period(x: Samples, s: ValidationSettings, out: Collector) -> None:
    """``t_0 = 0`` and increasing ("time"); every step the period, the last no longer
    ("period"). The period is ``s.period``, else the first step."""
    if abs(x.t[0]) > s.period_tolerance:
        out.add(Violation("time", float(x.t[0]), 0, None, float(x.t[0]), 0.0))
    dt = x.dt
    out.runs("time", ~(dt > 0), dt, 0.0, None, index_offset=1)
    if x.n >= 2:
        step = s.period if s.period is not None else float(dt[0])
        bad = np.abs(dt - step) > s.period_tolerance
        if len(dt):  # the final instant may come early, never late
            bad[-1] = not (0 < dt[-1] <= step + s.period_tolerance)
        out.runs("period", bad, dt, step, None, index_offset=1)


# ---------------------------------------------------------------------------------------------
# Joint limits and continuity


def position(q: np.ndarray, lim: JointLimits, s: ValidationSettings, out: Collector) -> None:
    """``q_lo - tol <= q_j <= q_hi + tol`` for every joint ("position", below and above)."""
    for j in range(6):
        lo, hi = lim.position[j]
        below = q[:, j] < lo - s.position_tolerance
        above = q[:, j] > hi + s.position_tolerance
        out.runs("position", below, q[:, j], lo, JOINTS[j])
        out.runs("position", above, q[:, j], hi, JOINTS[j])


def rate(
    kind: str, a: np.ndarray, bound: np.ndarray, s: ValidationSettings, out: Collector
) -> float:
    """``|a_j| <= bound_j (1 + limit_tolerance)`` per joint, reported as ``kind``
    ("velocity", "acceleration", "torque"). Returns the largest ``|a| / bound``."""
    ratio = np.abs(a) / bound
    for j in range(6):
        out.runs(kind, ratio[:, j] > 1.0 + s.limit_tolerance, a[:, j], bound[j], JOINTS[j])
    return float(np.nanmax(ratio))


def continuity(x: Samples, lim: JointLimits, s: ValidationSettings, out: Collector) -> None:
    """Per-step bounds tying samples together: "jump" (``q`` steps within ``v_max dt``),
    "velocity_jump" (``qd`` within ``a_max dt``), "derivative" (the trapezoid rule)."""
    if x.n < 2:
        return
    dq, dqd = np.diff(x.q, axis=0), np.diff(x.qd, axis=0)
    h = np.maximum(x.dt, 0.0)[:, None]
    grow = 1 + s.jump_tolerance
    tests = (
        ("jump", dq, lim.velocity * h * grow + 1e-12),
        ("velocity_jump", dqd, lim.acceleration * h * grow + 1e-12),
        ("derivative", dq - h * (x.qd[1:] + x.qd[:-1]) / 2, lim.acceleration * h**2 + 1e-12),
    )
    for j in range(6):
        for kind, value, bound in tests:
            out.runs(
                kind, np.abs(value[:, j]) > bound[:, j], value[:, j], bound[:, j], JOINTS[j], 1
            )


def torque_model(
    x: Samples, scene: ValidationScene, s: ValidationSettings, out: Collector
) -> float:
    """``|tau - ID(q, qd, qdd)| <= torque_model_tolerance tau_max`` with the Lagrangian's
    inverse dynamics ("torque_model"). Returns the largest ``|tau - ID|`` [N m]."""
    model = inverse_dynamics_batch(
        x.q_finite,
        np.nan_to_num(x.qd),
        np.nan_to_num(x.qdd),
        scene.brush,
        scene.payload_mass,
        s.compile_dynamics,
    )
    err = x.tau - model
    for j in range(6):
        bound = s.torque_model_tolerance * scene.limits.torque[j]
        out.runs("torque_model", np.abs(err[:, j]) > bound, err[:, j], bound, JOINTS[j])
    return float(np.nanmax(np.abs(err)))


# ---------------------------------------------------------------------------------------------
# The brush on the canvas


def tcp_pose(x: Samples, scene: ValidationScene, frames: bool = True) -> Pose:
    """DH frames of every sample and the TCP in the canvas frame; ``frames=False``: the
    flange frame alone is computed (``Pose.frames`` then holds just it, (1, N, 4, 4)), for
    checks that do not read the links (all but the clearance)."""
    dh = fk_batch(x.q_finite) if frames else fk_flange(x.q_finite)[None]
    base_T_tcp = dh[-1] @ scene.flange_T_tcp
    Rc, oc = scene.base_T_canvas[:3, :3], scene.base_T_canvas[:3, 3]
    p_canvas = (base_T_tcp[:, :3, 3] - oc) @ Rc
    height = p_canvas[:, 2] - scene.surface.height(p_canvas[:, :2])
    return Pose(dh, p_canvas, base_T_tcp[:, :3, 2] @ Rc, height)


def stroke_index(stroke: np.ndarray, n_strokes: int, out: Collector) -> Labels:
    """The ``stroke`` column holds -1 or an index < ``n_strokes`` ("stroke_index")."""
    index = np.rint(np.nan_to_num(stroke.astype(float), nan=-2.0)).astype(int)
    valid = (index == stroke) & (index >= -1) & (index < n_strokes)
    out.runs("stroke_index", ~valid, stroke.astype(float), n_strokes - 1, None)
    return Labels(index, valid, valid & (index >= 0))


def contact(
    pose: Pose, labels: Labels, scene: ValidationScene, s: ValidationSettings, out: Collector
) -> None:
    """No unlabelled sample below the canvas surface over the canvas ("contact"); below the
    plane beside the canvas is fine (a pot may lie lower)."""
    p = pose.p_canvas
    width, height = scene.canvas_size
    over = (p[:, 0] >= 0) & (p[:, 0] <= width) & (p[:, 1] >= 0)
    over &= p[:, 1] <= height
    z = pose.height
    bad = ~labels.painting & labels.valid & over & (z < -s.contact_tolerance)
    out.runs("contact", bad, z, -s.contact_tolerance, None)


def lift(pose: Pose, labels: Labels, s: ValidationSettings, out: Collector) -> None:
    """Labelled samples at most ``max_lift`` above the surface ("lifted")."""
    z = pose.height
    out.runs("lifted", labels.painting & (z > s.max_lift), z, s.max_lift, None)


def tilt(pose: Pose, labels: Labels, s: ValidationSettings, out: Collector) -> float | None:
    """Brush axis within ``tilt_tolerance`` of the canvas normal while painting ("tilt").
    Returns the largest painting tilt [rad] (None when nothing is painted)."""
    angle = np.arccos(np.clip(-pose.z_tool[:, 2], -1.0, 1.0))
    painting = labels.painting
    out.runs("tilt", painting & (angle > s.tilt_tolerance), angle, s.tilt_tolerance, None)
    return float(angle[painting].max()) if painting.any() else None


def tracking(
    i: int,
    poly: np.ndarray,
    idx: np.ndarray,
    xy: np.ndarray,
    track: np.ndarray,
    s: ValidationSettings,
    out: Collector,
) -> None:
    """Stroke ``i``'s samples ``idx`` (canvas ``xy``) within ``tracking_tolerance`` of its
    polyline ("tracking"); their distances are written into ``track``."""
    if not len(idx):
        return
    track[idx] = point_polyline_distance(xy, poly)
    far = idx[track[idx] > s.tracking_tolerance]
    if len(far):
        mask = np.zeros(len(track), dtype=bool)
        mask[far] = True
        out.runs("tracking", mask, track, s.tracking_tolerance, f"stroke {i}")


def press_depth(
    i: int, idx: np.ndarray, pose: Pose, want: float, s: ValidationSettings, out: Collector
) -> float:
    """Stroke ``i``'s painting samples ``idx`` reach the press depth its width asks for:
    ``|max(-height) - want| <= tracking_tolerance`` ("press_depth"), the depth measured
    below the painted surface (``want`` [m] from the brush's width model). Returns that
    error [m] (0 when the stroke has no painting sample)."""
    if not len(idx):
        return 0.0
    depth = -pose.height[idx]
    k = int(np.argmax(depth))
    err = abs(float(depth[k]) - want)
    if err > s.tracking_tolerance:
        at = int(idx[k])
        out.add(
            Violation("press_depth", float(out.t[at]), at, f"stroke {i}", err, s.tracking_tolerance)
        )
    return err


def coverage(
    i: int,
    poly: np.ndarray,
    xy: np.ndarray,
    skipped: Sequence[SkippedPart],
    s: ValidationSettings,
    out: Collector,
) -> bool:
    """Check that painted samples ``xy`` (canvas) cover stroke ``i`` end to end ("coverage").

    Check points every ``coverage_gap / 4`` along the polyline must each lie within
    ``coverage_gap / 2 + tracking_tolerance`` of a painted sample, the two ends within
    ``coverage_end_tolerance + tracking_tolerance``. Returns True when covered.
    """
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(cum[-1])
    name = f"stroke {i}"
    excused_len = sum(max(0.0, min(k.end, length) - max(k.start, 0.0)) for k in skipped)
    if len(xy) == 0:
        if excused_len >= length - s.coverage_end_tolerance:
            return False  # declared skipped in full: not covered, but no violation
        out.add(Violation("coverage", math.nan, -1, name, length, 0.0))
        return False
    n_pts = max(2, int(math.ceil(length / (s.coverage_gap / 4))) + 1)
    arc = np.union1d(np.linspace(0.0, length, n_pts), cum)
    pts = np.column_stack([np.interp(arc, cum, poly[:, 0]), np.interp(arc, cum, poly[:, 1])])
    dist, _ = cKDTree(xy).query(pts)
    reach = s.coverage_gap / 2 + s.tracking_tolerance
    bad = dist > reach
    ends = np.zeros(len(arc), dtype=bool)
    ends[[0, -1]] = True
    bad |= ends & (dist > s.coverage_end_tolerance + s.tracking_tolerance)
    tol = s.coverage_gap
    for k in skipped:
        bad &= ~((arc >= k.start - tol) & (arc <= k.end + tol))
    if not bad.any():
        return excused_len <= 0.0
    idx = np.flatnonzero(bad)
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        a0 = arc[max(run[0] - 1, 0)]
        a1 = arc[min(run[-1] + 1, len(arc) - 1)]
        out.add(Violation("coverage", math.nan, -1, name, float(a1 - a0), s.coverage_gap))
    return False


# ---------------------------------------------------------------------------------------------
# Clearance


def clearance(
    pose: Pose | None,
    scene: ValidationScene,
    s: ValidationSettings,
    out: Collector,
    caps: dict[str, tuple[np.ndarray, np.ndarray, float]] | None = None,
) -> tuple[float, tuple[str, str] | None]:
    """Every checked pair at least the clearance apart ("clearance", one per pair and run;
    ``s.clearance`` or the scene's). Returns the least distance [m] and its pair. ``caps``:
    the arm's capsules (:func:`planner.check.geometry.capsules_of`) instead of ``pose``."""
    limit = s.clearance if s.clearance is not None else scene.clearance
    names, dists = clearances(None if pose is None else pose.frames, scene, limit, caps)
    best, best_pair = math.inf, None
    for (body_a, body_b), d in zip(names, dists, strict=True):
        k = int(np.argmin(d))
        if d[k] < best:
            best, best_pair = float(d[k]), (body_a, body_b)
        out.runs("clearance", d < limit, d, limit, f"{body_a}/{body_b}", lowest=True)
    return best, best_pair
