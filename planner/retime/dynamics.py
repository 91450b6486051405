"""Kinematics and dynamics along a path: the recursive Newton-Euler chain of the arm as
kernels (numpy over many points, or compiled: :mod:`planner.retime.kernels`), and the same
quantities from pinocchio.

For the torque constraint ``tau = a sdd + b sd^2 + c`` at a path point ``q`` with ``q'``,
``q''``: ``c = g(q)`` (gravity), ``a = M(q) q'``, ``b = M(q) q'' + C(q, q') q'``; with them
the TCP's ``p``, ``p' = J q'`` and ``p'' = J q'' + Jdot q'`` (base frame). :func:`path_dynamics`
computes them with the chain (RNEA is linear in the base acceleration, so ``a`` and ``b`` are
RNEA without gravity and the three share one forward kinematics); :func:`path_dynamics_pinocchio`
with pinocchio (``c = RNEA(q, 0, 0)``, ``a = RNEA(q, 0, q') - c``, ``b = RNEA(q, q', q'') - c``).
The tests check one against the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from planner.retime import kernels
from robot.model import RobotModel

__all__ = [
    "Chain",
    "inverse_dynamics",
    "path_dynamics",
    "path_dynamics_pinocchio",
    "tcp_kinematics",
    "tcp_positions",
]

#: Points per block of the numpy kernels (their temporaries stay small).
_BLOCK = 4096


@dataclass(frozen=True)
class Chain:
    """The pinocchio model of a 6R serial arm as arrays for the kernels.

    ``jR``, ``jp``: joint placements in the parent joint frame (6, 3, 3), (6, 3); joint
    ``i`` turns about its local z. ``mass`` (6,), ``lever`` (6, 3) (centre of mass in the
    joint frame), ``inertia`` (6, 3, 3) about the centre of mass; ``gravity`` (3,) in the
    base frame; ``tcp`` (3,) the TCP point in joint 6's frame.
    """

    jR: np.ndarray
    jp: np.ndarray
    mass: np.ndarray
    lever: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    tcp: np.ndarray

    @classmethod
    def of(cls, robot: RobotModel) -> Chain:
        """The arrays of ``robot``'s model (read now: a later change of the model is not seen).

        Raises:
            ValueError: the model is not a serial chain of 6 joints revolute about z with
                the TCP frame on joint 6 and no armature.
        """
        m = robot.model
        if m.njoints != 7 or list(m.parents) != [0, 0, 1, 2, 3, 4, 5]:
            raise ValueError("retime: needs a serial 6-joint model")
        for j in range(1, 7):
            if not isinstance(m.joints[j].extract(), pin.JointModelRZ):
                raise ValueError("retime: every joint must be revolute about z")
        if np.any(np.asarray(m.armature) != 0.0):
            raise ValueError("retime: joint armature is not modelled")
        frame = m.frames[robot.tcp_id]
        if frame.parentJoint != 6:
            raise ValueError("retime: the TCP frame must hang on joint 6")
        pl = [m.jointPlacements[j] for j in range(1, 7)]
        ins = [m.inertias[j] for j in range(1, 7)]
        return cls(
            jR=np.ascontiguousarray([p.rotation for p in pl], dtype=float),
            jp=np.ascontiguousarray([p.translation for p in pl], dtype=float),
            mass=np.array([i.mass for i in ins], dtype=float),
            lever=np.ascontiguousarray([i.lever for i in ins], dtype=float),
            inertia=np.ascontiguousarray([i.inertia for i in ins], dtype=float),
            gravity=np.array(m.gravity.linear, dtype=float),
            tcp=np.array(frame.placement.translation, dtype=float),
        )


# -- kernels: one point (compiled loops) or the last axis of arrays (numpy) ----------------


def _cross(a0: Any, a1: Any, a2: Any, b0: Any, b1: Any, b2: Any) -> tuple[Any, Any, Any]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def _inertia_times(m, cx, cy, cz, Ic, l0, l1, l2, w0, w1, w2):
    """Spatial inertia (mass ``m``, centre of mass ``c``, rotational inertia ``Ic`` about
    it) times the motion ``(l, w)``: ``(m (l - c x w), Ic w + c x (m (l - c x w)))``."""
    e0, e1, e2 = _cross(cx, cy, cz, w0, w1, w2)
    h0, h1, h2 = m * (l0 - e0), m * (l1 - e1), m * (l2 - e2)
    g0, g1, g2 = _cross(cx, cy, cz, h0, h1, h2)
    a0 = Ic[0, 0] * w0 + Ic[0, 1] * w1 + Ic[0, 2] * w2 + g0
    a1 = Ic[1, 0] * w0 + Ic[1, 1] * w1 + Ic[1, 2] * w2 + g1
    a2 = Ic[2, 0] * w0 + Ic[2, 1] * w1 + Ic[2, 2] * w2 + g2
    return h0, h1, h2, a0, a1, a2


def _chain(q, jR, R):
    """``R[i] = jR[i] Rz(q_i)``: joint frame i in its parent's axes (``q[i]``: joint i)."""
    for i in range(6):
        c = np.cos(q[i])
        s = np.sin(q[i])
        for r in range(3):
            R[i, r, 0] = jR[i, r, 0] * c + jR[i, r, 1] * s
            R[i, r, 1] = -jR[i, r, 0] * s + jR[i, r, 1] * c
            R[i, r, 2] = jR[i, r, 2]


