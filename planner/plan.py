"""``plan_drawing``: an ordered Drawing and a cell to a labelled, collision-free joint path.

For each stroke: pick the IK branch (``planner.seed``), approach from the hover height down
to the press depth that gives the stroke's width, track the stroke with the differential-IK
QP (``planner.track``), retreat to the hover height. Between strokes: joint-space travel
(``planner.transitions``); a dip in the stroke colour's pot whenever the paint load is
spent, with a rinse at colour changes. Parts that cannot be painted are split off and
reported, never dropped silently.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from planner.errors import PlannerError
from planner.seed import Seeder, tool_pose
from planner.settings import PlanSettings
from planner.track import Tracker, densify
from planner.transitions import BlockedMove, TransitionPlanner
from planner.types import JointPlan, PathSegment, SkippedPart
from robot.cell import Cell, Pot
from robot.collision import CollisionModel
from robot.kinematics import fk_all
from robot.model import RobotModel
from strokes.types import Drawing

log = logging.getLogger(__name__)

#: Spacing of the closed-form IK checks along a stroke when choosing its branch [m].
SEED_CHECK_SPACING = 0.01


@dataclass
class _State:
    q: np.ndarray
    segments: list[PathSegment] = field(default_factory=list)
    skipped: list[SkippedPart] = field(default_factory=list)
    paint_left: float = 0.0
    color: str | None = None
    travel_length: float = 0.0


def _hex_rgb(color: str) -> np.ndarray:
    return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], dtype=float)


def pot_for(cell: Cell, color: str) -> Pot | None:
    """The paint pot nearest in RGB to ``color`` (None when the cell has none)."""
    pots = [p for p in cell.pots if p.color != "rinse"]
    if not pots:
        return None
    rgb = _hex_rgb(color)
    return min(pots, key=lambda p: float(np.linalg.norm(_hex_rgb(p.color) - rgb)))


class Planner:
    """Plans one drawing in one cell; holds the robot, collision model and helpers."""

    def __init__(self, cell: Cell, settings: PlanSettings | None = None) -> None:
        self.cell = cell
        self.settings = settings or PlanSettings()
        self.robot = RobotModel(brush=cell.brush, payload_mass=cell.payload_mass)
        self.collision = CollisionModel(self.robot, cell)
        s = self.settings
        self.tracker = Tracker(self.robot, self.collision, s)
        self.seeder = Seeder(self.robot, self.collision, s.joint_margin)
        self.transitions = TransitionPlanner(
            self.robot,
            self.collision,
            cell,
            min_height=0.5 * s.hover_height,
            travel_height=s.travel_height,
        )
        self.base_T_canvas = cell.base_T_canvas
        self.axis = -self.base_T_canvas[:3, 2]  # tool z along canvas -z
        self.timings: dict[str, float] = {"seed": 0.0, "track": 0.0, "transition": 0.0}

    # -- geometry -------------------------------------------------------------------------
    def to_base(self, xy: np.ndarray, z: float | np.ndarray) -> np.ndarray:
        """Canvas points (n, 2) at canvas height ``z`` to base-frame points (n, 3) [m]."""
        xy = np.atleast_2d(xy)
        local = np.column_stack([xy, np.broadcast_to(z, len(xy))])
        return local @ self.base_T_canvas[:3, :3].T + self.base_T_canvas[:3, 3]

    def _pose(self, p: np.ndarray) -> np.ndarray:
        return tool_pose(p, self.axis, self.base_T_canvas[:3, 0])

    def home(self) -> np.ndarray:
        """Rest configuration: brush upright above the canvas centre at travel height."""
        c = self.cell.canvas
        p = self.to_base(np.array([[c.width / 2, c.height / 2]]), 4 * self.settings.travel_height)[
            0
        ]
        choice = self.seeder.choose([self._pose(p)], np.zeros(6))
        if choice is None:
            raise PlannerError("no collision-free rest configuration above the canvas")
        return choice[0]

    # -- pieces ---------------------------------------------------------------------------
    def _travel(self, st: _State, q_to: np.ndarray) -> None:
        t0 = time.perf_counter()
        try:
            legs = self.transitions.plan(st.q, q_to)
        finally:
            self.timings["transition"] += time.perf_counter() - t0
        for leg in legs:
            if float(np.abs(leg[-1] - leg[0]).max()) < 1e-9:
                continue
            tcp = np.array(
                [T[:3, 3] for T in (fk_all(self.robot, q, [self.robot.tcp_id])[0] for q in leg)]
            )
            st.travel_length += float(np.sum(np.linalg.norm(np.diff(tcp, axis=0), axis=1)))
            st.segments.append(PathSegment("travel", None, leg, tcp, np.zeros(len(leg), bool)))
        st.q = q_to

    def _vertical(
        self,
        st: _State,
        kind: str,
        stroke: int | None,
        base_xy: np.ndarray,
        z0: float,
        z1: float,
        surface: np.ndarray,
        normal: np.ndarray,
    ) -> bool:
        """Track a straight move along ``normal`` from height ``z0`` to ``z1`` above
        ``surface`` point; ``press`` marks heights <= 0."""
        n = max(int(np.ceil(abs(z1 - z0) / self.settings.waypoint_spacing)), 1)
        heights = np.linspace(z0, z1, n + 1)
        targets = surface + heights[:, None] * normal
        t0 = time.perf_counter()
        res = self.tracker.track(st.q, targets, self.axis)
        self.timings["track"] += time.perf_counter() - t0
        if res.failure is not None:
            return False
        h = (res.tcp - surface) @ normal
        st.segments.append(PathSegment(kind, stroke, res.q, res.tcp, h <= 1e-9))
        st.q = res.q[-1]
        return True

    def _dip(self, st: _State, pot: Pot, kind_note: str) -> None:
        """Travel above ``pot``, dip to ``dip_depth`` below its rim and come back up."""
        s = self.settings
        rim = pot.rim_center
        up = np.array([0.0, 0.0, 1.0])
        above = rim + s.travel_height * up
        pose = tool_pose(above, -up, self.base_T_canvas[:3, 0])
        choice = self.seeder.choose(
            [pose, tool_pose(rim - s.dip_depth * up, -up, self.base_T_canvas[:3, 0])], st.q
        )
        if choice is None:
            log.warning("pot %s cannot be reached upright: dip skipped", pot.color)
            return
        self._travel(st, choice[0])
        axis = self.axis
        self.axis = -up
        try:
            ok = self._vertical(st, "dip", None, rim, s.travel_height, -s.dip_depth, rim, up)
            ok = ok and self._vertical(st, "dip", None, rim, -s.dip_depth, s.travel_height, rim, up)
        finally:
            self.axis = axis
        if not ok:
            log.warning("dip into pot %s (%s) failed", pot.color, kind_note)
        # The dip's own samples are not painting: clear their press flags.
        for i in range(len(st.segments) - 2, len(st.segments)):
            seg = st.segments[i]
            if seg.kind == "dip":
                st.segments[i] = PathSegment(
                    "dip", None, seg.q, seg.tcp, np.zeros(len(seg.q), bool)
                )

    def _refill(self, st: _State, color: str, length: float) -> None:
        """Dip when the load is spent or the colour changes (rinsing first)."""
        changed = st.color is not None and st.color != color
        if not changed and st.color is not None and st.paint_left >= length:
            return
        if not self.cell.pots:
            st.color, st.paint_left = color, float("inf")
            return
        if changed:
            rinse = next((p for p in self.cell.pots if p.color == "rinse"), None)
            if rinse is not None:
                self._dip(st, rinse, "rinse")
        pot = pot_for(self.cell, color)
        if pot is not None:
            self._dip(st, pot, "paint")
        st.color, st.paint_left = color, self.settings.paint_load

    def _paint_part(
        self, st: _State, index: int, targets: np.ndarray, arc: np.ndarray, depth: float, start: int
    ) -> int:
        """Paint ``targets[start:]``; returns the index reached (``len - 1`` when whole)."""
        s = self.settings
        hover_targets = targets + (s.hover_height + depth) * self.base_T_canvas[:3, 2]
        # Branch choice along the part (closed-form IK at about every 1 cm).
        step = max(int(SEED_CHECK_SPACING / s.waypoint_spacing), 1)
        picks = list(range(start, len(targets), step)) + [len(targets) - 1]
        poses = [self._pose(hover_targets[start])] + [self._pose(targets[i]) for i in picks]
        t0 = time.perf_counter()
        choice = self.seeder.choose(poses, st.q, checks=len(poses))
        if choice is None:  # the whole rest cannot be followed by one branch: try the start only
            choice = self.seeder.choose(poses[:2], st.q)
        self.timings["seed"] += time.perf_counter() - t0
        if choice is None:
            return start - 1
        q_hover = choice[0]
        try:
            self._travel(st, q_hover)
        except BlockedMove:
            return start - 1
        normal = self.base_T_canvas[:3, 2]
        surface0 = targets[start] + depth * normal
        if not self._vertical(
            st, "approach", index, surface0, s.hover_height, -depth, surface0, normal
        ):
            return start - 1
        t0 = time.perf_counter()
        res = self.tracker.track(st.q, targets[start:], self.axis, q_ref=st.q)
        self.timings["track"] += time.perf_counter() - t0
        reached = start + res.reached
        if res.reached >= 1:
            st.segments.append(
                PathSegment("paint", index, res.q, res.tcp, np.ones(len(res.q), bool))
            )
            st.q = res.q[-1]
        surface1 = targets[reached] + depth * normal
        if not self._vertical(
            st, "retreat", index, surface1, -depth, s.hover_height, surface1, normal
        ):
            raise PlannerError(f"stroke {index}: cannot lift the brush off at {arc[reached]:.3f} m")
        if res.failure is not None:
            st.skipped.append(
                SkippedPart(
                    index,
                    float(arc[reached]),
                    float(arc[min(reached + 1, len(arc) - 1)]),
                    res.failure,
                )
            )
        return reached

    def plan(self, drawing: Drawing) -> JointPlan:
        t_start = time.perf_counter()
        s = self.settings
        st = _State(q=self.home())
        q_home = st.q.copy()
        for index, stroke in enumerate(drawing.strokes):
            depth = s.brush.depth_for_width(stroke.width)
            xy = densify(stroke.points, s.waypoint_spacing)
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
            targets = self.to_base(xy, -depth)
            self._refill(st, stroke.color, float(arc[-1]))
            start = 0
            while start < len(targets) - 1:
                reached = self._paint_part(st, index, targets, arc, depth, start)
                if reached >= len(targets) - 1:
                    break
                # Skip forward past the failure and try again from there.
                nxt = max(reached + 1, start + 1)
                if reached < start:
                    # Could not even start here: mark a short piece and move on.
                    nxt = min(start + max(int(0.005 / s.waypoint_spacing), 1), len(targets) - 1)
                    st.skipped.append(
                        SkippedPart(index, float(arc[start]), float(arc[nxt]), "unreachable")
                    )
                elif st.skipped and st.skipped[-1].stroke == index:
                    last = st.skipped[-1]
                    st.skipped[-1] = SkippedPart(index, last.start, float(arc[nxt]), last.reason)
                start = nxt
            st.paint_left -= float(arc[-1])
        self._travel(st, q_home)
        self.timings["total"] = time.perf_counter() - t_start
        self.timings["qp_steps"] = float(self.tracker.steps)
        return JointPlan(
            drawing=drawing,
            cell=self.cell,
            segments=tuple(st.segments),
            skipped=tuple(_merge_skipped(st.skipped)),
            settings=s.to_dict(),
            timings=dict(self.timings, travel_length=st.travel_length),
        )


def _merge_skipped(parts: list[SkippedPart]) -> list[SkippedPart]:
    """Merge touching skipped parts of the same stroke and reason."""
    out: list[SkippedPart] = []
    for p in parts:
        if (
            out
            and out[-1].stroke == p.stroke
            and out[-1].reason == p.reason
            and p.start <= out[-1].end + 1e-9
        ):
            out[-1] = SkippedPart(p.stroke, out[-1].start, max(out[-1].end, p.end), p.reason)
        else:
            out.append(p)
    return out


def plan_drawing(drawing: Drawing, cell: Cell, settings: PlanSettings | None = None) -> JointPlan:
    """Plan ``drawing`` (canvas frame, in painting order) in ``cell``."""
    return Planner(cell, settings).plan(drawing)
