"""The per-step kernel shared by every classical controller: modes, outer loop, inner loop.

One call of ``controller_step`` maps one observation to one torque and advances one row of the
controller's data by one control period (1 ms):

1. reset the row's state if it is fresh or the observed time did not advance (a new episode);
2. mode logic (``policies.modes``) and the x command: x_d in free space, the outer loop in contact
   (``policies.outer_loop``: PID impedance, AFTIC or admittance), x_d plus a decaying offset
   after release;
3. the inner loop's torque (``policies.inner_loop``);
4. the adaptive laws: θ̂ (``policies.adaptive_jacobian``) and Ŵ (``policies.rbf``);
5. the outer loop's states advanced to the next step.

With ``EnvironmentEstimation`` configured (``annpftic-ee``), step 2 also feeds the wall estimator
(``policies.wall_estimator``) in contact and inverts the estimated wall instead of the assumed one;
with ``RobustConfig`` (``annpftic-robust``) see ``policies.robust``.

The data are named records (``policies.model``): ``cfg`` the configuration record shared by all
rows, ``st`` one row's state record, so a batch of N independent controllers is one kernel call
(``controller_step_batch``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from envs.arm import jacobian
from envs.privileged import WALL_POSITION_NOW, WALL_STIFFNESS_LOCAL, WALL_VELOCITY_NOW
from policies.adaptive_jacobian import update_theta
from policies.impedance import min_jerk_decay, onset_initial_slope, onset_transient
from policies.inner_loop import inner_loop_torque
from policies.model import ControllerData, ControllerModel
from policies.modes import CONTACT, FREE, RELEASE, path_clear_of_wall, should_engage, should_release
from policies.outer_loop import advance_outer, engage_outer, outer_command
from policies.outer_pid import pid_gains
from policies.rbf import rbf_update
from policies.reading import Reading, read_observation, with_force
from policies.robust import approach_governor, bumpless_shift, feedthrough_force, wall_target
from policies.wall_estimator import (
    wall_estimator_reset,
    wall_estimator_update,
    wall_estimator_values,
)


@njit(cache=True, error_model="numpy")
def reset_controller(m: ControllerModel, d: ControllerData, i: int, force: float) -> None:
    """Row ``i`` afresh: free-space mode, θ̂ = θ̂(0), Ŵ = 0.

    The gain factors and force offset (set from outside, by residual RL) are kept.
    """
    st = d.state[i]
    b, k, kp, ki, kd = st.factor_b, st.factor_k, st.factor_kp, st.factor_ki, st.factor_kd
    offset = st.force_offset
    d.state[i] = m.initial_state[0]
    st.factor_b, st.factor_k, st.factor_kp, st.factor_ki, st.factor_kd = b, k, kp, ki, kd
    st.force_offset = offset
    st.force_detect = force
    d.rbf_weights[i, :, :] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def desired_force(cfg, st, fd: float, dfd: float, t: float) -> tuple[float, float]:
    """F_d* and its rate: F_d plus the onset transient (``policies.impedance.onset_transient``)."""
    e, de = onset_transient(st.onset_e0, st.onset_de0, cfg.onset_rate, t - st.t_engage)
    return fd + e, dfd + de


@njit(cache=True, error_model="numpy", inline="always")
def normal_velocity(st, r: Reading) -> float:
    """ẋ estimated as the first row of Ĵ(q, θ̂)·q̇ (eq. 36)."""
    j11, j12, _, _ = jacobian(r.q1, r.q2, st.theta[0], st.theta[1])
    return j11 * r.dq1 + j12 * r.dq2


@njit(cache=True, error_model="numpy", inline="always")
def blend_wall_estimate(cfg, st, stiffness: float, damping: float, position: float) -> None:
    """Low-pass a ready estimate into the wall the outer loop inverts (time constant blend_time)."""
    alpha = cfg.dt / (cfg.blend_time + cfg.dt)
    st.wall_k += alpha * (stiffness - st.wall_k)
    st.wall_b += alpha * (damping - st.wall_b)
    st.wall_x += alpha * (position - st.wall_x)


@njit(cache=True, error_model="numpy")
def update_wall_estimate(cfg, st, r: Reading) -> None:
    """Feed the wall estimator one contact sample; blend a ready estimate into wall_*."""
    est, ecfg = st.estimator, cfg.estimator
    wall_estimator_update(est, ecfg, r.x, normal_velocity(st, r), r.fx, True, ecfg.forgetting)
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    if ready:
        blend_wall_estimate(cfg, st, stiffness, damping, position)


@njit(cache=True, error_model="numpy")
def update_wall_estimate_robust(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """annpftic-robust: feed the estimator (not during the impact), blend a ready estimate into
    wall_*, and move the PID loop's states so that X_c stays continuous (R3)."""
    est, ecfg = st.estimator, cfg.estimator
    if r.t - st.t_engage >= cfg.r_estimator_delay:
        wall_estimator_update(est, ecfg, r.x, normal_velocity(st, r), r.fx, True, ecfg.forgetting)
        if cfg.r_change_threshold > 0.0:
            detect_wall_change(cfg, st)
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    if not ready:
        return
    _, _, k, _, ki_old, _ = pid_gains(cfg, st)
    xf_old, _ = wall_target(force, dforce, st.wall_k, st.wall_b, st.wall_x)
    blend_wall_estimate(cfg, st, stiffness, damping, position)
    _, _, k, _, ki_new, _ = pid_gains(cfg, st)
    xf_new, _ = wall_target(force, dforce, st.wall_k, st.wall_b, st.wall_x)
    pid = st.outer.pid
    pid.eta *= ki_old / ki_new  # the scheduled K_i: keep K_i·η, the integral force
    pid.xi, pid.eta = bumpless_shift(pid.xi, pid.eta, xf_new - xf_old, k, ki_new)


