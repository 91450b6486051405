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
# Limits with a 1e-12 rad tolerance, so a pose at a limit is kept despite rounding.
_LO_TOL = tuple(float(v) - 1e-12 for v in irb120.POSITION_LIMITS[:, 0])
_HI_TOL = tuple(float(v) + 1e-12 for v in irb120.POSITION_LIMITS[:, 1])
_TWO_PI = 2.0 * math.pi
#: |sin q5| below this is treated as the wrist singularity (q4 + q6 only is defined).
WRIST_SINGULAR_SIN = 1e-9


_PI = math.pi
_OFF3 = _OFF[2]
assert _OFF[0] == _OFF[1] == _OFF[3] == _OFF[4] == _OFF[5] == 0.0, "only axis 3 has an offset"


def _arm_solutions(cx: float, cy: float, cz: float) -> list[tuple[float, float, float]]:
    """Joints 1-3 (OPW angles, before offsets) that place the wrist centre at c."""
    out: list[tuple[float, float, float]] = []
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
    (r11, r12, r13, px), (r21, r22, r23, py), (r31, r32, r33, pz) = base_T_flange[:3].tolist()
    cx = px - _C4 * r13
    cy = py - _C4 * r23
    cz = pz - _C4 * r33
    sols: list[list[float]] = []
    for t1, t2, t3 in _arm_solutions(cx, cy, cz):
        s1, c1 = math.sin(t1), math.cos(t1)
        s23, c23 = math.sin(t2 + t3), math.cos(t2 + t3)
        m = r13 * s23 * c1 + r23 * s23 * s1 + r33 * c23
        t5 = math.atan2(math.sqrt(max(0.0, 1.0 - m * m)), m)
        if abs(math.sin(t5)) < WRIST_SINGULAR_SIN:
            # Wrist singular: only t4 + t6 (t5 = 0) is defined; keep q4 from the seed.
            e_x = r11 * c23 * c1 + r21 * c23 * s1 - r31 * s23
            e_y = r21 * c1 - r11 * s1
            t46 = math.atan2(e_y, e_x)
            t4 = q4_seed
            t6 = t46 - t4
            wrists = [(t4, 0.0, t6)]
        else:
            t4 = math.atan2(r23 * c1 - r13 * s1, r13 * c23 * c1 + r23 * c23 * s1 - r33 * s23)
            t6 = math.atan2(
                r12 * s23 * c1 + r22 * s23 * s1 + r32 * c23,
                -r11 * s23 * c1 - r21 * s23 * s1 - r31 * c23,
            )
            wrists = [(t4, t5, t6), (t4 + math.pi, -t5, t6 - math.pi)]
        # Offsets: only axis 3 has one (-pi/2); wrap every angle to (-pi, pi].
        q1 = (t1 + _PI) % _TWO_PI - _PI
        q2 = (t2 + _PI) % _TWO_PI - _PI
        q3 = (t3 + _OFF3 + _PI) % _TWO_PI - _PI
        for t4, t5, t6 in wrists:
            sols.append(
                [
                    q1,
                    q2,
                    q3,
                    (t4 + _PI) % _TWO_PI - _PI,
                    (t5 + _PI) % _TWO_PI - _PI,
                    (t6 + _PI) % _TWO_PI - _PI,
                ]
            )
    return sols


def ik_flange(
    base_T_flange: np.ndarray, seed: Sequence[float] | np.ndarray | None = None
) -> np.ndarray:
    """All joint solutions within the limits for a flange pose, nearest to ``seed`` first.

    Returns an ``(n, 6)`` array [rad]; ``n = 0`` means out of reach. Each branch is also
    shifted by multiples of 2 pi on axis 6 where its +-400 deg range allows (the other axes
    span less than 360 deg). Distance is Euclidean in joint space.
    """
    s1, s2, s3, s4, s5, s6 = (0.0,) * 6 if seed is None else np.asarray(seed, dtype=float).tolist()
    (l1, l2, l3, l4, l5, l6), (h1, h2, h3, h4, h5, h6) = _LO_TOL, _HI_TOL
    out: list[tuple[float, list[float]]] = []
    for q1, q2, q3, q4, q5, q6 in ik_flange_all(base_T_flange, q4_seed=s4):
        if not (
            l1 <= q1 <= h1
            and l2 <= q2 <= h2
            and l3 <= q3 <= h3
            and l4 <= q4 <= h4
            and l5 <= q5 <= h5
        ):
            continue
        d5 = (q1 - s1) ** 2 + (q2 - s2) ** 2 + (q3 - s3) ** 2 + (q4 - s4) ** 2 + (q5 - s5) ** 2
        for k in range(math.ceil((l6 - q6) / _TWO_PI), math.floor((h6 - q6) / _TWO_PI) + 1):
            q6k = q6 + k * _TWO_PI
            out.append((d5 + (q6k - s6) ** 2, [q1, q2, q3, q4, q5, q6k]))
    out.sort(key=lambda item: item[0])
    return np.array([qs for _, qs in out]).reshape(len(out), 6)


def ik(
    base_T_tcp: np.ndarray,
    flange_T_tcp: np.ndarray,
    seed: Sequence[float] | np.ndarray | None = None,
) -> np.ndarray:
    """All joint solutions within limits for a TCP pose, nearest to ``seed`` first.

    ``base_T_flange = base_T_tcp @ inv(flange_T_tcp)``; see :func:`ik_flange`. For many
    calls with one tool, :class:`ToolIK` keeps the inverse.
    """
    return ik_flange(base_T_tcp @ _inv_se3(flange_T_tcp), seed)


class ToolIK:
    """Closed-form IK for the TCP of one tool: ``solve(base_T_tcp, seed)`` as :func:`ik`."""

    def __init__(self, flange_T_tcp: np.ndarray) -> None:
        self.tcp_T_flange = _inv_se3(np.asarray(flange_T_tcp, dtype=float))

    def solve(
        self, base_T_tcp: np.ndarray, seed: Sequence[float] | np.ndarray | None = None
    ) -> np.ndarray:
        return ik_flange(base_T_tcp @ self.tcp_T_flange, seed)


def ik_nearest(
    base_T_tcp: np.ndarray,
    flange_T_tcp: np.ndarray,
    seed: Sequence[float] | np.ndarray | None = None,
) -> np.ndarray:
    """The solution nearest to ``seed``; raises :class:`UnreachableError` if there is none."""
    sols = ik(base_T_tcp, flange_T_tcp, seed)
    if len(sols) == 0:
        p = base_T_tcp[:3, 3]
        raise UnreachableError(
            f"pose at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m has no IK solution "
            "within the joint limits"
        )
    return sols[0]


def _inv_se3(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    Ti = np.eye(4)
    Ti[:3, :3] = R.T
    Ti[:3, 3] = -R.T @ p
    return Ti
