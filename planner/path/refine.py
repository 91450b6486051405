"""NLP refinement of the QP's paint paths with casadi + ipopt: smoother joint paths, same strokes.

The differential-IK QP (``planner.ik.track``) solves one waypoint at a time and spends the
redundancy the painting task leaves (spin about the brush, tilt within the cone) greedily.
Here each paint segment's whole joint path is re-solved for low joint-space curvature under
the painting constraints (:func:`planner.path.refine_nlp.build_nlp` states the problem).
Build, then solve: :meth:`SegmentRefiner.build` returns a segment's :class:`RefineProblem`
(inspectable), :meth:`SegmentRefiner.solve` solves it and keeps the result only when an
independent numpy check (:meth:`SegmentRefiner.check`) passes and the curvature went down.
Choosing between the QP plan and the refined one is :mod:`planner.path.choose`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from planner.geometry import segment_distance
from planner.ik.track import DAMPER_BUFFER

# choose_plan & co. moved to planner.path.choose (issue 11); importable here while callers move.
from planner.path.choose import PlanChoice as PlanChoice
from planner.path.choose import PlanScore as PlanScore
from planner.path.choose import choose_plan as choose_plan
from planner.path.choose import jerk_integral as jerk_integral
from planner.path.choose import score_plan as score_plan
from planner.path.refine_nlp import SOLVED, RefineNlp, build_nlp, clearance_rows, tcp_pose_fn
from planner.settings import PlanSettings
from planner.types import JointPlan, PathSegment
from robot.cell import Cell
from robot.collision import CollisionModel
from robot.kinematics import fk_batch
from robot.model import RobotModel

__all__ = [
    "RefineProblem",
    "RefineResult",
    "RefineSettings",
    "SegmentRefiner",
    "curvature_cost",
    "refine_plan",
    "refine_segment",
    "tcp_points",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefineSettings:
    """How hard the refinement may move the QP path, and how ipopt is run.

    Attributes:
        waypoint_fraction: ``rho_w`` as a fraction of the tracking tolerance; the QP puts
            its waypoints within 0.1 of it, the acceptance check allows 0.5.
        midpoint_fraction: ``rho_m`` (chord-midpoint line distance) as a fraction of the
            tracking tolerance (at least the QP path's own midpoint error, so the warm start
            is feasible); the acceptance check allows 0.5.
        tilt_fraction: fraction of the planner's tilt tolerance the NLP may use (the
            retimed spline runs between the waypoints).
        trust_region: ``delta``, largest change of any joint from the QP path [rad].
        velocity_weight: ``w_v``, weight of the joint path-length term (0: curvature only).
        clearance_buffer: ``d_safe`` above the cell's clearance for the linearised rows [m]
            (covers the linearisation error within the trust region).
        pairs_per_waypoint: linearised collision rows kept per waypoint (the closest pairs
            within the influence distance).
        bucket: smallest solver size; sizes double from it (solvers are reused between
            segments and plans).
        max_size: largest solver size [waypoints]; longer paths are solved in overlapping
            windows of this size.
        overlap: waypoints at the end of a window that the next window solves again.
        max_iter: ipopt iteration limit.
        tol: ipopt convergence tolerance (the objective is scaled to 1 at the warm start).
        min_points: paths shorter than this are left alone (nothing to smooth).
    """

    waypoint_fraction: float = 0.25
    midpoint_fraction: float = 0.4
    tilt_fraction: float = 0.8
    trust_region: float = 0.05
    velocity_weight: float = 0.0
    clearance_buffer: float = DAMPER_BUFFER
    pairs_per_waypoint: int = 3
    bucket: int = 16
    max_size: int = 128
    overlap: int = 24
    max_iter: int = 200
    tol: float = 1e-6
    min_points: int = 4


@dataclass(frozen=True)
class RefineResult:
    """The outcome of refining one paint segment.

    Attributes:
        q: (n, 6) joint path to use [rad]: the refined one when accepted, else the QP's.
        accepted: True when the refined path passed every check and lowered the cost.
        reason: "ok", or why the QP path was kept ("ipopt: <status>", "tracking",
            "midpoint", "tilt", "joint limit", "clearance", "no improvement", "too short").
        cost_before, cost_after: curvature cost ``sum ||q_{k+1} - 2 q_k + q_{k-1}||^2``
            [rad^2] of the QP path and of the NLP's solution (equal when not solved).
        max_tcp_error: largest waypoint distance ``|p(q_k) - r_k|`` of the returned path [m].
        max_midpoint_error: largest chord-midpoint distance to its reference segment [m].
        solve_time: ipopt wall time [s] (problem set-up excluded).
        build_time: time spent building the casadi solver for this call [s] (0 when reused).
        status: ipopt's return status ("" when not solved).
        iterations: ipopt iterations.
    """

    q: np.ndarray
    accepted: bool
    reason: str
    cost_before: float
    cost_after: float
    max_tcp_error: float
    max_midpoint_error: float
    solve_time: float
    build_time: float = 0.0
    status: str = ""
    iterations: int = 0


def curvature_cost(q: np.ndarray) -> float:
    """Joint-space curvature ``sum_k ||q_{k+1} - 2 q_k + q_{k-1}||^2`` of a path (n, 6) [rad^2]."""
    q = np.asarray(q, dtype=float)
    if len(q) < 3:
        return 0.0
    return float(np.sum((q[2:] - 2.0 * q[1:-1] + q[:-2]) ** 2))


def tcp_points(q: np.ndarray, flange_T_tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP positions (n, 3) [m] and brush axes (n, 3) by the numpy DH product (no casadi)."""
    T = fk_batch(np.atleast_2d(q))[5] @ flange_T_tcp
    return T[:, :3, 3], T[:, :3, 2]


