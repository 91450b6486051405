"""Closed-form inverse kinematics of the IRB120 (ortho-parallel arm, spherical wrist).

The OPW solution (Brandstoetter, Angerer, Hofbaur, "An analytical solution of the inverse
kinematics problem of industrial serial manipulators with an ortho-parallel basis and a
spherical wrist", 2014): the wrist centre ``c = p - c4 R e_z`` fixes joints 1-3 (two
shoulder x two elbow branches), the wrist orientation fixes joints 4-6 (two wrist branches).

Written with scalar ``math`` calls: for 8 branches this is several times faster than numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robot import irb120
from robot.errors import UnreachableError

_P = irb120.OPW
_A1, _A2, _B = _P["a1"], _P["a2"], _P["b"]
_C1, _C2, _C3, _C4 = _P["c1"], _P["c2"], _P["c3"], _P["c4"]
_OFF = [float(o) for o in irb120.OPW_OFFSETS]
_LO = [float(v) for v in irb120.POSITION_LIMITS[:, 0]]
_HI = [float(v) for v in irb120.POSITION_LIMITS[:, 1]]
_TWO_PI = 2.0 * math.pi
#: |sin q5| below this is treated as the wrist singularity (q4 + q6 only is defined).
WRIST_SINGULAR_SIN = 1e-9


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def _arm_solutions(cx: float, cy: float, cz: float) -> list[tuple[float, float, float]]:
    """Joints 1-3 (OPW angles, before offsets) that place the wrist centre at c."""
    out = []
    k2 = _A2 * _A2 + _C3 * _C3
    k = math.sqrt(k2)
    r2 = cx * cx + cy * cy - _B * _B
    if r2 < 0.0:
        return out
    nx1 = math.sqrt(r2) - _A1
    dz = cz - _C1
    atan_a2c3 = math.atan2(_A2, _C3)
    base = math.atan2(cy, cx)
    for shoulder in (0, 1):
        if shoulder == 0:
            t1 = base - math.atan2(_B, nx1 + _A1)
            s2 = nx1 * nx1 + dz * dz
            phi = math.atan2(nx1, dz)
        else:
            t1 = base + math.atan2(_B, nx1 + _A1) - math.pi
            s2 = (nx1 + 2 * _A1) ** 2 + dz * dz
            phi = -math.atan2(nx1 + 2 * _A1, dz)
        s = math.sqrt(s2)
        if s < 1e-12:
            continue
        cos_t2 = (s2 + _C2 * _C2 - k2) / (2 * s * _C2)
        cos_t3 = (s2 - _C2 * _C2 - k2) / (2 * _C2 * k)
        if abs(cos_t2) > 1.0 + 1e-12 or abs(cos_t3) > 1.0 + 1e-12:
            continue
        a2 = math.acos(max(-1.0, min(1.0, cos_t2)))
        a3 = math.acos(max(-1.0, min(1.0, cos_t3)))
        for elbow in (1.0, -1.0):
            out.append((t1, phi - elbow * a2, elbow * a3 - atan_a2c3))
    return out


def ik_flange_all(base_T_flange: np.ndarray, q4_seed: float = 0.0) -> list[list[float]]:
    """Every OPW branch for a flange pose, wrapped to (-pi, pi], no limit filtering.

    Args:
        base_T_flange: flange pose in the base frame (4x4).
        q4_seed: the q4 kept at the wrist singularity (where only q4 + q6 is defined).

    Returns:
        Up to 8 joint vectors [rad] in ABB axis angles.
    """
    T = base_T_flange
    r11, r12, r13 = float(T[0, 0]), float(T[0, 1]), float(T[0, 2])
    r21, r22, r23 = float(T[1, 0]), float(T[1, 1]), float(T[1, 2])
    r31, r32, r33 = float(T[2, 0]), float(T[2, 1]), float(T[2, 2])
    cx = float(T[0, 3]) - _C4 * r13
    cy = float(T[1, 3]) - _C4 * r23
    cz = float(T[2, 3]) - _C4 * r33
    sols: list[list[float]] = []
    for t1, t2, t3 in _arm_solutions(cx, cy, cz):
        s1, c1 = math.sin(t1), math.cos(t1)
        s23, c23 = math.sin(t2 + t3), math.cos(t2 + t3)
        m = r13 * s23 * c1 + r23 * s23 * s1 + r33 * c23
        t5 = math.atan2(math.sqrt(max(0.0, 1.0 - m * m)), m)
        if abs(math.sin(t5)) < WRIST_SINGULAR_SIN:
            # Wrist singular: only t4 + t6 (t5 = 0) is defined; keep q4 from the seed.
            e_x = (r11 * c23 * c1 + r21 * c23 * s1 - r31 * s23)
            e_y = (r21 * c1 - r11 * s1)
            t46 = math.atan2(e_y, e_x)
            t4 = q4_seed - _OFF[3]
            t6 = t46 - t4
            wrists = [(t4, 0.0, t6)]
        else:
            t4 = math.atan2(r23 * c1 - r13 * s1, r13 * c23 * c1 + r23 * c23 * s1 - r33 * s23)
            t6 = math.atan2(
                r12 * s23 * c1 + r22 * s23 * s1 + r32 * c23,
                -r11 * s23 * c1 - r21 * s23 * s1 - r31 * c23,
            )
            wrists = [(t4, t5, t6), (t4 + math.pi, -t5, t6 - math.pi)]
        for t4, t5, t6 in wrists:
            theta = (t1, t2, t3, t4, t5, t6)
            sols.append([_wrap(theta[i] + _OFF[i]) for i in range(6)])
    return sols


def _within(q: Sequence[float]) -> bool:
    return all(_LO[i] - 1e-12 <= q[i] <= _HI[i] + 1e-12 for i in range(6))


def ik_flange(base_T_flange: np.ndarray, seed: Sequence[float] | None = None) -> list[np.ndarray]:
    """All joint solutions within the limits for a flange pose, nearest to ``seed`` first.

    Each branch is also shifted by +-2 pi on axis 6 where its +-400 deg range allows (the
    other axes span less than 360 deg). Distance is Euclidean in joint space.
    """
    seed_l = [0.0] * 6 if seed is None else [float(v) for v in seed]
    out: list[tuple[float, list[float]]] = []
    for q in ik_flange_all(base_T_flange, q4_seed=seed_l[3]):
        for k in (-2, -1, 0, 1, 2):
            qs = q.copy()
            qs[5] = q[5] + k * _TWO_PI
            if _within(qs):
                d = sum((qs[i] - seed_l[i]) ** 2 for i in range(6))
                out.append((d, qs))
    out.sort(key=lambda item: item[0])
    return [np.array(qs) for _, qs in out]


def ik(
    base_T_tcp: np.ndarray, flange_T_tcp: np.ndarray, seed: Sequence[float] | None = None
) -> list[np.ndarray]:
    """All joint solutions within limits for a TCP pose, nearest to ``seed`` first.

    ``base_T_flange = base_T_tcp @ inv(flange_T_tcp)``. An empty list means out of reach.
    """
    return ik_flange(base_T_tcp @ _inv_se3(flange_T_tcp), seed)


def ik_nearest(
    base_T_tcp: np.ndarray, flange_T_tcp: np.ndarray, seed: Sequence[float] | None = None
) -> np.ndarray:
    """The solution nearest to ``seed``; raises :class:`UnreachableError` if there is none."""
    sols = ik(base_T_tcp, flange_T_tcp, seed)
    if not sols:
        p = base_T_tcp[:3, 3]
        raise UnreachableError(
            f"pose at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m has no IK solution within the joint limits"
        )
    return sols[0]


def _inv_se3(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    Ti = np.eye(4)
    Ti[:3, :3] = R.T
    Ti[:3, 3] = -R.T @ p
    return Ti
