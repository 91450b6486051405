"""Compiled, batched TOPP-RA for the continuous retiming (``RetimeSettings.solver="compiled"``).

The same problem :func:`planner.retime.retime_piece` hands to toppra, solved for every piece
of a plan in one call so that the Python work is per plan, not per path or gridpoint:

* **Spline** ``q(s)``, ``q'``, ``q''`` at all gridpoints of all pieces from the pieces' cubic
  coefficients (the same ``scipy`` splines the profiles keep), one compiled loop.
* **Path dynamics** per gridpoint, one recursive Newton-Euler chain (the pinocchio model's
  joint placements and link inertias, all joints revolute about z) for the torque
  constraint ``tau = a sdd + b sd^2 + c`` with ``c = g(q)`` (gravity only),
  ``a = M q'`` (``qd = 0``, ``qdd = q'``, no gravity), ``b = M q'' + C(q, q') q'``
  (``qd = q'``, ``qdd = q''``, no gravity): RNEA is linear in the base acceleration, so the
  three share one forward kinematics; the third pass also gives the TCP's ``p``,
  ``p' = J q'`` and ``p'' = J q'' + Jdot q'`` (classical acceleration of the TCP point).
  Checked against ``pinocchio.rnea`` and the frame kinematics in the tests.
* **TOPP-RA** (Pham & Pham 2018) over ``x = sd^2``, ``u = sdd``, with the constraints of
  stage ``i`` written as rows ``alpha u + beta x <= c`` (joint acceleration, torque and, on
  painted gridpoints, TCP acceleration at gridpoint ``i`` and, interpolation
  discretisation, at ``i + 1`` with ``x_{i+1} = x + 2 ds u``) and ``0 <= x <= x_max(s_i)``
  (joint velocity, TCP speed). Backward: the controllable sets
  ``K_i = {x : exists u, rows hold, x + 2 ds u in K_{i+1}}``, ``K_N = {0}``, each an
  interval found exactly: eliminating ``u``, the set is ``{x : L(x) <= U(x)}`` with ``L``
  the largest lower bound on ``u`` (convex, piecewise linear) and ``U`` the smallest upper
  one (concave), and its ends are found by Newton steps on ``h = L - U`` from the ends of
  ``[0, x_max]`` (each step lands on the root of the active linear piece, which lies on the
  near side of the true end because ``h`` is convex, so the steps stop exactly after a few
  pieces). Forward: ``x_0 = 0``, ``u_i = U(x_i)`` (the greedy largest path acceleration),
  ``x_{i+1} = x_i + 2 ds u_i`` kept in ``K_{i+1}``.
* **Between gridpoints**: the exact joint acceleration peak per grid interval and the
  velocity at four instants (as :func:`planner.retime._overshoot`); intervals above the
  limit and their neighbours are quartered and only the pieces that failed are solved again.

toppra stays the reference (``solver="seidel"``): the tests compare the path velocities of
the two on the same grid and constraints. Compiled with numba (``cache=True``: the first
call in a fresh checkout compiles for some seconds, later processes load the cache).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

if TYPE_CHECKING:
    from robot.model import RobotModel

__all__ = [
    "RobotTables",
    "cubic_coefficients",
    "gather_rows",
    "inverse_dynamics",
    "not_a_knot_slopes",
    "overshoot_batch",
    "path_dynamics",
    "ppoly_eval",
    "press_batch",
    "segment_cumsum",
    "spline_eval",
    "spread_grids",
    "tcp_positions",
    "time_at_batch",
    "topp_batch",
]


@dataclass(frozen=True)
class RobotTables:
    """The pinocchio model of a 6R serial arm as arrays for the compiled loops.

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
    def of(cls, robot: RobotModel) -> RobotTables:
        import pinocchio as pin

        m = robot.model
        if m.njoints != 7 or list(m.parents) != [0, 0, 1, 2, 3, 4, 5]:
            raise ValueError("retime_pass: needs a serial 6-joint model")
        for j in range(1, 7):
            if not isinstance(m.joints[j].extract(), pin.JointModelRZ):
                raise ValueError("retime_pass: every joint must be revolute about z")
        if np.any(np.asarray(m.armature) != 0.0):
            raise ValueError("retime_pass: joint armature is not modelled")
        frame = m.frames[robot.tcp_id]
        if frame.parentJoint != 6:
            raise ValueError("retime_pass: the TCP frame must hang on joint 6")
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


_TABLES: dict[int, tuple[object, RobotTables]] = {}


def tables_for(robot: RobotModel) -> RobotTables:
    """:meth:`RobotTables.of`, cached per model object (the entry holds the model: an id
    alone is reused by a later model once the first is freed, and a robot with another
    brush or payload then got the old tables)."""
    key = id(robot.model)
    hit = _TABLES.get(key)
    if hit is None or hit[0] is not robot.model:
        hit = (robot.model, RobotTables.of(robot))
        _TABLES[key] = hit
    return hit[1]


# -- splines through waypoints --------------------------------------------------------------


