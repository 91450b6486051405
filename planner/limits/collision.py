"""Collision avoidance as velocity dampers on the pairs that are close.

For a pair (a, b) at distance ``d`` with witness points ``p_a``, ``p_b`` and unit normal
``n`` (a -> b), the distance rate is ``d_dot = n^T (J_b(p_b) - J_a(p_a)) qd``. The damper

    -n^T (J_b - J_a) dq <= gain * (d - d_safe)

lets the gap shrink by at most a fraction ``gain`` of its excess per step (Faverjon and
Tournassoud's velocity damper). Only pairs closer than ``influence`` get a row.

Exact distances are expensive (python-fcl, ~2 us a pair), so each pair keeps the distance
and configuration of its last exact query and a conservative bound on how far it can have
closed since: a point on an object carried by joints 1..k moves at most
``sum_{j<=k} R_j |q_j - q_j'|`` where ``R_j`` bounds the distance of any point carried by
joint j from its axis (:data:`LEVER_ARMS`). Pairs whose bound stays beyond ``influence``
are not queried.
"""

from __future__ import annotations

import numpy as np

from planner.configuration import Configuration
from planner.limits.limit import Constraint
from robot.collision import CollisionModel, Distances

#: Upper bounds [m] on the distance of any point carried by joint j from axis j, from the
#: chain lengths (IRB120.md) with a brush up to 0.15 m: axes 1-2 reach the brush tip over
#: 0.27 + 0.31 + 0.072 + 0.15 m; axis 3 over 0.31 + 0.072 + 0.15 m; axes 4-5 over
#: 0.072 + 0.15 m; axis 6 carries the brush along itself (its capsule radius and the flange
#: disc). Rounded up; a test checks them on random motions.
LEVER_ARMS = np.array([0.85, 0.85, 0.56, 0.25, 0.25, 0.05])


class CollisionDamper:
    """Velocity-damper rows for every live collision pair that may be within ``influence``."""

    def __init__(
        self, collision: CollisionModel, d_safe: float, influence: float, gain: float
    ) -> None:
        self.collision = collision
        self.d_safe = d_safe
        self.influence = influence
        self.gain = gain
        names = collision.live_pair_names
        self.names = names
        self._n = len(names)
        # Number of joints carrying each side of each pair (0 for fixed objects).
        chain = collision.joint_count
        self._ka = np.array([chain(a) for a, _ in names])
        self._kb = np.array([chain(b) for _, b in names])
        self._q_last = np.full((self._n, 6), np.nan)
        self._d_last = np.full(self._n, -np.inf)
        self._rows = np.arange(self._n)
        self.exact_queries = 0

    def reset(self) -> None:
        """Forget every distance (the next step queries all pairs)."""
        self._q_last[:] = np.nan
        self._d_last[:] = -np.inf

    def _candidates(self, q: np.ndarray) -> np.ndarray:
        """Pairs whose distance may be below ``influence`` at ``q``.

        ``d(q) >= d(q') - sum_{j<=k_a} R_j |dq_j| - sum_{j<=k_b} R_j |dq_j|`` for the last exact
        query at ``q'``; one vectorised pass over all pairs (about 10 us).
        """
        moved = np.abs(q - self._q_last) * LEVER_ARMS
        cum = np.concatenate([np.zeros((self._n, 1)), np.cumsum(moved, axis=1)], axis=1)
        bound = self._d_last - (cum[self._rows, self._ka] + cum[self._rows, self._kb])
        # NaN (never queried) compares False: those are candidates too.
        return np.flatnonzero(~(bound > self.influence))

    def distances(
        self, q: np.ndarray, kinematics_done: bool = False
    ) -> tuple[np.ndarray, Distances]:
        """Exact distances of the candidate pairs (indices into ``names``, Distances)."""
        idx = self._candidates(q)
        res = self.collision.query_pairs(q, idx, kinematics_done)
        self._q_last[idx] = q
        self._d_last[idx] = res.distance
        self.exact_queries += len(idx)
        return idx, res

    def compute_constraint(self, configuration: Configuration) -> Constraint:
        # The configuration has just computed the joint placements at q.
        _, res = self.distances(configuration.q, kinematics_done=True)
        d = res.distance
        near = np.flatnonzero(d < self.influence)
        if len(near) == 0:
            return _EMPTY
        witness = np.array([res.witness(int(k)) for k in near], dtype=float)  # (m, 2, 3)
        pa, pb = witness[:, 0], witness[:, 1]
        diff = pb - pa
        norm = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        keep = norm >= 1e-9  # touching pairs give no direction to damp along
        if not keep.all():
            near, pa, pb, diff, norm = near[keep], pa[keep], pb[keep], diff[keep], norm[keep]
            if len(near) == 0:
                return _EMPTY
        # Overlapping pairs report crossed witness points: keep n pointing a -> b.
        n = diff * (np.where(d[near] >= 0.0, 1.0, -1.0) / norm)[:, None]
        names = tuple(res.names[k] for k in near)
        G = np.zeros((len(near), 6))
        frame = self.collision.object_frame
        # d_dot = n^T (v_b(p_b) - v_a(p_a)); for a point p on frame f,
        # n^T v(p) = [n; (p - o_f) x n]^T J_f qd. Rows sharing a frame go in one product.
        for side, points, sign in ((1, pb, -1.0), (0, pa, 1.0)):
            frames = np.array([frame(pair[side]) for pair in names])
            for f in np.unique(frames):
                if f < 0:
                    continue  # fixed objects do not move
                rows = np.flatnonzero(frames == f)
                J, origin = configuration.frame_jacobian(int(f))
                r, nr = points[rows] - origin, n[rows]
                rxn = np.column_stack([
                    r[:, 1] * nr[:, 2] - r[:, 2] * nr[:, 1],
                    r[:, 2] * nr[:, 0] - r[:, 0] * nr[:, 2],
                    r[:, 0] * nr[:, 1] - r[:, 1] * nr[:, 0],
                ])  # fmt: skip
                G[rows] += sign * (np.hstack([nr, rxn]) @ J)
        return Constraint(G, self.gain * (d[near] - self.d_safe), names)


_EMPTY = Constraint(np.zeros((0, 6)), np.zeros(0))