def _flange(R, jp, W, W2, o):
    """World pose of joint 6 from the chain ``R`` (:func:`_chain`): ``W = R_0 ... R_5``
    (written into ``W``; ``W2`` is scratch) and ``o = sum_i W_{i-1} p_i`` (into ``o``)."""
    o[0] = o[1] = o[2] = 0.0
    for r in range(3):
        for c in range(3):
            W[r, c] = 1.0 if r == c else 0.0
    for i in range(6):
        for r in range(3):
            o[r] += W[r, 0] * jp[i, 0] + W[r, 1] * jp[i, 1] + W[r, 2] * jp[i, 2]
        for r in range(3):
            for c in range(3):
                W2[r, c] = W[r, 0] * R[i, 0, c] + W[r, 1] * R[i, 1, c] + W[r, 2] * R[i, 2, c]
        W[:, :] = W2


def _rnea(R, jp, qd, qdd, a0, mass, lever, inertia, tau, V, A, F):
    """Recursive Newton-Euler in joint frames (pinocchio's spatial conventions).

    ``V[i] = (v, w)``, ``A[i] = (a, dw)`` (spatial acceleration), ``F[i] = (f, n)`` (6,
    linear first); ``a0`` is the base's linear acceleration (``-gravity`` or 0). Writes
    ``tau``; leaves ``V``, ``A`` of every joint frame for the caller.
    """
    vl0 = vl1 = vl2 = 0.0
    w0 = w1 = w2 = 0.0
    al0, al1, al2 = a0[0], a0[1], a0[2]
    dw0 = dw1 = dw2 = 0.0
    for i in range(6):
        p0, p1, p2 = jp[i, 0], jp[i, 1], jp[i, 2]
        c0, c1, c2 = _cross(w0, w1, w2, p0, p1, p2)
        t0, t1, t2 = vl0 + c0, vl1 + c1, vl2 + c2
        d0, d1, d2 = _cross(dw0, dw1, dw2, p0, p1, p2)
        s0, s1, s2 = al0 + d0, al1 + d1, al2 + d2
        Ri = R[i]
        # child quantities = R^T (parent quantities at the child's origin)
        nvl0 = Ri[0, 0] * t0 + Ri[1, 0] * t1 + Ri[2, 0] * t2
        nvl1 = Ri[0, 1] * t0 + Ri[1, 1] * t1 + Ri[2, 1] * t2
        nvl2 = Ri[0, 2] * t0 + Ri[1, 2] * t1 + Ri[2, 2] * t2
        nw0 = Ri[0, 0] * w0 + Ri[1, 0] * w1 + Ri[2, 0] * w2
        nw1 = Ri[0, 1] * w0 + Ri[1, 1] * w1 + Ri[2, 1] * w2
        nw2 = Ri[0, 2] * w0 + Ri[1, 2] * w1 + Ri[2, 2] * w2 + qd[i]
        na0 = Ri[0, 0] * s0 + Ri[1, 0] * s1 + Ri[2, 0] * s2
        na1 = Ri[0, 1] * s0 + Ri[1, 1] * s1 + Ri[2, 1] * s2
        na2 = Ri[0, 2] * s0 + Ri[1, 2] * s1 + Ri[2, 2] * s2
        ndw0 = Ri[0, 0] * dw0 + Ri[1, 0] * dw1 + Ri[2, 0] * dw2
        ndw1 = Ri[0, 1] * dw0 + Ri[1, 1] * dw1 + Ri[2, 1] * dw2
        ndw2 = Ri[0, 2] * dw0 + Ri[1, 2] * dw1 + Ri[2, 2] * dw2 + qdd[i]
        # + v x (S qd): (v_lin x z qd, w x z qd), with u x z = (u1, -u0, 0)
        na0 = na0 + nvl1 * qd[i]
        na1 = na1 - nvl0 * qd[i]
        ndw0 = ndw0 + nw1 * qd[i]
        ndw1 = ndw1 - nw0 * qd[i]
        vl0, vl1, vl2, w0, w1, w2 = nvl0, nvl1, nvl2, nw0, nw1, nw2
        al0, al1, al2, dw0, dw1, dw2 = na0, na1, na2, ndw0, ndw1, ndw2
        V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5] = vl0, vl1, vl2, w0, w1, w2
        A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5] = al0, al1, al2, dw0, dw1, dw2
        # f = I a + v x* (I v); I (v, w) = (m (v - c x w), Ic w + c x (m (v - c x w)))
        m = mass[i]
        cx, cy, cz = lever[i, 0], lever[i, 1], lever[i, 2]
        Ic = inertia[i]
        hl0, hl1, hl2, ha0, ha1, ha2 = _inertia_times(m, cx, cy, cz, Ic, vl0, vl1, vl2, w0, w1, w2)
        fl0, fl1, fl2, fa0, fa1, fa2 = _inertia_times(
            m, cx, cy, cz, Ic, al0, al1, al2, dw0, dw1, dw2
        )
        # v x* h = (w x h_lin, w x h_ang + v x h_lin)
        k0, k1, k2 = _cross(w0, w1, w2, hl0, hl1, hl2)
        fl0, fl1, fl2 = fl0 + k0, fl1 + k1, fl2 + k2
        k0, k1, k2 = _cross(w0, w1, w2, ha0, ha1, ha2)
        j0, j1, j2 = _cross(vl0, vl1, vl2, hl0, hl1, hl2)
        F[i, 0], F[i, 1], F[i, 2] = fl0, fl1, fl2
        F[i, 3], F[i, 4], F[i, 5] = fa0 + k0 + j0, fa1 + k1 + j1, fa2 + k2 + j2
    _rnea_backward(R, jp, tau, F)