def not_a_knot_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Knot slopes ``s_i = q'(x_i)`` (n, d) of the C2 cubic spline through ``(x_i, y_i)`` with
    not-a-knot ends (third derivative continuous at the second and the second-last knot),
    the spline ``scipy.interpolate.CubicSpline`` builds by default: for ``0 < i < n - 1``

    .. math::

        h_i s_{i-1} + 2 (h_{i-1} + h_i) s_i + h_{i-1} s_{i+1}
        = 3 (h_i m_{i-1} + h_{i-1} m_i),

    with ``h_i = x_{i+1} - x_i`` and chord slopes ``m_i``; the end rows are the not-a-knot
    conditions ``h_1 s_0 + (h_0 + h_1) s_1 = ((h_0 + 2 (h_0 + h_1)) h_1 m_0 + h_0^2 m_1) /
    (h_0 + h_1)`` (mirrored at the end). Two knots: the chord (a line); three: the parabola
    through them (``s_0 + s_1 = 2 m_0``, ``s_1 + s_2 = 2 m_1``)."""
    from scipy.linalg.lapack import dgtsv

    h = np.diff(x)
    m = np.diff(y, axis=0) / h[:, None]
    n = len(x)
    if n == 2:
        return np.vstack([m[0], m[0]])
    if n == 3:
        mid = (h[1] * m[0] + h[0] * m[1]) / (h[0] + h[1])
        return np.vstack([2.0 * m[0] - mid, mid, 2.0 * m[1] - mid])
    lower = np.empty(n - 1)
    diag = np.empty(n)
    upper = np.empty(n - 1)
    b = np.empty((n, y.shape[1]))
    diag[1:-1] = 2.0 * (h[:-1] + h[1:])
    upper[1:] = h[:-1]
    lower[:-1] = h[1:]
    b[1:-1] = 3.0 * (h[1:, None] * m[:-1] + h[:-1, None] * m[1:])
    d = x[2] - x[0]
    diag[0], upper[0] = h[1], d
    b[0] = ((h[0] + 2.0 * d) * h[1] * m[0] + h[0] ** 2 * m[1]) / d
    d = x[-1] - x[-3]
    diag[-1], lower[-1] = h[-2], d
    b[-1] = (h[-1] ** 2 * m[-2] + (2.0 * d + h[-1]) * h[-2] * m[-1]) / d
    # LAPACK's tridiagonal solver with partial pivoting (the not-a-knot rows are not
    # diagonally dominant)
    *_, slopes, info = dgtsv(lower, diag, upper, b, 1, 1, 1, 1)
    if info != 0:
        raise ValueError(f"not_a_knot_slopes: singular system (LAPACK info {info})")
    return np.asarray(slopes)


def cubic_coefficients(x: np.ndarray, y: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Piecewise-cubic (Hermite) coefficients (4, n - 1, d), highest power first, local
    variable ``s - x_i``: ``c_3 = y_i``, ``c_2 = s_i``, ``c_1 = (m_i - s_i) / h_i - t_i``,
    ``c_0 = t_i / h_i`` with ``t_i = (s_i + s_{i+1} - 2 m_i) / h_i``."""
    h = np.diff(x)[:, None]
    m = np.diff(y, axis=0) / h
    t = (slopes[:-1] + slopes[1:] - 2.0 * m) / h
    return np.stack([t / h, (m - slopes[:-1]) / h - t, slopes[:-1], y[:-1]])


# -- rigid-body chain ----------------------------------------------------------------------


@nb.njit(cache=True, inline="always")
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@nb.njit(cache=True, inline="always")
def _interval(v, lo, m, x, strict):
    """The interval of ``x`` among the ``m`` sorted values ``v[lo : lo + m]``: the last
    ``j`` with ``v[lo + j] <= x`` (``< x`` if ``strict``), clamped to ``[0, m - 2]``."""
    a, b = 0, m
    while a < b:
        h = (a + b) // 2
        if v[lo + h] < x or (not strict and v[lo + h] == x):
            a = h + 1
        else:
            b = h
    return min(max(a - 1, 0), m - 2)


@nb.njit(cache=True, inline="always")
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


@nb.njit(cache=True)
def _chain(q, jR, R):
    """``R[i] = jR[i] Rz(q_i)``: joint frame i in its parent's axes."""
    for i in range(6):
        c = math.cos(q[i])
        s = math.sin(q[i])
        for r in range(3):
            R[i, r, 0] = jR[i, r, 0] * c + jR[i, r, 1] * s
            R[i, r, 1] = -jR[i, r, 0] * s + jR[i, r, 1] * c
            R[i, r, 2] = jR[i, r, 2]


@nb.njit(cache=True)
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


@nb.njit(cache=True)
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
        na0 += nvl1 * qd[i]
        na1 -= nvl0 * qd[i]
        ndw0 += nw1 * qd[i]
        ndw1 -= nw0 * qd[i]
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


_CHUNK = 256


