"""The thesis' Lagrangian (casadi) against pinocchio's RNEA / CRBA on the same model."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from robot.lagrangian import (
    LagrangianDynamics,
    dh_partials,
    dh_T_link_frames,
    link_pseudo_inertias,
    pseudo_inertia,
    transform_pseudo_inertia,
)
from robot.model import build_model, dh_chain
from robot.tool import Brush

N_SAMPLES = 50
TOL = 1e-9


class Pair:
    """A Lagrangian model and the pinocchio model built with the same brush and payload."""

    def __init__(self, payload_mass: float) -> None:
        self.lagrangian = LagrangianDynamics(Brush(), payload_mass)
        self.model = build_model(Brush(), payload_mass)
        self.data = self.model.createData()


@pytest.fixture(scope="module", params=[0.0, 3.0], ids=["no_payload", "payload_3kg"])
def pair(request: pytest.FixtureRequest) -> Pair:
    return Pair(request.param)


def samples(model: pin.Model, n: int = N_SAMPLES, seed: int = 0):
    """Seeded random (q, qd, qdd) within the position and speed limits."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        qd = rng.uniform(-1.0, 1.0, 6) * model.velocityLimit
        qdd = rng.uniform(-1.0, 1.0, 6) * model.velocityLimit / 0.15
        yield q, qd, qdd


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_inverse_dynamics_matches_rnea(pair: Pair) -> None:
    errs = [
        rel(
            pair.lagrangian.inverse_dynamics(q, qd, qdd),
            pin.rnea(pair.model, pair.data, q, qd, qdd),
        )
        for q, qd, qdd in samples(pair.model)
    ]
    assert max(errs) < TOL


def test_mass_matrix_matches_crba(pair: Pair) -> None:
    for q, _, _ in samples(pair.model, seed=1):
        M_l = pair.lagrangian.mass_matrix(q)
        M_p = pin.crba(pair.model, pair.data, q)
        M_p = np.triu(M_p) + np.triu(M_p, 1).T
        np.testing.assert_array_equal(M_l, M_l.T)
        assert rel(M_l, M_p) < TOL
        assert np.linalg.eigvalsh(M_l).min() > 0.0


def test_gravity_matches_pinocchio(pair: Pair) -> None:
    for q, _, _ in samples(pair.model, seed=2):
        g_p = pin.computeGeneralizedGravity(pair.model, pair.data, q)
        assert rel(pair.lagrangian.gravity(q), g_p) < TOL


def test_coriolis_matches_nonlinear_effects(pair: Pair) -> None:
    for q, qd, _ in samples(pair.model, seed=3):
        nle = pin.nonLinearEffects(pair.model, pair.data, q, qd)
        c = pair.lagrangian.coriolis(q, qd) + pair.lagrangian.gravity(q)
        assert rel(c, nle) < TOL


def test_energies_match_pinocchio(pair: Pair) -> None:
    for q, qd, _ in samples(pair.model, n=10, seed=4):
        K = pair.lagrangian.kinetic_energy(q, qd)
        assert K == pytest.approx(pin.computeKineticEnergy(pair.model, pair.data, q, qd), rel=TOL)
        assert K == pytest.approx(0.5 * qd @ pair.lagrangian.mass_matrix(q) @ qd, rel=TOL)
        # pinocchio's potential is also m g z with the base frame at zero height.
        P_p = pin.computePotentialEnergy(pair.model, pair.data, q)
        assert pair.lagrangian.potential_energy(q) == pytest.approx(P_p, rel=TOL)


def test_payload_changes_torques() -> None:
    """The payload is really in J_6: its weight adds ``-m g x_tcp`` to the shoulder's g_2.

    ``g = dP/dq``; +q2 tilts the arm forward and lowers the TCP, so dP/dq2 < 0.
    """
    light, heavy = LagrangianDynamics(Brush(), 0.0), LagrangianDynamics(Brush(), 3.0)
    q = np.zeros(6)  # arm stretched forward: TCP at x = 0.374 + brush, shoulder at x = 0
    dg = heavy.gravity(q)[1] - light.gravity(q)[1]
    tcp_x = 0.374 + Brush().length
    assert dg == pytest.approx(-3.0 * 9.81 * tcp_x, rel=1e-12)


