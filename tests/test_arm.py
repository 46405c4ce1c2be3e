"""The arm model against independent derivations: point-mass kinematics, Christoffel symbols."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcetrack.envs.arm import (
    coriolis_matrix,
    disturbance_torque,
    forward_kinematics,
    friction_torque,
    gravity_vector,
    jacobian,
    jacobian_dot,
    mass_matrix,
    mechanical_energy,
)

M1, M2, L1, L2, G = 2.0, 3.0, 1.0, 1.0, 9.8
RNG = np.random.default_rng(12345)
STATES = [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3.0, 3.0, 2)) for _ in range(50)]


def mass(q: np.ndarray, m1=M1, m2=M2, l1=L1, l2=L2) -> np.ndarray:
    m11, m12, m22 = mass_matrix(q[1], m1, m2, l1, l2)
    return np.array([[m11, m12], [m12, m22]])


def coriolis(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    return np.array(coriolis_matrix(q[1], dq[0], dq[1], M2, L1, L2)).reshape(2, 2)


def point_mass_kinetic_energy(q: np.ndarray, dq: np.ndarray, eps: float = 1e-6) -> float:
    """½Σ m·|v|² with the velocities of the two point masses from central differences."""

    def positions(angles):
        elbow = np.array([L1 * math.cos(angles[0]), L1 * math.sin(angles[0])])
        return elbow, np.array(forward_kinematics(angles[0], angles[1], L1, L2))

    (e_plus, t_plus), (e_minus, t_minus) = positions(q + eps * dq), positions(q - eps * dq)
    v_elbow, v_tip = (e_plus - e_minus) / (2 * eps), (t_plus - t_minus) / (2 * eps)
    return 0.5 * M1 * v_elbow @ v_elbow + 0.5 * M2 * v_tip @ v_tip


@pytest.mark.parametrize(("q", "dq"), STATES[:20])
def test_mass_matrix_is_the_kinetic_energy_of_the_point_masses(q, dq):
    assert 0.5 * dq @ mass(q) @ dq == pytest.approx(point_mass_kinetic_energy(q, dq), rel=1e-8)


def test_mass_matrix_symmetric_positive_definite_over_random_configurations():
    for q, _ in STATES:
        for params in [(M1, M2, L1, L2), (1.6, 3.3, 1.1, 0.9), (0.1, 10.0, 0.3, 2.0)]:
            m = mass(q, *params)
            assert np.array_equal(m, m.T)
            assert np.linalg.eigvalsh(m).min() > 0.0


def test_mdot_minus_2c_is_skew_symmetric():
    eps = 1e-6
    for q, dq in STATES:
        m_dot = (mass(q + eps * dq) - mass(q - eps * dq)) / (2 * eps)
        n = m_dot - 2 * coriolis(q, dq)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-7)
        zeta = RNG.normal(size=2)
        assert abs(zeta @ n @ zeta) < 1e-7


def test_coriolis_vector_matches_christoffel_symbols_of_m():
    eps = 1e-6
    for q, dq in STATES:
        dm = [(mass(q + eps * e) - mass(q - eps * e)) / (2 * eps) for e in np.eye(2)]
        christoffel = np.array(
            [
                sum(
                    0.5 * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * dq[j] * dq[k]
                    for j in range(2)
                    for k in range(2)
                )
                for i in range(2)
            ]
        )
        np.testing.assert_allclose(coriolis(q, dq) @ dq, christoffel, atol=1e-7)


def test_printed_coriolis_of_eq77_is_not_skew_symmetric():
    """Erratum E1: the C printed in eq. (77) breaks Property 3."""
    q, dq = np.array([0.3, 1.1]), np.array([0.7, -1.3])
    h = M2 * L1 * L2 * math.sin(q[1])
    printed = np.array([[-2 * h * dq[1], h * dq[1]], [h * dq[1], 0.0]])
    eps = 1e-6
    n = (mass(q + eps * dq) - mass(q - eps * dq)) / (2 * eps) - 2 * printed
    assert np.abs(n + n.T).max() > 1.0


def test_gravity_is_the_gradient_of_the_potential():
    eps = 1e-6
    for q, _ in STATES:

        def potential(a):
            return mechanical_energy(a[0], a[1], 0.0, 0.0, M1, M2, L1, L2, G)

        numeric = [(potential(q + eps * e) - potential(q - eps * e)) / (2 * eps) for e in np.eye(2)]
        np.testing.assert_allclose(
            gravity_vector(q[0], q[1], M1, M2, L1, L2, G), numeric, atol=1e-6
        )


def test_jacobian_matches_finite_differences_of_forward_kinematics():
    eps = 1e-6
    for q, _ in STATES:
        columns = [
            (
                np.array(forward_kinematics(*(q + eps * e), 1.1, 0.9))
                - np.array(forward_kinematics(*(q - eps * e), 1.1, 0.9))
            )
            / (2 * eps)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(
            np.array(jacobian(q[0], q[1], 1.1, 0.9)).reshape(2, 2),
            np.column_stack(columns),
            atol=1e-8,
        )


def test_jacobian_dot_matches_finite_differences_along_the_motion():
    eps = 1e-6
    for q, dq in STATES:
        numeric = (
            np.array(jacobian(*(q + eps * dq), L1, L2))
            - np.array(jacobian(*(q - eps * dq), L1, L2))
        ) / (2 * eps)
        np.testing.assert_allclose(
            jacobian_dot(q[0], q[1], dq[0], dq[1], L1, L2), numeric, atol=1e-7
        )


def test_friction_and_disturbance_are_the_papers():
    assert friction_torque(0.5, -2.0, 1.0) == pytest.approx((3 * 0.5 + 0.8, -2.0 - 1.1))
    assert friction_torque(0.0, 0.0, 1.0) == (0.0, 0.0)
    assert friction_torque(0.5, -2.0, 2.0) == pytest.approx((2 * (1.5 + 0.8), 2 * (-3.1)))
    t = 0.7
    assert disturbance_torque(t, 1.0) == pytest.approx((-3 * math.cos(2 * t), 3 * math.sin(t)))
    assert disturbance_torque(t, 3.0) == pytest.approx((-9 * math.cos(2 * t), 9 * math.sin(t)))
