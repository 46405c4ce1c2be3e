"""Rigid-body dynamics and kinematics of the two-link planar arm (paper §2.2 and §5).

The arm carries point masses ``m1`` and ``m2`` at the ends of links of length ``l1`` and ``l2``;
joint angles are absolute for link 1 and relative for link 2; gravity acts along −y.
The equation of motion is eq. (7) of the paper,

    M(q) q̈ + C(q, q̇) q̇ + G(q) + τ_f(q̇) + τ_d(t) = τ − Jᵀ(q) F_e,

with M, G from eq. (77) and J from eq. (78), which are consistent with point masses.

**Deviation from the paper.** The Coriolis matrix printed in eq. (77) is wrong (errata E1 in
``docs/errata.md``): it gives the wrong C·q̇ and Ṁ − 2C is not skew-symmetric. We use the
Christoffel form derived from M,

    h = m2·l1·l2·sin q2,   C = [[−h·q̇2, −h·(q̇1 + q̇2)], [h·q̇1, 0]],

which satisfies Property 3 (tested in ``tests/test_arm.py``), so a passive frictionless arm
conserves energy.

Every function here is a scalar ``numba`` kernel returning tuples of floats: the simulator calls
them10,000 times per simulated 10 s, so they must not allocate. The controllers reuse the same
kernels with their own *nominal* parameters (one home for the model).
"""

from __future__ import annotations

import math

from forcetrack.envs.jit import njit


@njit(cache=True, error_model="numpy", inline="always")
def forward_kinematics(q1: float, q2: float, l1: float, l2: float) -> tuple[float, float]:
    """End-effector position X = P(q) (eq. 12) of the two-link arm."""
    q12 = q1 + q2
    return l1 * math.cos(q1) + l2 * math.cos(q12), l1 * math.sin(q1) + l2 * math.sin(q12)


@njit(cache=True, error_model="numpy", inline="always")
def jacobian(q1: float, q2: float, l1: float, l2: float) -> tuple[float, float, float, float]:
    """Jacobian J(q) of eq. (78), returned row-major as (J11, J12, J21, J22)."""
    q12 = q1 + q2
    s12 = math.sin(q12)
    c12 = math.cos(q12)
    return (
        -l1 * math.sin(q1) - l2 * s12,
        -l2 * s12,
        l1 * math.cos(q1) + l2 * c12,
        l2 * c12,
    )


@njit(cache=True, error_model="numpy", inline="always")
def jacobian_dot(
    q1: float, q2: float, dq1: float, dq2: float, l1: float, l2: float
) -> tuple[float, float, float, float]:
    """Time derivative dJ/dt = Σ_k (∂J/∂q_k)·q̇_k at fixed link lengths, row-major."""
    q12 = q1 + q2
    w12 = dq1 + dq2
    s12 = math.sin(q12)
    c12 = math.cos(q12)
    return (
        -l1 * math.cos(q1) * dq1 - l2 * c12 * w12,
        -l2 * c12 * w12,
        -l1 * math.sin(q1) * dq1 - l2 * s12 * w12,
        -l2 * s12 * w12,
    )


@njit(cache=True, error_model="numpy", inline="always")
def mass_matrix(
    q2: float, m1: float, m2: float, l1: float, l2: float
) -> tuple[float, float, float]:
    """Inertia matrix M(q) of eq. (77), returned as its entries (M11, M12, M22); M21 = M12."""
    c2 = math.cos(q2)
    m12 = m2 * (l2 * l2 + l1 * l2 * c2)
    return (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2, m12, m2 * l2 * l2


@njit(cache=True, error_model="numpy", inline="always")
def coriolis_matrix(
    q2: float, dq1: float, dq2: float, m2: float, l1: float, l2: float
) -> tuple[float, float, float, float]:
    """Christoffel Coriolis/centrifugal matrix C(q, q̇), row-major (C11, C12, C21, C22).

    Replaces the misprinted C of eq. (77) (errata E1); see the module docstring.
    """
    h = m2 * l1 * l2 * math.sin(q2)
    return -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def gravity_vector(
    q1: float, q2: float, m1: float, m2: float, l1: float, l2: float, g: float
) -> tuple[float, float]:
    """Gravity torques G(q) of eq. (77) (gravity along −y)."""
    g2 = m2 * l2 * g * math.cos(q1 + q2)
    return (m1 + m2) * l1 * g * math.cos(q1) + g2, g2


@njit(cache=True, error_model="numpy", inline="always")
def _sign(v: float) -> float:
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def friction_torque(dq1: float, dq2: float, scale: float) -> tuple[float, float]:
    """Joint friction τ_f of §5, F_n = [3q̇1 + 0.8·sign(3q̇1), q̇2 + 1.1·sign(2q̇2)], times ``scale``.

    sign(3q̇1) = sign(q̇1) and sign(2q̇2) = sign(q̇2); sign(0) = 0, as numpy's sign.
    """
    return (
        scale * (3.0 * dq1 + 0.8 * _sign(dq1)),
        scale * (dq2 + 1.1 * _sign(dq2)),
    )


@njit(cache=True, error_model="numpy", inline="always")
def disturbance_torque(t: float, scale: float) -> tuple[float, float]:
    """External disturbance τ_d(t) = [−3·cos 2t, 3·sin t] of §5, times ``scale``."""
    return -3.0 * scale * math.cos(2.0 * t), 3.0 * scale * math.sin(t)


@njit(cache=True, error_model="numpy")
def mechanical_energy(
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    m1: float,
    m2: float,
    l1: float,
    l2: float,
    g: float,
) -> float:
    """Kinetic plus potential energy ½q̇ᵀMq̇ + V(q), with V consistent with G = ∂V/∂q."""
    m11, m12, m22 = mass_matrix(q2, m1, m2, l1, l2)
    kinetic = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    potential = (m1 + m2) * g * l1 * math.sin(q1) + m2 * g * l2 * math.sin(q1 + q2)
    return kinetic + potential
