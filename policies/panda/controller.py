"""The Panda's per-step kernel: the two-link arm's modes and outer loop along the surface normal,
then the n-joint inner loop and the adaptive laws.

One call of ``panda_step`` maps one observation (``envs.panda.observation``) to 7 joint torques:

1. a fresh row or a clock that did not advance resets both the normal axis' row
   (``policies.controller.reset_controller``) and the Panda's (θ̂ = θ_nominal, Ŵ = 0);
2. the kinematics at (q, q̇, θ̂), and ẋ's estimate along the normal, −n·Ĵ_p q̇ (eq. 36);
3. the normal axis as a ``Reading`` in the depth coordinate s = −n·x (the surface pushes back as
   s grows, as the two-link wall does along x) and ``policies.controller.normal_axis_command``:
   modes, onset, the outer loop (PID impedance, AFTIC) and any robust component give s_c;
4. X_c = X_d + (s_d − s_c)·n: the path in the tangent directions, the outer loop along n;
5. the inner loop (``policies.panda.inner_loop``), θ̂ (eq. 64, n joints) and Ŵ (eq. 65);
6. the outer loop advanced (``policies.outer_loop.advance_outer``).
"""

from __future__ import annotations

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.envs.panda.observation import (
    DDX_DES,
    DFORCE_DES,
    DQ,
    DX_DES,
    FORCE,
    FORCE_DES,
    TIME,
    X_DES,
    Q,
    X,
)
from forcetrack.policies.components import contact_gamma_theta
from forcetrack.policies.controller import normal_axis_command, reset_controller
from forcetrack.policies.modes import CONTACT
from forcetrack.policies.outer_loop import advance_outer
from forcetrack.policies.panda.inner_loop import _jv, panda_inner_loop_torque
from forcetrack.policies.panda.kinematics import (
    N_THETA,
    arm_kinematics,
    force_regressor,
    position_jacobian,
    velocity_regressor,
)
from forcetrack.policies.panda.model import PandaData, PandaModel
from forcetrack.policies.rbf import rbf_update_outputs
from forcetrack.policies.reading import Reading
from forcetrack.policies.robust import feedthrough_force


@njit(cache=True, error_model="numpy", inline="always")
def _dot3(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy")
def update_theta_n(pc, ps, kin, dq, fe, rq, ex, gain: float, dt: float) -> None:
    """One Euler step of eq. (64) for n joints, θ̂̇ = −Γ_θ[Yᵀ(L_p + ΛL_v)E_x − Y_fᵀ(q, F_e)r_q],
    then the projection onto the box [θ_lo, θ_hi] (componentwise clip, as the two-link law)."""
    _, axes, omega, u = kin
    y = velocity_regressor(omega, u)
    yf = force_regressor(axes, u, fe)
    weight = pc.lp + pc.lam * pc.lv
    for k in range(N_THETA):
        grad = weight * (y[0, k] * ex[0] + y[1, k] * ex[1] + y[2, k] * ex[2])
        for j in range(rq.shape[0]):
            grad -= yf[j, k] * rq[j]
        value = ps.theta[k] - gain * dt * grad
        ps.theta[k] = min(max(value, pc.theta_lo[k]), pc.theta_hi[k])


@njit(cache=True, error_model="numpy")
def panda_step(obs: np.ndarray, m: PandaModel, d: PandaData, i: int) -> np.ndarray:
    """One control period of row ``i``: the 7 torques for ``obs``; the row's data advance."""
    cfg = m.normal.config[0]
    st = d.normal.state[i]
    pc = m.config[0]
    ps = d.state[i]
    n = pc.normal
    t = obs[TIME]
    q, dq, x, f = obs[Q], obs[DQ], obs[X], obs[FORCE]
    xd, dxd, ddxd = obs[X_DES], obs[DX_DES], obs[DDX_DES]
    if not st.initialized or t <= st.t_last:
        reset_controller(m.normal, d.normal, i, _dot3(n, f))
        ps.theta[:] = pc.theta0
        ps.feed_f[:] = 0.0
        d.rbf_weights[i, :, :] = 0.0
    kin = arm_kinematics(q, dq)
    jp = position_jacobian(kin[1], kin[3], ps.theta)
    st.dx_normal = -_dot3(n, _jv(jp, dq))
    sd, dsd, ddsd = -_dot3(n, xd), -_dot3(n, dxd), -_dot3(n, ddxd)
    r = Reading(
        0.0, 0.0, 0.0, 0.0, -_dot3(n, x), 0.0, _dot3(n, f), 0.0, sd, 0.0, dsd, 0.0, ddsd, 0.0,
        _dot3(n, obs[FORCE_DES]), _dot3(n, obs[DFORCE_DES]), t,
    )  # fmt: skip
    sc, dsc, ddsc, force, dforce = normal_axis_command(cfg, st, r)
    # The outer loop's Ẍ_c carries K_d·u̇_f, the force error's filtered derivative: bounded here,
    # as the 7-joint arm's torque limits are met by its spikes (impact, noise) long before the
    # path's accelerations (< 0.1 m/s²) matter.
    ddsc = min(max(ddsc, -pc.max_accel), pc.max_accel)
    xc = xd + (sd - sc) * n
    dxc = dxd + (dsd - dsc) * n
    ddxc = ddxd + (ddsd - ddsc) * n

    # F_e, the force on the surface (eq. 58); the sensor gives the surface's force on the tool.
    fe = np.empty(3)
    for c in range(3):
        if cfg.feedthrough:  # annpftic-robust's filtered feed-through (R6), per component
            ps.feed_f[c] = feedthrough_force(ps.feed_f[c], f[c], cfg.r_feedthrough_filter, cfg.dt)
            fe[c] = -ps.feed_f[c]
        else:
            fe[c] = -f[c]
    weights, phi = d.rbf_weights[i], d.phi[i]
    tau, rq, ex = panda_inner_loop_torque(
        pc, ps, q, dq, x, kin, jp, (xc, dxc, ddxc), fe, weights, phi, m.centres,
        m.inverse_width_squared,
    )  # fmt: skip
    rbf_update_outputs(weights, phi, rq, pc.gamma_w, cfg.dt)
    gain = contact_gamma_theta(cfg, st, t)  # Γ_θ, frozen after an impact (robust)
    update_theta_n(pc, ps, kin, dq, fe, rq, ex, gain, cfg.dt)
    if st.mode == CONTACT:
        advance_outer(cfg, st, force, dforce, r.fx)
    st.t_last = t
    st.force_des = force
    ps.xc[:] = xc
    ps.tau[:] = tau
    return tau


@njit(cache=True, error_model="numpy")
def panda_step_batch(obs: np.ndarray, m: PandaModel, d: PandaData, actions: np.ndarray) -> None:
    """``panda_step`` for every row of a batch (independent controllers)."""
    for i in range(obs.shape[0]):
        actions[i] = panda_step(obs[i], m, d, i)
