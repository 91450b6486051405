"""Joint-space moves between segments: straight in joint space when free, else lifted.

A move is checked at fine resolution (no joint moves more than ``resolution`` between
checks): every collision pair keeps ``clearance`` and, over the canvas, the brush tip
stays ``min_height`` above the surface. When the straight move is blocked, it detours
through lifted copies of its end poses (same tool orientation, moved off the canvas, up,
or both), trying higher lifts until one is free.
"""

from __future__ import annotations

import math

import numpy as np

from planner.errors import PlannerError
from planner.types import PathSegment
from robot.cell import Cell
from robot.collision import CollisionModel
from robot.ik import ToolIK
from robot.kinematics import fk_all
from robot.model import RobotModel
from robot.surface import MAX_SLOPE, CanvasSurface, heights_above

#: Largest joint step between two collision checks of a move [rad].
RESOLUTION = 0.01
#: Lifts tried for a detour, as multiples of the travel height.
LIFTS = (1.0, 2.0, 3.0, 5.0)


class BlockedMove(PlannerError):
    """No free joint-space move (direct or lifted) was found between two configurations."""


class TransitionPlanner:
    """Plans collision-free joint-space moves in one cell."""

    def __init__(
        self,
        robot: RobotModel,
        collision: CollisionModel,
        cell: Cell,
        min_height: float,
        travel_height: float,
    ) -> None:
        self.robot = robot
        self.collision = collision
        self.cell = cell
        self.min_height = min_height
        self.travel_height = travel_height
        self.canvas_T_base = np.linalg.inv(cell.base_T_canvas)
        self.ik = ToolIK(robot.brush.flange_T_tcp)
        self.checks = 0
        #: Free rest configurations a blocked move may stop at on its way.
        self.via: list[np.ndarray] = []
        # Detour directions: off the canvas, straight up, and between the two (for an easel
        # canvas, moving off it and moving up toward the pots differ).
        normal = cell.base_T_canvas[:3, 2]
        up = np.array([0.0, 0.0, 1.0])
        mid = normal + up
        dirs = [normal, up] + ([mid / np.linalg.norm(mid)] if np.linalg.norm(mid) > 1e-6 else [])
        self.directions = [
            d for i, d in enumerate(dirs) if all(abs(d @ e) < 0.999 for e in dirs[:i])
        ]

    def interpolate(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """Joint-space samples from ``qa`` to ``qb`` at :data:`RESOLUTION` (both ends included)."""
        n = max(int(np.ceil(float(np.abs(qb - qa).max()) / RESOLUTION)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        return qa + t * (qb - qa)

    def free(self, q: np.ndarray) -> bool:
        """True if ``q`` keeps every clearance and the tip is clear of the canvas."""
        self.checks += 1
        if float(self.collision.query(q).distance.min()) < self.cell.clearance:
            return False
        return self.tip_margin(q) >= 0.0

    def tip_margin(self, q: np.ndarray) -> float:
        """How far [m] the tip at ``q`` is from breaking the canvas rule (below
        ``min_height`` while over the canvas, widened by 2 cm): the larger of its height
        above ``min_height`` and its distance outside the widened rectangle; negative when
        broken. A tip displacement ``delta`` changes each part by at most ``delta``."""
        tip = fk_all(self.robot, q, [self.robot.tcp_id])[0][:3, 3]
        c = self.canvas_T_base[:3, :3] @ tip + self.canvas_T_base[:3, 3]
        w, h = self.cell.canvas.width, self.cell.canvas.height
        outside = max(-0.02 - c[0], c[0] - (w + 0.02), -0.02 - c[1], c[1] - (h + 0.02))
        above = c[2] - self.min_height
        surface = self.cell.surface
        if not surface.flat:
            # Above the measured surface, scaled to change by at most the tip's displacement
            # (|grad h| <= MAX_SLOPE), as the lever-arm bound of path_free needs.
            above = (above - float(surface.height(c[:2])[0])) / math.hypot(1.0, MAX_SLOPE)
        # On the rectangle's edge counts as over it (as the rule's closed interval does).
        return float(max(above, outside if outside > 0.0 else -np.inf))

    def path_free(self, path: np.ndarray) -> bool:
        """True if every inside sample of ``path`` is :meth:`free` (the ends are checked
        by the caller's segments). Exact queries only where the lever-arm bound cannot
        prove a sample free from the last one queried
        (:meth:`robot.collision.CollisionModel.first_closer`): the same answer as
        checking every sample."""
        inner = path[1:-1]
        if len(inner) == 0:
            return True
        before = self.collision.sweep_queries
        free = self.collision.first_closer(inner, self.cell.clearance, self.tip_margin) == len(
            inner
        )
        self.checks += self.collision.sweep_queries - before
        return free

    def lifted(
        self, q: np.ndarray, height: float, direction: np.ndarray | None = None
    ) -> np.ndarray | None:
        """``q`` with its TCP moved by ``height`` along ``direction`` (default: the canvas
        normal), same orientation; None if no nearby IK solution exists."""
        T = fk_all(self.robot, q, [self.robot.tcp_id])[0].copy()
        T[:3, 3] += height * (self.cell.base_T_canvas[:3, 2] if direction is None else direction)
        sols = self.ik.solve(T, q)
        if len(sols) == 0 or float(np.abs(sols[0] - q).max()) > 1.0:
            return None
        return sols[0]

    def plan(self, qa: np.ndarray, qb: np.ndarray) -> list[np.ndarray]:
        """Legs of a free move from ``qa`` to ``qb``: each an (n, 6) sampled joint path.

        Tried in turn: the straight joint-space move, detours through lifted end poses, and
        (when :attr:`via` holds free rest configurations) a stop at one of those.
        """
        legs = self._direct_or_lifted(qa, qb)
        if legs is not None:
            return legs
        for rest in self.via:
            first = self._direct_or_lifted(qa, rest)
            second = self._direct_or_lifted(rest, qb) if first is not None else None
            if first is not None and second is not None:
                return first + second
        raise BlockedMove("no free move found (direct, lifted or through the rest pose)")

    def _direct_or_lifted(self, qa: np.ndarray, qb: np.ndarray) -> list[np.ndarray] | None:
        direct = self.interpolate(qa, qb)
        if self.path_free(direct):
            return [direct]
        for lift in LIFTS:
            h = lift * self.travel_height
            for direction in self.directions:
                ua, ub = self.lifted(qa, h, direction), self.lifted(qb, h, direction)
                if ua is None or ub is None or not self.free(ua) or not self.free(ub):
                    continue
                legs = [
                    self.interpolate(qa, ua),
                    self.interpolate(ua, ub),
                    self.interpolate(ub, qb),
                ]
                if all(self.path_free(leg) for leg in legs):
                    return legs
        return None


#: Tip heights above the canvas (or a pot's dip bottom plus its depth) [m] below which the
#: brush moves slowly (the retimer's contact zone). A dip's way up and down is straight
#: inside it; above it an air move is blended.
CONTACT_ZONE = 0.003
#: Lowest tip height above the canvas [m] at which a hop between strokes leaves a
#: lift-off or joins a touch-down: the blend starts on the lift-off's first waypoint at
#: least this high (and ends on the touch-down's last), inside the contact zone, so that
#: climbing out of the zone and sinking into it overlap the move along the canvas
#: instead of adding to it; below this the brush moves straight along the canvas normal.
HOP_LOW = 0.0005
#: Longest step [m] of a lift-off or touch-down below :data:`HOP_LOW` (see _with_level).
NEAR_STEP = 0.00025
#: Scales of the end tangents tried for a blended air move: higher lifts in turn. The
#: lowest first: sinking through the contact zone is slow at the retimer's contact speed,
#: so a hop between nearby strokes should stay low.
BLEND_SCALES = (0.4, 1.0, 1.6, 2.5, 4.0)
#: Shortest end tangent [rad] of a blended air move (see smooth_move).
MIN_TANGENT = 0.002
#: Fewest intervals a blended air move is sampled with: the retimer splines through the
#: samples, and a hop of a few millimetres bends most near its ends (too few intervals
#: there give a spline TOPP-RA cannot time).
MIN_HOP_SAMPLES = 8
#: Kinds an air move may leave from / arrive in (they rise from / sink into paint).
_LEAVE = ("retreat", "dip")
_ARRIVE = ("approach", "dip")


def smooth_move(
    tp: TransitionPlanner,
    points: list[np.ndarray],
    d0: np.ndarray,
    d1: np.ndarray,
    floor: float,
) -> np.ndarray | None:
    """A C2 joint path through ``points`` leaving along ``d0`` and arriving along ``d1``
    (unit joint-space tangents), sampled at :data:`RESOLUTION`: a cubic spline over chord
    length with clamped end tangents ``c d``, for the first ``c`` of :data:`BLEND_SCALES`
    whose samples are all free with the tip at least ``floor`` above the canvas (a larger
    ``c`` lifts higher). None when no scale is free.
    """
    from scipy.interpolate import CubicSpline

    P = np.asarray(points)
    chord = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))))
    if chord[-1] < 1e-9 or np.any(np.diff(chord) < 1e-9):
        return None
    keep = tp.min_height
    tp.min_height = floor
    # End tangents at least MIN_TANGENT long: a shorter one bends the path so sharply at
    # its ends that the retimer's refinement cannot hold the joint limits between its
    # gridpoints.
    scales = [c for c in BLEND_SCALES if c * chord[-1] >= MIN_TANGENT] or [BLEND_SCALES[-1]]
    try:
        for c in scales:
            spline = CubicSpline(chord, P, bc_type=((1, c * d0), (1, c * d1)))
            fine = spline(np.linspace(0.0, chord[-1], 8 * len(P) + 32))
            step = float(np.abs(np.diff(fine, axis=0)).max())
            n = max(int(np.ceil(step * (len(fine) - 1) / RESOLUTION)), MIN_HOP_SAMPLES)
            path = spline(np.linspace(0.0, chord[-1], n + 1))
            path[0], path[-1] = P[0], P[-1]
            if tp.path_free(path):
                return path
    finally:
        tp.min_height = keep
    return None


