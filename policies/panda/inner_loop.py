"""The inner loop of eq. (58) for n joints: adaptive Jacobian, RBF network, robust term, with the
tool's orientation held and a null-space posture for the redundant joint.

The derivation is in ``docs/panda-controllers.md``; in short, with the 6×7 task Jacobian
Ĵ = [Ĵ_p(q, θ̂); J_o(q)] (position, adaptive; rotation, exact), its damped right inverse
Ĵ⁺ = Ĵᵀ(ĴĴᵀ + λ²1)⁻¹ and the null-space projector N = 1 − Ĵ⁺Ĵ:

    E_x = X_c − X,  Ê_x = Ẋ_c − Ĵ_p q̇,  e_o = ½Σ_i r_i × r_d,i,  ê_o = −ω      (eq. 40–42)
    ν = [Ẋ_c + ΛE_x; Λ_o e_o],  ν̂ = [Ẍ_c + ΛÊ_x; Λ_o ê_o]                      (eq. 40, 51)
    q̇_v = Ĵ⁺ν + N q̇_0,  q̇_0 = −k_0(q − q_home),  r_q = q̇_v − q̇               (eq. 47, 48)
    q̈_v = Ĵ⁺(ν̂ − (dĴ/dt)q̇_v) + N q̈_0,  q̈_0 = −k_0 q̇                          (eq. 52)
    τ = Ĵ_pᵀ(L_p E_x + L_v Ê_x + F_e) + J_oᵀ(L_o e_o + L_ω ê_o) + Ĥ_0(q, q̇, q̈_v + k_r r_q)
        + Ŵᵀφ(χ) + ρ r_q/max(‖r_q‖, ε)                                             (eq. 58, 63)

with the two-link loop's corrections (the + sign of eq. 58, errata E2; the nominal model Ĥ_0)
and two terms of ours: M̂k_r r_q, the joint-space damping of the Slotine–Li form, which alone
acts in the null space (the task-space PD has no component there) and is scaled by the nominal
inertia because the wrist's is ~100 times smaller than the shoulder's (a constant gain stable at
1 kHz on joint 1 makes joint 7 oscillate), and the posture q̇_0. dN/dt is
neglected in q̈_v (it multiplies q̇_0, which is small near q_home).
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.policies.panda.dynamics import inverse_dynamics
from forcetrack.policies.panda.kinematics import N_JOINTS, N_THETA, jacobian_dot_times
from forcetrack.policies.rbf import rbf_features, rbf_outputs

N_TASK = 6
# The RBF input χ = (q, q̇, q̇_v, q̈_v, θ̂), as the two-link loop's (eq. 27's Z).
N_CHI = 4 * N_JOINTS + N_THETA


@njit(cache=True, error_model="numpy")
def cholesky_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a·x = b for a symmetric positive definite ``a`` (in place on a copy)."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = math.sqrt(s) if i == j else s / low[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k, i] * x[k]
        x[i] = s / low[i, i]
    return x


@njit(cache=True, error_model="numpy", inline="always")
def _jt(jac: np.ndarray, v: np.ndarray) -> np.ndarray:
    """jacᵀ·v."""
    out = np.zeros(jac.shape[1])
    for r in range(jac.shape[0]):
        for c in range(jac.shape[1]):
            out[c] += jac[r, c] * v[r]
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _jv(jac: np.ndarray, v: np.ndarray) -> np.ndarray:
    """jac·v."""
    out = np.zeros(jac.shape[0])
    for r in range(jac.shape[0]):
        for c in range(jac.shape[1]):
            out[r] += jac[r, c] * v[c]
    return out


@njit(cache=True, error_model="numpy")
def right_inverse(jac: np.ndarray, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """(ĴĴᵀ + λ²1, Ĵ): apply Ĵ⁺v as ``_jt(jac, cholesky_solve(gram, v))``."""
    m = jac.shape[0]
    gram = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            s = 0.0
            for c in range(jac.shape[1]):
                s += jac[i, c] * jac[j, c]
            gram[i, j] = s
        gram[i, i] += damping
    return gram, jac


@njit(cache=True, error_model="numpy", inline="always")
def _pinv(gram: np.ndarray, jac: np.ndarray, v: np.ndarray) -> np.ndarray:
    return _jt(jac, cholesky_solve(gram, v))


@njit(cache=True, error_model="numpy", inline="always")
def _null(gram: np.ndarray, jac: np.ndarray, v: np.ndarray) -> np.ndarray:
    """N·v = v − Ĵ⁺Ĵv."""
    return v - _pinv(gram, jac, _jv(jac, v))


@njit(cache=True, error_model="numpy")
def orientation_error(rot: np.ndarray, target: np.ndarray) -> np.ndarray:
    """e_o = ½Σ_i r_i × r_d,i (columns of the tool's R and of R_d): the rotation vector from R to
    R_d for small errors, in the world frame."""
    e = np.zeros(3)
    for i in range(3):
        a0, a1, a2 = rot[0, i], rot[1, i], rot[2, i]
        b0, b1, b2 = target[0, i], target[1, i], target[2, i]
        e[0] += 0.5 * (a1 * b2 - a2 * b1)
        e[1] += 0.5 * (a2 * b0 - a0 * b2)
        e[2] += 0.5 * (a0 * b1 - a1 * b0)
    return e


@njit(cache=True, error_model="numpy")
def panda_inner_loop_torque(pc, ps, q, dq, x, kin, jp, command, fe, weights, phi, centres, iw2):
    """τ of eq. (58) for n joints (module docstring); returns (τ, r_q, E_x).

    ``kin`` = ``kinematics.arm_kinematics(q, q̇)``, ``jp`` = Ĵ_p(q, θ̂); ``command`` = (X_c, Ẋ_c,
    Ẍ_c) (3-vectors); ``fe`` the force on the surface F_e (3); ``pc``, ``ps`` the Panda loop's
    configuration and row records (``policies.panda.model``)."""
    rot, axes, omega, u = kin
    xc, dxc, ddxc = command
    n = N_JOINTS
    jac = np.empty((N_TASK, n))
    jac[:3] = jp
    for j in range(n):
        jac[3, j], jac[4, j], jac[5, j] = axes[j, 0], axes[j, 1], axes[j, 2]
    gram, _ = right_inverse(jac, pc.dls)

    ex = xc - x
    eh = dxc - _jv(jp, dq)
    eo = orientation_error(rot[n], pc.r_des)
    w = omega[n]
    nu = np.empty(N_TASK)
    nuh = np.empty(N_TASK)
    for c in range(3):
        nu[c] = dxc[c] + pc.lam * ex[c]
        nu[3 + c] = pc.lam_o * eo[c]
        nuh[c] = ddxc[c] + pc.lam * eh[c]
        nuh[3 + c] = -pc.lam_o * w[c]
    dq0 = -pc.k_posture * (q - pc.q_home)
    qv = _pinv(gram, jac, nu) + _null(gram, jac, dq0)
    jd = jacobian_dot_times(axes, omega, u, ps.theta, qv)
    qa = _pinv(gram, jac, nuh - jd) + _null(gram, jac, -pc.k_posture * dq)
    rq = qv - dq

    chi = ps.chi
    chi[:n] = q
    chi[n : 2 * n] = dq
    chi[2 * n : 3 * n] = qv
    chi[3 * n : 4 * n] = qa
    chi[4 * n :] = ps.theta
    rbf_features(chi, centres, iw2, phi)

    fpos = pc.lp * ex + pc.lv * eh + fe
    mrot = pc.lo * eo - pc.lw * w
    tau = _jt(jp, fpos)
    tau += _jt(jac[3:], mrot)
    if pc.use_model:  # Ĥ_0 with the damping k_r·r_q as an acceleration (scaled by M̂)
        accel = qa + pc.kr * rq
        tau += inverse_dynamics(q, dq, accel, pc.origin, pc.mass, pc.moment, pc.inertia, pc.g)
    rbf_outputs(weights, phi, tau)
    norm = math.sqrt(np.sum(rq * rq))
    scale = 0.0
    if pc.bl > 0.0:
        scale = pc.rho / max(norm, pc.bl)
    elif norm > 0.0:
        scale = pc.rho / norm
    tau += scale * rq
    return tau, rq, ex
