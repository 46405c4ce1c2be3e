"""The per-step controller kernel shared by ANNPFTIC and AFTIC: modes, outer loop, inner loop.

One call of ``controller_step`` maps one observation to one torque and advances the controller's
own state by one control period (1 ms):

1. reset the row's state if it is fresh or the observed time did not advance (a new episode);
2. mode logic (``policies.modes``) and the x command: x_d in free space, the outer loop in contact
   (``policies.impedance``), x_d plus a decaying offset after release;
3. the inner loop's torque (``policies.inner_loop``);
4. the adaptive laws: θ̂ (``policies.adaptive_jacobian``) and Ŵ (``policies.rbf``);
5. the outer loop's states advanced to the next step.

With ``EnvironmentEstimation`` configured (``annpftic-ee``), step 2 also feeds the wall estimator
(``policies.wall_estimator``) in contact and inverts the estimated wall instead of the assumed one.

All controller state lives in flat float64 arrays (``S_*`` layout), one row per environment, so
a batch of N independent controllers is one kernel call (``controller_step_batch``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from envs.arm import jacobian
from policies.adaptive_jacobian import update_theta
from policies.config import (
    C_AF_B,
    C_AF_ETA,
    C_AF_M,
    C_BE,
    C_BL,
    C_BLEND_TIME,
    C_DETECT_TAU,
    C_DT,
    C_ENGAGE_FORCE,
    C_ENGAGE_MARGIN,
    C_ESTIMATOR,
    C_GAMMA_THETA,
    C_GAMMA_W,
    C_IMP_B,
    C_IMP_K,
    C_IMP_M,
    C_KD,
    C_KE,
    C_KI,
    C_KP,
    C_LAM,
    C_LITERAL,
    C_LP,
    C_LV,
    C_MODEL_USE,
    C_ONSET_RATE,
    C_OUTER,
    C_R_APPROACH_BAND,
    C_R_APPROACH_DECEL,
    C_R_APPROACH_SPEED,
    C_R_ESTIMATOR_DELAY,
    C_R_FEEDTHROUGH_FILTER,
    C_R_SCHEDULE_EXP,
    C_R_SCHEDULE_EXP_I,
    C_R_THETA_CONTACT,
    C_R_THETA_FREEZE,
    C_RELEASE_MARGIN,
    C_RELEASE_TIME,
    C_RHO,
    C_ROBUST,
    C_SCHEDULE_GAINS,
    C_THETA0_1,
    C_THETA0_2,
    C_THETA_HI,
    C_THETA_LO,
    C_USE_ESTIMATOR,
    C_WF,
    C_XE,
    OUTER_PID_IMPEDANCE,
)
from policies.impedance import (
    aftic_acceleration,
    aftic_step,
    environment_inverse_quasi_steady,
    environment_inverse_rates,
    environment_inverse_step,
    min_jerk_decay,
    onset_initial_slope,
    onset_transient,
    pid_impedance_acceleration,
    pid_impedance_step,
)
from policies.inner_loop import N_INNER_OUT, O_EX1, O_EX2, O_R1, O_R2, inner_loop_torque
from policies.modes import CONTACT, FREE, RELEASE, path_clear_of_wall, should_engage, should_release
from policies.rbf import rbf_update
from policies.robust import (
    approach_governor,
    bumpless_shift,
    feedthrough_force,
    stiffness_schedule,
    wall_target,
)
from policies.wall_estimator import (
    N_WALL_CONFIG,
    N_WALL_STATE,
    wall_estimator_reset,
    wall_estimator_update,
    wall_estimator_values,
)

# Layout of one controller's state row.
(
    S_INITIALIZED,
    S_T_LAST,
    S_MODE,
    S_ARMED,
    S_FORCE_DETECT,
    S_T_ENGAGE,
    S_ONSET_E0,
    S_ONSET_DE0,
    S_T_RELEASE,
    S_RELEASE_D0,
    S_RELEASE_V0,
    S_RELEASE_A0,
    S_UF,
    S_XI,
    S_DXI,
    S_ETA,
    S_XF,
    S_AF_XC,
    S_AF_DXC,
    S_AF_PHI,
    S_THETA1,
    S_THETA2,
    S_XC1,
    S_XC2,
    S_DXC1,
    S_DXC2,
    S_DDXC1,
    S_DDXC2,
    S_FORCE_DES,
    S_TAU1,
    S_TAU2,
    S_FACTOR_B,
    S_FACTOR_K,
    S_FACTOR_KP,
    S_FACTOR_KI,
    S_FACTOR_KD,
    S_FORCE_OFFSET,
    S_WALL_K,  # the wall the outer loop inverts: the assumed one, or the blended estimate
    S_WALL_B,
    S_WALL_X,
    S_GOV_ACTIVE,  # annpftic-robust's approach governor: active flag, x command and its rate
    S_GOV_X,
    S_GOV_V,
    S_FEED_FX,  # annpftic-robust: the low-passed force the inner loop feeds through (R6)
    S_FEED_FY,
    S_ESTIMATOR,  # first of the N_WALL_STATE entries of the wall estimator's state
) = range(46)
N_STATE = S_ESTIMATOR + N_WALL_STATE
N_FACTORS = 5  # B, K, K_p, K_i, K_d multipliers (residual RL); 1.0 = the configured gains


@njit(cache=True, error_model="numpy")
def reset_controller(cfg: np.ndarray, st: np.ndarray, weights: np.ndarray, force: float) -> None:
    """A fresh controller: free-space mode, θ̂ = θ̂(0), Ŵ = 0.

    The gain factors and force offset (set from outside, by residual RL) are kept.
    """
    factors = st[S_FACTOR_B : S_FORCE_OFFSET + 1].copy()
    st[:] = 0.0
    st[S_FACTOR_B : S_FORCE_OFFSET + 1] = factors
    st[S_INITIALIZED] = 1.0
    st[S_T_LAST] = -np.inf
    st[S_MODE] = FREE
    st[S_ARMED] = 1.0
    st[S_FORCE_DETECT] = force
    st[S_THETA1] = cfg[C_THETA0_1]
    st[S_THETA2] = cfg[C_THETA0_2]
    weights[:, :] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def desired_force(cfg: np.ndarray, st: np.ndarray, fd: float, dfd: float, t: float):
    """F_d* and its rate: F_d plus the onset transient (``policies.impedance.onset_transient``)."""
    e, de = onset_transient(st[S_ONSET_E0], st[S_ONSET_DE0], cfg[C_ONSET_RATE], t - st[S_T_ENGAGE])
    return fd + e, dfd + de


@njit(cache=True, error_model="numpy", inline="always")
def _pid_gains(cfg: np.ndarray, st: np.ndarray):
    """(M, B, K, K_p, K_i, K_d): configured × residual factors (× the stiffness schedule)."""
    kp = cfg[C_KP] * st[S_FACTOR_KP]
    ki = cfg[C_KI] * st[S_FACTOR_KI]
    kd = cfg[C_KD] * st[S_FACTOR_KD]
    if cfg[C_SCHEDULE_GAINS] != 0.0:
        # Keep the loop gain of G(s)(K_e + B_e s) at its design value (EnvironmentEstimation).
        c = cfg[C_KE] / st[S_WALL_K]
        kp *= c
        ki *= c
        kd *= min(c, 1.0)
    elif cfg[C_ROBUST] != 0.0:
        c = stiffness_schedule(cfg[C_KE], st[S_WALL_K], cfg[C_R_SCHEDULE_EXP])
        kp *= c
        ki *= stiffness_schedule(cfg[C_KE], st[S_WALL_K], cfg[C_R_SCHEDULE_EXP_I])
        kd *= min(c, 1.0)
    return cfg[C_IMP_M], cfg[C_IMP_B] * st[S_FACTOR_B], cfg[C_IMP_K] * st[S_FACTOR_K], kp, ki, kd


@njit(cache=True, error_model="numpy")
def update_wall_estimate(cfg: np.ndarray, st: np.ndarray, obs: np.ndarray) -> None:
    """Feed the wall estimator one contact sample; blend a ready estimate into S_WALL_*."""
    est = st[S_ESTIMATOR : S_ESTIMATOR + N_WALL_STATE]
    ecfg = cfg[C_ESTIMATOR : C_ESTIMATOR + N_WALL_CONFIG]
    j11, j12, _, _ = jacobian(obs[0], obs[1], st[S_THETA1], st[S_THETA2])
    wall_estimator_update(est, ecfg, obs[4], j11 * obs[2] + j12 * obs[3], obs[6], True, ecfg[0])
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    if ready:
        alpha = cfg[C_DT] / (cfg[C_BLEND_TIME] + cfg[C_DT])
        st[S_WALL_K] += alpha * (stiffness - st[S_WALL_K])
        st[S_WALL_B] += alpha * (damping - st[S_WALL_B])
        st[S_WALL_X] += alpha * (position - st[S_WALL_X])


@njit(cache=True, error_model="numpy")
def update_wall_estimate_robust(
    cfg: np.ndarray, st: np.ndarray, obs: np.ndarray, t: float, force: float, dforce: float
) -> None:
    """annpftic-robust: feed the estimator (not during the impact), blend a ready estimate into
    S_WALL_*, and move the outer loop's states so that X_c stays continuous (R3)."""
    est = st[S_ESTIMATOR : S_ESTIMATOR + N_WALL_STATE]
    ecfg = cfg[C_ESTIMATOR : C_ESTIMATOR + N_WALL_CONFIG]
    if t - st[S_T_ENGAGE] >= cfg[C_R_ESTIMATOR_DELAY]:
        j11, j12, _, _ = jacobian(obs[0], obs[1], st[S_THETA1], st[S_THETA2])
        dx = j11 * obs[2] + j12 * obs[3]
        wall_estimator_update(est, ecfg, obs[4], dx, obs[6], True, ecfg[0])
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    if not ready:
        return
    _, _, k, _, ki_old, _ = _pid_gains(cfg, st)
    xf_old, _ = wall_target(force, dforce, st[S_WALL_K], st[S_WALL_B], st[S_WALL_X])
    alpha = cfg[C_DT] / (cfg[C_BLEND_TIME] + cfg[C_DT])
    st[S_WALL_K] += alpha * (stiffness - st[S_WALL_K])
    st[S_WALL_B] += alpha * (damping - st[S_WALL_B])
    st[S_WALL_X] += alpha * (position - st[S_WALL_X])
    _, _, k, _, ki_new, _ = _pid_gains(cfg, st)
    xf_new, _ = wall_target(force, dforce, st[S_WALL_K], st[S_WALL_B], st[S_WALL_X])
    st[S_ETA] *= ki_old / ki_new  # the scheduled K_i: keep K_i·η, the integral force
    st[S_XI], st[S_ETA] = bumpless_shift(st[S_XI], st[S_ETA], xf_new - xf_old, k, ki_new)


