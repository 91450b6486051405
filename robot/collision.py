"""Collision model with python-fcl: link capsules, the brush, and the cell's obstacles.

Capsule-capsule distances are exact (fcl's closed form); capsule-box and -cylinder ones come
from GJK (micrometres). Each query returns, per pair,
the distance, the witness points (base frame) and the unit normal from object ``a`` to
object ``b``, so that the planner can build velocity dampers
``d_dot = n^T (J_b(p_b) - J_a(p_a)) qd``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import fcl
import numpy as np
import pinocchio as pin

from robot import irb120
from robot.cell import Box, Cell
from robot.kinematics import fk_all
from robot.model import RobotModel

#: What fcl's unsigned distance returns for overlapping shapes it has no closed form for.
_OVERLAP_SENTINEL = -1.0

#: Upper bounds [m] on the distance of any point carried by joint j from axis j, from the
#: chain lengths (IRB120.md) with a brush up to :data:`LEVER_BRUSH` long: axes 1-2 reach the
#: brush tip over 0.27 + 0.31 + 0.072 + 0.15 m; axis 3 over 0.31 + 0.072 + 0.15 m; axes 4-5
#: over 0.072 + 0.15 m; axis 6 carries the brush along itself (its capsule radius and the
#: flange disc). Rounded up; a test checks them on random motions. So a point on an object
#: carried by joints 1..k moves at most ``sum_{j<=k} R_j |q'_j - q_j|`` between any ``q`` and
#: ``q'`` (turn one joint at a time: a turn by ``t`` about axis j moves a point at distance
#: ``r <= R_j`` from it by ``2 r sin(t / 2) <= R_j |t|``; then the triangle inequality).
LEVER_ARMS = np.array([0.85, 0.85, 0.56, 0.25, 0.25, 0.05])
#: Brush length [m] :data:`LEVER_ARMS` covers (see :func:`lever_arms` for longer brushes).
LEVER_BRUSH = 0.15


def closing_bound(
    dq: np.ndarray, lever: np.ndarray, chain_a: np.ndarray, chain_b: np.ndarray
) -> np.ndarray:
    """How far the distance of pairs can change [m] between ``q`` and ``q + dq``:
    ``B = sum_{min(k_a, k_b) < j <= max(k_a, k_b)} R_j |dq_j|`` per pair, ``k_a``, ``k_b``
    (``chain_a``, ``chain_b``) the joints carrying each side (0: fixed). Joints carrying
    both sides move them together (the distance is invariant under a common rigid motion);
    in the frame of the shorter chain's last link only joints above it move the other side,
    each point by at most its lever arm ``R_j = lever[j-1]`` times the turn. ``dq``: (6,)
    or (pairs, 6) (a row per pair)."""
    moved = np.abs(dq) * lever
    cum = np.concatenate([np.zeros((*moved.shape[:-1], 1)), np.cumsum(moved, axis=-1)], axis=-1)
    if cum.ndim == 1:
        return np.abs(cum[chain_a] - cum[chain_b])
    rows = np.arange(len(cum))
    return np.abs(cum[rows, chain_a] - cum[rows, chain_b])


def closing_weights(lever: np.ndarray, chain_a: np.ndarray, chain_b: np.ndarray) -> np.ndarray:
    """:func:`closing_bound` as weights ``W`` (pairs, 6): ``B_p = sum_j W_pj |dq_j|``, with
    ``W_pj = R_j`` for the joints between the pair's two chains, else 0 (one product and a
    sum per query instead of a cumulative sum and two look-ups)."""
    j = np.arange(1, 7)
    lo = np.minimum(chain_a, chain_b)[:, None]
    hi = np.maximum(chain_a, chain_b)[:, None]
    return np.where((j > lo) & (j <= hi), lever, 0.0)


def lever_arms(brush_length: float) -> np.ndarray:
    """:data:`LEVER_ARMS` for a brush ``brush_length`` [m] long: a longer brush moves its
    tip further from axes 1..5 by the excess length (triangle inequality)."""
    return LEVER_ARMS + np.array([1, 1, 1, 1, 1, 0]) * max(brush_length - LEVER_BRUSH, 0.0)


@dataclass(frozen=True)
class PairDistance:
    """Distance between two collision objects at one configuration.

    Attributes:
        a, b: object names (links like ``link_3``, ``brush``, or cell objects like ``pot_0``).
        distance: signed distance [m]; negative when the shapes overlap.
        point_a, point_b: witness points in the base frame [m].
        normal: unit vector from ``a`` toward ``b`` (base frame); the direction in which
            the distance grows when ``b`` moves.
    """

    a: str
    b: str
    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation matrix whose z axis is the unit vector ``direction`` (the identity for
    a zero vector: a capsule of no length is a sphere, any axis will do; a NaN rotation
    makes fcl's signed distance query crash the process).

    Raises:
        ValueError: ``direction`` is not finite.
    """
    norm = float(np.linalg.norm(direction))
    if not np.isfinite(norm):
        raise ValueError(f"axis direction is not finite: {direction}")
    if norm < 1e-12:
        return np.eye(3)
    z = direction / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _capsule_shape(radius: float, p0: np.ndarray, p1: np.ndarray) -> tuple[fcl.Capsule, np.ndarray]:
    """An fcl capsule (along its local z, centred) and its pose in the carrying frame."""
    axis = p1 - p0
    T = np.eye(4)
    T[:3, :3] = _z_to(axis)
    T[:3, 3] = (p0 + p1) / 2
    return fcl.Capsule(radius, float(np.linalg.norm(axis))), T