def _height(seg_tcp: np.ndarray, kind: str, base_T_canvas: np.ndarray, low: np.ndarray,
            dip_depth: float, surface: CanvasSurface) -> np.ndarray:  # fmt: skip
    """Tip height above the paper: above the canvas surface, or for a dip above the pot's
    paint surface."""
    if kind == "dip":
        return (seg_tcp - low) @ np.array([0.0, 0.0, 1.0]) - dip_depth
    return heights_above(base_T_canvas, surface, seg_tcp)


def blend_air_moves(
    segments: list[PathSegment],
    tp: TransitionPlanner,
    base_T_canvas: np.ndarray,
    dip_depth: float,
    zone: float = CONTACT_ZONE,
    low: float = HOP_LOW,
) -> list[PathSegment]:
    """Air moves without corners: each run lift-off (retreat or a dip's way up), travel
    legs, touch-down (approach or a dip's way down) becomes the lift-off's part below its
    first waypoint at least ``low`` above the canvas (a dip: at least ``zone`` above the
    pot's paint), one blended travel (:func:`smooth_move` through the travel legs' via
    points, leaving and arriving along the vertical moves, its tip kept at least half
    the lower end's height above the canvas) and the touch-down's part below its last
    such waypoint. Runs whose blend is not free keep their original geometry."""
    out: list[PathSegment] = []
    i = 0
    n = len(segments)
    while i < n:
        seg = segments[i]
        j = i + 1
        while j < n and segments[j].kind == "travel":
            j += 1
        if not (seg.kind in _LEAVE and j > i + 1 and j < n and segments[j].kind in _ARRIVE):
            out.append(seg)
            i += 1
            continue
        down = segments[j]
        if seg.kind == "dip" and not (seg.tcp[-1, 2] > seg.tcp[0, 2]):
            out.append(seg)  # a dip's way down is not a lift-off
            i += 1
            continue
        blended = _blend_one(
            seg, segments[i + 1 : j], down, tp, base_T_canvas, dip_depth, zone, low
        )
        if blended is None:
            out.extend(segments[i:j])
            i = j
            continue
        out.extend(blended[:2])
        segments = [*segments[:j], blended[2], *segments[j + 1 :]]
        i = j
    return out


