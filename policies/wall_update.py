"""The wall the controller inverts, updated in contact from the wall estimator (one component).

``update_wall`` is called at every contact step; ``policies.components.select_components`` picks
its variant (``wall_update``): none (ANNPFTIC, AFTIC: the assumed wall), blended (``annpftic-ee``:
a ready estimate low-passed into ``wall_k``, ``wall_b``, ``wall_x``) or bumpless (R3,
``annpftic-robust``: the same blend after ``estimator_delay``, with the PID loop's states moved so
that X_c stays continuous, and optionally restarted when the wall changes under the tool).
The estimator itself is ``policies.wall_estimator``. The privileged variant
(``EnvironmentModel.privileged``) reads the wall from the privileged observation at every step
instead (``read_wall``) and estimates nothing; with robust's transfer (``privileged_transfer``,
``annpftic-oracle``) x_e(t), ẋ_e(t) enter directly and K_e the way a perfect estimate would
(``transfer_privileged_stiffness``). ``engaged_wall`` is the wall a contact starts from; a wall
that changes under the tool is detected by ``detect_wall_change`` (``annpftic-robust-dynamic``).
"""

from __future__ import annotations

import numpy as np

from forcetrack.envs.arm import jacobian
from forcetrack.envs.jit import njit
from forcetrack.envs.privileged import WALL_POSITION_NOW, WALL_STIFFNESS_LOCAL, WALL_VELOCITY_NOW
from forcetrack.policies.components import (
    RESTART_SOFTER,
    UPDATE_BLEND,
    UPDATE_BUMPLESS,
    UPDATE_PRIVILEGED,
)
from forcetrack.policies.modes import CONTACT
from forcetrack.policies.outer_pid import pid_gains
from forcetrack.policies.reading import Reading
from forcetrack.policies.robust import bumpless_shift, wall_target
from forcetrack.policies.wall_estimator import (
    wall_estimator_reset,
    wall_estimator_update,
    wall_estimator_values,
)
from forcetrack.policies.wall_motion import (
    alpha_beta_step,
    force_noise_variance,
    observer_may_start,
    wall_moved,
    wall_position_measurement,
)


@njit(cache=True, error_model="numpy", inline="always")
def two_link_normal_velocity(st, r: Reading) -> float:
    """ẋ estimated as the first row of Ĵ(q, θ̂)·q̇ (eq. 36), the two-link arm's."""
    j11, j12, _, _ = jacobian(r.q1, r.q2, st.theta[0], st.theta[1])
    return j11 * r.dq1 + j12 * r.dq2


@njit(cache=True, error_model="numpy", inline="always")
def normal_velocity(st, r: Reading) -> float:
    """ẋ along the normal, n·Ĵ(q, θ̂)q̇ (eq. 36): the arm's kernel sets ``st.dx_normal`` once per
    step, before the outer loop (θ̂ changes only after it), so every arm's outer loop reads it."""
    return st.dx_normal


@njit(cache=True, error_model="numpy", inline="always")
def blend_step(value: float, target: float, time_constant: float, dt: float) -> float:
    """One step of the first-order low-pass by which an estimate enters the inverted wall:
    value + T/(τ + T)·(target − value)."""
    return value + dt / (time_constant + dt) * (target - value)


@njit(cache=True, error_model="numpy", inline="always")
def blend_wall_estimate(cfg, st, stiffness: float, damping: float, position: float) -> None:
    """Low-pass a ready estimate into the wall the outer loop inverts (time constant blend_time)."""
    st.wall_k = blend_step(st.wall_k, stiffness, cfg.blend_time, cfg.dt)
    st.wall_b = blend_step(st.wall_b, damping, cfg.blend_time, cfg.dt)
    st.wall_x = blend_step(st.wall_x, position, cfg.blend_time, cfg.dt)


@njit(cache=True, error_model="numpy")
def update_wall_estimate(cfg, st, r: Reading) -> None:
    """Feed the wall estimator one contact sample; blend a ready estimate into wall_*."""
    est, ecfg = st.estimator, cfg.estimator
    wall_estimator_update(est, ecfg, r.x, normal_velocity(st, r), r.fx, True, ecfg.forgetting)
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    if ready:
        blend_wall_estimate(cfg, st, stiffness, damping, position)