@dataclass
class _Body:
    name: str
    frame_id: int  # pinocchio frame carrying the shape (-1: fixed in the base frame)
    frame_T_shape: np.ndarray
    obj: fcl.CollisionObject
    shape: fcl.CollisionGeometry


#: Pairs of the SRDF list that the conservative capsules cannot check: link 2's and link 4's
#: capsules overlap over the whole q3 >= 0 half of the datasheet range, the calibration pose
#: included, where the real arm is free (the joint-3 range keeps the real forearm off the
#: upper arm). A test shows the overlap at q = 0.
EXCLUDED_PAIRS: tuple[tuple[str, str], ...] = (("link_2", "link_4"),)


def _moving_bodies(robot: RobotModel, cell: Cell) -> tuple[list[_Body], _Body]:
    """The arm's bodies (links 1-5 as capsules, link 6 the flange disc, the brush) and,
    apart, the free bristles (checked against obstacles only)."""
    model = robot.model
    moving: list[_Body] = []
    for name in irb120.LINK_NAMES[1:6]:
        cap = irb120.LINK_CAPSULES[name]
        shape, T = _capsule_shape(cap.radius, np.array(cap.p0, float), np.array(cap.p1, float))
        moving.append(_Body(name, model.getFrameId(name), T, fcl.CollisionObject(shape), shape))
    # Link 6: a disc at the flange, axis along link_6 x, from the flange face inward.
    T6 = np.eye(4)
    T6[:3, :3] = _z_to(np.array([1.0, 0.0, 0.0]))
    T6[:3, 3] = [-irb120.FLANGE_DISC_THICKNESS / 2, 0.0, 0.0]
    disc = fcl.Cylinder(irb120.FLANGE_DISC_RADIUS, irb120.FLANGE_DISC_THICKNESS)
    moving.append(_Body("link_6", model.getFrameId("link_6"), T6, fcl.CollisionObject(disc), disc))
    b0, b1 = cell.brush.capsule_segment
    shape, T = _capsule_shape(cell.brush.radius, b0, b1)
    moving.append(_Body("brush", model.getFrameId("flange"), T, fcl.CollisionObject(shape), shape))
    # The free bristles: against obstacles only (they touch the canvas, table and paint).
    c0, c1 = cell.brush.bristle_segment
    shape, T = _capsule_shape(cell.brush.bristle_radius, c0, c1)
    bristles = _Body("bristles", model.getFrameId("flange"), T, fcl.CollisionObject(shape), shape)
    return moving, bristles