def _rnea_backward(R, jp, tau, F):
    """The backward pass of :func:`_rnea`: joint torques from the link forces ``F``."""
    for i in range(5, -1, -1):
        tau[i] = F[i, 5]
        if i == 0:
            break
        Ri = R[i]
        fl0 = Ri[0, 0] * F[i, 0] + Ri[0, 1] * F[i, 1] + Ri[0, 2] * F[i, 2]
        fl1 = Ri[1, 0] * F[i, 0] + Ri[1, 1] * F[i, 1] + Ri[1, 2] * F[i, 2]
        fl2 = Ri[2, 0] * F[i, 0] + Ri[2, 1] * F[i, 1] + Ri[2, 2] * F[i, 2]
        fa0 = Ri[0, 0] * F[i, 3] + Ri[0, 1] * F[i, 4] + Ri[0, 2] * F[i, 5]
        fa1 = Ri[1, 0] * F[i, 3] + Ri[1, 1] * F[i, 4] + Ri[1, 2] * F[i, 5]
        fa2 = Ri[2, 0] * F[i, 3] + Ri[2, 1] * F[i, 4] + Ri[2, 2] * F[i, 5]
        c0, c1, c2 = _cross(jp[i, 0], jp[i, 1], jp[i, 2], fl0, fl1, fl2)
        F[i - 1, 0] += fl0
        F[i - 1, 1] += fl1
        F[i - 1, 2] += fl2
        F[i - 1, 3] += fa0 + c0
        F[i - 1, 4] += fa1 + c1
        F[i - 1, 5] += fa2 + c2


def _tcp_motion(V, A, W, o, tcp, p, ps, pss):
    """TCP position, velocity and classical acceleration (base frame) from joint 6's spatial
    velocity ``V[5]`` and acceleration ``A[5]`` and its pose ``W``, ``o`` (into ``p``, ``ps``,
    ``pss``, (3,) each)."""
    t0, t1, t2 = tcp[0], tcp[1], tcp[2]
    c0, c1, c2 = _cross(V[5, 3], V[5, 4], V[5, 5], t0, t1, t2)
    v0, v1, v2 = V[5, 0] + c0, V[5, 1] + c1, V[5, 2] + c2
    d0, d1, d2 = _cross(A[5, 3], A[5, 4], A[5, 5], t0, t1, t2)
    e0, e1, e2 = _cross(V[5, 3], V[5, 4], V[5, 5], v0, v1, v2)
    x0, x1, x2 = A[5, 0] + d0 + e0, A[5, 1] + d1 + e1, A[5, 2] + d2 + e2
    p[0], p[1], p[2] = o[0], o[1], o[2]
    for r in range(3):
        p[r] += W[r, 0] * t0 + W[r, 1] * t1 + W[r, 2] * t2
        ps[r] = W[r, 0] * v0 + W[r, 1] * v1 + W[r, 2] * v2
        pss[r] = W[r, 0] * x0 + W[r, 1] * x1 + W[r, 2] * x2