def _with_level(
    seg: PathSegment, tp: TransitionPlanner, base_T_canvas: np.ndarray, level: float
) -> PathSegment:
    """``seg`` (a straight move along the canvas normal) with a waypoint where its tip
    crosses ``level`` above the canvas, so that a hop can leave or join it right there,
    one on the paper, and steps of at most :data:`NEAR_STEP` below the level. The
    retimer's C2 spline carries the hop's bend into the straight intervals next to it, by
    an amount growing with their length squared, which a long step below the paper would
    push beyond the tracking tolerance, so the steps are short below the paper too (a
    touch-down's twice as long there); one long interval below the paper would also bend
    the path enough for the joint accelerations to brake the brush at the paper. New
    waypoints are joint-linear between their neighbours, as the retimer's own subdivision
    (micrometres from the line on these short straight steps); pressed where at or below
    the paper."""
    surface = tp.cell.surface
    h = _height(seg.tcp, seg.kind, base_T_canvas, seg.tcp[0], 0.0, surface)
    q_out, tcp_out = [seg.q[0]], [seg.tcp[0]]
    for i in range(len(seg.q) - 1):
        fs = [
            float((z - h[i]) / (h[i + 1] - h[i]))
            for z in (0.0, level)
            if (h[i] - z) * (h[i + 1] - z) < 0.0
        ]
        cuts = sorted({0.0, *fs, 1.0})
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            mid = h[i] + 0.5 * (a + b) * (h[i + 1] - h[i])
            span = abs(h[i + 1] - h[i]) * (b - a)
            # Below the paper a touch-down's steps are twice as long: the retimer may
            # still halve them (planner.retime.MIN_CHORD) to round a moving landing.
            step = 2.0 * NEAR_STEP if seg.kind == "approach" and mid < 0.0 else NEAR_STEP
            n = max(int(np.ceil(span / step - 1e-9)), 1) if mid < level else 1
            for f in np.linspace(a, b, n + 1)[1:]:
                if f >= 1.0:
                    q_out.append(seg.q[i + 1])
                    tcp_out.append(seg.tcp[i + 1])
                    continue
                q = seg.q[i] + f * (seg.q[i + 1] - seg.q[i])
                q_out.append(q)
                tcp_out.append(fk_all(tp.robot, q, [tp.robot.tcp_id])[0][:3, 3])
    if len(q_out) == len(seg.q):
        return seg
    tcp = np.array(tcp_out)
    press = (heights_above(base_T_canvas, surface, tcp) <= 1e-9) & seg.press.any()
    press[[0, -1]] = seg.press[[0, -1]]
    return PathSegment(seg.kind, seg.stroke, np.array(q_out), tcp, press)