@njit(cache=True, error_model="numpy", inline="always")
def read_privileged_wall(cfg, st, obs: np.ndarray) -> None:
    """PRIVILEGED (``EnvironmentModel.privileged``, annpftic-oracle): the wall the outer loop
    inverts is the true local one of the privileged observation (``envs.privileged``)."""
    st.wall_k = obs[WALL_STIFFNESS_LOCAL]
    st.wall_b = cfg.be
    st.wall_x = obs[WALL_POSITION_NOW]
    st.wall_v = obs[WALL_VELOCITY_NOW]


@njit(cache=True, error_model="numpy", inline="always")
def detect_wall_change(cfg, st) -> None:
    """annpftic-robust-dynamic: restart the estimator from the wall in use once its model's
    a-priori error has exceeded ``change_threshold`` for ``change_time`` (``RobustConfig``)."""
    est = st.estimator
    if est.ready > 0.5 and abs(est.error) > cfg.r_change_threshold:
        st.change_time += cfg.dt
    else:
        st.change_time = 0.0
    if st.change_time >= cfg.r_change_time:
        wall_estimator_reset(est, cfg.estimator, st.wall_k, st.wall_b, st.wall_x)
        st.change_time = 0.0


@njit(cache=True, error_model="numpy")
def engage_contact(cfg, st, r: Reading, fd: float, dfd: float, xc: float, dxc: float) -> None:
    """Enter contact mode, bumpless from the current free-space command (xc, ẋc)."""
    st.mode = CONTACT
    st.t_engage = r.t
    ke, be, xe = cfg.ke, cfg.be, cfg.xe
    if cfg.privileged:  # the true wall, read this step (read_privileged_wall)
        ke = st.wall_k
    else:
        st.wall_k, st.wall_b, st.wall_x = ke, be, xe  # each contact starts from the model
    if cfg.use_estimator:
        wall_estimator_reset(st.estimator, cfg.estimator, ke, be, xe)
    if cfg.literal:
        st.onset_e0 = st.onset_de0 = 0.0
    else:
        # Start F_d* at the measured force with the rate the approach implies, F ≈ K_e·ẋ.
        approach_rate = ke * normal_velocity(st, r)
        e0 = r.fx - fd
        st.onset_e0 = e0
        st.onset_de0 = onset_initial_slope(e0, approach_rate - dfd, cfg.onset_rate)
    force, dforce = desired_force(cfg, st, fd, dfd, r.t)
    engage_outer(cfg, st, force, dforce, xc, dxc)