@njit(cache=True, error_model="numpy")
def engage_contact(
    cfg: np.ndarray,
    st: np.ndarray,
    obs: np.ndarray,
    t: float,
    fd: float,
    dfd: float,
    xc: float,
    dxc: float,
) -> None:
    """Enter contact mode, bumpless from the current free-space command (xc, ẋc)."""
    st[S_MODE] = CONTACT
    st[S_T_ENGAGE] = t
    st[S_UF] = st[S_XI] = st[S_DXI] = st[S_ETA] = 0.0
    ke, be, xe = cfg[C_KE], cfg[C_BE], cfg[C_XE]
    st[S_WALL_K], st[S_WALL_B], st[S_WALL_X] = ke, be, xe  # each contact starts from the model
    if cfg[C_USE_ESTIMATOR] != 0.0:
        est = st[S_ESTIMATOR : S_ESTIMATOR + N_WALL_STATE]
        wall_estimator_reset(est, cfg[C_ESTIMATOR : C_ESTIMATOR + N_WALL_CONFIG], ke, be, xe)
    literal = cfg[C_LITERAL] != 0.0
    if literal:
        st[S_ONSET_E0] = st[S_ONSET_DE0] = 0.0
    else:
        # Start F_d* at the measured force with the rate the approach implies, F ≈ K_e·ẋ.
        j11, j12, _, _ = jacobian(obs[0], obs[1], st[S_THETA1], st[S_THETA2])
        approach_rate = ke * (j11 * obs[2] + j12 * obs[3])
        e0 = obs[6] - fd
        st[S_ONSET_E0] = e0
        st[S_ONSET_DE0] = onset_initial_slope(e0, approach_rate - dfd, cfg[C_ONSET_RATE])
    if cfg[C_OUTER] == OUTER_PID_IMPEDANCE:
        if literal:
            st[S_XF] = xe  # eq. (30)'s filter at rest before contact; X_c jumps to it
            return
        force, dforce = desired_force(cfg, st, fd, dfd, t)
        if cfg[C_ROBUST] != 0.0:
            st[S_XF], dxf = wall_target(force, dforce, ke, be, xe)
        else:
            st[S_XF] = environment_inverse_quasi_steady(force, dforce, ke, be, xe)
            dxf, _ = environment_inverse_rates(st[S_XF], force, dforce, ke, be, xe)
        st[S_XI] = xc - st[S_XF]
        st[S_DXI] = dxc - dxf
    else:
        st[S_AF_XC] = xc
        st[S_AF_DXC] = dxc
        st[S_AF_PHI] = 0.0