@nb.njit(cache=True)
def _path_dynamics(q, qs, qss, jR, jp, mass, lever, inertia, gravity, tcp):
    n = q.shape[0]
    a = np.empty((n, 6))
    b = np.empty((n, 6))
    c = np.empty((n, 6))
    p = np.empty((n, 3))
    ps = np.empty((n, 3))
    pss = np.empty((n, 3))
    n_chunks = (n + _CHUNK - 1) // _CHUNK
    for ch in nb.prange(n_chunks):
        R = np.empty((6, 3, 3))
        V = np.empty((6, 6))
        A = np.empty((6, 6))
        F = np.empty((6, 6))
        zero = np.zeros(6)
        z3 = np.zeros(3)
        ag = -gravity
        W = np.empty((3, 3))
        W2 = np.empty((3, 3))
        o = np.empty(3)
        for k in range(ch * _CHUNK, min(n, (ch + 1) * _CHUNK)):
            _chain(q[k], jR, R)
            _rnea(R, jp, zero, zero, ag, mass, lever, inertia, c[k], V, A, F)
            _rnea(R, jp, zero, qs[k], z3, mass, lever, inertia, a[k], V, A, F)
            _rnea(R, jp, qs[k], qss[k], z3, mass, lever, inertia, b[k], V, A, F)
            _flange(R, jp, W, W2, o)
            t0, t1, t2 = tcp[0], tcp[1], tcp[2]
            c0, c1, c2 = _cross(V[5, 3], V[5, 4], V[5, 5], t0, t1, t2)
            v0, v1, v2 = V[5, 0] + c0, V[5, 1] + c1, V[5, 2] + c2
            d0, d1, d2 = _cross(A[5, 3], A[5, 4], A[5, 5], t0, t1, t2)
            e0, e1, e2 = _cross(V[5, 3], V[5, 4], V[5, 5], v0, v1, v2)
            x0, x1, x2 = A[5, 0] + d0 + e0, A[5, 1] + d1 + e1, A[5, 2] + d2 + e2
            p[k, 0], p[k, 1], p[k, 2] = o[0], o[1], o[2]
            for r in range(3):
                p[k, r] += W[r, 0] * t0 + W[r, 1] * t1 + W[r, 2] * t2
                ps[k, r] = W[r, 0] * v0 + W[r, 1] * v1 + W[r, 2] * v2
                pss[k, r] = W[r, 0] * x0 + W[r, 1] * x1 + W[r, 2] * x2
    return p, ps, pss, a, b, c