@njit(cache=True, error_model="numpy", inline="always")
def theta_gain_in_contact(cfg, since_engage: float) -> float:
    """annpftic-robust: Γ_θ's multiplier in contact: 0 during the impact and the onset (the
    force transient would drive θ̂ away), ``theta_contact_gain`` afterwards."""
    return 0.0 if since_engage < cfg.r_theta_freeze else cfg.r_theta_contact


@njit(cache=True, error_model="numpy")
def governed_command(cfg, st, xc: float, dxc: float, ddxc: float) -> tuple[float, float, float]:
    """annpftic-robust's x command in free space through the approach governor (R4, R5); in the
    other modes the governor just follows the command (so it leaves it bumplessly)."""
    if st.mode != FREE:
        st.gov_active, st.gov_x, st.gov_v = False, xc, dxc
        return xc, dxc, ddxc
    band = cfg.r_approach_band
    x, v, a, st.gov_x, st.gov_v, active = approach_governor(
        st.gov_active, st.gov_x, st.gov_v, (xc, dxc, ddxc), cfg.xe - band, cfg.r_approach_speed,
        cfg.r_approach_decel, band, cfg.dt,
    )  # fmt: skip
    st.gov_active = active
    return x, v, a


@njit(cache=True, error_model="numpy")
def free_space_command(cfg, st, r: Reading) -> tuple[float, float, float]:
    """The x command outside contact: the path, or the path plus the decaying release offset."""
    xc, dxc, ddxc = r.xd, r.dxd, r.ddxd
    if st.mode == RELEASE:
        since = r.t - st.t_release
        d, v, a = min_jerk_decay(
            st.release_d0, st.release_v0, st.release_a0, cfg.release_time, since
        )
        xc, dxc, ddxc = r.xd + d, r.dxd + v, r.ddxd + a
        if since >= cfg.release_time:
            st.mode = FREE
    if cfg.robust:
        xc, dxc, ddxc = governed_command(cfg, st, xc, dxc, ddxc)
    return xc, dxc, ddxc


@njit(cache=True, error_model="numpy")
def contact_command(
    cfg, st, r: Reading, fd: float, dfd: float, xc: float, dxc: float, ddxc: float
) -> tuple[float, float, float, float, float]:
    """Engage or release, and the x command of the outer loop in contact; also F_d*, Ḟ_d*."""
    if st.mode != CONTACT:
        if path_clear_of_wall(r.xd, cfg.xe, cfg.engage_margin):
            st.armed = True
        if should_engage(
            st.armed, st.force_detect, r.xd, cfg.xe, cfg.engage_force, cfg.engage_margin
        ):
            engage_contact(cfg, st, r, fd, dfd, xc, dxc)
    force, dforce = fd, dfd
    if st.mode == CONTACT:
        force, dforce = desired_force(cfg, st, fd, dfd, r.t)  # independent of the wall estimate
        if cfg.privileged:
            pass  # the true wall, read this step: nothing to estimate
        elif cfg.robust:
            update_wall_estimate_robust(cfg, st, r, force, dforce)
        elif cfg.use_estimator:
            update_wall_estimate(cfg, st, r)
        xc, dxc, ddxc = outer_command(cfg, st, force, dforce, r.fx)
        if should_release(r.xd, r.dxd, cfg.xe, cfg.release_margin):
            st.mode = RELEASE
            st.armed = False
            st.t_release = r.t
            st.release_d0, st.release_v0, st.release_a0 = xc - r.xd, dxc - r.dxd, ddxc - r.ddxd
    return xc, dxc, ddxc, force, dforce