@njit(cache=True, error_model="numpy")
def contact_command(cfg: np.ndarray, st: np.ndarray, force: float, dforce: float, measured: float):
    """X_c,x and its two derivatives from the outer loop's states and the measured force."""
    if cfg[C_OUTER] == OUTER_PID_IMPEDANCE:
        m, b, k, kp, ki, kd = _pid_gains(cfg, st)
        ke, be, xe = st[S_WALL_K], st[S_WALL_B], st[S_WALL_X]
        if cfg[C_ROBUST] != 0.0:
            xf, dxf = wall_target(force, dforce, ke, be, xe)
            ddxf = 0.0  # F̈_d* is not observed; the PID part absorbs it
        else:
            xf = st[S_XF]
            dxf, ddxf = environment_inverse_rates(xf, force, dforce, ke, be, xe)
        ddxi = pid_impedance_acceleration(
            st[S_UF], force - measured, st[S_XI], st[S_DXI], st[S_ETA], cfg[C_WF],
            m, b, k, kp, ki, kd,
        )  # fmt: skip
        return xf + st[S_XI], dxf + st[S_DXI], ddxf + ddxi
    dd = aftic_acceleration(st[S_UF], st[S_AF_DXC], st[S_AF_PHI], cfg[C_AF_M], cfg[C_AF_B])
    return st[S_AF_XC], st[S_AF_DXC], dd


