"""The checker's own forward kinematics: the DH product of :mod:`robot.irb120`'s table,
batched in numpy (no pinocchio frames, no code shared with the planner)."""

from __future__ import annotations

import math

import numpy as np

from robot import irb120

__all__ = ["fk_batch", "fk_flange", "apply"]

#: Samples per block of :func:`fk_batch` and :func:`fk_flange` (factors stay in the cache).
FLANGE_BLOCK = 4096


def _dh_batch(theta: np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` for a vector of angles: (N, 4, 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca_, sa = math.cos(alpha), math.sin(alpha)
    A = np.zeros((len(theta), 4, 4))
    A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca_, st * sa, a * ct
    A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca_, -ct * sa, a * st
    A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca_, d
    A[:, 3, 3] = 1.0
    return A


def fk_batch(q: np.ndarray, block: int = FLANGE_BLOCK) -> np.ndarray:
    """DH frames 1..6 in the base frame for every sample: ``T_0i = A_1 ... A_i``.

    Args:
        q: (N, 6) joint angles [rad] (ABB axis angles, ``theta_i = q_i + offset_i``).
        block: samples whose factors ``A_i`` are built at a time (each sample's frames are
            the same whatever the block; small blocks keep the factors in the cache
            instead of six (N, 4, 4) temporaries, 240 MB on 300k samples).

    Returns:
        (6, N, 4, 4); ``[5]`` is the flange. The factors are those of
        :func:`robot.model.dh_chain`, evaluated for all samples at once.
    """
    q = np.atleast_2d(np.asarray(q, float))
    theta = q + irb120.DH_THETA_OFFSET
    n = len(q)
    out = np.empty((6, n, 4, 4))
    for a in range(0, n, block):
        b = min(a + block, n)
        for i in range(6):
            A = _dh_batch(theta[a:b, i], irb120.DH_D[i], irb120.DH_A[i], irb120.DH_ALPHA[i])
            if i == 0:
                out[0, a:b] = A
            else:
                np.matmul(out[i - 1, a:b], A, out=out[i, a:b])  # in place: no temporary
    return out


def fk_flange(q: np.ndarray, block: int = FLANGE_BLOCK) -> np.ndarray:
    """The flange frame ``T_06`` (N, 4, 4) of every sample: :func:`fk_batch`'s ``[5]``,
    bit for bit (the same operations on each sample), without the other five frames
    (~200 MB on 300k samples)."""
    q = np.atleast_2d(np.asarray(q, float))
    out = np.empty((len(q), 4, 4))
    for start in range(0, len(q), block):
        out[start : start + block] = fk_batch(q[start : start + block], block)[5]
    return out


def apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points ``p`` (3,) in the frames ``T`` (N, 4, 4) -> (N, 3) in the base frame."""
    return T[:, :3, :3] @ p + T[:, :3, 3]