@njit(cache=True, error_model="numpy")
def adapt(cfg, st, r: Reading, errors: tuple[float, float, float, float], weights, phi) -> None:
    """The adaptive laws one period on: Ŵ (eq. 65) and θ̂ (eq. 64); ``errors`` = (r_q, E_x)."""
    r1, r2, ex1, ex2 = errors
    dt = cfg.dt
    rbf_update(weights, phi, r1, r2, cfg.gamma_w, dt)
    gamma_theta = cfg.gamma_theta
    if cfg.robust and st.mode == CONTACT:
        gamma_theta *= theta_gain_in_contact(cfg, r.t - st.t_engage)
    joints, force, bounds = (r.q1, r.q2, r.dq1, r.dq2), (r.fx, r.fy), (cfg.theta_lo, cfg.theta_hi)
    weight = cfg.lp + cfg.lam * cfg.lv
    update_theta(st.theta, joints, force, (ex1, ex2, r1, r2), weight, gamma_theta, bounds, dt)


@njit(cache=True, error_model="numpy")
def controller_step(
    obs: np.ndarray, m: ControllerModel, d: ControllerData, i: int
) -> tuple[float, float]:
    """One control period of row ``i``: the torque for ``obs``; the row's data advance."""
    cfg = m.config[0]
    st = d.state[i]
    r = read_observation(obs)
    # A clock that does not advance is a new episode too (one that ended at its first step).
    if not st.initialized or r.t <= st.t_last:
        reset_controller(m, d, i, r.fx)
    if cfg.privileged:
        read_privileged_wall(cfg, st, obs)
    dt = cfg.dt
    st.force_detect += dt / (cfg.detect_tau + dt) * (r.fx - st.force_detect)
    fd = r.fd + st.force_offset

    xc, dxc, ddxc = free_space_command(cfg, st, r)
    xc, dxc, ddxc, force, dforce = contact_command(cfg, st, r, fd, r.dfd, xc, dxc, ddxc)

    inner = r
    if cfg.robust:  # the inner loop and θ̂ see the low-passed force (R6)
        w = cfg.r_feedthrough_filter
        st.feed_fx = feedthrough_force(st.feed_fx, r.fx, w, dt)
        st.feed_fy = feedthrough_force(st.feed_fy, r.fy, w, dt)
        inner = with_force(r, st.feed_fx, st.feed_fy)
    weights, phi = d.rbf_weights[i], d.phi[i]
    command = (xc, r.yd, dxc, r.dyd, ddxc, r.ddyd)
    tau1, tau2, r1, r2, ex1, ex2 = inner_loop_torque(
        inner, command, cfg, st.theta, st.chi, weights, phi, m.centres, m.inverse_width_squared
    )
    adapt(cfg, st, inner, (r1, r2, ex1, ex2), weights, phi)
    if st.mode == CONTACT:
        advance_outer(cfg, st, force, dforce, r.fx)

    st.t_last = r.t
    st.xc[0], st.xc[1], st.dxc[0], st.dxc[1] = xc, r.yd, dxc, r.dyd
    st.ddxc[0], st.ddxc[1] = ddxc, r.ddyd
    st.force_des = force
    st.tau[0], st.tau[1] = tau1, tau2
    return tau1, tau2


@njit(cache=True, error_model="numpy")
def controller_step_unpacked(
    obs: np.ndarray, model: tuple, data: tuple, i: int
) -> tuple[float, float]:
    """``controller_step`` for calls from Python, one row at a time: ``model`` and ``data`` may
    be plain tuples of the arrays (``tuple(model)``). Numba types a NamedTuple argument in Python
    on every call (~2 µs, half a controller step); a plain tuple takes its fast path (~0.3 µs).
    """
    return controller_step(obs, ControllerModel(*model), ControllerData(*data), i)


@njit(cache=True, error_model="numpy")
def controller_step_batch(obs: np.ndarray, model: tuple, data: tuple, actions: np.ndarray) -> None:
    """``controller_step`` for every row of a batch (independent controllers); ``model`` and
    ``data`` as in ``controller_step_unpacked``."""
    m, d = ControllerModel(*model), ControllerData(*data)
    for i in range(obs.shape[0]):
        actions[i, 0], actions[i, 1] = controller_step(obs[i], m, d, i)
