"""The Panda's nominal kinematics, linear in its DH lengths θ (the adaptive Jacobian's parameters).

Franka's published table in Craig's (modified) DH convention: frame i follows frame i−1 by
RotX(α_i)·TransX(a_i)·RotZ(q_i)·TransZ(d_i), with

    i      1      2      3      4        5        6      7      flange (+ tool)
    a_i    0      0      0      0.0825  −0.0825   0      0.088  0
    d_i    0.333  0      0.316  0        0.384    0      0      0.107 + tool length
    α_i    0     −π/2    π/2    π/2     −π/2      π/2    π/2    0

(m, rad). Every length multiplies a unit vector that depends on q only, so the tool-tip position
is linear in the lengths (the paper's eq. 34 for n joints):

    p(q, θ) = p_0 + Σ_k θ_k·u_k(q),   θ = (d1, d3, a4, a5, d5, a7, d_t),

where u_k is the z axis (a d length) or the x axis (an a length) of the frame it is fixed in
(``PARAM_FRAME``), and d_t = d_flange + tool length (the two lie on one axis and cannot be told
apart). With z_j the axis of joint j (the z axis of frame j) and ω_m = Σ_{j≤m} q̇_j·z_j the
angular velocity of frame m,

    ∂u_k/∂q_j = z_j × u_k  (j ≤ m_k, else 0),   J(q, θ) = Σ_k θ_k ∂u_k/∂q,
    J(q, θ)q̇ = Y(q, q̇)θ,   Y[:, k] = ω_{m_k} × u_k,                       (eq. 34)
    Jᵀ(q, θ)F = Y_f(q, F)θ,   Y_f[j, k] = (z_j × u_k)·F  (j ≤ m_k),          (eq. 35)
    d/dt(z_j × u_k) = (ω_j × z_j) × u_k + z_j × (ω_{m_k} × u_k)             (for dĴ/dt, eq. 52).

The orientation does not depend on θ: the tool's rotation is R_7(q) (the flange frame) and the
rotational Jacobian's columns are z_j. d1 moves the whole arm up and never enters J: its column
of Y is zero, so the adaptive law leaves it at its nominal value.
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.jit import njit

N_JOINTS = 7
N_THETA = 7
DH_ALPHA = np.array([0.0, -0.5 * math.pi, 0.5 * math.pi, 0.5 * math.pi, -0.5 * math.pi,
                     0.5 * math.pi, 0.5 * math.pi])  # fmt: skip
FLANGE_LENGTH = 0.107
# θ's names, the frame each length's unit vector is fixed in, and which axis of it (0 x, 2 z).
THETA_NAMES = ("d1", "d3", "a4", "a5", "d5", "a7", "d_tool")
PARAM_FRAME = np.array([1, 3, 3, 4, 5, 6, 7])
PARAM_AXIS = np.array([2, 2, 0, 0, 2, 0, 2])


def nominal_theta(tool_length: float) -> np.ndarray:
    """Franka's published lengths with the tool: (d1, d3, a4, a5, d5, a7, d_flange + tool)."""
    return np.array([0.333, 0.316, 0.0825, -0.0825, 0.384, 0.088, FLANGE_LENGTH + tool_length])


@njit(cache=True, error_model="numpy", inline="always")
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, error_model="numpy")
def frame_rotations(q: np.ndarray) -> np.ndarray:
    """R[i], the world rotation of DH frame i (R[0] the base's, identity), shape (8, 3, 3)."""
    rot = np.zeros((N_JOINTS + 1, 3, 3))
    rot[0, 0, 0] = rot[0, 1, 1] = rot[0, 2, 2] = 1.0
    for i in range(N_JOINTS):
        ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
        cq, sq = math.cos(q[i]), math.sin(q[i])
        # RotX(α)·RotZ(q), columns x, y, z
        local = np.array([[cq, -sq, 0.0], [ca * sq, ca * cq, -sa], [sa * sq, sa * cq, ca]])
        p = rot[i]
        for r in range(3):
            for c in range(3):
                rot[i + 1, r, c] = (
                    p[r, 0] * local[0, c] + p[r, 1] * local[1, c] + p[r, 2] * local[2, c]
                )
    return rot