class CollisionModel:
    """Collision objects of the arm and cell, and the pairs that are checked.

    Pairs: the self pairs of ``irb120.SELF_COLLISION_PAIRS``, the brush against links
    base..4, every moving part (links 2..6, brush) against every cell object (table,
    canvas board, pots, obstacles), and the free bristles against the obstacles. Link 1's
    capsule lies on axis 1, so its distance to anything fixed is constant: those pairs (and
    the base's) are computed once and still reported. The base stands on the table, so that
    pair is left out.
    """

    def __init__(self, robot: RobotModel, cell: Cell) -> None:
        self.robot = robot
        self.cell = cell
        # Unsigned requests take fcl's closed-form capsule-capsule path (exact); GJK with
        # signed distance errs by up to ~7e-5 m there. The unsigned query returns the sentinel
        # -1 for overlapping pairs without a closed form: those are re-queried signed.
        self._request = fcl.DistanceRequest(enable_nearest_points=True)
        self._signed = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        moving, bristles = _moving_bodies(robot, cell)
        self.moving = moving + [bristles]

        base_cap = irb120.LINK_CAPSULES["base"]
        shape, T = _capsule_shape(
            base_cap.radius, np.array(base_cap.p0, float), np.array(base_cap.p1, float)
        )
        self.base = _Body("base", -1, T, fcl.CollisionObject(shape, _transform(T)), shape)
        self.environment = [_static_body(n, s, T) for n, s, T in _cell_shapes(cell)]

        by_name = {b.name: b for b in self.moving}
        by_name["base"] = self.base
        self._bodies = by_name
        pairs: list[tuple[str, str]] = [
            p for p in irb120.SELF_COLLISION_PAIRS if p not in EXCLUDED_PAIRS
        ]
        pairs += [(link, "brush") for link in irb120.TOOL_COLLISION_LINKS]
        self.self_pairs = pairs
        self.env_pairs = [(b.name, e.name) for b in moving[1:] for e in self.environment]
        self.env_pairs += [("bristles", o.name) for o in cell.obstacles if _above_canvas(o, cell)]
        # Constant pairs: link_1 (on axis 1) and the fixed base against the cell.
        self._constant: list[PairDistance] = []
        link1 = by_name["link_1"]
        pin_fk = fk_all(robot, np.zeros(robot.nq), [link1.frame_id])[0]
        link1.obj.setTransform(_transform(pin_fk @ link1.frame_T_shape))
        for e in self.environment:
            self._constant.append(self._distance(link1.obj, "link_1", e.obj, e.name))
            if e.name != "table":
                self._constant.append(self._distance(self.base.obj, "base", e.obj, e.name))
        self._frame_M_shape = [pin.SE3(b.frame_T_shape) for b in self.moving]
        self._moving_index = {b.name: i for i, b in enumerate(self.moving)}
        env_by_name = {e.name: e for e in self.environment}
        self._self_objs = [(by_name[a].obj, by_name[b].obj) for a, b in self.self_pairs]
        self._env_objs = [(by_name[a].obj, env_by_name[b].obj) for a, b in self.env_pairs]
        self._live = self._self_objs + self._env_objs
        # Candidate subsets repeat from one QP step to the next: cache their object lists.
        self._subset_cache: dict[bytes, tuple[list, list, list[int]]] = {}
        self._live_names = self.self_pairs + self.env_pairs
        # Per live pair: the moving objects (indices into self.moving) it involves.
        self._live_movers = [
            {self._moving_index[n] for n in pair if n in self._moving_index}
            for pair in self._live_names
        ]
        self.lever_arms = lever_arms(cell.brush.length)
        # Joints carrying each side of every pair :meth:`query` reports (constants: none).
        every = self.pair_names
        self._chain_a = np.array([self.joint_count(a) for a, _ in every])
        self._chain_b = np.array([self.joint_count(b) for _, b in every])
        #: :func:`closing_weights` of every pair of :meth:`query` (live pairs first).
        self.closing_weights = closing_weights(self.lever_arms, self._chain_a, self._chain_b)
        #: Rows and pairs :meth:`first_closer` queried exactly (counters).
        self.sweep_queries = 0
        self.sweep_pairs = 0

    @property
    def pair_names(self) -> list[tuple[str, str]]:
        """Every checked pair, in the order :meth:`distances` reports them."""
        return self.self_pairs + self.env_pairs + [(d.a, d.b) for d in self._constant]

    @property
    def live_pair_names(self) -> list[tuple[str, str]]:
        """The pairs whose distance changes with ``q`` (indices for :meth:`query_pairs`)."""
        return self.self_pairs + self.env_pairs

    def joint_count(self, name: str) -> int:
        """How many joints carry object ``name`` (0 for the base and the cell)."""
        if name.startswith("link_"):
            return int(name[5:])
        return 6 if name in ("brush", "bristles") else 0

    def query_pairs(
        self, q: np.ndarray, indices: np.ndarray, data: pin.Data | None = None
    ) -> Distances:
        """Distances of the live pairs ``indices`` (into :attr:`live_pair_names`) at ``q``,
        moving only the objects those pairs involve.

        ``data``: pinocchio data that holds the joint placements at ``q`` (e.g. a planner
        configuration's own, after ``pin.computeJointJacobians``), so forward kinematics is
        not redone; None computes them in the robot's data.
        """
        key = indices.tobytes() if isinstance(indices, np.ndarray) else bytes(str(indices), "ascii")
        plan = self._subset_cache.get(key)
        if plan is None:
            idx = [int(k) for k in indices]
            needed = sorted(set().union(*(self._live_movers[k] for k in idx))) if idx else []
            plan = ([self._live[k] for k in idx], [self._live_names[k] for k in idx], needed)
            if len(self._subset_cache) > 256:
                self._subset_cache.clear()
            self._subset_cache[key] = plan
        pairs, names, needed = plan
        if needed:
            model = self.robot.model
            if data is None:
                data = self.robot.data
                pin.forwardKinematics(model, data, q)
            for i in needed:
                body = self.moving[i]
                M = pin.updateFramePlacement(model, data, body.frame_id) * self._frame_M_shape[i]
                body.obj.setTransform(fcl.Transform(M.rotation, M.translation))
        return self._run(pairs, names, False)

    def brush_clearance(self, base_T_flange: np.ndarray) -> float:
        """Smallest distance [m] from the brush, flange at ``base_T_flange``, to the cell's
        objects. The brush is symmetric about the flange axis, so this depends on the TCP
        position and axis alone: one query screens every branch and spin of a pose."""
        body = self._bodies["brush"]
        body.obj.setTransform(_transform(base_T_flange @ body.frame_T_shape))
        # Distances only (no witness points or normals): the same values as _distance.
        return float(
            self._run([(body.obj, e.obj) for e in self.environment], [], False).distance.min()
        )

    def object_frame(self, name: str) -> int:
        """Pinocchio frame id carrying object ``name`` (-1 for anything fixed)."""
        body = self._bodies.get(name)
        return body.frame_id if body is not None else -1

    def update(self, q: np.ndarray) -> None:
        """Move the arm's objects to configuration ``q`` (one kinematics pass)."""
        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, q)
        for body, frame_M_shape in zip(self.moving, self._frame_M_shape, strict=True):
            M = pin.updateFramePlacement(model, data, body.frame_id) * frame_M_shape
            body.obj.setTransform(fcl.Transform(M.rotation, M.translation))

    def query(
        self, q: np.ndarray, self_collision: bool = True, environment: bool = True
    ) -> Distances:
        """Distances of every checked pair at ``q``, as arrays (see :class:`Distances`)."""
        self.update(q)
        pairs = self._self_objs if self_collision else []
        names = self.self_pairs if self_collision else []
        if environment:
            pairs, names = pairs + self._env_objs, names + self.env_pairs
        return self._run(pairs, names, environment)

    def _run(
        self,
        pairs: list[tuple[fcl.CollisionObject, fcl.CollisionObject]],
        names: list[tuple[str, str]],
        with_constant: bool,
    ) -> Distances:
        request, signed, distance = self._request, self._signed, fcl.distance
        dists: list[float] = []
        points: list[list[np.ndarray]] = []
        for oa, ob in pairs:
            result = fcl.DistanceResult()
            dk = distance(oa, ob, request, result)
            if dk == _OVERLAP_SENTINEL:
                result = fcl.DistanceResult()
                dk = distance(oa, ob, signed, result)
            dists.append(dk)
            points.append(result.nearest_points)
        if with_constant and self._constant:
            names = names + [(c.a, c.b) for c in self._constant]
            dists += [c.distance for c in self._constant]
            points += [[c.point_a, c.point_b] for c in self._constant]
        return Distances(names, np.array(dists), points)

    def first_closer(
        self,
        qs: np.ndarray,
        threshold: float,
        extra: Callable[[np.ndarray], float] | None = None,
    ) -> int:
        """Index of the first row of ``qs`` (m, 6) at which some pair of :meth:`query` is
        closer than ``threshold`` [m], or ``extra(q) < 0``; ``m`` when none is.

        The same answer as querying every pair at every row, with fewer exact queries
        (conservative advancement, per pair): each pair keeps the row ``i`` of its last
        exact query and its distance ``d_p`` there; at row ``k`` it is proven to keep
        ``threshold`` when the bound on how far its two objects can have closed since
        (:func:`closing_bound` of ``q_k - q_i``, by :attr:`closing_weights`) is below
        ``d_p - threshold``; only the pairs not proven are queried. ``extra`` (a margin
        that a point on the brush can change by no more than its own displacement, e.g. a
        tip height) is advanced the same way with ``k = 6``. This bounds the rows
        themselves, not the motion between them.
        """
        qs = np.asarray(qs, dtype=float)
        m = len(qs)
        if m == 0:
            return 0
        if self._constant and min(c.distance for c in self._constant) < threshold:
            return 0
        R = self.lever_arms
        n = len(self._live)
        W = self.closing_weights[:n]
        q_last = np.full((n, 6), np.nan)  # NaN: never queried, so not proven
        margin = np.full(n, -np.inf)
        q_extra, e_margin = np.full(6, np.nan), -np.inf
        for k in range(m):
            q = qs[k]
            # NaN (never queried) compares False: due.
            due = np.flatnonzero(~((np.abs(q - q_last) * W).sum(axis=1) < margin))
            if len(due):
                self.sweep_queries += 1
                self.sweep_pairs += len(due)
                d = self.query_pairs(q, due).distance - threshold
                if float(d.min()) < 0.0:
                    return k
                q_last[due] = q
                margin[due] = d
            if extra is not None and not float(np.abs(q - q_extra) @ R) < e_margin:
                e_margin = float(extra(q))
                if e_margin < 0.0:
                    return k
                q_extra = q
        return m

    def distances(
        self, q: np.ndarray, self_collision: bool = True, environment: bool = True
    ) -> list[PairDistance]:
        """Distances of every checked pair at ``q``, one record per pair."""
        return self.query(q, self_collision, environment).pairs()

    def min_distance(self, q: np.ndarray) -> PairDistance:
        """The closest pair at ``q``."""
        res = self.query(q)
        return res.pair(int(np.argmin(res.distance)))

    def collisions(self, q: np.ndarray, margin: float = 0.0) -> list[PairDistance]:
        """Pairs closer than ``margin`` [m] at ``q`` (overlapping ones for ``margin = 0``)."""
        res = self.query(q)
        return [res.pair(int(k)) for k in np.flatnonzero(res.distance <= margin)]

    def _distance(
        self, oa: fcl.CollisionObject, a: str, ob: fcl.CollisionObject, b: str
    ) -> PairDistance:
        result = fcl.DistanceResult()
        d = np.array([fcl.distance(oa, ob, self._request, result)])
        if d[0] == _OVERLAP_SENTINEL:
            result = fcl.DistanceResult()
            d[0] = fcl.distance(oa, ob, self._signed, result)
        pa = np.asarray(result.nearest_points[0], dtype=float)[None]
        pb = np.asarray(result.nearest_points[1], dtype=float)[None]
        return PairDistance(a, b, float(d[0]), pa[0], pb[0], _normals(d, pa, pb)[0])