@njit(cache=True, error_model="numpy", inline="always")
def read_privileged_wall(cfg, st, obs: np.ndarray) -> None:
    """PRIVILEGED (``EnvironmentModel.privileged``, annpftic-oracle): the wall the outer loop
    inverts is the true local one of the privileged observation (``envs.privileged``)."""
    st.wall_k = obs[WALL_STIFFNESS_LOCAL]
    st.wall_b = cfg.be
    st.wall_x = obs[WALL_POSITION_NOW]
    st.wall_v = obs[WALL_VELOCITY_NOW]


@njit(cache=True, error_model="numpy", inline="always")
def read_privileged_wall_for_transfer(cfg, st, obs: np.ndarray) -> None:
    """PRIVILEGED, ``privileged_transfer`` (annpftic-oracle): x_e(t), ẋ_e(t) enter directly; the
    true K_e(y) is kept in ``wall_k_true`` for ``transfer_privileged_stiffness`` and is the
    inverted one outside contact (a contact starts from the true wall)."""
    st.wall_k_true = obs[WALL_STIFFNESS_LOCAL]
    st.wall_b = cfg.be
    st.wall_x = obs[WALL_POSITION_NOW]
    st.wall_v = obs[WALL_VELOCITY_NOW]
    if st.mode != CONTACT:
        st.wall_k = st.wall_k_true


@njit(cache=True, error_model="numpy", inline="always")
def privileged_stiffness_estimate(
    previous: float, true: float, blend_time: float, dt: float
) -> float:
    """The oracle's K̂_e: a drop of the true K_e taken at once, a rise low-passed with
    ``blend_time`` (``blend_step``, ``blend_wall_estimate``'s law). The gain schedule (R1)
    follows K̂_e, so either way the loop gain K_e·K_p(K̂_e) is never below its design value
    during a change (a lagging drop leaves the loop sluggish while the force sags; an instant
    rise slows it while the force surges; measured on ``dynamic-tuning``, docs/surfaces.md)."""
    if true <= previous:
        return true
    return blend_step(previous, true, blend_time, dt)


@njit(cache=True, error_model="numpy", inline="always")
def outer_before_change(cfg, st, force: float, dforce: float) -> tuple[float, float]:
    """(R3) X_f and the scheduled K_i of the wall in use, taken before a change of it, for
    ``shift_bumpless`` after it."""
    _, _, _, _, ki, _ = pid_gains(cfg, st)
    xf, _ = wall_target(force, dforce, st.wall_k, st.wall_b, st.wall_x)
    return xf, ki


@njit(cache=True, error_model="numpy", inline="always")
def shift_bumpless(cfg, st, xf_old: float, ki_old: float, force: float, dforce: float) -> None:
    """(R3) The PID loop's states moved for a change of the inverted wall made since X_f was
    ``xf_old`` and K_i was ``ki_old`` (``outer_before_change``): X_c and the integral force
    K_i·η stay where they were."""
    _, _, k, _, ki_new, _ = pid_gains(cfg, st)
    xf_new, _ = wall_target(force, dforce, st.wall_k, st.wall_b, st.wall_x)
    pid = st.outer.pid
    pid.eta *= ki_old / ki_new  # the scheduled K_i: keep K_i·η, the integral force
    pid.xi, pid.eta = bumpless_shift(pid.xi, pid.eta, xf_new - xf_old, k, ki_new)


@njit(cache=True, error_model="numpy")
def hand_over_stiffness(cfg, st, stiffness: float, force: float, dforce: float) -> None:
    """(R3) Invert ``stiffness`` from now on, with the ΔX_f it causes handed to the PID states
    (``bumpless_shift``) and K_i·η kept through the schedule's change of K_i: X_c and ξ's
    equilibrium stay where they were. x̂_e is not touched (this step's X_f both times). An
    unchanged stiffness changes nothing (the shift would be exactly zero)."""
    if stiffness == st.wall_k:
        return
    xf_old, ki_old = outer_before_change(cfg, st, force, dforce)
    st.wall_k = stiffness
    shift_bumpless(cfg, st, xf_old, ki_old, force, dforce)