def _tcp_point(W, o, tcp, p):
    """The TCP point ``o + W tcp`` (into ``p``)."""
    for r in range(3):
        p[r] = o[r] + W[r, 0] * tcp[0] + W[r, 1] * tcp[1] + W[r, 2] * tcp[2]


_KERNELS = (_chain, _flange, _rnea)
_INLINE = (_cross, _inertia_times, _rnea_backward, _tcp_motion, _tcp_point)


def _path_dynamics_loop(q, qs, qss, jR, jp, mass, lever, inertia, gravity, tcp):
    """:func:`path_dynamics`, compiled: one point after the other."""
    n = q.shape[0]
    p, ps, pss = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    a, b, c = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    R = np.empty((6, 3, 3))
    V, A, F = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    W, W2, o = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    zero, z3 = np.zeros(6), np.zeros(3)  # (exact: qd = 0, and no gravity)
    ag = -gravity
    for k in range(n):
        # (the steps of the numpy blocks in path_dynamics, spelled out: numba's inlining of
        # one function holding them makes slower code than these calls)
        _chain(q[k], jR, R)
        _rnea(R, jp, zero, zero, ag, mass, lever, inertia, c[k], V, A, F)
        _rnea(R, jp, zero, qs[k], z3, mass, lever, inertia, a[k], V, A, F)
        _rnea(R, jp, qs[k], qss[k], z3, mass, lever, inertia, b[k], V, A, F)
        _flange(R, jp, W, W2, o)
        _tcp_motion(V, A, W, o, tcp, p[k], ps[k], pss[k])
    return p, ps, pss, a, b, c


def _tcp_positions_loop(q, jR, jp, tcp):
    """:func:`tcp_positions`, compiled."""
    n = q.shape[0]
    out = np.empty((n, 3))
    R = np.empty((6, 3, 3))
    W, W2, o = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    for k in range(n):
        _chain(q[k], jR, R)
        _flange(R, jp, W, W2, o)
        _tcp_point(W, o, tcp, out[k])
    return out


def _inverse_dynamics_loop(q, qd, qdd, jR, jp, mass, lever, inertia, gravity):
    """:func:`inverse_dynamics`, compiled."""
    n = q.shape[0]
    tau = np.empty((n, 6))
    R = np.empty((6, 3, 3))
    V, A, F = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    ag = -gravity
    for k in range(n):
        _chain(q[k], jR, R)
        _rnea(R, jp, qd[k], qdd[k], ag, mass, lever, inertia, tau[k], V, A, F)
    return tau


def _rows(*arrays: np.ndarray) -> list[np.ndarray]:
    return [np.ascontiguousarray(x, dtype=float) for x in arrays]


def _scratch(n: int) -> tuple[np.ndarray, ...]:
    """The kernels' work arrays for ``n`` points at once (points last): ``(R, V, A, F, W,
    W2, o, zero6, zero3)``."""
    e = np.empty
    R, W, W2, o = e((6, 3, 3, n)), e((3, 3, n)), e((3, 3, n)), e((3, n))
    return R, e((6, 6, n)), e((6, 6, n)), e((6, 6, n)), W, W2, o, np.zeros((6, n)), np.zeros(3)