def path_dynamics(
    tables: RobotTables, q: np.ndarray, qs: np.ndarray, qss: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(p, p', p'', a, b, c)`` at path points ``q`` with ``q'``, ``q''`` (rows): the TCP
    position and its first two path derivatives (base frame), and the torque constraint's
    ``tau = a sdd + b sd^2 + c`` coefficients (see the module docstring)."""
    t = tables
    return _path_dynamics(
        np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qs, dtype=float),
        np.ascontiguousarray(qss, dtype=float), t.jR, t.jp, t.mass, t.lever, t.inertia,
        t.gravity, t.tcp,
    )  # fmt: skip


@nb.njit(cache=True)
def _tcp_positions(q, jR, jp, tcp):
    n = q.shape[0]
    out = np.empty((n, 3))
    R = np.empty((6, 3, 3))
    W = np.empty((3, 3))
    W2 = np.empty((3, 3))
    o = np.empty(3)
    for k in range(n):
        _chain(q[k], jR, R)
        _flange(R, jp, W, W2, o)
        for r in range(3):
            out[k, r] = o[r] + W[r, 0] * tcp[0] + W[r, 1] * tcp[1] + W[r, 2] * tcp[2]
    return out


def tcp_positions(tables: RobotTables, q: np.ndarray) -> np.ndarray:
    """TCP positions (n, 3) [m] in the base frame at joint positions ``q`` (rows): forward
    kinematics of the same chain."""
    return _tcp_positions(np.ascontiguousarray(q, dtype=float), tables.jR, tables.jp, tables.tcp)


@nb.njit(cache=True)
def _inverse_dynamics(q, qd, qdd, jR, jp, mass, lever, inertia, gravity):
    n = q.shape[0]
    tau = np.empty((n, 6))
    n_chunks = (n + _CHUNK - 1) // _CHUNK
    for ch in nb.prange(n_chunks):
        R = np.empty((6, 3, 3))
        V = np.empty((6, 6))
        A = np.empty((6, 6))
        F = np.empty((6, 6))
        ag = -gravity
        for k in range(ch * _CHUNK, min(n, (ch + 1) * _CHUNK)):
            _chain(q[k], jR, R)
            _rnea(R, jp, qd[k], qdd[k], ag, mass, lever, inertia, tau[k], V, A, F)
    return tau


def inverse_dynamics(
    tables: RobotTables, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> np.ndarray:
    """``tau = M(q) qdd + C(q, qd) qd + g(q)`` for rows of ``q``, ``qd``, ``qdd`` (RNEA)."""
    t = tables
    f = np.ascontiguousarray
    return _inverse_dynamics(
        f(q, dtype=float), f(qd, dtype=float), f(qdd, dtype=float), t.jR, t.jp, t.mass,
        t.lever, t.inertia, t.gravity,
    )  # fmt: skip


# -- splines -------------------------------------------------------------------------------


@nb.njit(cache=True)
def spline_eval(pid, s, knot_off, knots, coef):
    """``q, q', q''`` of piece ``pid[k]``'s cubic at its local ``s[k]``; also the knot
    interval ``s`` lies in counting a point on a knot to the right one (``right``) and to the
    left one (``left``), clipped to the piece (``np.searchsorted`` sides minus one)."""
    n = len(s)
    q = np.empty((n, 6))
    qs = np.empty((n, 6))
    qss = np.empty((n, 6))
    right = np.empty(n, dtype=np.int64)
    left = np.empty(n, dtype=np.int64)
    for k in nb.prange(n):
        lo = knot_off[pid[k]]
        m = knot_off[pid[k] + 1] - lo  # knots of the piece
        x = s[k]
        # right: last knot index j with knots[j] <= x; left: last with knots[j] < x
        r = _interval(knots, lo, m, x, False)
        right[k] = r
        left[k] = _interval(knots, lo, m, x, True)
        iv = lo - pid[k] + r  # coefficient rows: one fewer than knots per piece
        d = x - knots[lo + r]
        for j in range(6):
            c0, c1, c2, c3 = coef[iv, 0, j], coef[iv, 1, j], coef[iv, 2, j], coef[iv, 3, j]
            q[k, j] = ((c0 * d + c1) * d + c2) * d + c3
            qs[k, j] = (3.0 * c0 * d + 2.0 * c1) * d + c2
            qss[k, j] = 6.0 * c0 * d + 2.0 * c1
    return q, qs, qss, right, left


@nb.njit(cache=True)
def gather_rows(old, src, fresh):
    """Rows ``old[src[i]]``, and where ``src[i] < 0`` the next row of ``fresh`` (2-D)."""
    out = np.empty((len(src), old.shape[1]))
    k = 0
    for i in range(len(src)):
        if src[i] >= 0:
            out[i, :] = old[src[i], :]
        else:
            out[i, :] = fresh[k, :]
            k += 1
    return out


@nb.njit(cache=True)
def segment_cumsum(x, off):
    """Per segment ``p`` (entries ``off[p] : off[p + 1]`` of the output, one more than of
    ``x``: ``x[off[p] : off[p + 1] - 1]`` are its steps, ``x[off[p + 1] - 1]`` lies between
    two segments and is skipped), ``concatenate(([0], cumsum(steps)))``: the same
    left-to-right sums as ``np.cumsum``."""
    out = np.empty(off[-1])
    for p in range(len(off) - 1):
        a, b = off[p], off[p + 1]
        out[a] = 0.0
        acc = 0.0
        for i in range(a, b - 1):
            acc = x[i] if i == a else acc + x[i]
            out[i + 1] = acc
    return out


@nb.njit(cache=True)
def _sorted_unique(a):
    """``np.unique`` of a float array without NaN (sorted, exact duplicates once)."""
    a = np.sort(a)
    keep = np.ones(len(a), dtype=np.bool_)
    for i in range(1, len(a)):
        keep[i] = a[i] != a[i - 1]
    return a[keep]


@nb.njit(cache=True)
def _interp(x, xp, fp):
    """``np.interp(x, xp, fp)`` for ``x`` within ``[xp[0], xp[-1]]`` and increasing ``xp``,
    with numpy's arithmetic (``slope (x - xp_j) + fp_j``, exact at the knots)."""
    out = np.empty(len(x))
    n = len(xp)
    for i in range(len(x)):
        v = x[i]
        j = np.searchsorted(xp, v, side="right") - 1  # last j with xp[j] <= v
        if j < 0:
            out[i] = fp[0]
        elif j >= n - 1:
            out[i] = fp[n - 1]
        elif xp[j] == v:
            out[i] = fp[j]
        else:
            slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
            out[i] = slope * (v - xp[j]) + fp[j]
    return out


#: Closest a first grid's spread point may be to a waypoint knot [rad of path]: nearer, it
#: gives way to the knot. toppra's interval constraints lose
#: their feasible set over a sliver (a 6 mm lift-off of the 1,906-stroke painting, a point
#: 8.8e-9 rad from a knot: "not controllable"); the refinement never splits below 2e-6.
GRID_MIN_GAP = 1e-7


@nb.njit(cache=True)
def spread_grids(knots, knot_off, weight, union, min_iv, max_iv, extra, extra_off, extra_tol):
    """The first TOPP-RA grid of every piece, as ``GridPolicy.spread`` and then
    ``planner.retime._with_extra`` make it one piece at a time (the same operations).

    Piece ``p``'s knots are ``knots[knot_off[p] : knot_off[p + 1]]``, ``weight`` per knot
    interval (one fewer per piece) the gridpoints it wants (``max(rho, per_waypoint / ds)
    ds``): ``n`` intervals (the weights' sum rounded up, clipped to ``[min_iv, max_iv]``)
    spread evenly over their running sum; with ``union`` the knots join the grid (a spread
    point within :data:`GRID_MIN_GAP` of one gives way to it) and a point within ``1e-9``
    of the length after the previous one is dropped; the ends are
    exactly 0 and the length. Then the ``extra`` points ``extra[extra_off[p] :
    extra_off[p + 1]]`` inside the path farther than ``extra_tol`` times the length from
    the grid join it. Returns ``(grid, grid_off)``, concatenated."""
    P = len(knot_off) - 1
    parts = []
    total = 0
    for p in range(P):
        lo, hi = knot_off[p], knot_off[p + 1]
        kn = knots[lo:hi]
        w = weight[lo - p : hi - p - 1]
        cum = np.empty(len(kn))
        cum[0] = 0.0
        acc = 0.0
        for i in range(len(w)):
            acc = w[i] if i == 0 else acc + w[i]
            cum[i + 1] = acc
        s_end = kn[-1]
        n = int(math.ceil(cum[-1] - 1e-9))
        n = min(max(n, min_iv), max_iv)
        step = cum[-1] / n
        x = np.empty(n + 1)
        for i in range(n + 1):
            x[i] = i * step + 0.0
        x[n] = cum[-1]
        grid = _interp(x, cum, kn)
        if union:
            far = np.ones(len(grid), dtype=np.bool_)
            for i in range(len(grid)):
                j = min(max(np.searchsorted(kn, grid[i]), 1), len(kn) - 1)
                far[i] = min(grid[i] - kn[j - 1], kn[j] - grid[i]) > GRID_MIN_GAP
            u = _sorted_unique(np.concatenate((grid[far], kn)))
            keep = np.ones(len(u), dtype=np.bool_)
            tol = 1e-9 * max(s_end, 1e-9)
            for i in range(1, len(u)):
                keep[i] = u[i] - u[i - 1] > tol
            grid = u[keep]
        grid[0] = 0.0
        grid[-1] = s_end
        e = extra[extra_off[p] : extra_off[p + 1]]
        if len(e):
            e = e[(e > 0.0) & (e < grid[-1])]
            add = np.ones(len(e), dtype=np.bool_)
            for i in range(len(e)):
                j = min(max(np.searchsorted(grid, e[i]), 1), len(grid) - 1)
                gap = min(e[i] - grid[j - 1], grid[j] - e[i])
                add[i] = gap > extra_tol * grid[-1]
            grid = _sorted_unique(np.concatenate((grid, e[add])))
        parts.append(grid)
        total += len(grid)
    out = np.empty(total)
    off = np.zeros(P + 1, dtype=np.int64)
    for p in range(P):
        off[p + 1] = off[p] + len(parts[p])
        out[off[p] : off[p + 1]] = parts[p]
    return out, off


@nb.njit(cache=True)
def ppoly_eval(pid, s, knot_off, knots, coef):
    """``q(s[k])`` of piece ``pid[k]``'s cubic (tables as :func:`spline_eval`) with
    ``scipy.interpolate.PPoly``'s arithmetic (the power sum ``c_3 + c_2 d + c_1 d^2 + c_0
    d^3`` term by term, ``d = s - x_i``; its interval search, ends extrapolated), so the
    values equal the profile splines' own ``path(s)`` bit for bit (a test)."""
    n = len(s)
    K = coef.shape[1]
    q = np.empty((n, coef.shape[2]))
    for k in range(n):
        lo = knot_off[pid[k]]
        m = knot_off[pid[k] + 1] - lo
        r = _interval(knots, lo, m, s[k], False)
        iv = lo - pid[k] + r
        d = s[k] - knots[lo + r]
        for j in range(coef.shape[2]):
            res = 0.0
            z = 1.0
            for kp in range(K):
                res = res + coef[iv, K - kp - 1, j] * z * 1.0
                if kp < K - 1:
                    z *= d
            q[k, j] = res
    return q


# -- TOPP-RA -------------------------------------------------------------------------------

#: Most rows of one stage's LP: 2 sides x (6 joint accelerations + 6 torques + 3 TCP axes)
#: x 2 gridpoints, plus the two rows of the next controllable set.
_ROWS = 2 * 15 * 2 + 2
#: Feasibility tolerance of ``h = L - U`` relative to the size of the bounds on ``u``.
_TOL = 1e-10


@nb.njit(cache=True)
def _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc):
    """Rows ``ra u + rb x <= rc`` of stage ``g`` (gridpoints g, g + 1); returns their count."""
    n = 0
    for side in range(2):
        h = g + side
        f = 2.0 * ds if side == 1 else 0.0  # x_{g+1} = x + 2 ds u
        for j in range(6):
            al = qs[h, j] + f * qss[h, j]
            be = qss[h, j]
            ra[n], rb[n], rc[n] = al, be, a_lim[j]
            ra[n + 1], rb[n + 1], rc[n + 1] = -al, -be, a_lim[j]
            al = ta[h, j] + f * tb[h, j]
            be = tb[h, j]
            ra[n + 2], rb[n + 2], rc[n + 2] = al, be, tau_lim[j] - tc[h, j]
            ra[n + 3], rb[n + 3], rc[n + 3] = -al, -be, tau_lim[j] + tc[h, j]
            n += 4
        for j in range(3):
            be = pss[h, j]
            al = ps[h, j] + f * be
            if al == 0.0 and be == 0.0:
                continue  # no TCP acceleration limit at this gridpoint
            ra[n], rb[n], rc[n] = al, be, a_tcp
            ra[n + 1], rb[n + 1], rc[n + 1] = -al, -be, a_tcp
            n += 2
    return n


@nb.njit(cache=True)
def _bounds(n, ra, rb, rc, x):
    """``(L, dL/dx, U, dU/dx)``: the largest lower and smallest upper bound on ``u`` at ``x``
    over rows with ``ra != 0`` (``-inf``/``inf`` when there is none)."""
    lo = -np.inf
    up = np.inf
    dlo = 0.0
    dup = 0.0
    for r in range(n):
        a = ra[r]
        if a > 0.0:
            v = (rc[r] - rb[r] * x) / a
            if v < up:
                up = v
                dup = -rb[r] / a
        elif a < 0.0:
            v = (rc[r] - rb[r] * x) / a
            if v > lo:
                lo = v
                dlo = -rb[r] / a
    return lo, dlo, up, dup


@nb.njit(cache=True)
def _edge(n, ra, rb, rc, x, xmin, xmax, upward):
    """The end of ``{x in [xmin, xmax] : L(x) <= U(x)}`` nearest ``x`` (``xmax`` when
    ``upward`` is False, i.e. moving down from the top; ``xmin`` when True), by Newton steps
    on the convex ``h = L - U``; NaN when the set is empty."""
    for _ in range(200):
        lo, dlo, up, dup = _bounds(n, ra, rb, rc, x)
        h = lo - up
        if h <= _TOL * (1.0 + abs(lo) + abs(up)) or not math.isfinite(h):
            return x
        slope = dlo - dup
        if upward:
            if slope >= 0.0:
                return np.nan
        elif slope <= 0.0:
            return np.nan
        x_new = x - h / slope
        if x_new == x:
            return x
        x = x_new
        if x < xmin - 1e-12 * (1.0 + abs(xmin)) or x > xmax + 1e-12 * (1.0 + abs(xmax)):
            return np.nan
    return x


@nb.njit(cache=True)
def _solve_one(g0, g1, s, qs, qss, ta, tb, tc, ps, pss, xmax, a_lim, tau_lim, a_tcp, x, klo, khi):
    """TOPP-RA of the problem on gridpoints ``g0 .. g1`` (inclusive), rest to rest. Writes
    ``x``; returns -1, or the first stage whose controllable set is empty (``g1 - g0`` when
    the start at rest is not controllable)."""
    ra = np.empty(_ROWS)
    rb = np.empty(_ROWS)
    rc = np.empty(_ROWS)
    klo[g1] = 0.0
    khi[g1] = 0.0
    for g in range(g1 - 1, g0 - 1, -1):
        ds = s[g + 1] - s[g]
        n = _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc)
        ra[n], rb[n], rc[n] = 2.0 * ds, 1.0, khi[g + 1]
        ra[n + 1], rb[n + 1], rc[n + 1] = -2.0 * ds, -1.0, -klo[g + 1]
        n += 2
        xl, xh = 0.0, xmax[g]
        # rows without u bound x directly
        for r in range(n):
            if ra[r] == 0.0:
                if rb[r] > 0.0:
                    xh = min(xh, rc[r] / rb[r])
                elif rb[r] < 0.0:
                    xl = max(xl, rc[r] / rb[r])
        if xl > xh:
            return g - g0
        hi = _edge(n, ra, rb, rc, xh, xl, xh, False)
        lo = _edge(n, ra, rb, rc, xl, xl, xh, True)
        if math.isnan(hi) or math.isnan(lo):
            return g - g0
        klo[g] = lo
        khi[g] = max(hi, lo)
    if klo[g0] > 1e-9 * (1.0 + khi[g0]):
        return g1 - g0
    x[g0] = 0.0
    for g in range(g0, g1):
        ds = s[g + 1] - s[g]
        n = _stage_rows(g, ds, qs, qss, ta, tb, tc, ps, pss, a_lim, tau_lim, a_tcp, ra, rb, rc)
        ra[n], rb[n], rc[n] = 2.0 * ds, 1.0, khi[g + 1]
        n += 1
        _, _, up, _ = _bounds(n, ra, rb, rc, x[g])
        xn = x[g] + 2.0 * ds * up
        x[g + 1] = min(max(xn, klo[g + 1], 0.0), khi[g + 1])
    x[g1] = 0.0
    return -1