@njit(cache=True, error_model="numpy", inline="always")
def transfer_privileged_stiffness(cfg, st, force: float, dforce: float) -> None:
    """PRIVILEGED (annpftic-oracle): the true K_e enters as a perfect estimate would enter
    annpftic-robust (``privileged_stiffness_estimate``: a drop at once, a rise with
    ``blend_time``), handed over bumplessly (R3, ``hand_over_stiffness``), so X_c stays
    continuous when the tool crosses a stiffness change. x_e(t) is not shifted: the wall's
    motion moves X_f, hence X_c, directly."""
    k = privileged_stiffness_estimate(st.wall_k, st.wall_k_true, cfg.blend_time, cfg.dt)
    hand_over_stiffness(cfg, st, k, force, dforce)


@njit(cache=True, error_model="numpy", inline="always")
def read_wall(cfg, st, obs: np.ndarray) -> None:
    """Every step, before the mode logic: the privileged variant reads the true wall."""
    if cfg.wall_update == UPDATE_PRIVILEGED:
        if cfg.privileged_transfer:
            read_privileged_wall_for_transfer(cfg, st, obs)
        else:
            read_privileged_wall(cfg, st, obs)


@njit(cache=True, error_model="numpy", inline="always")
def engaged_wall(cfg, st) -> tuple[float, float, float]:
    """The wall (K_e, B_e, x_e) a contact starts from, for the estimator's reset and the onset:
    the model, copied into ``wall_*`` (each contact starts from it), or, privileged, the true
    stiffness read this step (``wall_*`` keep the true wall)."""
    ke, be, xe = cfg.ke, cfg.be, cfg.xe
    if cfg.wall_update == UPDATE_PRIVILEGED:
        ke = st.wall_k
    else:
        st.wall_k, st.wall_b, st.wall_x = ke, be, xe
        st.wall_v = 0.0  # the motion observer (if any) starts again with the estimate
        st.motion_on = st.motion_fitted = False
        st.motion_var = 0.0
        st.motion_x, st.motion_v = xe, 0.0
    return ke, be, xe


@njit(cache=True, error_model="numpy", inline="always")
def local_stiffness_at_surface(
    force: float, x: float, surface: float, k_min: float, k_max: float
) -> float:
    """K = F/(x − x̂_e): the stiffness that explains the force now if the surface x̂_e has not
    moved (a change *along* the surface), clipped to the estimator's bounds; k_max where the
    tool is within 0.1 mm of the surface (the ratio means nothing there)."""
    depth = x - surface
    if depth < 1e-4:
        return k_max
    return min(max(force / depth, k_min), k_max)