def _blend_one(
    up: PathSegment,
    legs: list[PathSegment],
    down: PathSegment,
    tp: TransitionPlanner,
    base_T_canvas: np.ndarray,
    dip_depth: float,
    zone: float,
    low: float,
) -> tuple[PathSegment, PathSegment, PathSegment] | None:
    if down.kind == "dip" and not (down.tcp[-1, 2] < down.tcp[0, 2]):
        return None
    if up.kind != "dip":
        up = _with_level(up, tp, base_T_canvas, low)
    if down.kind != "dip":
        down = _with_level(down, tp, base_T_canvas, low)
    h_up = _height(up.tcp, up.kind, base_T_canvas, up.tcp[0], dip_depth, tp.cell.surface)
    h_down = _height(down.tcp, down.kind, base_T_canvas, down.tcp[-1], dip_depth, tp.cell.surface)
    # A dip stays straight through the zone above the pot's paint (the retimer's dip rule
    # holds on dip segments only); a stroke's lift-off and touch-down lean from ``low``.
    # (FK puts the inserted level waypoint within micrometres of ``low``.)
    above_up = np.flatnonzero(h_up >= (zone if up.kind == "dip" else low - 1e-5))
    above_down = np.flatnonzero(h_down >= (zone if down.kind == "dip" else low - 1e-5))
    if len(above_up) == 0 or len(above_down) == 0:
        return None
    e, m = int(above_up[0]), int(above_down[-1])
    if e < 1 or m > len(down.q) - 2:
        return None
    vias = [leg.q[-1] for leg in legs[:-1]]
    points = [up.q[e], *vias, down.q[m]]
    d0 = up.q[min(e + 1, len(up.q) - 1)] - up.q[e - 1]
    d1 = down.q[m + 1] - down.q[max(m - 1, 0)]
    if np.linalg.norm(d0) < 1e-12 or np.linalg.norm(d1) < 1e-12:
        return None
    ends = [h for h, kind in ((h_up[e], up.kind), (h_down[m], down.kind)) if kind != "dip"]
    floor = min([zone, *(0.5 * h for h in ends)])
    path = smooth_move(tp, points, d0 / np.linalg.norm(d0), d1 / np.linalg.norm(d1), floor)
    if path is None:
        return None
    tcp = np.array([fk_all(tp.robot, q, [tp.robot.tcp_id])[0][:3, 3] for q in path])
    travel = PathSegment("travel", None, path, tcp, np.zeros(len(path), bool))
    return (
        PathSegment(up.kind, up.stroke, up.q[: e + 1], up.tcp[: e + 1], up.press[: e + 1]),
        travel,
        PathSegment(down.kind, down.stroke, down.q[m:], down.tcp[m:], down.press[m:]),
    )
