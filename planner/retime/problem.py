"""The TOPP-RA problems of a plan, built once: what every solver and the refinement consume.

:func:`build_problem` sets up the moving pieces (their splines as one table, the plan
segment of each knot interval, the press flags at the knots), the zones' speed caps and
ends per knot interval and the first grids; :func:`point_data` gives the constraint rows at
gridpoints (pointwise, so a refined grid computes only its new points). Over ``x = sd^2``
and ``u = sdd`` at a gridpoint with ``q'``, ``q''``:

.. math::

    |q' u + q'' x| \\le \\ddot q_{max}, \\qquad |a u + b x + c| \\le \\tau_{max}, \\qquad
    |p' u + p'' x| \\le a_{tcp} \\text{ (painted gridpoints)}, \\qquad
    0 \\le x \\le \\min(x_{tcp}, \\min_j (\\dot q_{j,max} / |q_j'|)^2)

with ``a``, ``b``, ``c`` and ``p'``, ``p''`` from :mod:`planner.retime.dynamics` and ``x_tcp``
from the zones (:func:`planner.retime.zones.gridpoint_xmax`). Every solver
(:mod:`planner.retime.solvers`) consumes these rows; the problem's ``compiled`` flag (the
plan's size) says whether they come from the compiled kernels or from scipy and pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from planner.retime import kernels
from planner.retime.dynamics import Chain, path_dynamics, path_dynamics_pinocchio
from planner.retime.grid import first_grids
from planner.retime.pieces import Piece
from planner.retime.profile import SegmentProfile, static_profile
from planner.retime.settings import RetimeSettings
from planner.retime.spline import DUPLICATE_STEP, Spline, SplineTable, evaluate, joint_path
from planner.retime.zones import PlanZones, gridpoint_xmax, interval_caps, level_crossings
from planner.types import JointPlan, PathSegment
from robot.model import RobotModel

__all__ = ["Kinematics", "Problem", "Rows", "build_problem", "kinematics", "point_data"]


class Rows(NamedTuple):
    """The constraint rows at gridpoints (one row per gridpoint, rows in the order of the
    ``(pid, s)`` asked for): ``qs`` = ``q'``, ``qss`` = ``q''`` (n, 6); the torque rows
    ``ta``, ``tb``, ``tc`` (``a``, ``b``, ``c``, (n, 6)); the TCP acceleration rows
    ``tcp_ps`` = ``p'``, ``tcp_pss`` = ``p''`` (n, 3; zero off paint); ``x_tcp``, the
    zones' TCP speed bound on ``x`` (n,); ``paint`` (n,), whether a painting segment is on
    either side."""

    qs: np.ndarray
    qss: np.ndarray
    ta: np.ndarray
    tb: np.ndarray
    tc: np.ndarray
    tcp_ps: np.ndarray
    tcp_pss: np.ndarray
    x_tcp: np.ndarray
    paint: np.ndarray

    def take(self, src: np.ndarray, fresh: Rows, compiled: bool) -> Rows:
        """Rows ``self[src[i]]``, and where ``src[i] < 0`` the next row of ``fresh``
        (``compiled``: one compiled pass per array)."""
        if compiled:
            loop = kernels.compiled(_gather_loop)
            return Rows(*(
                loop(np.ascontiguousarray(a.reshape(len(a), -1)), src,
                     np.ascontiguousarray(b.reshape(len(b), -1))).reshape(len(src), *a.shape[1:])
                for a, b in zip(self, fresh, strict=True)
            ))  # fmt: skip
        at = np.where(src >= 0, src, len(self.qs) + np.cumsum(src < 0) - 1)
        return Rows(*(np.concatenate((a, b))[at] for a, b in zip(self, fresh, strict=True)))


def _gather_loop(old, src, fresh):
    """:meth:`Rows.take` of one array (2-D), compiled."""
    out = np.empty((len(src), old.shape[1]), dtype=old.dtype)
    k = 0
    for i in range(len(src)):
        if src[i] >= 0:
            out[i, :] = old[src[i], :]
        else:
            out[i, :] = fresh[k, :]
            k += 1
    return out


class Kinematics(NamedTuple):
    """What a solver computes at gridpoints ``s`` of problems ``pid``: ``q'``, ``q''``
    (n, 6); the knot interval of each (a point on a knot counted to the ``right`` one and
    to the ``left`` one); and :func:`planner.retime.dynamics.path_dynamics`' ``(p, p', p'',
    a, b, c)``."""

    qs: np.ndarray
    qss: np.ndarray
    right: np.ndarray
    left: np.ndarray
    dynamics: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Problem:
    """The rest-to-rest TOPP-RA problems of a plan's moving pieces.

    Attributes:
        pieces: every piece of the plan, in order; ``index``: each problem's position there.
        segments: per problem, the piece as a segment (kind and stroke of its first
            segment); ``paths``: its spline; ``press``: its press flags at the knots.
        table: the problems' splines; ``owner``: the plan segment of each knot interval
            (rows as ``table.coef``).
        grid, grid_off: the first grids (problem ``p``'s at ``grid_off[p] : grid_off[p+1]``).
        static: the profiles of the pieces that do not move, by position in ``pieces``.
        zones, robot, chain, settings: what the rows are computed from.
        compiled: the kinematics and dynamics by the compiled kernels (the spline by
            Horner's rule, the chain's RNEA) or by scipy and pinocchio
            (:func:`kinematics`).
    """

    pieces: list[Piece]
    index: np.ndarray
    segments: list[PathSegment]
    paths: list[Spline]
    press: list[np.ndarray]
    table: SplineTable
    owner: np.ndarray
    grid: np.ndarray
    grid_off: np.ndarray
    static: dict[int, SegmentProfile]
    zones: PlanZones
    robot: RobotModel
    chain: Chain
    settings: RetimeSettings
    compiled: bool

    def __len__(self) -> int:
        return len(self.paths)

    def owners(self, p: int) -> np.ndarray:
        """The plan segment of each knot interval of problem ``p``."""
        off = self.table.knot_off
        return self.owner[off[p] - p : off[p + 1] - p - 1]


def _setup(
    pieces: list[Piece], plan: JointPlan
) -> tuple[
    list[tuple[int, PathSegment, Spline, np.ndarray, np.ndarray, np.ndarray]],
    dict[int, SegmentProfile],
]:
    """Each moving piece as ``(position, segment, spline, press at knots, owner per knot
    interval, TCP at knots)``, and the static profiles of the others; the array work over
    all pieces at once (row norms, comparisons and ORs are per row: the values of one
    piece alone)."""
    sizes = np.array([len(p.q) for p in pieces])
    first = np.concatenate(([0], np.cumsum(sizes)))
    Q = np.concatenate([p.q for p in pieces])
    keep = np.concatenate(([True], np.linalg.norm(np.diff(Q, axis=0), axis=1) > DUPLICATE_STEP))
    keep[first[:-1]] = True  # (a piece's first waypoint; the steps across pieces unused)
    group = np.cumsum(keep) - 1  # knot of each waypoint, numbered over all pieces
    press = np.zeros(int(group[-1]) + 1, dtype=bool)
    np.logical_or.at(press, group, np.concatenate([p.press for p in pieces]))
    kfirst = group[first[:-1]]
    moving, static = [], {}
    for j, piece in enumerate(pieces):
        path, knots, _ = piece.spline or joint_path(piece.q)
        kp = keep[int(first[j]) : int(first[j + 1])]
        owner0 = int(piece.owner[0])
        seg0 = plan.segments[owner0]
        seg = PathSegment(seg0.kind, seg0.stroke, piece.q, piece.tcp, piece.press)
        pk = press[int(kfirst[j]) : int(kfirst[j]) + len(knots)]
        if path is None:
            static[j] = static_profile(seg, knots, pk, owner0)
        else:
            moving.append((j, seg, path, pk, piece.owner[kp[1:]], piece.tcp[kp]))
    return moving, static


def build_problem(
    pieces: list[Piece],
    plan: JointPlan,
    robot: RobotModel,
    settings: RetimeSettings,
    compiled: bool,
    chain: Chain | None = None,
) -> Problem:
    """The problems of ``pieces`` (:func:`planner.retime.pieces.plan_pieces` of ``plan``):
    the grid's speed cap per knot interval (:func:`planner.retime.zones.interval_caps`),
    the zones' ends as extra gridpoints (the paper and the contact zone's top) and the
    first grids (:func:`planner.retime.grid.first_grids`; ``compiled``: its kernel)."""
    zones = PlanZones.of(plan)
    moving, static = _setup(pieces, plan)
    chain = chain or Chain.of(robot)
    if not moving:
        empty = SplineTable(np.zeros(0), np.zeros(1, dtype=np.int64), np.zeros((0, 4, 6)))
        z = np.zeros(0)
        return Problem(pieces, np.zeros(0, dtype=np.int64), [], [], [], empty, z.astype(int), z,
                       np.zeros(1, dtype=np.int64), static, zones, robot, chain, settings,
                       compiled)  # fmt: skip
    paths = [m[2] for m in moving]
    table = SplineTable.of(paths)
    own = np.concatenate([m[4] for m in moving])
    n_iv = np.array([len(m[4]) for m in moving])
    piece_of = np.repeat(np.arange(len(moving)), n_iv)
    lo = np.arange(len(own)) + piece_of  # knot interval row -> its first knot
    tk = np.concatenate([m[5] for m in moving])  # (one row per knot)
    h0 = zones.heights(tk[lo], own)
    h1 = zones.heights(tk[lo + 1], own)
    kind = zones.kinds[own]
    knots = table.knots
    cap = interval_caps(
        zones, tk[lo + 1] - tk[lo], knots[lo + 1] - knots[lo], kind, h0, h1, settings
    )
    levels, lev_piece = level_crossings(
        knots[lo], knots[lo + 1], h0, h1, piece_of, (0.0, settings.contact_zone)
    )
    lev_off = np.searchsorted(lev_piece, np.arange(len(moving) + 1))
    v_lim, a_lim, _ = settings.limits(robot)
    grid, grid_off = first_grids(
        settings.grid, table, (v_lim, a_lim), cap, levels, lev_off, compiled
    )
    return Problem(
        pieces, np.array([m[0] for m in moving], dtype=np.int64), [m[1] for m in moving], paths,
        [m[3] for m in moving], table, own, grid, grid_off, static, zones, robot, chain, settings,
        compiled,
    )  # fmt: skip


def kinematics(problem: Problem, pid: np.ndarray, s: np.ndarray) -> Kinematics:
    """:class:`Kinematics` at gridpoints ``s`` of problems ``pid``: compiled (Horner's rule,
    :func:`planner.retime.dynamics.path_dynamics`), or each path's scipy spline and
    pinocchio (:func:`planner.retime.dynamics.path_dynamics_pinocchio`), per
    ``problem.compiled``. Pointwise: a point's values do not depend on the others asked."""
    if problem.compiled:
        q, qs, qss, right, left = evaluate(problem.table, pid, s, compiled=True)
        return Kinematics(qs, qss, right, left,
                          path_dynamics(problem.chain, q, qs, qss, compiled=True))  # fmt: skip
    n = len(s)
    q, qs, qss = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    right, left = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    for p in np.unique(pid).tolist():
        at = np.flatnonzero(pid == p)
        path, x = problem.paths[p], s[at]
        q[at], qs[at], qss[at] = path(x), path(x, 1), path(x, 2)
        last = len(path.knots) - 2
        right[at] = np.clip(np.searchsorted(path.knots, x, side="right") - 1, 0, last)
        left[at] = np.clip(np.searchsorted(path.knots, x, side="left") - 1, 0, last)
    return Kinematics(qs, qss, right, left, path_dynamics_pinocchio(problem.robot, q, qs, qss))


def point_data(problem: Problem, pid: np.ndarray, s: np.ndarray) -> Rows:
    """The constraint rows (:class:`Rows`) at gridpoints ``s`` [rad] of problems ``pid``
    (:func:`kinematics`): the TCP rows on painted gridpoints (a painting segment on either
    side), the zones' TCP speed bound of the lower side."""
    kin = kinematics(problem, pid, s)
    p, ps, pss, ta, tb, tc = kin.dynamics
    row0 = problem.table.knot_off[:-1] - np.arange(len(problem))
    own_r, own_l = problem.owner[row0[pid] + kin.right], problem.owner[row0[pid] + kin.left]
    zones = problem.zones
    k_r, k_l = zones.kinds[own_r], zones.kinds[own_l]
    paint = (k_r == "paint") | (k_l == "paint")
    sides = ((k_r, zones.heights(p, own_r)), (k_l, zones.heights(p, own_l)))
    x_tcp = gridpoint_xmax(zones, ps, sides, problem.settings)
    tcp_ps, tcp_pss = np.where(paint[:, None], ps, 0.0), np.where(paint[:, None], pss, 0.0)
    return Rows(kin.qs, kin.qss, ta, tb, tc, tcp_ps, tcp_pss, x_tcp, paint)
