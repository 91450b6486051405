"""Track a Cartesian path with the differential-IK QP, subdividing where needed.

At each target the QP is iterated from the previous configuration until the TCP is within
``converge`` of it (usually one or two steps for 2 mm spacing). Between consecutive
targets the joint path is linear; its midpoint is checked by FK, and the step is split
in two (recursively) while the TCP midpoint strays from the straight Cartesian segment by
more than half the tracking tolerance, so the whole joint polyline stays on the stroke.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from planner.errors import PlannerError
from planner.geometry import segment_distance
from planner.ik.configuration import Configuration
from planner.ik.limits import CollisionDamper, JointPositionLimit
from planner.ik.qp import QP, NoSolutionFound, solve_daqp, solve_qp
from planner.ik.tasks import PostureTask, Task, TcpPositionTask, ToolAxisTask
from planner.settings import PlanSettings
from robot import irb120
from robot.collision import CollisionModel
from robot.kinematics import fk
from robot.model import RobotModel
from robot.reach import Margins

log = logging.getLogger(__name__)

#: Margin the velocity dampers keep above the cell's clearance [m] (:attr:`Margins.buffer`).
DAMPER_BUFFER = Margins().buffer
#: Deepest recursive halving of one step before the step is declared untrackable.
MAX_SUBDIVISION = 6
#: Weights of the step's TCP position and tool axis tasks, the posture task's gain.
TCP_WEIGHT = 1.0
AXIS_WEIGHT = 1e-2
POSTURE_GAIN = 0.01
_NO_ROWS = np.zeros((0, 6))
_NO_H = np.zeros(0)


@dataclass
class TrackResult:
    """Outcome of tracking targets ``0..n-1`` from a configuration at target 0.

    Attributes:
        q: (m, 6) configurations, one per reached target (subdivision points included).
        tcp: (m, 3) the Cartesian reference of each row of ``q`` [m].
        reached: index of the last input target reached.
        failure: why tracking stopped early ("joint limit", "collision", "singular",
            "tracking"), or None when every target was reached.
        steps: QP solves performed.
    """

    q: np.ndarray
    tcp: np.ndarray
    reached: int
    failure: str | None = None
    steps: int = 0
    stats: dict[str, float] = field(default_factory=dict)


def _norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a real vector as numpy computes it, ``sqrt(v . v)``, without
    its argument handling (the same bits, a fraction of the time in the step loop)."""
    return math.sqrt(float(v.dot(v)))


def plan_margins(clearance: float, settings: PlanSettings) -> Margins:
    """The margins of a plan: the cell's ``clearance`` [m] and the settings' joint margin."""
    return Margins(clearance=clearance, joint=settings.joint_margin)