@njit(cache=True, error_model="numpy")
def arm_kinematics(q: np.ndarray, dq: np.ndarray):
    """What every θ-linear quantity needs at (q, q̇): the frames' rotations R (8, 3, 3), the joint
    axes z (7, 3), the frames' angular velocities ω (8, 3) (ω[m] of frame m) and the length
    directions u (7, 3)."""
    rot = frame_rotations(q)
    axes = np.empty((N_JOINTS, 3))
    omega = np.zeros((N_JOINTS + 1, 3))
    for j in range(N_JOINTS):
        for c in range(3):
            axes[j, c] = rot[j + 1, c, 2]
            omega[j + 1, c] = omega[j, c] + dq[j] * axes[j, c]
    u = np.empty((N_THETA, 3))
    for k in range(N_THETA):
        for c in range(3):
            u[k, c] = rot[PARAM_FRAME[k], c, PARAM_AXIS[k]]
    return rot, axes, omega, u


@njit(cache=True, error_model="numpy")
def tip_position(q: np.ndarray, theta: np.ndarray, base: np.ndarray) -> np.ndarray:
    """p(q, θ) = p_0 + Σ θ_k u_k(q), the tool tip in the world frame."""
    rot = frame_rotations(q)
    p = base.copy()
    for k in range(N_THETA):
        for c in range(3):
            p[c] += theta[k] * rot[PARAM_FRAME[k], c, PARAM_AXIS[k]]
    return p


@njit(cache=True, error_model="numpy")
def position_jacobian(axes: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Ĵ(q, θ) = Σ_k θ_k ∂u_k/∂q, shape (3, 7)."""
    jac = np.zeros((3, N_JOINTS))
    w = np.empty(3)
    for k in range(N_THETA):
        for j in range(PARAM_FRAME[k]):
            _cross(axes[j], u[k], w)
            for c in range(3):
                jac[c, j] += theta[k] * w[c]
    return jac


@njit(cache=True, error_model="numpy")
def velocity_regressor(omega: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Y(q, q̇) with J(q, θ)q̇ = Yθ: column k is ω_{m_k} × u_k, shape (3, 7)."""
    y = np.empty((3, N_THETA))
    w = np.empty(3)
    for k in range(N_THETA):
        _cross(omega[PARAM_FRAME[k]], u[k], w)
        y[:, k] = w
    return y


@njit(cache=True, error_model="numpy")
def force_regressor(axes: np.ndarray, u: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Y_f(q, F) with Jᵀ(q, θ)F = Y_f θ: entry (j, k) is (z_j × u_k)·F, shape (7, 7)."""
    yf = np.zeros((N_JOINTS, N_THETA))
    w = np.empty(3)
    for k in range(N_THETA):
        for j in range(PARAM_FRAME[k]):
            _cross(axes[j], u[k], w)
            yf[j, k] = w[0] * force[0] + w[1] * force[1] + w[2] * force[2]
    return yf


@njit(cache=True, error_model="numpy")
def jacobian_dot_times(
    axes: np.ndarray, omega: np.ndarray, u: np.ndarray, theta: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """(dĴ/dt)·v at fixed θ, stacked with the rotational part: shape (6,) = (dJ_p v, dJ_o v)."""
    out = np.zeros(6)
    a = np.empty(3)
    b = np.empty(3)
    wz = np.empty((N_JOINTS, 3))  # ω_j × z_j (= dz_j/dt)
    for j in range(N_JOINTS):
        _cross(omega[j + 1], axes[j], a)
        wz[j] = a
        for c in range(3):
            out[3 + c] += v[j] * a[c]
    for k in range(N_THETA):
        m = PARAM_FRAME[k]
        wu = np.empty(3)
        _cross(omega[m], u[k], wu)  # du_k/dt
        for j in range(m):
            _cross(wz[j], u[k], a)
            _cross(axes[j], wu, b)
            s = theta[k] * v[j]
            for c in range(3):
                out[c] += s * (a[c] + b[c])
    return out