def test_link_poses_are_the_dh_products() -> None:
    lag = LagrangianDynamics()
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        T = np.eye(4)
        for Ti, Ai in zip(lag.link_poses(q), dh_chain(q), strict=True):
            T = T @ Ai
            np.testing.assert_allclose(Ti, T, atol=1e-14)
    flange = lag.link_poses(np.zeros(6))[5]
    np.testing.assert_allclose(flange[:3, 3], [0.374, 0.0, 0.630], atol=1e-15)
    np.testing.assert_allclose(flange[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)


def test_q_rule_partials_match_finite_differences() -> None:
    """U_ij = A_1..A_{j-1} Q A_j..A_i equals dT_0i/dq_j (central differences), 0 for j > i."""
    q = ca.SX.sym("q", 6)
    T, U = dh_partials(q)
    f_T = ca.Function("T", [q], T)
    f_U = ca.Function("U", [q], [U[i][j] for i in range(6) for j in range(i + 1)])
    rng = np.random.default_rng(6)
    h = 1e-6
    for _ in range(5):
        q0 = rng.uniform(-np.pi, np.pi, 6)
        Us = iter(f_U(q0))
        for i in range(6):
            for j in range(i + 1):
                dq = np.zeros(6)
                dq[j] = h
                fd = (np.array(f_T(q0 + dq)[i]) - np.array(f_T(q0 - dq)[i])) / (2 * h)
                np.testing.assert_allclose(np.array(next(Us)), fd, atol=1e-9)
            for j in range(i + 1, 6):
                dq = np.zeros(6)
                dq[j] = h
                np.testing.assert_allclose(f_T(q0 + dq)[i], f_T(q0)[i], atol=1e-15)


def test_pseudo_inertia_is_second_moment_of_point_masses() -> None:
    """J = sum m_k r_k r_k^T for a cloud of point masses, with the thesis' sign of I_xy."""
    rng = np.random.default_rng(7)
    pts = rng.normal([0.1, -0.05, 0.2], [0.03, 0.05, 0.02], size=(40, 3))
    masses = rng.uniform(0.1, 1.0, 40)
    m = masses.sum()
    c = masses @ pts / m
    d = pts - c
    I_com = sum(
        mk * (dk @ dk * np.eye(3) - np.outer(dk, dk)) for mk, dk in zip(masses, d, strict=True)
    )
    r = np.hstack([pts, np.ones((40, 1))])
    expected = (masses[:, None] * r).T @ r
    np.testing.assert_allclose(pseudo_inertia(m, c, I_com), expected, atol=1e-14)
    # Same cloud seen from another frame: J transforms as X J X^T.
    X = np.eye(4)
    X[:3, :3] = pin.rpy.rpyToMatrix(0.3, -1.1, 2.0)
    X[:3, 3] = [0.2, 0.1, -0.4]
    r_a = r @ X.T
    np.testing.assert_allclose(
        transform_pseudo_inertia(X, expected), (masses[:, None] * r_a).T @ r_a, atol=1e-14
    )


def test_link_frames_conversion_is_rigid() -> None:
    """dh_i_T_link_i is a proper rigid transform and agrees with the pinocchio frames."""
    model = build_model()
    data = model.createData()
    rng = np.random.default_rng(8)
    q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    for i, X in enumerate(dh_T_link_frames()):
        np.testing.assert_allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-15)
        dh = data.oMf[model.getFrameId(f"dh_{i + 1}")].homogeneous
        link = data.oMf[model.getFrameId(f"link_{i + 1}")].homogeneous
        np.testing.assert_allclose(dh @ X, link, atol=1e-14)
    # Link masses land in the last entry, brush in J_6.
    J = link_pseudo_inertias(Brush(mass=0.0), 0.0)
    assert J[5][3, 3] == pytest.approx(0.137)
