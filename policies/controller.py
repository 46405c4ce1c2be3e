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

The variants (``annpftic-ee``'s estimated wall, ``annpftic-oracle``'s true wall,
``annpftic-robust``'s governor, feed-through filter, θ̂ freeze, algebraic inverse and gain
schedule) are components this kernel calls without knowing which one runs:
``policies.components`` (chosen there, from the configuration, once), ``policies.wall_update``.

The data are named records (``policies.model``): ``cfg`` the configuration record shared by all
rows, ``st`` one row's state record, so a batch of N independent controllers is one kernel call
(``controller_step_batch``).
"""

from __future__ import annotations

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.policies.adaptive_jacobian import update_theta
from forcetrack.policies.components import (
    approach_command,
    contact_gamma_theta,
    sensed_reading,
)
from forcetrack.policies.inner_loop import inner_loop_torque
from forcetrack.policies.model import ControllerData, ControllerModel
from forcetrack.policies.modes import (
    CONTACT,
    FREE,
    RELEASE,
    min_jerk_decay,
    onset_initial_slope,
    onset_transient,
    path_clear_of_wall,
    should_engage,
    should_release,
)
from forcetrack.policies.outer_loop import advance_outer, engage_outer, outer_command
from forcetrack.policies.rbf import rbf_update
from forcetrack.policies.reading import Reading, read_observation, starts_episode_kernel
from forcetrack.policies.wall_estimator import wall_estimator_reset
from forcetrack.policies.wall_update import (
    engaged_wall,
    normal_velocity,
    read_wall,
    two_link_normal_velocity,
    update_wall,
)


@njit(cache=True, error_model="numpy")
def reset_controller(m: ControllerModel, d: ControllerData, i: int, force: float) -> None:
    """Row ``i`` afresh: free-space mode, θ̂ = θ̂(0), Ŵ = 0.

    The gain factors, force offset and observer factors (set from outside, by residual RL) are
    kept.
    """
    st = d.state[i]
    b, k, kp, ki, kd = st.factor_b, st.factor_k, st.factor_kp, st.factor_ki, st.factor_kd
    offset, bandwidth, gate = st.force_offset, st.factor_bandwidth, st.factor_gate
    d.state[i] = m.initial_state[0]
    st.factor_b, st.factor_k, st.factor_kp, st.factor_ki, st.factor_kd = b, k, kp, ki, kd
    st.force_offset, st.factor_bandwidth, st.factor_gate = offset, bandwidth, gate
    st.force_detect = force
    d.rbf_weights[i, :, :] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def desired_force(cfg, st, fd: float, dfd: float, t: float) -> tuple[float, float]:
    """F_d* and its rate: F_d plus the onset transient (``policies.modes.onset_transient``)."""
    e, de = onset_transient(st.onset_e0, st.onset_de0, cfg.onset_rate, t - st.t_engage)
    return fd + e, dfd + de


@njit(cache=True, error_model="numpy")
def engage_contact(cfg, st, r: Reading, fd: float, dfd: float, xc: float, dxc: float) -> None:
    """Enter contact mode, bumpless from the current free-space command (xc, ẋc)."""
    st.mode = CONTACT
    st.t_engage = r.t
    ke, be, xe = engaged_wall(cfg, st)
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
    return approach_command(cfg, st, xc, dxc, ddxc)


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
        update_wall(cfg, st, r, force, dforce)
        xc, dxc, ddxc = outer_command(cfg, st, force, dforce, r.fx)
        if should_release(r.xd, r.dxd, cfg.xe, cfg.release_margin):
            st.mode = RELEASE
            st.armed = False
            st.t_release = r.t
            st.release_d0, st.release_v0, st.release_a0 = xc - r.xd, dxc - r.dxd, ddxc - r.ddxd
    return xc, dxc, ddxc, force, dforce


@njit(cache=True, error_model="numpy")
def normal_axis_command(cfg, st, r: Reading) -> tuple[float, float, float, float, float]:
    """Modes and the outer loop along the surface normal, for any arm: the force detector, the
    free-space command, engagement and the outer loop's X_c, Ẋ_c, Ẍ_c, F_d*, Ḟ_d*.

    ``r`` holds the normal axis in its x fields (``r.x`` the position along the normal into the
    surface, ``r.fx`` the normal force); ``st.dx_normal`` must be this step's ẋ estimate."""
    dt = cfg.dt
    st.force_detect += dt / (cfg.detect_tau + dt) * (r.fx - st.force_detect)
    fd = r.fd + st.force_offset
    xc, dxc, ddxc = free_space_command(cfg, st, r)
    return contact_command(cfg, st, r, fd, r.dfd, xc, dxc, ddxc)


@njit(cache=True, error_model="numpy")
def adapt(cfg, st, r: Reading, errors: tuple[float, float, float, float], weights, phi) -> None:
    """The adaptive laws one period on: Ŵ (eq. 65) and θ̂ (eq. 64); ``errors`` = (r_q, E_x)."""
    r1, r2, ex1, ex2 = errors
    dt = cfg.dt
    rbf_update(weights, phi, r1, r2, cfg.gamma_w, dt)
    gamma_theta = contact_gamma_theta(cfg, st, r.t)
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
    # A clock that does not advance is a new episode (``starts_episode``).
    if not st.initialized or starts_episode_kernel(r.t, st.t_last):
        reset_controller(m, d, i, r.fx)
    read_wall(cfg, st, obs)
    st.dx_normal = two_link_normal_velocity(st, r)
    xc, dxc, ddxc, force, dforce = normal_axis_command(cfg, st, r)

    inner = sensed_reading(cfg, st, r)  # the force the inner loop and θ̂ see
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