def nlp_for(n: int, options: RefineSettings, flange_T_tcp: np.ndarray) -> tuple[RefineNlp, float]:
    """The solver for paths of ``n`` waypoints and the time building it took [s] (0 when it
    came from the cache).

    Sizes are ``bucket * 2^j`` up to ``max_size`` (a path of n waypoints pads to less than
    2n); longer paths are solved in windows of ``max_size``.
    """
    r = options
    size = r.bucket
    while size < n and size < r.max_size:
        size *= 2
    size = min(size, r.max_size)
    misses = build_nlp.cache_info().misses
    t0 = time.perf_counter()
    nlp = build_nlp(size, r.pairs_per_waypoint, r.max_iter, r.tol, flange_T_tcp.tobytes())
    if build_nlp.cache_info().misses == misses:
        return nlp, 0.0
    dt = time.perf_counter() - t0
    log.debug("built refinement NLP for %d waypoints in %.2f s", size, dt)
    return nlp, dt


@dataclass(frozen=True)
class RefineProblem:
    """One paint segment's refinement, built and ready to solve.

    Attributes:
        q0: (n, 6) the QP path [rad]: warm start, trust-region centre, kept on rejection.
        ref: (n, 3) TCP references [m] (the segment's ``tcp``).
        cost0: curvature cost of ``q0`` [rad^2].
        nlp: the solver (None when the path is too short to smooth).
        G, h: clearance rows at ``q0`` (:func:`clearance_rows`), (n, pairs, 6) and (n, pairs).
        build_time: time spent building ``nlp`` for this problem [s] (0 when cached).
    """

    q0: np.ndarray
    ref: np.ndarray
    cost0: float
    nlp: RefineNlp | None
    G: np.ndarray
    h: np.ndarray
    build_time: float = 0.0


@dataclass(frozen=True)
class _Solved:
    """The refined path of a problem's windows and how ipopt did."""

    q: np.ndarray
    status: str
    iterations: int
    solve_time: float


