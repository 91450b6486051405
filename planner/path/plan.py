"""``plan_drawing``: an ordered Drawing and a cell to a labelled, collision-free joint path.

For each stroke: pick the IK branch (``planner.path.seed``), approach from the hover height down
to the press depth that gives the stroke's width, track the stroke with the differential-IK
QP (``planner.ik.track``), retreat to the hover height. Between strokes: joint-space travel
(``planner.path.transitions``); a dip in the stroke colour's pot whenever the paint load is
spent, with a rinse at colour changes. Parts that cannot be painted are split off and
reported, never dropped silently.

Several processes (``PlanSettings.workers``): the drawing is cut into runs of strokes of
about equal work (waypoints), and each run but the first is planned in a forked process
from a guessed state: the configuration a stroke starts from is only known once the
previous stroke is planned, but a stroke's plan depends on nothing else (the paint load
before each stroke follows from the colours and lengths alone, :func:`paint_loads`). Each
forked run starts :data:`JOIN_STROKES` strokes before its own part; this process plans the
first run, then goes on stroke by stroke until its state after a stroke (configuration,
paint load, colour) is bit-equal to the forked run's after the same stroke, and takes the
run's strokes from there. From equal states the two computations are the same, so the plan
is the serial plan (tested); where a run never meets the serial state, its strokes are
planned here (the serial cost, never a different plan).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planner.errors import PlannerError
from planner.ik.track import Tracker, densify, plan_margins
from planner.path.seed import Seeder, Start, tool_pose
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
#: Fewest strokes for which plan() uses several processes (a fork costs ~0.1 s, and each
#: forked run plans :data:`JOIN_STROKES` strokes twice).
POOL_MIN_STROKES = 64
#: Strokes a forked run plans before its own part, from a guessed start, so that its state
#: can meet the serial one before its part begins.
JOIN_STROKES = 4
#: Share of a stroke's planning time spent choosing its start (measured: 3.9 of 22.7 s on
#: the 2,053-stroke painting); balances the runs, whose guesses cost that much per stroke.
SEED_SHARE = 0.17


@dataclass
class _State:
    q: np.ndarray
    segments: list[PathSegment] = field(default_factory=list)
    skipped: list[SkippedPart] = field(default_factory=list)
    paint_left: float = 0.0
    color: str | None = None


@dataclass(frozen=True)
class _Stroke:
    """A stroke prepared for planning: press depth [m], waypoints (base frame [m]), their
    arc length along the stroke [m], colour."""

    depth: float
    targets: np.ndarray
    arc: np.ndarray
    color: str


@dataclass(frozen=True)
class _Record:
    """What planning one stroke added (segments, skipped parts, notes) and the state after."""

    segments: list[PathSegment]
    skipped: list[SkippedPart]
    notes: list[tuple[str, bool]]
    q: np.ndarray
    paint_left: float
    color: str | None


def _needs_refill(color_now: str | None, left: float, color: str, length: float) -> bool:
    """Whether a stroke of ``color`` and ``length`` [m] needs a dip first: no paint yet, a
    colour change, or less load left than its length."""
    return color_now is None or color_now != color or left < length


def paint_loads(
    strokes: Sequence[_Stroke], full: float, carried: str | None = None
) -> list[tuple[str | None, float]]:
    """(colour, load left [m]) before each stroke, as :meth:`Planner._refill` leaves them
    (``full``: the load after a dip; ``carried``: the paint on the brush at the start; the
    same float operations in the same order)."""
    color: str | None = carried
    left = 0.0
    out = []
    for s in strokes:
        out.append((color, left))
        length = float(s.arc[-1])
        if _needs_refill(color, left, s.color, length):
            color, left = s.color, full
        left -= length
    return out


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


def workers_for(settings: PlanSettings, n_strokes: int) -> int:
    """Processes :meth:`Planner.plan` uses: ``settings.workers`` (0: one per core this
    process may run on), 1 below :data:`POOL_MIN_STROKES` strokes, without fork, or when this
    process is itself a child process and ``workers`` is 0 (``paintplan batch`` plans in
    parallel already)."""
    if settings.workers == 0 and multiprocessing.parent_process() is not None:
        return 1
    n = settings.workers or len(os.sched_getaffinity(0))
    if n_strokes < POOL_MIN_STROKES or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n, n_strokes // POOL_MIN_STROKES))


#: What a forked run plans: (planner, strokes, paint loads, configuration before stroke 0);
#: set only while a pool runs (fork start: the children inherit it, nothing is pickled).
_RUN: tuple[Planner, list[_Stroke], list[tuple[str | None, float]], np.ndarray] | None = None


#: Strokes each forked run has planned (shared memory, one slot a run, by the run's first
#: stroke), so the parent's progress counts them while it waits; set only while a pool runs.
_PLANNED: tuple[Any, dict[int, int]] | None = None

#: Seconds between progress reports while the parent waits for a forked run.
PROGRESS_INTERVAL = 0.25


class _StrokeCount:
    """The plan stage's ``progress(done, total)``: strokes planned in this process and,
    while forked runs work, theirs past this process's count (an estimate until they join:
    a run that does not join is planned again here, so the count waits, never goes back)."""

    def __init__(self, progress: Callable[[int, int], None] | None, n: int) -> None:
        self.progress, self.n, self.shown = progress, n, 0
        self.runs: list[tuple[int, int, int]] = []
        self.planned: Any = None  # strokes each run planned (shared memory, one slot a run)

    def share(self, runs: list[tuple[int, int, int]], ctx: Any) -> Any:
        """The shared counters of ``runs`` (first, own, stop), for forked runs to write."""
        self.runs = runs
        self.planned = ctx.Array("i", len(runs), lock=False)
        return self.planned

    def tell(self, done: int) -> None:
        """Report ``done`` strokes planned here plus the runs' past them."""
        count = done
        if self.planned is not None:
            count += sum(
                max(0, min(first + self.planned[i], stop) - max(own, done))
                for i, (first, own, stop) in enumerate(self.runs)
            )
        if self.progress is not None and count > self.shown:
            self.shown = count
            self.progress(min(count, self.n), self.n)


