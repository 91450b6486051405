"""Collision avoidance as velocity dampers on the pairs that are close.

For a pair (a, b) at distance ``d`` with witness points ``p_a``, ``p_b`` and unit normal
``n`` (a -> b), the distance rate is ``d_dot = n^T (J_b(p_b) - J_a(p_a)) qd``. The damper

    -n^T (J_b - J_a) dq <= gain * (d - d_safe)

lets the gap shrink by at most a fraction ``gain`` of its excess per step (Faverjon and
Tournassoud's velocity damper). Only pairs closer than ``influence`` get a row.

Exact distances are expensive (python-fcl, ~2 us a pair), so each pair keeps the distance
and configuration of its last exact query and a conservative bound on how far it can have
closed since: a point on an object carried by joints 1..k moves at most
``R * sum_{j<=k} |q_j - q_j'|`` where ``R`` bounds the distance of any point of the arm and
brush from any joint axis. Pairs whose bound stays beyond ``influence`` are not queried.
"""

from __future__ import annotations

import numpy as np

from planner.configuration import Configuration
from planner.limits.limit import Constraint
from robot.collision import CollisionModel

#: Upper bound on the distance of any arm or brush point from any joint axis [m]
#: (0.58 m wrist reach + 0.072 m flange + 0.2 m brush, rounded up).
LEVER_ARM = 0.9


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
        self.exact_queries = 0

    def reset(self) -> None:
        self._q_last[:] = np.nan
        self._d_last[:] = -np.inf

    def _candidates(self, q: np.ndarray) -> np.ndarray:
        """Indices of pairs whose distance may be below ``influence`` now."""
        moved = np.abs(q - self._q_last)
        cum = np.concatenate([np.zeros((self._n, 1)), np.cumsum(moved, axis=1)], axis=1)
        rows = np.arange(self._n)
        bound = self._d_last - LEVER_ARM * (cum[rows, self._ka] + cum[rows, self._kb])
        # NaN (never queried) compares False: those are candidates too.
        return np.flatnonzero(~(bound > self.influence))

    def distances(self, q: np.ndarray) -> tuple[np.ndarray, object]:
        """Exact distances of the candidate pairs (indices into ``names``, Distances)."""
        idx = self._candidates(q)
        res = self.collision.query_pairs(q, idx)
        self._q_last[idx] = q
        self._d_last[idx] = res.distance
        self.exact_queries += len(idx)
        return idx, res

    def compute_constraint(self, configuration: Configuration) -> Constraint:
        idx, res = self.distances(configuration.q)
        near = np.flatnonzero(res.distance < self.influence)  # type: ignore[attr-defined]
        if len(near) == 0:
            return Constraint(np.zeros((0, 6)), np.zeros(0))
        G = np.empty((len(near), 6))
        h = np.empty(len(near))
        names = []
        coll = self.collision
        for row, k in enumerate(near):
            a, b = res.names[k]  # type: ignore[attr-defined]
            n = res.normal[k]  # type: ignore[attr-defined]
            J = np.zeros((3, 6))
            fa, fb = coll.object_frame(a), coll.object_frame(b)
            if fb >= 0:
                J += configuration.point_jacobian(fb, res.point_b[k])  # type: ignore[attr-defined]
            if fa >= 0:
                J -= configuration.point_jacobian(fa, res.point_a[k])  # type: ignore[attr-defined]
            G[row] = -n @ J
            h[row] = self.gain * (res.distance[k] - self.d_safe)  # type: ignore[attr-defined]
            names.append((a, b))
        return Constraint(G, h, tuple(names))