class Tracker:
    """Differential-IK tracking of TCP targets with a tool-axis target inside a cone."""

    def __init__(
        self,
        robot: RobotModel,
        collision: CollisionModel,
        settings: PlanSettings,
        margins: Margins | None = None,
    ) -> None:
        self.robot = robot
        self.settings = settings
        self.margins = margins or plan_margins(collision.cell.clearance, settings)
        self.position_limit = JointPositionLimit(robot.q_min, robot.q_max, self.margins.joint)
        # The damper keeps the margins' buffer above the cell's clearance, so that joint-space
        # moves leaving a tracked path (checked against the clearance itself) start free.
        self.damper = CollisionDamper(
            collision,
            self.margins.safe_distance,
            settings.influence_distance,
            settings.damper_gain,
        )
        self.converge = 0.1 * settings.tracking_tolerance
        self.steps = 0
        self._data = robot.model.createData()  # the step loop's (see Configuration)
        # Constants of step_qp (the step's task weights and bounds).
        n = robot.model.nv
        self._damping_eye = settings.damping * np.eye(n)
        self._zeros = np.zeros(n)
        w = settings.posture_weight
        self._posture_H = w * np.eye(n)
        self._posture_c = POSTURE_GAIN * w
        self._v_max = np.asarray(irb120.VELOCITY_LIMITS, dtype=float)
        self._axis_key = b""
        self._axis_unit = np.zeros(3)
        self._last: Configuration | None = None  # the configuration self._data holds

    def step_tasks(self, target: np.ndarray, axis: np.ndarray, q_ref: np.ndarray) -> list[Task]:
        """The step's cost terms (TCP position, tool axis, posture), as objects."""
        return [
            TcpPositionTask(target, weight=TCP_WEIGHT, gain=1.0),
            ToolAxisTask(axis, weight=AXIS_WEIGHT, gain=1.0),
            PostureTask(q_ref, weight=self.settings.posture_weight, gain=POSTURE_GAIN),
        ]

    def step_qp(
        self,
        conf: Configuration,
        target: np.ndarray,
        axis: np.ndarray,
        q_ref: np.ndarray,
        dt: float,
    ) -> QP:
        """The QP of one step: :func:`build_qp` of :meth:`step_tasks`, the joint position and
        velocity bounds and the collision dampers, assembled here without the task and limit
        objects (it runs at every step of every stroke). Bit for bit the same
        arrays: the same floating-point operations in the same order (tested against
        ``build_qp``); only products by 1.0 are left out (exact)."""
        # TCP position, weight 1, gain 1: H = J^T (J w), c = (J w)^T e (Task.compute_objective).
        J_tcp = conf.J_tcp
        J = J_tcp[:3]
        WJ = J * TCP_WEIGHT
        H = self._damping_eye + J.T @ WJ
        c = self._zeros + WJ.T @ (conf.tcp_position - target)
        # Tool axis (ToolAxisTask): e = [x^T; y^T] (a x z), J = [x^T; y^T] J_w.
        R = conf.base_T_tcp[:3, :3]
        a = self._unit(axis)
        z = R[:, 2]
        w = np.array(
            [a[1] * z[2] - a[2] * z[1], a[2] * z[0] - a[0] * z[2], a[0] * z[1] - a[1] * z[0]]
        )
        Rxy = R[:, :2].T
        J = Rxy @ J_tcp[3:]
        WJ = J * AXIS_WEIGHT
        H += J.T @ WJ
        c += WJ.T @ (Rxy @ w)
        # Posture (PostureTask): H = w I, c = (gain w) (q - q_ref).
        H += self._posture_H
        c += self._posture_c * (conf.q - q_ref)
        # Bounds: joint position (with margin), then joint speed over dt.
        q = conf.q
        step = self._v_max * dt
        lower = np.maximum(np.minimum(self.position_limit.lower - q, 0.0), -step)
        upper = np.minimum(np.maximum(self.position_limit.upper - q, 0.0), step)
        con = self.damper.compute_constraint(conf)
        G, h = (con.G, con.h) if con.G.shape[0] else (_NO_ROWS, _NO_H)
        return QP(H, c, lower, upper, G, h)

    def _unit(self, axis: np.ndarray) -> np.ndarray:
        """``axis`` normalised as :class:`ToolAxisTask` does (cached: one axis a stroke)."""
        key = axis.tobytes()
        if key != self._axis_key:
            a = np.asarray(axis, dtype=float)
            self._axis_key, self._axis_unit = key, a / math.sqrt(float(a @ a))
        return self._axis_unit

    def solve_step(
        self,
        conf: Configuration,
        target: np.ndarray,
        axis: np.ndarray,
        q_ref: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """One QP step ``dq`` toward ``target`` from the configuration ``conf``."""
        qp = self.step_qp(conf, target, axis, q_ref, dt)
        self.steps += 1
        if self.settings.qp_backend == "daqp":
            return solve_daqp(qp)
        return solve_qp(qp, self.settings.qp_backend)

    def _reach(
        self,
        q: np.ndarray,
        target: np.ndarray,
        axis: np.ndarray,
        q_ref: np.ndarray,
        dt: float,
        cone: np.ndarray,
    ) -> tuple[np.ndarray, bool]:
        """Iterate QP steps until the TCP is within ``converge`` of ``target`` (and the
        tool axis within the tilt cone about ``cone``)."""
        cos_tilt = np.cos(self.settings.tilt_tolerance)
        for it in range(self.settings.max_iterations + 1):
            # One data for the step loop: each step's configuration replaces the last. A
            # target starts where the previous one converged: that configuration is reused
            # (nothing else writes this data, so it still holds the kinematics at its q).
            last = self._last
            if last is not None and bool((last.q == q).all()):
                conf = last
            else:
                conf = self._last = Configuration(self.robot, q, self._data)
            if (
                _norm(conf.tcp_position - target) < self.converge
                and conf.tool_axis @ cone >= cos_tilt
            ):
                return q, True
            if it == self.settings.max_iterations:
                break
            try:
                q = q + self.solve_step(conf, target, axis, q_ref, dt)
            except NoSolutionFound:
                # Infeasible step (a damper already violated, say): this target is out.
                break
        return q, False

    def _diagnose(self, q: np.ndarray) -> str:
        """Name the likely reason a target could not be reached from ``q``."""
        lo, hi = self.margins.joint_range(self.robot)
        if np.any(q <= lo + 1e-3) or np.any(q >= hi - 1e-3):
            return "joint limit"
        if abs(np.sin(q[4])) < self.margins.min_sin_q5:
            return "singular"
        res = self.damper.collision.query(q)
        k = int(np.argmin(res.distance))
        if float(res.distance[k]) < self.damper.d_safe + 1e-3:
            log.debug("collision stop: %s at %.4f m", res.names[k], res.distance[k])
            return "collision"
        return "tracking"

    def track(
        self,
        q0: np.ndarray,
        targets: np.ndarray,
        axis: np.ndarray,
        q_ref: np.ndarray | None = None,
        cone: np.ndarray | None = None,
    ) -> TrackResult:
        """Track ``targets`` (n, 3) [m] with the tool z pulled toward ``axis`` and kept within
        the tilt tolerance of ``cone`` (default: ``axis``); ``q0`` sits on target 0."""
        s = self.settings
        cone = axis if cone is None else cone
        q_ref = np.array(q0 if q_ref is None else q_ref, dtype=float)
        qs = [np.array(q0, dtype=float)]
        refs = [np.array(targets[0], dtype=float)]
        steps0 = self.steps
        tol = s.tracking_tolerance
        for i in range(1, len(targets)):
            ok = self._advance(qs, refs, np.asarray(targets[i], float), axis, q_ref, tol, 0, cone)
            if not ok:
                reason = self._diagnose(qs[-1])
                return TrackResult(np.array(qs), np.array(refs), i - 1, reason, self.steps - steps0)
        return TrackResult(
            np.array(qs), np.array(refs), len(targets) - 1, None, self.steps - steps0
        )

    def _advance(
        self,
        qs: list[np.ndarray],
        refs: list[np.ndarray],
        target: np.ndarray,
        axis: np.ndarray,
        q_ref: np.ndarray,
        tol: float,
        depth: int,
        cone: np.ndarray,
    ) -> bool:
        """Append the configuration(s) reaching ``target``; False if it cannot be reached."""
        q_prev, p_prev = qs[-1], refs[-1]
        step = _norm(target - p_prev)
        dt = max(step / self.settings.nominal_speed, 1e-3)
        q_new, ok = self._reach(q_prev, target, axis, q_ref, dt, cone)
        if ok:
            p_mid = fk(self.robot, 0.5 * (q_prev + q_new), "tcp")[:3, 3]
            if segment_distance(p_mid, p_prev, target) <= 0.5 * tol:
                qs.append(q_new)
                refs.append(target)
                return True
        if depth >= MAX_SUBDIVISION or step < 1e-6:
            return False
        # Split the step: reach the midpoint first, then the target.
        mid = 0.5 * (p_prev + target)
        if not self._advance(qs, refs, mid, axis, q_ref, tol, depth + 1, cone):
            return False
        return self._advance(qs, refs, target, axis, q_ref, tol, depth + 1, cone)


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points along each polyline edge so no gap exceeds ``spacing``; vertices kept."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        raise PlannerError("a path needs at least two points")
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / spacing)), 1)
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)