#: A stretch ``segments[start:end]`` of the plan already blended: (start, end, blended).
_Block = tuple[int, int, list[PathSegment]]


def _plan_run(
    bounds: tuple[int, int, int],
) -> tuple[list[_Record], _Block | None, dict[str, float], int]:
    """In a forked process: plan strokes ``bounds[0]:bounds[2]`` from the guessed start.

    Returns a record per stroke (fewer if planning stopped with an error: the parent plans
    the rest itself); the blend of the run's own part (strokes ``bounds[1]:``) between its
    first and its last lift-off, with those cuts relative to the part's first segment
    (:func:`_lift_off_cuts`; valid if the run joins where its part starts); the stage
    times spent and the QP steps taken.
    """
    assert _RUN is not None, "only in a process forked by Planner._plan_strokes"
    planner, strokes, loads, q0 = _RUN
    lo, own, hi = bounds
    before = dict(planner.timings)
    steps = planner.tracker.steps
    color, left = loads[lo]
    st = _State(q=planner.guess_start(strokes, loads, q0, lo), paint_left=left, color=color)
    records: list[_Record] = []
    tail: _Block | None = None
    try:
        for k in range(lo, hi):
            records.append(planner._plan_stroke(st, k, strokes[k]))
            if _PLANNED is not None:
                _PLANNED[0][_PLANNED[1][lo]] = len(records)
        segs = [g for rec in records[own - lo :] for g in rec.segments]
        cuts = _lift_off_cuts(segs, 0)
        if cuts is not None:
            tail = (*cuts, planner._blend(segs[cuts[0] : cuts[1]]))
    except Exception as exc:  # the parent plans these strokes again and raises there
        log.debug("forked run %d-%d stopped at stroke %d: %s", lo, hi, lo + len(records), exc)
    spent = {k: planner.timings[k] - before.get(k, 0.0) for k in planner.timings}
    return records, tail, spent, planner.tracker.steps - steps