@nb.njit(cache=True)
def _topp_batch(off, s, qs, qss, ta, tb, tc, ps, pss, xmax, a_lim, tau_lim, a_tcp):
    G = len(s)
    x = np.zeros(G)
    klo = np.zeros(G)
    khi = np.zeros(G)
    P = len(off) - 1
    status = np.full(P, -1, dtype=np.int64)
    for k in nb.prange(P):
        status[k] = _solve_one(
            off[k], off[k + 1] - 1, s, qs, qss, ta, tb, tc, ps, pss, xmax, a_lim, tau_lim,
            a_tcp, x, klo, khi,
        )  # fmt: skip
    return x, status


def topp_batch(
    off: np.ndarray,
    s: np.ndarray,
    qs: np.ndarray,
    qss: np.ndarray,
    torque: tuple[np.ndarray, np.ndarray, np.ndarray],
    tcp: tuple[np.ndarray, np.ndarray],
    xmax: np.ndarray,
    a_lim: np.ndarray,
    tau_lim: np.ndarray,
    a_tcp: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Rest-to-rest TOPP-RA of many problems at once.

    Problem ``k`` has gridpoints ``off[k] .. off[k+1] - 1`` of the concatenated arrays
    (``s``: path positions, increasing within a problem). Constraints per gridpoint:
    ``|q' u + q'' x| <= a_lim``, ``|a u + b x + c| <= tau_lim`` (``torque = (a, b, c)``),
    ``|p' u + p'' x| <= a_tcp`` per axis (``tcp = (p', p'')``, rows of zeros: none there),
    all interpolated over each grid interval, and ``0 <= x <= xmax``.

    Returns ``(x, status)``: ``x = sd^2`` per gridpoint, and per problem -1 (solved) or
    the stage (gridpoint index within the problem) where it is infeasible.
    """
    f = np.ascontiguousarray
    return _topp_batch(
        f(off, dtype=np.int64), f(s, dtype=float), f(qs, dtype=float), f(qss, dtype=float),
        f(torque[0], dtype=float), f(torque[1], dtype=float), f(torque[2], dtype=float),
        f(tcp[0], dtype=float), f(tcp[1], dtype=float), f(xmax, dtype=float),
        f(a_lim, dtype=float), f(tau_lim, dtype=float), float(a_tcp),
    )  # fmt: skip


# -- limits between gridpoints -------------------------------------------------------------

#: Points per grid interval where the velocity is checked (as ``planner.retime._CHECKS``).
_CHECKS = 4


@nb.njit(cache=True)
def _derivs_at(lo, m, cbase, knots, coef, x, qs, qss):
    """``q'``, ``q''`` at ``x`` of the piece whose knots are ``knots[lo : lo + m]`` and
    whose coefficient rows start at ``cbase`` (into ``qs``, ``qss``, (6,) each)."""
    r = _interval(knots, lo, m, x, False)
    d = x - knots[lo + r]
    iv = cbase + r
    for j in range(6):
        c0, c1, c2 = coef[iv, 0, j], coef[iv, 1, j], coef[iv, 2, j]
        qs[j] = (3.0 * c0 * d + 2.0 * c1) * d + c2
        qss[j] = 6.0 * c0 * d + 2.0 * c1


@nb.njit(cache=True)
def overshoot_batch(off, pid, s, x, knot_off, knots, coef, v_lim, a_lim):
    """Per grid interval (at the index of its first gridpoint; a problem's last gridpoint
    gets 0), the largest ratio of a joint velocity or acceleration to its limit inside it:
    the velocity at ``_CHECKS`` instants, the acceleration exactly (a quadratic in ``s``
    within a knot interval: its peak is at an end or at its vertex; see
    ``planner.retime._overshoot``)."""
    G = len(s)
    ratio = np.zeros(G)
    P = len(off) - 1
    for k in nb.prange(P):
        p = pid[off[k]]
        lo = knot_off[p]
        m = knot_off[p + 1] - lo
        cbase = lo - p
        qs = np.empty(6)
        qss = np.empty(6)
        q0 = np.empty(6)
        q00 = np.empty(6)
        q1 = np.empty(6)
        q11 = np.empty(6)
        for g in range(off[k], off[k + 1] - 1):
            ds = s[g + 1] - s[g]
            x0 = max(x[g], 0.0)
            x1 = max(x[g + 1], 0.0)
            sd0 = math.sqrt(x0)
            sd1 = math.sqrt(x1)
            u = (x1 - x0) / (2.0 * ds)
            if sd0 + sd1 <= 0.0:
                # Stalled: the greedy pass met a pinched controllable set on a coarse grid
                # (toppra leaves sd ~ 1e-4 there, a crawl of seconds); refine it.
                ratio[g] = np.inf
                continue
            dt = 2.0 * ds / (sd0 + sd1)
            worst = 0.0
            for c in range(_CHECKS):
                tau = (c + 0.5) / _CHECKS * dt
                sc = min(max(s[g] + sd0 * tau + 0.5 * u * tau * tau, s[g]), s[g + 1])
                sd = max(sd0 + u * tau, 0.0)
                _derivs_at(lo, m, cbase, knots, coef, sc, qs, qss)
                for j in range(6):
                    worst = max(worst, abs(qs[j] * sd) / v_lim[j])
                    worst = max(worst, abs(qs[j] * u + qss[j] * sd * sd) / a_lim[j])
            _derivs_at(lo, m, cbase, knots, coef, s[g], q0, q00)
            _derivs_at(lo, m, cbase, knots, coef, s[g + 1], q1, q11)
            _derivs_at(lo, m, cbase, knots, coef, s[g] + 0.5 * ds, qs, qss)
            xm = x0 + u * ds
            for j in range(6):
                f0 = q0[j] * u + q00[j] * x0
                f1 = q1[j] * u + q11[j] * x1
                fm = qs[j] * u + qss[j] * xm
                b = 4.0 * fm - 3.0 * f0 - f1
                c2 = 2.0 * (f0 + f1) - 4.0 * fm
                t = 0.0
                if c2 != 0.0:
                    t = min(max(-b / (2.0 * c2), 0.0), 1.0)
                fv = f0 + b * t + c2 * t * t
                worst = max(worst, max(abs(f0), abs(f1), abs(fv)) / a_lim[j])
            ratio[g] = worst
    return ratio


@nb.njit(cache=True)
def time_at_batch(pid, s, goff, grid, sd, sdd, ts):
    """``planner.retime._time_at`` of many profiles: the time profile ``pid[k]`` reaches
    ``s[k]``, profile ``p``'s gridpoints ``grid``, ``sd``, ``ts`` at ``goff[p] :
    goff[p + 1]`` and its ``sdd`` one fewer (rows ``goff[p] - p`` on); the same operations.
    """
    n = len(s)
    out = np.empty(n)
    for k in range(n):
        p = pid[k]
        g0 = goff[p]
        i = g0 + _interval(grid, g0, goff[p + 1] - g0, s[k], False)
        ds = max(s[k] - grid[i], 0.0)
        v = sd[i]
        root = math.sqrt(max(v * v + 2.0 * sdd[i - p] * ds, 0.0))
        tau = 2.0 * ds / (v + root) if v + root > 0 else 0.0
        out[k] = min(ts[i] + tau, ts[i + 1])
    return out


@nb.njit(cache=True)
def press_batch(pid, s, koff, knots, press):
    """The waypoint part of ``planner.retime.SegmentProfile.pressed`` for many profiles
    (profile ``p``'s knots and 0/1 press flags at ``koff[p] : koff[p + 1]``, at least two):
    ``(out, near, iv)``: pressed outright (the flags' interpolant ``>= 1 - 1e-12``), in
    or next to a touch-down or lift-off interval (interpolant ``> 1e-12``, or a pressed
    knot one before or two after the interval when a profile has more than two knots),
    and the knot interval of ``s`` (``np.searchsorted`` right minus one, clipped)."""
    n = len(s)
    out = np.empty(n, dtype=np.bool_)
    near = np.empty(n, dtype=np.bool_)
    iv = np.empty(n, dtype=np.int64)
    for k in range(n):
        p = pid[k]
        lo = koff[p]
        m = koff[p + 1] - lo
        x = s[k]
        r = _interval(knots, lo, m, x, False)
        iv[k] = r
        # np.interp(x, knots, press): numpy's arithmetic (exact at a knot, ends clamped)
        if x < knots[lo]:
            value = press[lo]
        elif x >= knots[lo + m - 1]:
            value = press[lo + m - 1]
        elif knots[lo + r] == x:
            value = press[lo + r]
        else:
            slope = (press[lo + r + 1] - press[lo + r]) / (knots[lo + r + 1] - knots[lo + r])
            value = slope * (x - knots[lo + r]) + press[lo + r]
        out[k] = value >= 1.0 - 1e-12
        nk = value > 1e-12
        if m > 2:
            if r >= 1 and press[lo + r - 1] > 0.5:
                nk = True
            if r + 2 <= m - 1 and press[lo + r + 2] > 0.5:
                nk = True
        near[k] = nk
    return out, near, iv


@nb.njit(cache=True)
def _sample_eval(pid, t, goff, ts, grid, sd, sdd, knot_off, knots, coef):
    n = len(t)
    s_out = np.empty(n)
    q = np.empty((n, 6))
    qd = np.empty((n, 6))
    qdd = np.empty((n, 6))
    qs = np.empty(6)
    qss = np.empty(6)
    for k in range(n):
        p = pid[k]
        g0 = goff[p]
        m = goff[p + 1] - g0  # gridpoints of the profile
        tk = min(max(t[k], 0.0), ts[g0 + m - 1])
        i = g0 + _interval(ts, g0, m, tk, False)  # last gridpoint with ts <= t
        tau = tk - ts[i]
        iv = i - p  # interval rows: one fewer than gridpoints per profile
        x = grid[i] + sd[i] * tau + 0.5 * sdd[iv] * tau * tau
        x = min(max(x, grid[i]), grid[i + 1])
        v = max(sd[i] + sdd[iv] * tau, 0.0)
        s_out[k] = x
        lo = knot_off[p]
        mk = knot_off[p + 1] - lo
        r = _interval(knots, lo, mk, x, False)
        d = x - knots[lo + r]
        row = lo - p + r
        for j in range(6):
            c0, c1, c2, c3 = coef[row, 0, j], coef[row, 1, j], coef[row, 2, j], coef[row, 3, j]
            q[k, j] = ((c0 * d + c1) * d + c2) * d + c3
            qs[j] = (3.0 * c0 * d + 2.0 * c1) * d + c2
            qss[j] = 6.0 * c0 * d + 2.0 * c1
            qd[k, j] = qs[j] * v
            qdd[k, j] = qs[j] * sdd[iv] + qss[j] * v * v
    return s_out, q, qd, qdd


def sample_eval(
    pid: np.ndarray,
    t: np.ndarray,
    profiles: list[tuple[np.ndarray, ...]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(s, q, qd, qdd)`` at local times ``t[k]`` of profile ``pid[k]``, each profile given
    as ``(ts, grid, sd, sdd, knots, coef)`` (constant path acceleration per grid interval,
    the cubic spline's coefficients (4, n - 1, 6)), as ``SegmentProfile.evaluate``."""
    f = np.ascontiguousarray
    goff = np.concatenate(([0], np.cumsum([len(p[0]) for p in profiles]))).astype(np.int64)
    koff = np.concatenate(([0], np.cumsum([len(p[4]) for p in profiles]))).astype(np.int64)
    ts, grid, sd, sdd, knots = (f(np.concatenate([p[j] for p in profiles])) for j in range(5))
    coef = f(np.concatenate([np.transpose(p[5], (1, 0, 2)) for p in profiles]), dtype=float)
    return _sample_eval(
        f(pid, dtype=np.int64), f(t, dtype=float), goff, ts, grid, sd, sdd, koff, knots, coef
    )
