"""Adaptive Jacobian: regressors linear in the link lengths and their update law (eq. 34–39, 64).

The two-link Jacobian (eq. 78) is linear in θ = [l1, l2], so (eq. 34, 35)

    J(q)q̇ = Y(q, q̇)θ,   Y = [[−s1·q̇1, −s12·(q̇1 + q̇2)], [c1·q̇1, c12·(q̇1 + q̇2)]],
    Jᵀ(q)F = Y_f(q, F)θ, Y_f = [[−s1F_x + c1F_y, −s12F_x + c12F_y], [0, −s12F_x + c12F_y]],

and the controller uses Ĵ = J(q, θ̂), X̂̇ = Ĵq̇ = Yθ̂ (eq. 36). The estimate follows eq. (64),

    θ̂̇ = −Γ_θ·[Yᵀ(q, q̇)(L_p + ΛL_v)E_x − Y_fᵀ(q, F_e)r_q],

whose sign we re-derived: with the corrected control law (58, plus sign, errata E2) the Lyapunov
derivative (71) contains −[E_xᵀ(L_p + ΛL_v)Y − r_qᵀY_f]θ̃ + θ̃ᵀΓ_θ⁻¹θ̃̇ with θ̃̇ = −θ̂̇, and (64) as
printed cancels it (errata D4).

**Deviation from the paper.** The paper says "by the projection algorithm" but gives none
(errata D4). Without one θ̂ can drift until Ĵ is singular (det Ĵ = l̂1·l̂2·sin q2). We project onto
the box [θ_min, θ_max]² with θ_min > 0 after each Euler step; for a box, the Euclidean projection
is the componentwise clip, and it can only decrease ‖θ̃‖ when θ lies in the box, so the Lyapunov
argument survives. Ĵ then stays as well-conditioned as the true J at the same q.
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.jit import njit


@njit(cache=True, error_model="numpy", inline="always")
def velocity_regressor(
    q1: float, q2: float, dq1: float, dq2: float
) -> tuple[float, float, float, float]:
    """Y(q, q̇) with J(q)q̇ = Yθ (eq. 34), row-major."""
    w12 = dq1 + dq2
    s12 = math.sin(q1 + q2)
    c12 = math.cos(q1 + q2)
    return -math.sin(q1) * dq1, -s12 * w12, math.cos(q1) * dq1, c12 * w12


@njit(cache=True, error_model="numpy", inline="always")
def force_regressor(
    q1: float, q2: float, fx: float, fy: float
) -> tuple[float, float, float, float]:
    """Y_f(q, F) with Jᵀ(q)F = Y_f·θ (eq. 35), row-major."""
    link2 = -math.sin(q1 + q2) * fx + math.cos(q1 + q2) * fy
    return -math.sin(q1) * fx + math.cos(q1) * fy, link2, 0.0, link2


@njit(cache=True, error_model="numpy")
def update_theta(
    theta: np.ndarray,
    joints: tuple[float, float, float, float],
    force: tuple[float, float],
    errors: tuple[float, float, float, float],
    position_weight: float,
    gain: float,
    bounds: tuple[float, float],
    dt: float,
) -> None:
    """One Euler step of eq. (64), then projection onto [lower, upper]² = ``bounds``².

    ``joints`` = (q1, q2, q̇1, q̇2), ``force`` = (F_x, F_y), ``errors`` = (E_x1, E_x2, r_q1, r_q2);
    ``position_weight`` is the scalar L_p + Λ·L_v (diagonal gains).
    """
    q1, q2, dq1, dq2 = joints
    fx, fy = force
    ex1, ex2, r1, r2 = errors
    lower, upper = bounds
    y11, y12, y21, y22 = velocity_regressor(q1, q2, dq1, dq2)
    f11, f12, f21, f22 = force_regressor(q1, q2, fx, fy)
    wx1 = position_weight * ex1
    wx2 = position_weight * ex2
    grad1 = y11 * wx1 + y21 * wx2 - (f11 * r1 + f21 * r2)
    grad2 = y12 * wx1 + y22 * wx2 - (f12 * r1 + f22 * r2)
    theta[0] = min(max(theta[0] - gain * dt * grad1, lower), upper)
    theta[1] = min(max(theta[1] - gain * dt * grad2, lower), upper)