@njit(cache=True, error_model="numpy")
def advance_outer_loop(
    cfg: np.ndarray, st: np.ndarray, force: float, dforce: float, measured: float
) -> None:
    """Advance the contact-mode states by one period with the error u = F_d* − F_e."""
    h = cfg[C_DT]
    u0 = force - measured
    wf = cfg[C_WF]
    if cfg[C_OUTER] == OUTER_PID_IMPEDANCE:
        m, b, k, kp, ki, kd = _pid_gains(cfg, st)
        st[S_UF], st[S_XI], st[S_DXI], st[S_ETA] = pid_impedance_step(
            st[S_UF], st[S_XI], st[S_DXI], st[S_ETA], u0, dforce, wf, m, b, k, kp, ki, kd, h
        )
        if cfg[C_ROBUST] != 0.0:  # X_f is algebraic (R2): recorded, not integrated
            st[S_XF], _ = wall_target(force, dforce, st[S_WALL_K], st[S_WALL_B], st[S_WALL_X])
        else:
            st[S_XF] = environment_inverse_step(
                st[S_XF], force, dforce, st[S_WALL_K], st[S_WALL_B], st[S_WALL_X], h
            )
    else:
        st[S_UF], st[S_AF_XC], st[S_AF_DXC], st[S_AF_PHI] = aftic_step(
            st[S_UF], st[S_AF_XC], st[S_AF_DXC], st[S_AF_PHI], u0, dforce, wf,
            cfg[C_AF_M], cfg[C_AF_B], cfg[C_AF_ETA], h,
        )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def theta_gain_in_contact(cfg: np.ndarray, since_engage: float) -> float:
    """annpftic-robust: Γ_θ's multiplier in contact: 0 during the impact and the onset (the
    force transient would drive θ̂ away), ``theta_contact_gain`` afterwards."""
    return 0.0 if since_engage < cfg[C_R_THETA_FREEZE] else cfg[C_R_THETA_CONTACT]