class Distances:
    """One distance query: per pair ``k``, ``names[k] = (a, b)``, ``distance[k]`` [m], and
    (computed on first use) witness points ``point_a[k]``, ``point_b[k]`` and the unit
    ``normal[k]`` from a to b, all in the base frame."""

    def __init__(
        self, names: list[tuple[str, str]], distance: np.ndarray, points: list[list[np.ndarray]]
    ) -> None:
        self.names = names
        self.distance = distance
        self._points = points

    @cached_property
    def _witness(self) -> np.ndarray:
        return np.array(self._points, dtype=float).reshape(len(self.names), 2, 3)

    @property
    def point_a(self) -> np.ndarray:
        return self._witness[:, 0]

    @property
    def point_b(self) -> np.ndarray:
        return self._witness[:, 1]

    @cached_property
    def normal(self) -> np.ndarray:
        return _normals(self.distance, self.point_a, self.point_b)

    def witness(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Witness points of pair ``k`` (a's, b's) without building the full arrays."""
        pa, pb = self._points[k]
        return pa, pb

    def pair(self, k: int) -> PairDistance:
        a, b = self.names[k]
        return PairDistance(
            a, b, float(self.distance[k]), self.point_a[k], self.point_b[k], self.normal[k]
        )

    def pairs(self) -> list[PairDistance]:
        return [self.pair(k) for k in range(len(self.names))]


def _normals(d: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Unit normals a -> b from witness points; overlapping pairs' points have crossed."""
    diff = pb - pa
    norm = np.linalg.norm(diff, axis=1)
    sign = np.where(d >= 0, 1.0, -1.0)
    n = diff * (sign / np.maximum(norm, 1e-12))[:, None]
    # Touching pairs (coincident witness points) get no direction: left as zeros.
    n[norm <= 1e-9] = 0.0
    return n


def _transform(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _static_body(name: str, shape: fcl.CollisionGeometry, T: np.ndarray) -> _Body:
    return _Body(name, -1, T, fcl.CollisionObject(shape, _transform(T)), shape)


def _above_canvas(box: Box, cell: Cell) -> bool:
    """Whether part of ``box`` lies in front of the painted surface (canvas z > 0). The
    bristles press on the paper and never pass it: a box wholly behind it (an easel's board)
    is no obstacle to them."""
    corners = np.array(box.center) + np.array(box.size) / 2 * np.array(
        [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    )
    T = cell.base_T_canvas
    return bool(((corners - T[:3, 3]) @ T[:3, 2]).max() > 1e-9)


def _cell_shapes(cell: Cell) -> list[tuple[str, fcl.CollisionGeometry, np.ndarray]]:
    """The cell's fixed objects as (name, fcl shape, base_T_shape)."""
    shapes: list[tuple[str, fcl.CollisionGeometry, np.ndarray]] = []
    t = cell.table
    T = np.eye(4)
    T[:3, 3] = t.center
    shapes.append(("table", fcl.Box(*t.size), T))
    c = cell.canvas
    # The board: the canvas rectangle, ``board_thickness`` deep behind the painted surface.
    canvas_T_board = np.eye(4)
    canvas_T_board[:3, 3] = [c.width / 2, c.height / 2, -c.board_thickness / 2]
    shapes.append(
        ("canvas", fcl.Box(c.width, c.height, c.board_thickness), c.base_T_canvas @ canvas_T_board)
    )
    for i, pot in enumerate(cell.pots):
        T = np.eye(4)
        T[:3, 3] = [pot.base[0], pot.base[1], pot.base[2] + pot.height / 2]
        shapes.append((f"pot_{i}", fcl.Cylinder(pot.radius, pot.height), T))
    for o in cell.obstacles:
        T = np.eye(4)
        T[:3, 3] = o.center
        shapes.append((o.name, fcl.Box(*o.size), T))
    return shapes