def _lift_off_cuts(segments: Sequence[PathSegment], start: int) -> tuple[int, int] | None:
    """The first and the last retreat in ``segments[start:]`` (indices), if two differ.

    An air move that blending joins runs from a lift-off through travel legs to a
    touch-down (:func:`blend_air_moves`), and a retreat is never inside one, so blending
    the stretches between cuts before retreats gives the blend of the whole list.
    """
    idx = [i for i in range(start, len(segments)) if segments[i].kind == "retreat"]
    return (idx[0], idx[-1]) if len(idx) >= 2 else None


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
        the planned one (145 of 145 strokes of the 2,053-stroke painting). Nothing is
        tracked: this costs the seeding alone, about a sixth of planning the strokes.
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
        """Plan every stroke into ``st``: serially, or in runs over :func:`workers_for`
        processes joined where the states meet (module docstring); the same plan."""
        global _RUN
        n = len(strokes)
        workers = workers_for(self.settings, n)
        self.joins = []
        self._blocks = []
        done = 0
        counter = _StrokeCount(progress, n)

        def tell() -> None:
            counter.tell(done)

        def serial(stop: int) -> None:
            nonlocal done
            while done < stop:
                self._plan_stroke(st, done, strokes[done])
                done += 1
                tell()

        if workers == 1:
            serial(n)
            return
        # Equal loads: run i also guesses its start by seeding every stroke before it
        # (SEED_SHARE of their work), so c_{i+1} = (1 - SEED_SHARE) c_i + L with c_1 = L
        # (fractions of the waypoints), and c_workers = 1.
        work = np.cumsum([len(s.targets) for s in strokes])
        keep = 1.0 - SEED_SHARE
        step = SEED_SHARE / (1.0 - keep**workers)
        frac, cuts = 0.0, [0]
        for _ in range(1, workers):
            frac = keep * frac + step
            cuts.append(int(np.searchsorted(work, work[-1] * frac)) + 1)
        cuts.append(n)
        # (first stroke planned, first stroke of its own part, end): each forked run
        # starts JOIN_STROKES before its part, to meet the serial state by then.
        runs = [
            (max(cuts[i] - JOIN_STROKES, 0), cuts[i], cuts[i + 1])
            for i in range(1, workers)
            if cuts[i + 1] > cuts[i] > cuts[i - 1]
        ]
        global _PLANNED
        loads = paint_loads(strokes, self._full_load(), self.settings.brush_paint)
        _RUN = (self, strokes, loads, st.q.copy())
        ctx = multiprocessing.get_context("fork")
        _PLANNED = (counter.share(runs, ctx), {r[0]: i for i, r in enumerate(runs)})
        try:
            with ProcessPoolExecutor(len(runs), mp_context=ctx) as pool:
                futures: list[
                    Future[tuple[list[_Record], _Block | None, dict[str, float], int]]
                ] = [pool.submit(_plan_run, r) for r in runs]
                for (first, own, stop), fut in zip(runs, futures, strict=True):
                    serial(own)
                    tell()
                    self._blend_ahead(st.segments)  # while the run finishes
                    while not wait([fut], timeout=PROGRESS_INTERVAL).done:
                        tell()
                    records, tail, spent, steps = fut.result()
                    for key, value in spent.items():
                        self.timings[key] = self.timings.get(key, 0.0) + value
                    self.tracker.steps += steps
                    joined = None
                    while done < stop:
                        # The run's state after stroke done - 1, when it planned that stroke.
                        k = done - 1 - first
                        if 0 <= k < len(records) - 1 and _same_state(st, records[k]):
                            joined = done
                            break
                        serial(done + 1)
                    self.joins.append((first, joined))
                    if joined is None:
                        continue
                    log.debug("forked run from stroke %d joined at stroke %d", first, joined)
                    if tail is not None and joined == own:  # the stretch the run blended
                        base = len(st.segments)
                        self._blocks.append((base + tail[0], base + tail[1], tail[2]))
                    for rec in records[joined - first :]:
                        st.segments.extend(rec.segments)
                        st.skipped.extend(rec.skipped)
                        self.notes.extend(rec.notes)
                        st.q, st.paint_left, st.color = rec.q, rec.paint_left, rec.color
                        done += 1
                        tell()
                    serial(stop)  # strokes a run that stopped early did not plan
        finally:
            _RUN = _PLANNED = None
        serial(n)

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


def _same_state(st: _State, rec: _Record) -> bool:
    """Whether ``st`` is bit-equal to the state ``rec`` left (from there on the plans are
    the same computation)."""
    return np.array_equal(st.q, rec.q) and st.paint_left == rec.paint_left and st.color == rec.color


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