@njit(cache=True, error_model="numpy")
def governed_command(cfg: np.ndarray, st: np.ndarray, xc: float, dxc: float, ddxc: float):
    """annpftic-robust's x command in free space through the approach governor (R4, R5); in the
    other modes the governor just follows the command (so it leaves it bumplessly)."""
    if st[S_MODE] != FREE:
        st[S_GOV_ACTIVE], st[S_GOV_X], st[S_GOV_V] = 0.0, xc, dxc
        return xc, dxc, ddxc
    band = cfg[C_R_APPROACH_BAND]
    x, v, a, st[S_GOV_X], st[S_GOV_V], active = approach_governor(
        st[S_GOV_ACTIVE] != 0.0, st[S_GOV_X], st[S_GOV_V], xc, dxc, ddxc, cfg[C_XE] - band,
        cfg[C_R_APPROACH_SPEED], cfg[C_R_APPROACH_DECEL], band, cfg[C_DT],
    )  # fmt: skip
    st[S_GOV_ACTIVE] = 1.0 if active else 0.0
    return x, v, a


@njit(cache=True, error_model="numpy")
def controller_step(
    obs: np.ndarray,
    cfg: np.ndarray,
    st: np.ndarray,
    weights: np.ndarray,
    phi: np.ndarray,
    work: np.ndarray,
    centres: np.ndarray,
    inverse_width_squared: np.ndarray,
) -> tuple[float, float]:
    """One control period of one controller: the torque for ``obs``; ``st`` etc. advance."""
    t = obs[18]
    # A clock that does not advance is a new episode too (one that ended at its first step).
    if st[S_INITIALIZED] == 0.0 or t <= st[S_T_LAST]:
        reset_controller(cfg, st, weights, obs[6])
    dt = cfg[C_DT]
    xe = cfg[C_XE]
    tau_detect = cfg[C_DETECT_TAU]
    st[S_FORCE_DETECT] += dt / (tau_detect + dt) * (obs[6] - st[S_FORCE_DETECT])
    xd, dxd, ddxd = obs[8], obs[10], obs[12]
    fd, dfd = obs[14] + st[S_FORCE_OFFSET], obs[16]

    # Free-space x command: the path, or the path plus the decaying post-release offset.
    xc, dxc, ddxc = xd, dxd, ddxd
    if st[S_MODE] == RELEASE:
        d, v, a = min_jerk_decay(
            st[S_RELEASE_D0], st[S_RELEASE_V0], st[S_RELEASE_A0], cfg[C_RELEASE_TIME],
            t - st[S_T_RELEASE],
        )  # fmt: skip
        xc, dxc, ddxc = xd + d, dxd + v, ddxd + a
        if t - st[S_T_RELEASE] >= cfg[C_RELEASE_TIME]:
            st[S_MODE] = FREE
    robust = cfg[C_ROBUST] != 0.0
    if robust:
        xc, dxc, ddxc = governed_command(cfg, st, xc, dxc, ddxc)
    if st[S_MODE] != CONTACT:
        if path_clear_of_wall(xd, xe, cfg[C_ENGAGE_MARGIN]):
            st[S_ARMED] = 1.0
        if should_engage(
            st[S_ARMED] != 0.0, st[S_FORCE_DETECT], xd, xe, cfg[C_ENGAGE_FORCE],
            cfg[C_ENGAGE_MARGIN],
        ):  # fmt: skip
            engage_contact(cfg, st, obs, t, fd, dfd, xc, dxc)
    force, dforce = fd, dfd
    if st[S_MODE] == CONTACT:
        force, dforce = desired_force(cfg, st, fd, dfd, t)  # independent of the wall estimate
        if robust:
            update_wall_estimate_robust(cfg, st, obs, t, force, dforce)
        elif cfg[C_USE_ESTIMATOR] != 0.0:
            update_wall_estimate(cfg, st, obs)
        xc, dxc, ddxc = contact_command(cfg, st, force, dforce, obs[6])
        if should_release(xd, dxd, xe, cfg[C_RELEASE_MARGIN]):
            st[S_MODE] = RELEASE
            st[S_ARMED] = 0.0
            st[S_T_RELEASE] = t
            st[S_RELEASE_D0], st[S_RELEASE_V0], st[S_RELEASE_A0] = xc - xd, dxc - dxd, ddxc - ddxd

    theta = st[S_THETA1 : S_THETA2 + 1]
    inner_obs = obs
    if robust:
        inner_obs = obs.copy()  # the inner loop and θ̂ see the low-passed force (R6)
        w = cfg[C_R_FEEDTHROUGH_FILTER]
        st[S_FEED_FX] = feedthrough_force(st[S_FEED_FX], obs[6], w, dt)
        st[S_FEED_FY] = feedthrough_force(st[S_FEED_FY], obs[7], w, dt)
        inner_obs[6], inner_obs[7] = st[S_FEED_FX], st[S_FEED_FY]
    tau1, tau2 = inner_loop_torque(
        inner_obs, xc, obs[9], dxc, obs[11], ddxc, obs[13], theta, weights, centres,
        inverse_width_squared, phi, cfg[C_LP], cfg[C_LV], cfg[C_LAM], cfg[C_RHO], cfg[C_BL],
        cfg[C_MODEL_USE : C_MODEL_USE + 6], work,
    )  # fmt: skip

    r1, r2 = work[O_R1], work[O_R2]
    rbf_update(weights, phi, r1, r2, cfg[C_GAMMA_W], dt)
    gamma_theta = cfg[C_GAMMA_THETA]
    if robust and st[S_MODE] == CONTACT:
        gamma_theta *= theta_gain_in_contact(cfg, t - st[S_T_ENGAGE])
    update_theta(
        theta, obs[0], obs[1], obs[2], obs[3], inner_obs[6], inner_obs[7], work[O_EX1],
        work[O_EX2], r1, r2, cfg[C_LP] + cfg[C_LAM] * cfg[C_LV], gamma_theta, cfg[C_THETA_LO],
        cfg[C_THETA_HI], dt,
    )  # fmt: skip
    if st[S_MODE] == CONTACT:
        advance_outer_loop(cfg, st, force, dforce, obs[6])

    st[S_T_LAST] = t
    st[S_XC1], st[S_XC2], st[S_DXC1], st[S_DXC2] = xc, obs[9], dxc, obs[11]
    st[S_DDXC1], st[S_DDXC2] = ddxc, obs[13]
    st[S_FORCE_DES] = force
    st[S_TAU1], st[S_TAU2] = tau1, tau2
    return tau1, tau2


@njit(cache=True, error_model="numpy")
def controller_step_batch(
    obs: np.ndarray,
    cfg: np.ndarray,
    states: np.ndarray,
    weights: np.ndarray,
    phi: np.ndarray,
    work: np.ndarray,
    centres: np.ndarray,
    inverse_width_squared: np.ndarray,
    actions: np.ndarray,
) -> None:
    """``controller_step`` for every row of a batch (independent controllers)."""
    for i in range(obs.shape[0]):
        actions[i, 0], actions[i, 1] = controller_step(
            obs[i], cfg, states[i], weights[i], phi[i], work[i], centres, inverse_width_squared
        )


assert N_INNER_OUT == 14
