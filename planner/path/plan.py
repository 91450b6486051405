"""``plan_drawing``: an ordered Drawing and a cell to a labelled, collision-free joint path.

For each stroke: pick the IK branch (``planner.path.seed``), approach from the hover height down
to the press depth that gives the stroke's width, track the stroke with the differential-IK
QP (``planner.ik.track``), retreat to the hover height. Between strokes: joint-space travel
(``planner.path.transitions``); a dip in the stroke colour's pot whenever the paint load is
spent, with a rinse at colour changes. Parts that cannot be painted are split off and
reported, never dropped silently.

Several processes (``PlanSettings.workers``): :mod:`planner.path.runs`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from planner.errors import PlannerError
from planner.ik.track import Tracker, densify, plan_margins
from planner.path.runs import _Block, plan_strokes
from planner.path.seed import Seeder, Start, tool_pose
from planner.path.state import _needs_refill, _Record, _State, _Stroke
from planner.path.transitions import BlockedMove, TransitionPlanner, blend_air_moves
from planner.settings import PlanSettings
from planner.types import JointPlan, PathSegment, SkippedPart
from robot.cell import Cell, Pot
from robot.collision import CollisionModel
from robot.kinematics import fk_all
from robot.model import RobotModel
from robot.surface import canvas_points
from strokes.types import Drawing

log = logging.getLogger(__name__)

#: Spacing of the closed-form IK checks along a stroke when choosing its branch [m].
SEED_CHECK_SPACING = 0.01
#: How far ahead along a stroke the chosen branch must be followable [m].
SEED_LOOKAHEAD = 0.05
#: RGB distance beyond which a stroke's colour counts as not matched by its pot.
COLOR_WARN_DISTANCE = 60.0
#: Step along a stroke when looking for a place to restart after a failure [m].
SKIP_STEP = 0.004


def _unique_notes(notes: Sequence[tuple[str, bool]]) -> list[str]:
    """The notes in order; those marked ``once`` only at their first occurrence."""
    seen: set[str] = set()
    out = []
    for note, once in notes:
        if once:
            if note in seen:
                continue
            seen.add(note)
        out.append(note)
    return out


def _hex_rgb(color: str) -> np.ndarray:
    return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], dtype=float)


def pot_for(cell: Cell, color: str, near: np.ndarray | None = None) -> Pot | None:
    """The paint pot nearest in RGB to ``color`` (None when the cell has none); of several
    pots of that colour, the one whose rim is nearest to ``near`` (base frame [m])."""
    pots = [p for p in cell.pots if p.color != "rinse"]
    if not pots:
        return None
    rgb = _hex_rgb(color)
    dist = [float(np.linalg.norm(_hex_rgb(p.color) - rgb)) for p in pots]
    best = [p for p, d in zip(pots, dist, strict=True) if d <= min(dist) + 1e-9]
    if near is None:
        return best[0]
    return min(best, key=lambda p: float(np.linalg.norm(np.asarray(p.rim_center) - near)))


class Planner:
    """Plans one drawing in one cell; holds the robot, collision model and helpers."""

    def __init__(self, cell: Cell, settings: PlanSettings | None = None) -> None:
        self.cell = cell
        self.settings = settings or PlanSettings()
        self.robot = RobotModel.for_cell(cell)
        self.collision = CollisionModel(self.robot, cell)
        s = self.settings
        # One set of margins for the start search and the tracker (robot.reach.Margins).
        self.margins = plan_margins(cell.clearance, s)
        self.tracker = Tracker(self.robot, self.collision, s, self.margins)
        self.seeder = Seeder(self.robot, self.collision, self.margins, s.tilt_tolerance)
        self.transitions = TransitionPlanner(
            self.robot,
            self.collision,
            cell,
            min_height=0.5 * s.hover_height,
            travel_height=s.travel_height,
        )
        self.base_T_canvas = cell.base_T_canvas
        self.axis = -self.base_T_canvas[:3, 2]  # tool z along canvas -z
        self.timings: dict[str, float] = {
            "seed": 0.0,
            "track": 0.0,
            "transition": 0.0,
            "blend": 0.0,
        }
        #: Stretches of the plan's segments blended while the forked runs plan.
        self._blocks: list[_Block] = []
        #: (note, once): notes for the plan's warnings; ``once`` ones are reported once.
        self.notes: list[tuple[str, bool]] = []
        #: Forked runs of the last plan: (first stroke, stroke it joined the serial plan at,
        #: or None when it never did).
        self.joins: list[tuple[int, int | None]] = []

    @property
    def warnings(self) -> list[str]:
        """The notes so far, each ``once`` note a single time."""
        return _unique_notes(self.notes)

    # -- geometry -------------------------------------------------------------------------
    def to_base(self, xy: np.ndarray, z: float | np.ndarray) -> np.ndarray:
        """Canvas points (n, 2) at height ``z`` above the cell's canvas surface (its
        measured height map, :func:`robot.surface.canvas_points`) to base-frame points
        (n, 3) [m]. Every Cartesian target of a stroke comes from here; the press, approach
        and lift-off directions stay the canvas normal."""
        return canvas_points(self.base_T_canvas, self.cell.surface, xy, z)

    def _pose(self, p: np.ndarray) -> np.ndarray:
        return tool_pose(p, self.axis, self.base_T_canvas[:3, 0])

    def home(self) -> np.ndarray:
        """Rest configuration: brush upright above the canvas centre at travel height."""
        c = self.cell.canvas
        centre = np.array([[c.width / 2, c.height / 2]])
        for lift in (4.0, 3.0, 2.0, 1.0):
            p = self.to_base(centre, lift * self.settings.travel_height)[0]
            choice = self.seeder.choose([self._pose(p)], np.zeros(6))
            if choice is not None:
                return choice[0]
        raise PlannerError("no collision-free rest configuration above the canvas")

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
            st.segments.append(PathSegment("travel", None, leg, tcp, np.zeros(len(leg), bool)))
        st.q = q_to

    def _vertical(
        self,
        st: _State,
        kind: str,
        stroke: int | None,
        surface: np.ndarray,
        normal: np.ndarray,
        z0: float,
        z1: float,
        axis: np.ndarray | None = None,
        paints: bool = True,
        cone: np.ndarray | None = None,
    ) -> bool:
        """Track a straight move along ``normal`` from height ``z0`` to ``z1`` above the
        ``surface`` point (base frame [m]), tool z along ``axis`` (default: into the canvas).

        Commits the segment to ``st`` only when every target is reached. ``press`` marks the
        waypoints at or below the surface when the move ``paints`` (canvas), none otherwise.
        """
        n = max(int(np.ceil(abs(z1 - z0) / self.settings.waypoint_spacing)), 1)
        targets = surface + np.linspace(z0, z1, n + 1)[:, None] * normal
        t0 = time.perf_counter()
        axis = self.axis if axis is None else axis
        res = self.tracker.track(st.q, targets, axis, cone=axis if cone is None else cone)
        self.timings["track"] += time.perf_counter() - t0
        if res.failure is not None:
            return False
        press = ((res.tcp - surface) @ normal <= 1e-9) & paints
        st.segments.append(PathSegment(kind, stroke, res.q, res.tcp, press))
        st.q = res.q[-1]
        return True

    def _dip(self, st: _State, pot: Pot) -> None:
        """Travel above ``pot``, dip to ``dip_depth`` below its rim and come back up."""
        s = self.settings
        rim = pot.rim_center
        up = np.array([0.0, 0.0, 1.0])
        choice = self.seeder.choose(self._dip_poses(pot), st.q)
        try:
            if choice is None:
                raise BlockedMove("cannot be reached upright")
            probe = _State(q=st.q)
            self._travel(probe, choice[0])
            down = self._vertical(
                probe, "dip", None, rim, up, s.travel_height, -s.dip_depth, -up, False
            )
            if not down or not self._vertical(
                probe, "dip", None, rim, up, -s.dip_depth, s.travel_height, -up, False
            ):
                raise BlockedMove("the dip itself is blocked")
        except BlockedMove as exc:
            note = f"pot {pot.color}: {exc}; dip skipped"
            log.warning(note)
            self.notes.append((note, False))
            return
        st.segments.extend(probe.segments)
        st.q = probe.q

    def _dip_poses(self, pot: Pot) -> list[np.ndarray]:
        """The TCP poses of a dip: upright at the travel height above ``pot``'s rim, then
        ``dip_depth`` below it."""
        s = self.settings
        up = np.array([0.0, 0.0, 1.0])
        return [
            tool_pose(pot.rim_center + h * up, -up, self.base_T_canvas[:3, 0])
            for h in (s.travel_height, -s.dip_depth)
        ]

    def _refill(self, st: _State, color: str, length: float) -> None:
        """Dip when the load is spent or the colour changes (rinsing first)."""
        if not _needs_refill(st.color, st.paint_left, color, length):
            return
        if not self.cell.pots:
            st.color, st.paint_left = color, self._full_load()
            return
        if st.color is not None and st.color != color:
            rinse = next((p for p in self.cell.pots if p.color == "rinse"), None)
            if rinse is not None:
                self._dip(st, rinse)
        tip = fk_all(self.robot, st.q, [self.robot.tcp_id])[0][:3, 3]
        pot = pot_for(self.cell, color, tip)
        if pot is not None:
            if float(np.linalg.norm(_hex_rgb(pot.color) - _hex_rgb(color))) > COLOR_WARN_DISTANCE:
                note = f"colour {color} has no pot of its own: painted with {pot.color}"
                self.notes.append((note, True))
            self._dip(st, pot)
        st.color, st.paint_left = color, self._full_load()

    def guess_start(
        self,
        strokes: Sequence[_Stroke],
        loads: Sequence[tuple[str | None, float]],
        q: np.ndarray,
        stop: int,
    ) -> np.ndarray:
        """A guess of the configuration before stroke ``stop``, from ``q`` before stroke 0:
        the chain of start (and dip) choices alone, each made from the previous choice
        instead of the configuration the previous stroke ended in.

        A start is the candidate of least joint motion from the previous configuration, so
        it follows the previous start's branch and spin, and the chain of choices repeats
        the planned one. Nothing is tracked: this costs the seeding alone.
        """
        rinse = next((p for p in self.cell.pots if p.color == "rinse"), None)
        for k in range(stop):
            s = strokes[k]
            color, left = loads[k]
            if self.cell.pots and _needs_refill(color, left, s.color, float(s.arc[-1])):
                pots = [rinse] if rinse is not None and color not in (None, s.color) else []
                for i in range(len(pots) + 1):
                    if i == len(pots):  # the paint pot: nearest to where the rinse left off
                        tip = fk_all(self.robot, q, [self.robot.tcp_id])[0][:3, 3]
                        pot = pot_for(self.cell, s.color, tip)
                        if pot is None:
                            break
                    else:
                        pot = pots[i]
                    choice = self.seeder.choose(self._dip_poses(pot), q)
                    if choice is not None:
                        q = choice[0]
            seed = self._seed_at(_State(q=q), s.targets, 0, s.depth)
            if seed is not None:
                q = seed.q
        return q

    def _full_load(self) -> float:
        """Paint load after a dip [m] (unlimited in a cell without pots)."""
        return self.settings.paint_load if self.cell.pots else float("inf")

    def _seed_at(self, st: _State, targets: np.ndarray, start: int, depth: float) -> Start | None:
        """Hover start above ``targets[start]`` (configuration, tool axis in the tilt cone)
        whose IK branch follows the next :data:`SEED_LOOKAHEAD` of the stroke (checked every
        :data:`SEED_CHECK_SPACING`)."""
        s = self.settings
        normal = self.base_T_canvas[:3, 2]
        step = max(int(SEED_CHECK_SPACING / s.waypoint_spacing), 1)
        stop = min(start + int(SEED_LOOKAHEAD / s.waypoint_spacing), len(targets) - 1)
        picks = sorted({*range(start, stop, step), stop})
        points = [targets[start] + (s.hover_height + depth) * normal]
        points += [targets[i] for i in picks]
        t0 = time.perf_counter()
        choice = self.seeder.choose_in_cone(
            points, self.axis, self.base_T_canvas[:3, 0], st.q, len(points), partial=1
        )
        self.timings["seed"] += time.perf_counter() - t0
        return choice

    def _paint_from(
        self,
        st: _State,
        index: int,
        seed: Start,
        targets: np.ndarray,
        depth: float,
        start: int,
        painted_to: int = -1,
    ) -> tuple[int, int, str | None]:
        """Travel to the ``seed``'s hover configuration, press, track ``targets[start:]``
        with its tool axis (in the tilt cone), lift off.

        A part is committed only if it paints past ``painted_to`` (the target nearest to
        where the previous part of the stroke ended). Returns the target nearest to the
        painted end (``start - 1`` if nothing was committed), the target the next part
        starts from (at or before the painted end, so that parts overlap instead of
        leaving a gap), and why the stroke stopped (None when painted to its end).
        """
        s = self.settings
        normal = self.base_T_canvas[:3, 2]
        probe = _State(q=st.q)
        axis = seed.axis
        try:
            self._travel(probe, seed.q)
        except BlockedMove:
            log.debug("stroke %d: no free move to the start of target %d", index, start)
            return start - 1, start, "collision"
        surface0 = targets[start] + depth * normal
        down = (probe, "approach", index, surface0, normal, s.hover_height, -depth, axis)
        if not self._vertical(*down, cone=self.axis):
            log.debug("stroke %d: approach to target %d blocked", index, start)
            return start - 1, start, "collision"
        t0 = time.perf_counter()
        res = self.tracker.track(probe.q, targets[start:], axis, q_ref=probe.q, cone=self.axis)
        self.timings["track"] += time.perf_counter() - t0
        # Lift off where tracking stopped; if that lift is blocked (the brush pressed
        # against an obstacle, say), back off along the painted path until one is free.
        n_ok = len(res.q)
        back = max(int(0.005 / s.waypoint_spacing), 1)
        while True:
            lift = _State(q=res.q[n_ok - 1])
            surface1 = res.tcp[n_ok - 1] + depth * normal
            up = (lift, "retreat", index, surface1, normal, -depth, s.hover_height, axis)
            if self._vertical(*up, cone=self.axis):
                break
            if n_ok == 1:
                return start - 1, start, res.failure or "collision"
            n_ok = max(n_ok - back, 1)
        end = res.tcp[n_ok - 1]
        nearest = start + int(np.argmin(np.linalg.norm(targets[start:] - end, axis=1)))
        failure = res.failure if n_ok == len(res.q) else (res.failure or "collision")
        if n_ok < 2 or (nearest <= painted_to and nearest < len(targets) - 1):
            # Nothing new would be painted: the caller skips ahead, reporting from here.
            return start - 1, start, failure or "collision"
        # Commit: travel, approach, paint, retreat.
        st.segments.extend(probe.segments)
        st.segments.append(
            PathSegment("paint", index, res.q[:n_ok], res.tcp[:n_ok], np.ones(n_ok, bool))
        )
        st.segments.extend(lift.segments)
        st.q = lift.q
        if nearest >= len(targets) - 1:
            return nearest, nearest, None
        # The next part starts at the last target at or before the painted end, so that
        # the parts overlap by less than a waypoint rather than leave a gap between them.
        step = targets[nearest] - targets[nearest - 1] if nearest > 0 else None
        ahead = step is not None and float(np.dot(targets[nearest] - end, step)) > 0.0
        return nearest, nearest - 1 if ahead else nearest, failure

    def _paint_stroke(
        self, st: _State, index: int, targets: np.ndarray, arc: np.ndarray, depth: float
    ) -> None:
        """Paint one stroke, splitting off (and reporting) the parts that cannot be painted."""
        s = self.settings
        last = len(targets) - 1
        hop = max(int(SKIP_STEP / s.waypoint_spacing), 1)
        start, painted_to = 0, -1
        while start < last:
            seed = self._seed_at(st, targets, start, depth)
            failure: str | None
            if seed is None:
                reached, failure = start - 1, "tracking"  # named by explain() below
            else:
                reached, restart, failure = self._paint_from(
                    st, index, seed, targets, depth, start, painted_to
                )
            if failure is None:
                return
            if reached > start:
                # Progress: lift off and start a new part right there, with a fresh branch.
                log.debug("stroke %d: %s at target %d, restarting there", index, failure, reached)
                painted_to = reached
                start = max(restart, start + 1)
                continue
            # Skip ahead to the next place a stroke part can start again.
            gap_start = max(reached, start)
            nxt = min(start + hop, last)
            while nxt < last and self._seed_at(st, targets, nxt, depth) is None:
                nxt = min(nxt + hop, last)
            # Say what blocks the part (every tilt, spin and branch examined at its middle)
            # and what would free it; where a start exists there, the tracker's reason.
            reason, detail = self.seeder.explain(
                targets[(gap_start + nxt) // 2], self.axis, self.base_T_canvas[:3, 0]
            )
            if reason == "tracking" and seed is not None:
                reason, detail = failure, f"{detail}; the tracker stopped ({failure})"
            part = SkippedPart(index, float(arc[gap_start]), float(arc[nxt]), reason, detail)
            st.skipped.append(part)
            start = nxt

    def _blend(self, segments: list[PathSegment]) -> list[PathSegment]:
        """:func:`blend_air_moves` of ``segments`` (timed)."""
        t0 = time.perf_counter()
        out = blend_air_moves(
            segments, self.transitions, self.base_T_canvas, self.settings.dip_depth
        )
        self.timings["blend"] += time.perf_counter() - t0
        return out

    def _blend_ahead(self, segments: list[PathSegment]) -> None:
        """Blend ``segments`` from the end of the last blended stretch up to their last
        retreat: a stretch of the final blend (cut before retreats, :func:`_lift_off_cuts`)."""
        start = self._blocks[-1][1] if self._blocks else 0
        last = next(
            (i for i in range(len(segments) - 1, start, -1) if segments[i].kind == "retreat"),
            None,
        )
        if last is not None:
            self._blocks.append((start, last, self._blend(segments[start:last])))

    def _blend_all(self, segments: list[PathSegment]) -> list[PathSegment]:
        """The blend of every air move: the stretches blended ahead, the rest here."""
        out: list[PathSegment] = []
        pos = 0
        for start, end, blended in self._blocks:
            out += self._blend(segments[pos:start])
            out += blended
            pos = end
        return out + self._blend(segments[pos:])

    def _plan_stroke(self, st: _State, index: int, stroke: _Stroke) -> _Record:
        """Refill if needed, paint stroke ``index``; what it added and the state after."""
        n_seg, n_skip, n_notes = len(st.segments), len(st.skipped), len(self.notes)
        length = float(stroke.arc[-1])
        self._refill(st, stroke.color, length)
        self._paint_stroke(st, index, stroke.targets, stroke.arc, stroke.depth)
        st.paint_left -= length
        return _Record(
            st.segments[n_seg:],
            st.skipped[n_skip:],
            self.notes[n_notes:],
            st.q.copy(),
            st.paint_left,
            st.color,
        )

    def _plan_strokes(
        self,
        st: _State,
        strokes: list[_Stroke],
        progress: Callable[[int, int], None] | None,
    ) -> None:
        """Plan every stroke into ``st``: serially, or in runs over several processes joined
        where the states meet (:func:`planner.path.runs.plan_strokes`); the same plan."""
        plan_strokes(self, st, strokes, progress)

    def plan(
        self, drawing: Drawing, progress: Callable[[int, int], None] | None = None
    ) -> JointPlan:
        """Plan every stroke of ``drawing``; ``progress(done, total)`` after each stroke."""
        t_start = time.perf_counter()
        s = self.settings
        # A brush that carries paint (a resumed plan) has no load left: the first stroke dips,
        # rinsing first when its colour differs.
        st = _State(q=self.home(), color=s.brush_paint)
        q_home = st.q.copy()
        self.transitions.via = [q_home]
        strokes = []
        for stroke in drawing.strokes:
            depth = s.brush.depth_for_width(stroke.width)
            xy = densify(stroke.points, s.waypoint_spacing)
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
            strokes.append(_Stroke(depth, self.to_base(xy, -depth), arc, stroke.color))
        self._plan_strokes(st, strokes, progress)
        try:
            self._travel(st, q_home)
        except BlockedMove:
            raise PlannerError(
                "no free move back to the rest pose at the end of the plan"
            ) from None
        segments = self._blend_all(st.segments)
        self.timings["total"] = time.perf_counter() - t_start
        self.timings["qp_steps"] = float(self.tracker.steps)
        return JointPlan(
            drawing=drawing,
            cell=self.cell,
            segments=tuple(segments),
            skipped=tuple(_merge_skipped(st.skipped)),
            settings=s,
            timings=dict(self.timings),
            travel_length=travel_length(segments),
            warnings=tuple(self.warnings),
        )


def travel_length(segments: list[PathSegment] | tuple[PathSegment, ...]) -> float:
    """TCP polyline length of the travel segments [m], after the air moves are blended."""
    return sum(
        float(np.linalg.norm(np.diff(s.tcp, axis=0), axis=1).sum())
        for s in segments
        if s.kind == "travel"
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
            out[-1] = replace(out[-1], end=max(out[-1].end, p.end))
        else:
            out.append(p)
    return out


def plan_drawing(
    drawing: Drawing,
    cell: Cell,
    settings: PlanSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> JointPlan:
    """Plan ``drawing`` (canvas frame, in painting order) in ``cell``."""
    return Planner(cell, settings).plan(drawing, progress)