class SegmentRefiner:
    """Builds and solves the refinement NLP of paint segments (solvers shared per process).

    Args:
        robot: the arm (its brush gives ``flange_T_tcp``; Jacobians for the clearance rows).
        cell: the cell (clearance).
        settings: the planner's tolerances (tracking, tilt, joint margin, influence).
        collision: the collision model of ``robot`` in ``cell``.
        refine: refinement settings.
    """

    def __init__(
        self,
        robot: RobotModel,
        cell: Cell,
        settings: PlanSettings,
        collision: CollisionModel,
        refine: RefineSettings | None = None,
    ) -> None:
        self.robot = robot
        self.cell = cell
        self.settings = settings
        self.collision = collision
        self.options = refine or RefineSettings()
        self.flange_T_tcp = np.asarray(robot.brush.flange_T_tcp, dtype=float)
        self._pose = tcp_pose_fn(self.flange_T_tcp)
        base_T_canvas = np.asarray(cell.base_T_canvas, dtype=float)
        self.axis = -base_T_canvas[:3, 2]
        #: Directions across the painting axis (canvas x and y) for the tilt components.
        self.tilt_axes = (base_T_canvas[:3, 0].copy(), base_T_canvas[:3, 1].copy())

    def refine(self, seg: PathSegment) -> RefineResult:
        """Refine one paint segment: :meth:`solve` of :meth:`build`; never raises on ipopt
        failure (the QP path is kept and the reason recorded)."""
        return self.solve(self.build(seg))

    # -- build ------------------------------------------------------------------------------
    def build(self, seg: PathSegment) -> RefineProblem:
        """The refinement problem of one paint segment: warm start, references, clearance
        rows and the solver of its size (no solver when the path is too short to smooth)."""
        q0 = np.asarray(seg.q, dtype=float)
        ref = np.asarray(seg.tcp, dtype=float)
        cost0 = curvature_cost(q0)
        r = self.options
        if len(q0) < r.min_points or cost0 <= 1e-16:
            return RefineProblem(q0, ref, cost0, None, np.zeros((0, 0, 6)), np.zeros((0, 0)))
        G, h, _ = self.clearance_rows(q0)
        nlp, build_time = nlp_for(len(q0), r, self.flange_T_tcp)
        return RefineProblem(q0, ref, cost0, nlp, G, h, build_time)

    def clearance_rows(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`clearance_rows` of ``q0`` with this refiner's robot, cell and settings."""
        r = self.options
        d_safe = self.cell.clearance + r.clearance_buffer
        return clearance_rows(
            self.robot, self.collision, q0, r.pairs_per_waypoint, d_safe,
            self.settings.influence_distance,
        )  # fmt: skip

    # -- solve ------------------------------------------------------------------------------
    def solve(self, problem: RefineProblem) -> RefineResult:
        """Solve a built problem; accept the refined path only when :meth:`check` passes and
        the curvature went down, else return the QP path with the reason."""
        q0, ref, cost0 = problem.q0, problem.ref, problem.cost0
        if problem.nlp is None:
            return self._result(q0, ref, False, "too short", cost0, cost0, 0.0, 0.0, "", 0)
        sol = self._solve_windows(problem, problem.nlp)
        cost1 = curvature_cost(sol.q)
        if sol.status not in SOLVED:
            log.debug("refinement: ipopt %s after %d iterations", sol.status, sol.iterations)
            reason: str | None = f"ipopt: {sol.status}"
        else:
            reason = self.check(sol.q, ref)
            if reason is None and cost1 >= cost0:
                reason = "no improvement"
        accepted = reason is None
        return self._result(
            sol.q if accepted else q0, ref, accepted, reason or "ok", cost0, cost1,
            sol.solve_time, problem.build_time, sol.status, sol.iterations,
        )  # fmt: skip

    def _solve_windows(self, problem: RefineProblem, nlp: RefineNlp) -> _Solved:
        """Solve the path in windows of the solver's size.

        Each window pins the two refined waypoints it starts on (curvature continuity with
        the part already refined) and its last waypoint; the last ``overlap`` waypoints of a
        window are solved again by the next one. Stops at the first window ipopt fails on.
        """
        q0, ref, G, h = problem.q0, problem.ref, problem.G, problem.h
        n, size = len(q0), nlp.size
        q = q0.copy()
        overlap = min(self.options.overlap, size - 4)
        a, solve_time, iters, statuses = 0, 0.0, 0, []
        while True:
            b = min(a + size, n)
            t0 = time.perf_counter()
            q_win, status, it = self._solve_window(
                nlp, q[a:b], q0[a:b], ref[a:b], G[a:b], h[a:b], pin_start=1 if a == 0 else 2
            )
            solve_time += time.perf_counter() - t0
            iters += it
            statuses.append(status)
            if status not in SOLVED:
                break
            if b == n:
                q[a:b] = q_win
                break
            keep_to = b - overlap
            q[a:keep_to] = q_win[: keep_to - a]
            a = keep_to - 2
        status = next((st for st in statuses if st not in SOLVED), statuses[-1])
        q[0], q[-1] = q0[0], q0[-1]
        return _Solved(q, status, iters, solve_time)

    def _solve_window(
        self,
        nlp: RefineNlp,
        q_start: np.ndarray,
        q_qp: np.ndarray,
        ref: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        pin_start: int,
    ) -> tuple[np.ndarray, str, int]:
        """Solve one window of ``n <= size`` waypoints from ``q_start``; the first
        ``pin_start`` and the last waypoint stay put. Trust region and clearance rows refer
        to the QP path ``q_qp``. Returns the window's path, ipopt's status and iterations."""
        n, size = len(q_start), nlp.size
        args = self.window_arguments(size, q_start, q_qp, ref, G, h, pin_start)
        sol = nlp.solver(**args)
        stats = nlp.solver.stats()
        q = np.array(sol["x"]).reshape(size, 6)[:n].copy()
        return q, str(stats.get("return_status", "")), int(stats.get("iter_count", 0))

    def window_arguments(
        self,
        size: int,
        q_start: np.ndarray,
        q_qp: np.ndarray,
        ref: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        pin_start: int,
    ) -> dict[str, np.ndarray]:
        """The solver's arguments (``x0``, ``p``, ``lbx``, ``ubx``, ``lbg``, ``ubg``) for one
        window of ``n <= size`` waypoints, padded to ``size`` (see :func:`build_nlp`)."""
        s, r = self.settings, self.options
        n = len(q_start)
        pad = size - n
        Q0 = np.vstack([q_start, np.repeat(q_start[-1:], pad, axis=0)])
        Qqp = np.vstack([q_qp, np.repeat(q_qp[-1:], pad, axis=0)])
        Rf = np.vstack([ref, np.repeat(ref[-1:], pad, axis=0)])
        N1, N2 = self._across(Rf)
        # Padding waypoints repeat the last one; their cost terms are switched off.
        w_c = (np.arange(size - 2) < n - 2).astype(float)
        w_v = r.velocity_weight * (np.arange(size - 1) < n - 1).astype(float)
        # Scale the objective to 1 at the warm start: ipopt's tolerances are absolute.
        cost_w = curvature_cost(q_start) + r.velocity_weight * float(
            np.sum(np.diff(q_start, axis=0) ** 2)
        )
        scale = 1.0 / max(cost_w, 1e-16)
        if pad:
            G = np.concatenate([G, np.repeat(G[-1:], pad, axis=0)])
            h = np.concatenate([h, np.repeat(h[-1:], pad, axis=0)])
        u1, u2 = self.tilt_axes
        params = np.concatenate([
            Rf.ravel(), N1.ravel(), N2.ravel(), w_c, w_v, [scale], G.reshape(size, -1).ravel(),
            [1.0 / s.tracking_tolerance], u1, u2,
        ])  # fmt: skip
        lbg, ubg = self._bounds(Q0, Rf, N1, N2, h)
        lo = np.maximum(self.robot.q_min + s.joint_margin, Qqp - r.trust_region)
        hi = np.minimum(self.robot.q_max - s.joint_margin, Qqp + r.trust_region)
        # Keep the warm start inside its box even if the QP sat on the margin itself.
        lo, hi = np.minimum(lo, Q0), np.maximum(hi, Q0)
        lo[:pin_start], hi[:pin_start] = Q0[:pin_start], Q0[:pin_start]
        lo[n - 1 :], hi[n - 1 :] = Q0[n - 1 :], Q0[n - 1 :]
        return {"x0": Q0.ravel(), "p": params, "lbx": lo.ravel(), "ubx": hi.ravel(),
                "lbg": lbg, "ubg": ubg}  # fmt: skip

    def _result(
        self,
        q: np.ndarray,
        ref: np.ndarray,
        accepted: bool,
        reason: str,
        cost0: float,
        cost1: float,
        solve_time: float,
        build_time: float,
        status: str,
        iters: int,
    ) -> RefineResult:
        """A :class:`RefineResult` for the path ``q`` that is returned (errors measured on it)."""
        p, _ = tcp_points(q, self.flange_T_tcp)
        return RefineResult(
            q=q,
            accepted=accepted,
            reason=reason,
            cost_before=cost0,
            cost_after=cost1,
            max_tcp_error=float(np.max(np.linalg.norm(p - ref, axis=1))),
            max_midpoint_error=float(self._midpoint_errors(q, ref).max(initial=0.0)),
            solve_time=solve_time,
            build_time=build_time,
            status=status,
            iterations=iters,
        )

    def _across(self, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit directions across each chord ``r_k -> r_{k+1}``: ``n_1`` in the canvas plane
        (normal x chord) and ``n_2`` the canvas normal, (size-1, 3) each."""
        normal = -self.axis
        chord = np.diff(ref, axis=0)
        n1 = np.cross(normal, chord)
        ln = np.linalg.norm(n1, axis=1, keepdims=True)
        # A zero chord (padding, or a pure press move) gets any in-plane direction.
        fallback = np.asarray(self.cell.base_T_canvas, dtype=float)[:3, 0]
        n1 = np.where(ln > 1e-12, n1 / np.maximum(ln, 1e-12), fallback)
        return n1, np.broadcast_to(normal, n1.shape).copy()

    def _bounds(
        self, Q0: np.ndarray, R: np.ndarray, N1: np.ndarray, N2: np.ndarray, h: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``lbg``, ``ubg`` of :func:`build_nlp`'s constraints, widened where needed so the warm
        start ``Q0`` is feasible (the QP's own errors are within the acceptance limits)."""
        r, s = self.options, self.settings
        tol = s.tracking_tolerance
        p, z = tcp_points(Q0, self.flange_T_tcp)
        pm, zm = tcp_points(0.5 * (Q0[1:] + Q0[:-1]), self.flange_T_tcp)
        e_w = (p - R) / tol  # (size, 3)
        em = (pm - 0.5 * (R[1:] + R[:-1])) / tol
        e_m = np.column_stack([np.sum(em * N1, axis=1), np.sum(em * N2, axis=1)])
        # Boxes inside the acceptance balls: 3-D corner sqrt(3) rho_w, 2-D corner sqrt(2) rho_m.
        b_w = np.maximum(r.waypoint_fraction / math.sqrt(3.0), 1.001 * np.abs(e_w))
        b_m = np.maximum(r.midpoint_fraction / math.sqrt(2.0), 1.001 * np.abs(e_m))
        u1, u2 = self.tilt_axes
        zz = np.empty((2 * len(Q0) - 1, 3))
        zz[0::2], zz[1::2] = z, zm
        t_now = np.abs(np.column_stack([zz @ u1, zz @ u2]))
        b_t = np.maximum(math.sin(r.tilt_fraction * s.tilt_tolerance) / math.sqrt(2.0), t_now)
        lbg = np.concatenate([-b_w.ravel(), -b_m.ravel(), -b_t.ravel(), h.ravel()])
        ubg = np.concatenate([b_w.ravel(), b_m.ravel(), b_t.ravel(), np.full(h.size, np.inf)])
        return lbg, ubg

    def _midpoint_errors(self, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Distance of ``p((q_k + q_{k+1})/2)`` to the segment ``r_k r_{k+1}`` [m], (n-1,)."""
        pm, _ = tcp_points(0.5 * (q[1:] + q[:-1]), self.flange_T_tcp)
        return segment_distance(pm, ref[:-1], ref[1:])

    def check(self, q: np.ndarray, ref: np.ndarray) -> str | None:
        """Independent check of a joint path against the planner's tolerances.

        Numpy DH product and exact fcl distances (no casadi, no linearisation): waypoint
        error ``|p(q_k) - r_k|`` and chord-midpoint error (to the segment ``r_k r_{k+1}``)
        at most half the tracking tolerance, tilt at waypoints and midpoints within the
        tilt tolerance, joints within the margin, every pair at least the cell's clearance
        at every waypoint. Returns None when all hold, else the first failing check's name.
        """
        s = self.settings
        half = 0.5 * s.tracking_tolerance
        p, z = tcp_points(q, self.flange_T_tcp)
        if float(np.max(np.linalg.norm(p - ref, axis=1))) > half:
            return "tracking"
        if float(np.max(self._midpoint_errors(q, ref))) > half:
            return "midpoint"
        _, zm = tcp_points(0.5 * (q[1:] + q[:-1]), self.flange_T_tcp)
        if float(np.min(np.concatenate([z, zm]) @ self.axis)) < math.cos(s.tilt_tolerance):
            return "tilt"
        lo = self.robot.q_min + s.joint_margin - 1e-9
        hi = self.robot.q_max - s.joint_margin + 1e-9
        if np.any(q < lo) or np.any(q > hi):
            return "joint limit"
        for qk in q:
            if float(np.min(self.collision.query(qk).distance)) < self.cell.clearance:
                return "clearance"
        return None


def refine_segment(
    seg: PathSegment,
    robot: RobotModel,
    cell: Cell,
    settings: PlanSettings,
    collision: CollisionModel,
    refine: RefineSettings | None = None,
) -> RefineResult:
    """Refine one paint segment's joint path (builds a one-off :class:`SegmentRefiner`).

    For many segments use :func:`refine_plan` or one :class:`SegmentRefiner`, which keeps its
    solvers between calls.
    """
    return SegmentRefiner(robot, cell, settings, collision, refine).refine(seg)


def refine_plan(
    plan: JointPlan,
    robot: RobotModel | None = None,
    collision: CollisionModel | None = None,
    settings: PlanSettings | None = None,
    refine: RefineSettings | None = None,
    results: list[RefineResult] | None = None,
) -> JointPlan:
    """``plan`` with each paint segment's ``q`` replaced by its refinement where accepted.

    ``tcp`` and ``press`` stay (the references are unchanged; endpoints are pinned, so the
    neighbouring approach and retreat still meet). ``timings`` gains ``refine`` (wall time
    [s]), ``refine_build`` (solver building [s]), ``refine_accepted`` and ``refine_segments``.
    Each segment's :class:`RefineResult` is appended to ``results`` when given.
    """
    t0 = time.perf_counter()
    robot = robot or RobotModel.for_cell(plan.cell)
    collision = collision or CollisionModel(robot, plan.cell)
    settings = settings or plan.settings
    refiner = SegmentRefiner(robot, plan.cell, settings, collision, refine)
    segments: list[PathSegment] = []
    accepted = total = 0
    build = 0.0
    for seg in plan.segments:
        if seg.kind != "paint":
            segments.append(seg)
            continue
        res = refiner.refine(seg)
        total += 1
        build += res.build_time
        if results is not None:
            results.append(res)
        if res.accepted:
            accepted += 1
            segments.append(replace(seg, q=res.q))
        else:
            log.debug("stroke %s: refinement rejected (%s)", seg.stroke, res.reason)
            segments.append(seg)
    timings = dict(plan.timings)
    timings.update(refine=time.perf_counter() - t0, refine_build=build,
                   refine_accepted=float(accepted), refine_segments=float(total))  # fmt: skip
    log.info("refinement: %d of %d paint segments accepted", accepted, total)
    return replace(plan, segments=tuple(segments), timings=timings)
