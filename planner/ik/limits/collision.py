"""Collision avoidance as velocity dampers on the pairs that are close.

For a pair (a, b) at distance ``d`` with witness points ``p_a``, ``p_b`` and unit normal
``n`` (a -> b), the distance rate is ``d_dot = n^T (J_b(p_b) - J_a(p_a)) qd``. The damper

    -n^T (J_b - J_a) dq <= gain * (d - d_safe)

lets the gap shrink by at most a fraction ``gain`` of its excess per step (Faverjon and
Tournassoud's velocity damper). Only pairs closer than ``influence`` get a row.

Exact distances are expensive (python-fcl, per pair), so each pair keeps the distance
and configuration of its last exact query and a conservative bound on how far it can have
closed since: a point on an object carried by joints 1..k moves at most
``sum_{j<=k} R_j |q_j - q_j'|`` where ``R_j`` bounds the distance of any point carried by
joint j from its axis (:data:`robot.collision.LEVER_ARMS`, lengthened for a longer brush).
Pairs whose bound stays beyond ``influence`` are not queried.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from planner.ik.configuration import Configuration
from planner.ik.limits.limit import Constraint
from robot.collision import LEVER_ARMS as LEVER_ARMS
from robot.collision import CollisionModel, Distances

# The bounds live with the collision model (robot.collision.LEVER_ARMS); kept importable here.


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
        self._q_last = np.full((self._n, 6), np.nan)
        self._d_last = np.full(self._n, -np.inf)
        # Per pair, the lever arms of the joints between its two sides (0 for the others).
        self._weights = collision.closing_weights[: self._n]
        # Per pair, the pinocchio frames carrying its two sides (-1: fixed).
        self._frames = [(collision.object_frame(a), collision.object_frame(b)) for a, b in names]
        self.exact_queries = 0

    def reset(self) -> None:
        """Forget every distance (the next step queries all pairs)."""
        self._q_last[:] = np.nan
        self._d_last[:] = -np.inf

    def _candidates(self, q: np.ndarray) -> np.ndarray:
        """Pairs whose distance may be below ``influence`` at ``q``.

        ``d(q) >= d(q') - sum_{min(k_a, k_b) < j <= max(k_a, k_b)} R_j |dq_j|`` for the last
        exact query at ``q'`` (:func:`robot.collision.closing_bound`); one vectorised pass
        over all pairs.
        """
        # Joints carrying both sides move them together (robot.collision.closing_bound).
        bound = self._d_last - (np.abs(q - self._q_last) * self._weights).sum(axis=1)
        # NaN (never queried) compares False: those are candidates too.
        return np.flatnonzero(~(bound > self.influence))

    def distances(
        self, q: np.ndarray, data: pin.Data | None = None
    ) -> tuple[np.ndarray, Distances]:
        """Exact distances of the candidate pairs (indices into ``names``, Distances).

        ``data``: pinocchio data holding the joint placements at ``q`` (a configuration's),
        so they are not computed again.
        """
        idx = self._candidates(q)
        res = self.collision.query_pairs(q, idx, data)
        self._q_last[idx] = q
        self._d_last[idx] = res.distance
        self.exact_queries += len(idx)
        return idx, res

    def compute_constraint(self, configuration: Configuration) -> Constraint:
        # The configuration's own data holds the joint placements at its q.
        idx, res = self.distances(configuration.q, configuration.data)
        influence, d_safe, gain = self.influence, self.d_safe, self.gain
        rows, h, names = [], [], []
        row_of = configuration.projected_point_jacobian
        for k, dk in enumerate(res.distance.tolist()):
            if dk >= influence:
                continue
            pa, pb = res.witness(k)
            diff = pb - pa
            norm = math.sqrt(float(diff @ diff))
            if norm < 1e-9:
                continue  # touching: no direction to damp along
            # Overlapping pairs report crossed witness points: keep n pointing a -> b.
            n = (diff * ((1.0 if dk >= 0.0 else -1.0) / norm)).tolist()
            fa, fb = self._frames[idx[k]]
            # n^T v(p) for a point p on frame f: [n; (p - o_f) x n]^T J_f qd.
            if fb >= 0:
                row = -row_of(fb, pb, n)
                if fa >= 0:
                    row += row_of(fa, pa, n)
            else:
                row = row_of(fa, pa, n)
            rows.append(row)
            h.append(gain * (dk - d_safe))
            names.append(res.names[k])
        if not rows:
            return _EMPTY
        return Constraint(np.array(rows), np.array(h), tuple(names))


_EMPTY = Constraint(np.zeros((0, 6)), np.zeros(0))
