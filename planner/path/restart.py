"""Restart paths: how a program takes a timed plan up again at any stroke after a stop.

Stroke ``i`` is taken up where the plan is about to land on it, its *join* sample ``R_i``:
the first sample of its first approach (a fraction of a millimetre above the paper, where
the air move into it ends). A restart at stroke ``i`` starts from the plan's rest pose (its
first sample) and

1. rinses the brush when the paint it may carry differs from stroke ``i``'s (the previous
   stroke's pot is another one, or the plan's ``brush_paint`` before the first stroke);
2. dips it in the pot of stroke ``i``'s colour (:func:`planner.path.plan.pot_for`, the
   planner's own choice), each dip a way from the rest pose into the pot and back;
3. moves through the air to the hover above ``R_i`` (``R_i``'s tool pose lifted to the
   hover height along the canvas normal) and straight down to ``R_i``.

From there the program paints stroke ``i`` again from its start and goes on as planned:
a stroke is always repainted whole (a stroke taken up in its middle would need a
touch-down inside wet paint, where the brush leaves a blot, from a pose no plan has
validated; the same paint laid again over its own first part changes nothing a pot of
opaque paint can show).

Every piece is planned by the planner's own moves, as the plan's air moves are: the dips
by :class:`planner.path.plan.Planner`, the air moves by its
:class:`~planner.path.transitions.TransitionPlanner` (clearance kept, the tip above the
travel floor over the canvas); the last leg down to ``R_i``, below that floor as every
touch-down is, keeps the clearance. When no free way to ``R_i`` exists the restart takes
up the nearest earlier stroke that has one (those strokes are painted twice). The programs
move through these joint paths with ``MoveAbsJ`` and ``fine`` points, so their path is the
joint-linear one between the kept targets, which ``paintplan check`` checks again with its
own geometry (:mod:`planner.check.restart`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.errors import PlannerError
from planner.path.plan import Planner, _State, pot_for
from planner.path.transitions import BlockedMove
from planner.settings import PlanSettings
from planner.types import Trajectory
from robot.cell import Cell

__all__ = ["Restart", "RestartPlan", "join_samples", "lift_off_samples", "plan_restarts"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Restart:
    """How the program takes up the plan after a stop before stroke ``asked`` is painted.

    Attributes:
        asked: the stroke the restart was asked for.
        stroke: the stroke the program goes on from (``asked``, or an earlier stroke when
            no free way to ``asked``'s join exists).
        pots: the pots dipped before it, in order (indices into ``cell.pots``).
        path: (m, 6) joint path [rad] from the rest pose to the join sample's joints
            (first row the rest pose, last row ``q[join]``).
        join: the trajectory sample it joins the plan at (``R_stroke``).
    """

    asked: int
    stroke: int
    pots: tuple[int, ...]
    path: np.ndarray
    join: int


@dataclass(frozen=True)
class RestartPlan:
    """The restart paths of a plan.

    Attributes:
        rest: the rest pose (the plan's first sample) [rad].
        dips: per pot dipped by some restart: its (m, 6) joint path from the rest pose into
            the pot and back to the rest pose.
        restarts: per stroke of the drawing, its restart (None when no stroke from it on is
            painted: nothing is left to do but stay at rest).
        joins: per stroke, :func:`join_samples`.
        lift_offs: per stroke, :func:`lift_off_samples`.
    """

    rest: np.ndarray
    dips: dict[int, np.ndarray]
    restarts: tuple[Restart | None, ...]
    joins: tuple[int, ...]
    lift_offs: tuple[int, ...]


def _nearest_samples(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The sample nearest each time (the earlier one on a tie)."""
    k = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    prev = np.maximum(k - 1, 0)
    return np.where((k > 0) & (np.abs(t[prev] - times) < np.abs(t[k] - times)), prev, k)


def join_samples(trajectory: Trajectory, n_strokes: int) -> tuple[int, ...]:
    """Per stroke, the sample its restart joins the plan at: the first sample of the
    stroke's first approach; for a stroke never painted, the next painted stroke's; past the
    last painted stroke, the last sample. Non-decreasing in the stroke index."""
    t = np.asarray(trajectory.t, float)
    first: dict[int, float] = {}
    for g in trajectory.segments:
        if g.kind == "approach" and g.stroke is not None and g.stroke not in first:
            first[int(g.stroke)] = g.t_start
    out = [len(t) - 1] * (n_strokes + 1)
    for i in range(n_strokes - 1, -1, -1):
        out[i] = int(_nearest_samples(t, np.array([first[i]]))[0]) if i in first else out[i + 1]
    return tuple(out[:n_strokes])


def lift_off_samples(trajectory: Trajectory, n_strokes: int) -> tuple[int, ...]:
    """Per stroke, the sample where its paint ends (the end of its last paint segment, the
    program's ``fine`` lift-off point); -1 for a stroke never painted."""
    t = np.asarray(trajectory.t, float)
    last: dict[int, float] = {}
    for g in trajectory.segments:
        if g.kind == "paint" and g.stroke is not None:
            last[int(g.stroke)] = g.t_end
    return tuple(
        int(_nearest_samples(t, np.array([last[i]]))[0]) if i in last else -1
        for i in range(n_strokes)
    )


def _path(legs: Sequence[np.ndarray]) -> np.ndarray:
    """Legs joined end to start (each leg's first row is the previous leg's last)."""
    rows = [legs[0]] + [leg[1:] for leg in legs[1:]]
    return np.vstack(rows)


class _Restarter:
    """The planner's moves in one cell, from one rest pose."""

    def __init__(self, trajectory: Trajectory, cell: Cell, settings: PlanSettings) -> None:
        self.cell = cell
        self.settings = settings
        self.planner = Planner(cell, settings)
        self.q = np.asarray(trajectory.q, float)
        self.rest = self.q[0].copy()
        self.planner.transitions.via = [self.rest]
        self.dips: dict[int, np.ndarray] = {}
        self.tried: set[int] = set()

    def pot(self, color: str) -> int | None:
        """The pot of ``color`` (the planner's choice from the rest pose), or None."""
        from robot.kinematics import fk_batch

        tip = (fk_batch(self.rest[None])[5][0] @ self.cell.brush.flange_T_tcp)[:3, 3]
        pot = pot_for(self.cell, color, tip)
        return None if pot is None else self.cell.pots.index(pot)

    def dip(self, index: int) -> bool:
        """Plan the dip in pot ``index`` from and back to the rest pose (once); whether
        one exists."""
        if index not in self.tried:
            self.tried.add(index)
            st = _State(q=self.rest.copy())
            self.planner._dip(st, self.cell.pots[index])
            try:
                if st.segments:
                    self.planner._travel(st, self.rest)
                    self.dips[index] = _path([g.q for g in st.segments])
            except BlockedMove:
                log.warning("restart: no free way back from pot %d to the rest pose", index)
        return index in self.dips

    def way_to(self, k: int) -> np.ndarray | None:
        """A free joint path from the rest pose to sample ``k``'s joints through the hover
        above it, or None."""
        from robot.kinematics import fk_batch

        tp = self.planner.transitions
        q_join = self.q[k]
        T = fk_batch(q_join[None])[5][0] @ self.cell.brush.flange_T_tcp
        z = float((np.linalg.inv(self.cell.base_T_canvas) @ T)[2, 3])
        legs: list[np.ndarray] = []
        hover = q_join
        if z < self.settings.hover_height:
            lifted = tp.lifted(q_join, self.settings.hover_height - z)
            if lifted is None or not tp.free(lifted):
                return None
            down = tp.interpolate(lifted, q_join)
            inner = down[1:-1]
            if self.planner.collision.first_closer(inner, self.cell.clearance) < len(inner):
                return None
            hover, legs = lifted, [down]
        try:
            air = tp.plan(self.rest, hover)
        except BlockedMove:
            return None
        return _path([*air, *legs])


def plan_restarts(
    trajectory: Trajectory,
    cell: Cell,
    colors: Sequence[str],
    settings: PlanSettings | None = None,
) -> RestartPlan:
    """The restart of every stroke of a timed plan (see the module docstring).

    Args:
        trajectory: the timed plan (its first sample is the rest pose).
        cell: the cell it was planned in.
        colors: every stroke's colour "#rrggbb", in stroke order.
        settings: the plan's settings (hover height, dip depth, ``brush_paint``...).

    Raises:
        PlannerError: no stroke up to a painted one has a free way from the rest pose.
    """
    s = settings or PlanSettings()
    n = len(colors)
    joins = join_samples(trajectory, n)
    lift_offs = lift_off_samples(trajectory, n)
    r = _Restarter(trajectory, cell, s)
    ways: dict[int, np.ndarray | None] = {}
    painted = [i for i in range(n) if lift_offs[i] >= 0]
    rinse = next((k for k, p in enumerate(cell.pots) if p.color == "rinse"), None)
    restarts: list[Restart | None] = []
    for i in range(n):
        later = [j for j in painted if j >= i]
        if not later:
            restarts.append(None)
            continue
        first = later[0]  # the stroke the brush is loaded for
        candidates = [first] + [j for j in reversed(painted) if j < first]
        stroke = next((j for j in candidates if _way(r, ways, joins[j]) is not None), None)
        if stroke is None:
            raise PlannerError(f"no free way from the rest pose to any stroke up to {first}")
        if stroke != first:
            log.warning("restart at stroke %d: no free way to it, taken up at %d", i, stroke)
        restarts.append(_restart(r, i, stroke, colors, painted, rinse, ways[joins[stroke]], joins))
    return RestartPlan(r.rest, dict(r.dips), tuple(restarts), joins, lift_offs)


def _way(r: _Restarter, ways: dict[int, np.ndarray | None], k: int) -> np.ndarray | None:
    if k not in ways:
        ways[k] = r.way_to(k)
    return ways[k]


def _restart(
    r: _Restarter,
    asked: int,
    stroke: int,
    colors: Sequence[str],
    painted: Sequence[int],
    rinse: int | None,
    path: np.ndarray | None,
    joins: Sequence[int],
) -> Restart:
    """The restart taking up ``stroke``: the dips its paint needs, then its way."""
    assert path is not None
    pots: list[int] = []
    pot = r.pot(colors[stroke])
    before = [j for j in painted if j < stroke]
    carried = r.pot(colors[before[-1]]) if before else None
    if not before and r.settings.brush_paint is not None:
        carried = r.pot(r.settings.brush_paint)
    if rinse is not None and carried is not None and carried != pot and r.dip(rinse):
        pots.append(rinse)
    if pot is not None and r.dip(pot):
        pots.append(pot)
    return Restart(asked, stroke, tuple(pots), path, joins[stroke])