@njit(cache=True, error_model="numpy", inline="always")
def follow_softer_wall(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """``RESTART_SOFTER``: hand a lower local stiffness at the surface in use (a softer wall,
    ``local_stiffness_at_surface``) to the controller at once (R3, bumplessly), so R1 raises K_p,
    K_i and the force stops sagging: the oracle's rule (``privileged_stiffness_estimate``: a
    drop at once). A stiffer wall waits for the new estimate (a faster loop meanwhile)."""
    ecfg = cfg.estimator
    local = local_stiffness_at_surface(r.fx, r.x, st.wall_x, ecfg.k_min, ecfg.k_max)
    if local < st.wall_k:
        hand_over_stiffness(cfg, st, local, force, dforce)


@njit(cache=True, error_model="numpy", inline="always")
def take_stiffer_wall(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """``change_surge`` (a surge reflex): at a change detected with the force *above* the
    model's, a higher local stiffness at the surface in use (``local_stiffness_at_surface``) is
    handed to the controller at once (R3, bumplessly), so R1 lowers K_p, K_i, K_d before the
    soft wall's gains, on a wall several times stiffer, command a retraction that throws the
    arm off it (docs/surfaces.md, "Steep stiffening")."""
    ecfg = cfg.estimator
    local = local_stiffness_at_surface(r.fx, r.x, st.wall_x, ecfg.k_min, ecfg.k_max)
    if local > st.wall_k:
        hand_over_stiffness(cfg, st, local, force, dforce)


@njit(cache=True, error_model="numpy", inline="always")
def detect_wall_change(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """annpftic-robust-dynamic: restart the estimator from the wall in use once its model's
    a-priori error has exceeded ``change_threshold`` for ``change_time`` (``RobustConfig``).
    With ``change_restart`` = ``RESTART_SOFTER``, a change detected with the force *below* the
    model's (a softer wall) is followed from the restart until the new estimate is ready
    (``follow_softer_wall``; state ``change_following``); with ``change_surge`` one detected with
    the force above it hands the stiffer local wall over at once (``take_stiffer_wall``)."""
    est = st.estimator
    if est.ready > 0.5:
        st.change_following = False
    if st.change_following:
        follow_softer_wall(cfg, st, r, force, dforce)
    if est.ready > 0.5 and abs(est.error) > cfg.r_change_threshold:
        st.change_time += cfg.dt
    else:
        st.change_time = 0.0
    if st.change_time >= cfg.r_change_time:
        # the force below the model's: a softer wall (a stiffer one surges, and its bounce
        # would read as a soft wall)
        st.change_following = cfg.change_restart == RESTART_SOFTER and est.error < 0.0
        if st.change_following:
            follow_softer_wall(cfg, st, r, force, dforce)
        elif cfg.change_surge:
            take_stiffer_wall(cfg, st, r, force, dforce)
        wall_estimator_reset(est, cfg.estimator, st.wall_k, st.wall_b, st.wall_x)
        st.change_time = 0.0


@njit(cache=True, error_model="numpy")
def update_wall_estimate_bumpless(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """(R3) Feed the estimator (not during the impact), blend a ready estimate into wall_*, and
    move the PID loop's states so that X_c stays continuous."""
    est, ecfg = st.estimator, cfg.estimator
    dx = normal_velocity(st, r)  # θ̂ does not change within this update: one Ĵ for all uses
    if r.t - st.t_engage >= cfg.r_estimator_delay:
        wall_estimator_update(est, ecfg, r.x, dx, r.fx, True, ecfg.forgetting)
        if cfg.r_change_threshold > 0.0:
            detect_wall_change(cfg, st, r, force, dforce)
    stiffness, damping, position, ready = wall_estimator_values(est, ecfg)
    estimate = (stiffness, damping, ready)
    if cfg.motion and observe_wall_motion(cfg, st, r, dx, (force, dforce), estimate):
        return
    if not ready:
        return
    xf_old, ki_old = outer_before_change(cfg, st, force, dforce)
    blend_wall_estimate(cfg, st, stiffness, damping, position)
    shift_bumpless(cfg, st, xf_old, ki_old, force, dforce)


@njit(cache=True, error_model="numpy")
def observe_wall_motion(
    cfg,
    st,
    r: Reading,
    dx: float,
    reference: tuple[float, float],
    estimate: tuple[float, float, bool],
) -> bool:
    """The motion observer (``motion``, ``policies.wall_motion``) each contact step; returns
    whether it is in charge of the inverted wall (then the fit's own blend is skipped).

    In charge, x̂_e, ẋ̂_e are the observer's (M1, M2); K̂_e, B̂_e are still blended in from a ready
    fit (R3), and as a change of them moves z, the observer's state moves with it (it goes on
    tracking the same wall) and only the rest of X_f's change is absorbed by the PID states.
    The take-over from the shadow is bumpless (R3); the observer's own steps are the wall's
    motion, fed to X_f unshifted (as the oracle's x_e(t)). The fit goes on running for the
    change detector; while a restarted fit is not ready the observer goes on with the wall in
    use. It hands the wall back to the fit (``hand_back``) as soon as the force is no longer
    quiet (M4): a stiffness change the observer would read as wall motion with the stale K̂_e
    makes the loop's gain K_e/K̂_e (up to 11× on the tuning rows) and the force rings.
    ``dx`` = ẋ (``normal_velocity``), ``reference`` = (F_d*, Ḟ_d*), ``estimate`` = (K̂_e, B̂_e,
    ready) of the fit.
    """
    ready = estimate[2]
    watch_force_noise(cfg, st, r)
    quiet = observer_may_start(np.sqrt(st.motion_var), cfg.r_motion_noise * st.factor_gate)
    if st.motion_on and not quiet:
        hand_back(st)
    if not st.motion_on:
        shadow_wall_motion(cfg, st, r, dx)
        if not motion_may_start(cfg, st, r, ready, quiet):
            return False
        force, dforce = reference
        xf_old, ki_old = outer_before_change(cfg, st, force, dforce)
        st.motion_on, st.wall_x, st.wall_v = True, st.motion_x, st.motion_v
        shift_bumpless(cfg, st, xf_old, ki_old, force, dforce)
        return True
    z = wall_position_measurement(r.x, dx, r.fx, st.wall_k, st.wall_b, st.wall_v)
    if ready:  # K̂_e, B̂_e from the fit, the observer kept on the same wall (see above)
        force, dforce = reference
        xf_old, ki_old = outer_before_change(cfg, st, force, dforce)
        blend_wall_estimate(cfg, st, estimate[0], estimate[1], st.wall_x)  # K̂_e, B̂_e only
        z_new = wall_position_measurement(r.x, dx, r.fx, st.wall_k, st.wall_b, st.wall_v)
        st.wall_x += z_new - z
        z = z_new
        shift_bumpless(cfg, st, xf_old, ki_old, force, dforce)
    w = cfg.r_motion_bandwidth * st.factor_bandwidth  # × 1 (a = 0): ω_o bit for bit
    st.wall_x, st.wall_v = alpha_beta_step(st.wall_x, st.wall_v, z, w, cfg.dt)
    return True


@njit(cache=True, error_model="numpy", inline="always")
def hand_back(st) -> None:
    """The fit takes the wall back where the observer left it (x̂_e kept, ẋ̂_e no longer fed
    forward); the shadow starts from there, and a take-over needs a ready fit again."""
    st.motion_on = st.motion_fitted = False
    st.motion_x, st.motion_v = st.wall_x, st.wall_v
    st.wall_v = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def motion_may_start(cfg, st, r: Reading, ready: bool, quiet: bool) -> bool:
    """The motion observer takes over the inverted wall once an estimate has been ready in this
    contact (the wall in use is a fit's, even if a change has restarted the estimator since),
    ``motion_delay`` after engagement, on a quiet force (M4), and once the wall is seen to move:
    the shadow observer's x̂_e differs from the fit's by ``motion_start_force``/K̂_e (M5)."""
    st.motion_fitted = st.motion_fitted or ready
    moved = wall_moved(st.motion_x, st.wall_x, st.wall_k, cfg.r_motion_start)
    return st.motion_fitted and r.t - st.t_engage >= cfg.r_motion_delay and quiet and moved


@njit(cache=True, error_model="numpy", inline="always")
def shadow_wall_motion(cfg, st, r: Reading, dx: float) -> None:
    """Until it takes over, the observer (M1, M2) runs on its own state (``motion_x``,
    ``motion_v``) with the wall in use, from engagement on: it tells whether the wall moves."""
    z = wall_position_measurement(r.x, dx, r.fx, st.wall_k, st.wall_b, st.motion_v)
    w = cfg.r_motion_bandwidth * st.factor_bandwidth  # × 1 (a = 0): ω_o bit for bit
    st.motion_x, st.motion_v = alpha_beta_step(st.motion_x, st.motion_v, z, w, cfg.dt)


@njit(cache=True, error_model="numpy", inline="always")
def watch_force_noise(cfg, st, r: Reading) -> None:
    """(M3) σ̂_F² from the measured force's second differences, from the third contact sample."""
    if r.t - st.t_engage >= 1.5 * cfg.dt:
        st.motion_var = force_noise_variance(
            st.motion_var, r.fx, st.motion_f[0], st.motion_f[1], cfg.r_motion_noise_time, cfg.dt
        )
    st.motion_f[1], st.motion_f[0] = st.motion_f[0], r.fx


@njit(cache=True, error_model="numpy", inline="always")
def update_wall(cfg, st, r: Reading, force: float, dforce: float) -> None:
    """The contact step's update of the inverted wall (``wall_update``; none, or privileged: the
    true wall is read each step by ``read_wall``, nothing to estimate)."""
    if cfg.wall_update == UPDATE_BUMPLESS:
        update_wall_estimate_bumpless(cfg, st, r, force, dforce)
    elif cfg.wall_update == UPDATE_BLEND:
        update_wall_estimate(cfg, st, r)
    elif cfg.wall_update == UPDATE_PRIVILEGED and cfg.privileged_transfer:
        transfer_privileged_stiffness(cfg, st, force, dforce)
