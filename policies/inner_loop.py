"""Inner loop: adaptive-Jacobian + RBFNN + robust task-space tracking of X_c (paper eq. 40–58, 63).

Given the command X_c, Ẋ_c, Ẍ_c from the outer loop, the measured X (task-space sensor), q, q̇
and F_e, with Ĵ = J(q, θ̂):

    E_x = X_c − X,   Ê_x = Ẋ_c − Ĵq̇           (eq. 40–42; Ẋ estimated as Ĵq̇, eq. 36)
    ν = Ẋ_c + ΛE_x,  ν̂ = Ẍ_c + ΛÊ_x            (eq. 40, 51)
    q̇_v = Ĵ⁻¹ν,      r_q = q̇_v − q̇              (eq. 47, 48)
    q̈̂_v = Ĵ⁻¹(ν̂ − (dĴ/dt)·q̇_v)                 (eq. 52, = Ĵ⁻¹ν̂ − Ĵ⁻¹ĴdĴ⁻¹ν; errata E4)
    τ = +Ĵᵀ(L_p E_x + L_v Ê_x + F_e) + Ĥ_0(χ) + Ŵᵀφ(χ) + u_rss           (eq. 58, corrected)
    u_rss = ρ·r_q/‖r_q‖                          (eq. 63; optional boundary layer ε)

**Deviations from the paper.**

1. Sign of eq. (58) (errata E2). Substituting τ into eq. (55), M ṙ_q = −τ + τ_e − C r_q + τ_d + H,
   gives the closed loop (59)/(61) only with τ = **+**Ĵᵀ(…); with the printed minus sign the
   task-space PD is positive feedback and the arm diverges within tens of milliseconds
   (``tests/test_policies.py::test_sign_of_the_task_space_pd_in_eq58``).
2. dĴ/dt is taken at fixed θ̂ (the θ̂̇ term is Γ_θ = 0.01 times small quantities).
3. Ĥ_0 (optional, on by default): the controller's *nominal* model (``NominalModel``, §5's
   "parameters of robot for simulation" m1 = 1.6, m2 = 3.3, l1 = 1.1, l2 = 0.9) evaluated as
   Ĥ_0 = M̂(q)q̈̂_v + Ĉ(q, q̇)q̇_v + Ĝ(q), the model part of eq. (56). The RBFNN then learns the
   residual H − Ĥ_0 instead of all of H. As printed the controller uses no model at all (errata D6)
   and the RBFNN, with Γ_W = 0.2 and φ nearly constant over the workspace, learns gravity (tens of
   N·m) far too slowly: the free-space error stays at centimetres. ``use_nominal_model=False``
   gives the printed structure (reported as an ablation).
4. ``boundary_layer`` ε > 0 replaces r_q/‖r_q‖ by r_q/max(‖r_q‖, ε) to remove chattering.
5. Near a singularity (|det Ĵ| = l̂1·l̂2·|sin q2| below ``SINGULAR_SIN_Q2``·l̂1·l̂2, the arm
   within 0.06° of straight or folded) Ĵ⁻¹ is replaced by the damped least-squares inverse
   Ĵᵀ(ĴĴᵀ + λ²I)⁻¹ with λ² = λ0²(1 − (det/det_0)²): equal to Ĵ⁻¹ at the threshold (continuous)
   and bounded at the singularity (‖·‖ ≤ 1/(2λ0)), where Ĵ⁻¹ gave NaN torques. Away from it the
   exact inverse is used, so every result outside that band is unchanged bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.arm import coriolis_matrix, gravity_vector, jacobian, jacobian_dot, mass_matrix
from forcetrack.envs.jit import njit
from forcetrack.policies.rbf import (
    CHI_DQ1,
    CHI_DQ2,
    CHI_L1,
    CHI_L2,
    CHI_Q1,
    CHI_Q2,
    CHI_QA1,
    CHI_QA2,
    CHI_QV1,
    CHI_QV2,
    rbf_features,
    rbf_output,
)
from forcetrack.policies.reading import Reading

# Damped least squares below this |sin q2| (0.06° from singular). Small on purpose: a diverging
# run of the committed evaluation (ANNPFTIC, K_e = 20 kN/m) passes |sin q2| = 0.0034 once, and
# every committed result must stay bit for bit what it was.
SINGULAR_SIN_Q2 = 1e-3
DLS_DAMPING = 0.05  # λ0 (m): bounds the inverse's gain by 1/(2λ0) = 10 per metre


@njit(cache=True, error_model="numpy", inline="always")
def jacobian_inverse(
    j11: float, j12: float, j21: float, j22: float, l1: float, l2: float
) -> tuple[float, float, float, float]:
    """Ĵ⁻¹ away from singularities, the damped least-squares inverse near them (row-major)."""
    det = j11 * j22 - j12 * j21
    threshold = SINGULAR_SIN_Q2 * abs(l1 * l2)
    if abs(det) >= threshold:
        return j22 / det, -j12 / det, -j21 / det, j11 / det
    damping = DLS_DAMPING * DLS_DAMPING * (1.0 - (det / threshold) ** 2)
    a11 = j11 * j11 + j12 * j12 + damping  # ĴĴᵀ + λ²I, symmetric
    a12 = j11 * j21 + j12 * j22
    a22 = j21 * j21 + j22 * j22 + damping
    d = a11 * a22 - a12 * a12
    b11, b12, b22 = a22 / d, -a12 / d, a11 / d
    return (
        j11 * b11 + j21 * b12,
        j11 * b12 + j21 * b22,
        j12 * b11 + j22 * b12,
        j12 * b12 + j22 * b22,
    )


@njit(cache=True, error_model="numpy")
def inner_loop_torque(
    r: Reading,
    command: tuple[float, float, float, float, float, float],
    cfg,
    theta: np.ndarray,
    chi: np.ndarray,
    weights: np.ndarray,
    phi: np.ndarray,
    centres: np.ndarray,
    inverse_width_squared: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """The joint torque of eq. (58) for one reading, then r_q and E_x (for the adaptive laws).

    ``command`` is (X_c, Y_c, Ẋ_c, Ẏ_c, Ẍ_c, Ÿ_c); ``cfg`` the configuration record (the gains
    ``lp lv lam rho bl`` and the nominal model ``use_model m1 m2 l1 l2 g``). ``chi`` receives the
    RBFNN's input χ, ``phi`` φ(χ) (reused by the weight update).
    """
    xc1, xc2, dxc1, dxc2, ddxc1, ddxc2 = command
    lp, lv, lam, rho, boundary_layer = cfg.lp, cfg.lv, cfg.lam, cfg.rho, cfg.bl
    q1, q2, dq1, dq2 = r.q1, r.q2, r.dq1, r.dq2
    l1h, l2h = theta[0], theta[1]
    j11, j12, j21, j22 = jacobian(q1, q2, l1h, l2h)
    i11, i12, i21, i22 = jacobian_inverse(j11, j12, j21, j22, l1h, l2h)

    ex1, ex2 = xc1 - r.x, xc2 - r.y
    eh1 = dxc1 - (j11 * dq1 + j12 * dq2)
    eh2 = dxc2 - (j21 * dq1 + j22 * dq2)
    nu1, nu2 = dxc1 + lam * ex1, dxc2 + lam * ex2
    qv1, qv2 = i11 * nu1 + i12 * nu2, i21 * nu1 + i22 * nu2
    r1, r2 = qv1 - dq1, qv2 - dq2
    d11, d12, d21, d22 = jacobian_dot(q1, q2, dq1, dq2, l1h, l2h)
    a1 = ddxc1 + lam * eh1 - (d11 * qv1 + d12 * qv2)
    a2 = ddxc2 + lam * eh2 - (d21 * qv1 + d22 * qv2)
    qa1, qa2 = i11 * a1 + i12 * a2, i21 * a1 + i22 * a2

    chi[CHI_Q1], chi[CHI_Q2], chi[CHI_DQ1], chi[CHI_DQ2] = q1, q2, dq1, dq2
    chi[CHI_QV1], chi[CHI_QV2], chi[CHI_QA1], chi[CHI_QA2] = qv1, qv2, qa1, qa2
    chi[CHI_L1], chi[CHI_L2] = l1h, l2h
    rbf_features(chi, centres, inverse_width_squared, phi)
    nn1, nn2 = rbf_output(weights, phi)

    h1 = 0.0
    h2 = 0.0
    if cfg.use_model:
        h1, h2 = nominal_model_torque(cfg, q1, q2, dq1, dq2, qv1, qv2, qa1, qa2)

    norm = math.sqrt(r1 * r1 + r2 * r2)
    scale = 0.0
    if boundary_layer > 0.0:
        scale = rho / max(norm, boundary_layer)
    elif norm > 0.0:
        scale = rho / norm

    f1 = lp * ex1 + lv * eh1 + r.fx
    f2 = lp * ex2 + lv * eh2 + r.fy
    return (
        j11 * f1 + j21 * f2 + h1 + nn1 + scale * r1,
        j12 * f1 + j22 * f2 + h2 + nn2 + scale * r2,
        r1,
        r2,
        ex1,
        ex2,
    )


@njit(cache=True, error_model="numpy", inline="always")
def nominal_model_torque(
    cfg, q1: float, q2: float, dq1: float, dq2: float, qv1: float, qv2: float, qa1: float,
    qa2: float,
) -> tuple[float, float]:  # fmt: skip
    """Ĥ_0 = M̂(q)q̈̂_v + Ĉ(q, q̇)q̇_v + Ĝ(q) of the nominal model (deviation 3 above)."""
    m1, m2, l1, l2, g = cfg.m1, cfg.m2, cfg.l1, cfg.l2, cfg.g
    m11, m12, m22 = mass_matrix(q2, m1, m2, l1, l2)
    c11, c12, c21, _ = coriolis_matrix(q2, dq1, dq2, m2, l1, l2)
    g1, g2 = gravity_vector(q1, q2, m1, m2, l1, l2, g)
    return (
        m11 * qa1 + m12 * qa2 + c11 * qv1 + c12 * qv2 + g1,
        m12 * qa1 + m22 * qa2 + c21 * qv1 + g2,
    )