def path_dynamics(
    chain: Chain, q: np.ndarray, qs: np.ndarray, qss: np.ndarray, *, compiled: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(p, p', p'', a, b, c)`` at path points ``q`` (n, 6) with ``q'``, ``q''``: the TCP
    position and its first two path derivatives (n, 3) [m, m/rad, m/rad^2], base frame, and
    the torque constraint's coefficients (n, 6) [N m s^2] (module docstring); by the chain,
    compiled or as numpy arrays (the same values)."""
    c = chain
    q, qs, qss = _rows(q, qs, qss)
    if compiled:
        loop = kernels.compiled(_path_dynamics_loop, _KERNELS, _INLINE)
        return loop(q, qs, qss, c.jR, c.jp, c.mass, c.lever, c.inertia, c.gravity, c.tcp)
    n = len(q)
    out = tuple(np.empty((k, n)) for k in (3, 3, 3, 6, 6, 6))
    ag = -c.gravity
    for a in range(0, n, _BLOCK):
        b = min(a + _BLOCK, n)
        p, ps, pss, ta, tb, tc = (x[:, a:b] for x in out)
        qa, qsa, qssa = q[a:b].T, qs[a:b].T, qss[a:b].T
        R, V, A, F, W, W2, o, zero, z3 = _scratch(b - a)
        # c = g(q): RNEA at rest; a = M q'; b = M q'' + C(q, q') q' (no gravity)
        _chain(qa, c.jR, R)
        _rnea(R, c.jp, zero, zero, ag, c.mass, c.lever, c.inertia, tc, V, A, F)
        _rnea(R, c.jp, zero, qsa, z3, c.mass, c.lever, c.inertia, ta, V, A, F)
        _rnea(R, c.jp, qsa, qssa, z3, c.mass, c.lever, c.inertia, tb, V, A, F)
        _flange(R, c.jp, W, W2, o)
        _tcp_motion(V, A, W, o, c.tcp, p, ps, pss)
    return tuple(np.ascontiguousarray(x.T) for x in out)  # type: ignore[return-value]


def tcp_positions(chain: Chain, q: np.ndarray, *, compiled: bool = False) -> np.ndarray:
    """TCP positions (n, 3) [m] in the base frame at joint positions ``q`` (n, 6): forward
    kinematics of the chain, compiled or as numpy arrays (the same values)."""
    c = chain
    (q,) = _rows(q)
    if compiled:
        return kernels.compiled(_tcp_positions_loop, _KERNELS, _INLINE)(q, c.jR, c.jp, c.tcp)
    n = len(q)
    out = np.empty((3, n))
    for a in range(0, n, _BLOCK):
        b = min(a + _BLOCK, n)
        R, _, _, _, W, W2, o, _, _ = _scratch(b - a)
        _chain(q[a:b].T, c.jR, R)
        _flange(R, c.jp, W, W2, o)
        _tcp_point(W, o, c.tcp, out[:, a:b])
    return np.ascontiguousarray(out.T)


def inverse_dynamics(
    chain: Chain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *, compiled: bool
) -> np.ndarray:
    """``tau = M(q) qdd + C(q, qd) qd + g(q)`` (n, 6) [N m] for rows of ``q``, ``qd``,
    ``qdd`` (RNEA of the chain), compiled or as numpy arrays (the same values)."""
    c = chain
    q, qd, qdd = _rows(q, qd, qdd)
    if compiled:
        loop = kernels.compiled(_inverse_dynamics_loop, _KERNELS, _INLINE)
        return loop(q, qd, qdd, c.jR, c.jp, c.mass, c.lever, c.inertia, c.gravity)
    n = len(q)
    tau = np.empty((6, n))
    ag = -c.gravity
    for a in range(0, n, _BLOCK):
        b = min(a + _BLOCK, n)
        R, V, A, F, *_ = _scratch(b - a)  # (qd, qdd given: no zeros)
        _chain(q[a:b].T, c.jR, R)
        _rnea(R, c.jp, qd[a:b].T, qdd[a:b].T, ag, c.mass, c.lever, c.inertia, tau[:, a:b], V, A, F)
    return np.ascontiguousarray(tau.T)


# -- pinocchio ---------------------------------------------------------------------------


def tcp_kinematics(
    robot: RobotModel, q: np.ndarray, qs: np.ndarray, qss: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TCP position ``p``, ``p' = J q'`` and ``p'' = J q'' + Jdot q'`` (the frame's classical
    acceleration for velocity ``q'`` and acceleration ``q''``) at path points (n, 3) each,
    base frame, by pinocchio."""
    model, data, fid = robot.model, robot.data, robot.tcp_id
    n = len(q)
    p, ps, pss = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    frame = pin.LOCAL_WORLD_ALIGNED
    for i in range(n):
        pin.forwardKinematics(model, data, q[i], qs[i], qss[i])
        p[i] = pin.updateFramePlacement(model, data, fid).translation
        ps[i] = pin.getFrameVelocity(model, data, fid, frame).linear
        pss[i] = pin.getFrameClassicalAcceleration(model, data, fid, frame).linear
    return p, ps, pss


def path_dynamics_pinocchio(
    robot: RobotModel, q: np.ndarray, qs: np.ndarray, qss: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`path_dynamics` by pinocchio (:func:`tcp_kinematics` and three RNEA calls a
    point, module docstring)."""
    p, ps, pss = tcp_kinematics(robot, q, qs, qss)
    model, data = robot.model, robot.data
    zero = np.zeros(6)
    n = len(q)
    a, b, c = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    for i in range(n):
        c[i] = pin.rnea(model, data, q[i], zero, zero)
        a[i] = pin.rnea(model, data, q[i], zero, qs[i])
        b[i] = pin.rnea(model, data, q[i], qs[i], qss[i])
    return p, ps, pss, a - c, b - c, c
