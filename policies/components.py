"""The controller's optional components, and the one place a configuration selects them.

ANNPFTIC's kernel (``policies.controller``, the PID loop ``policies.outer_pid``) calls each of
these hooks unconditionally; which variant runs is a small integer (or flag) of the
configuration record, set by ``select_components`` from the ``ControllerConfig`` alone:

- the wall the controller inverts (``wall_update``, hooks ``policies.wall_update.read_wall``,
  ``engaged_wall``, ``update_wall``, and the moving wall in ``policies.wall_inverse``): the
  assumed wall, blended (``annpftic-ee``, ``estimation``), bumpless (R3, ``robust``) or
  privileged (``environment.privileged``: the true wall read each step, nothing estimated);
- wall inverse X_f (``wall_inverse``, hooks ``policies.wall_inverse.feedforward*``): filtered
  (eq. 30) or algebraic (R2, ``robust``);
- gain schedule (``gain_schedule``, ``scheduled_gains``): none, K_e/K̂_e (``annpftic-ee``,
  ``estimation.schedule_gains``) or the power law (R1, ``robust``);
- approach (``approach``, ``approach_command``): the path or the governor (R4, R5, ``robust``);
- force feed-through (``feedthrough``, ``sensed_reading``): raw or low-passed (R6, ``robust``);
- θ̂ in contact (``theta_freeze``, ``contact_gamma_theta``): Γ_θ or frozen after the impact
  (``robust``);
- a moving wall (``motion``): x̂_e(t), ẋ̂_e(t) observed from each force sample
  (``policies.wall_motion``, ``RobustConfig.motion_bandwidth``; ``annpftic-robust-dynamic``);
- the privileged wall's stiffness (``privileged_transfer``, ``policies.wall_update.read_wall``,
  ``update_wall``): read at once, or through robust's transfer (a drop at once, a rise with
  ``blend_time``, handed over bumplessly by R3; ``environment.privileged`` with ``robust``:
  ``annpftic-oracle``);
- a detected wall change (``change_restart``, ``policies.wall_update.detect_wall_change``): the
  estimator restarts from the wall in use, or a softer wall is also followed at once
  (``robust.change_softer``), and a stiffer one taken at once (``change_surge``,
  ``robust.change_surge``; both ``annpftic-robust-dynamic``).

So ``annpftic-robust`` is ANNPFTIC with six components switched (the wall, wall inverse, gain
schedule, approach, feed-through and θ̂ in contact above; ``policies.robust`` holds its
equations R1–R6 and its tuning), and a new variant is one more value of a field here, not a
branch in the shared kernel. The hooks are inlined: an unused variant costs nothing measurable.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.policies.modes import CONTACT, FREE
from forcetrack.policies.reading import Reading, with_force
from forcetrack.policies.robust import approach_governor, feedthrough_force, stiffness_schedule

# Variants (the record's integer fields).
UPDATE_NONE, UPDATE_BLEND, UPDATE_BUMPLESS, UPDATE_PRIVILEGED = 0, 1, 2, 3  # wall_update
INVERSE_FILTERED, INVERSE_ALGEBRAIC = 0, 1  # wall_inverse
SCHEDULE_NONE, SCHEDULE_INVERSE, SCHEDULE_POWER = 0, 1, 2  # gain_schedule
APPROACH_PATH, APPROACH_GOVERNOR = 0, 1  # approach
RESTART_IN_USE, RESTART_SOFTER = 0, 1  # change_restart (a wall change detected)

# Their fields in the configuration record (``policies.model.CONFIG_DTYPE``).
COMPONENT_FIELDS = [
    ("wall_update", np.int64),
    ("wall_inverse", np.int64),
    ("gain_schedule", np.int64),
    ("approach", np.int64),
    ("feedthrough", np.bool_),
    ("theta_freeze", np.bool_),
    ("motion", np.bool_),
    ("privileged_transfer", np.bool_),  # privileged K_e through robust's transfer (oracle)
    ("change_restart", np.int64),  # what a detected wall change restarts from
    ("change_surge", np.bool_),  # a detected stiffer wall handed over at once
]


def select_components(config: Any, record: np.void) -> None:
    """Write the variants ``config`` (a ``ControllerConfig``) asks for into ``record``: the one
    place they are chosen."""
    estimation, robust = config.estimation, config.robust
    if estimation is not None:
        record["wall_update"] = UPDATE_BLEND
        record["gain_schedule"] = SCHEDULE_INVERSE if estimation.schedule_gains else SCHEDULE_NONE
    if robust is not None:  # ControllerConfig refuses robust together with estimation
        record["wall_update"] = UPDATE_BUMPLESS
        record["wall_inverse"] = INVERSE_ALGEBRAIC
        record["gain_schedule"] = SCHEDULE_POWER
        record["approach"] = APPROACH_GOVERNOR
        record["feedthrough"] = True
        record["theta_freeze"] = True
        record["motion"] = robust.motion_bandwidth > 0.0
        record["change_restart"] = RESTART_SOFTER if robust.change_softer else RESTART_IN_USE
        record["change_surge"] = robust.change_surge
    if config.environment.privileged:  # the true wall each step replaces any estimate
        record["wall_update"] = UPDATE_PRIVILEGED
        # ... and, with robust's transfer, enters the way robust's own estimate does (a fair bound)
        record["privileged_transfer"] = robust is not None


# ---------------------------------------------------------------------- a moving wall
@njit(cache=True, error_model="numpy", inline="always")
def wall_moves(cfg) -> bool:
    """Whether the inverted wall has a velocity ``wall_v`` to feed forward: the true one
    (privileged) or the motion observer's (``motion``); otherwise it is 0."""
    return cfg.wall_update == UPDATE_PRIVILEGED or cfg.motion


# ---------------------------------------------------------------------- gain schedule
@njit(cache=True, error_model="numpy", inline="always")
def scheduled_gains(cfg, st, kp: float, ki: float, kd: float) -> tuple[float, float, float]:
    """K_p, K_i, K_d rescaled for the wall the controller inverts (``gain_schedule``)."""
    if cfg.gain_schedule == SCHEDULE_INVERSE:
        # Keep the loop gain of G(s)(K_e + B_e s) at its design value (EnvironmentEstimation).
        c = cfg.ke / st.wall_k
        kp *= c
        ki *= c
        kd *= min(c, 1.0)
    elif cfg.gain_schedule == SCHEDULE_POWER:  # (R1)
        c = stiffness_schedule(cfg.ke, st.wall_k, cfg.r_schedule_exp)
        kp *= c
        ki *= stiffness_schedule(cfg.ke, st.wall_k, cfg.r_schedule_exp_i)
        kd *= min(c, 1.0)
    return kp, ki, kd


# ---------------------------------------------------------------------- approach
@njit(cache=True, error_model="numpy")
def governed_command(cfg, st, xc: float, dxc: float, ddxc: float) -> tuple[float, float, float]:
    """The x command in free space through the approach governor (R4, R5); in the other modes
    the governor just follows the command (so it leaves it bumplessly)."""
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


@njit(cache=True, error_model="numpy", inline="always")
def approach_command(cfg, st, xc: float, dxc: float, ddxc: float) -> tuple[float, float, float]:
    """The x command outside contact (``approach``): the command as given, or governed."""
    if cfg.approach == APPROACH_GOVERNOR:
        return governed_command(cfg, st, xc, dxc, ddxc)
    return xc, dxc, ddxc


# ---------------------------------------------------------------------- force feed-through
@njit(cache=True, error_model="numpy", inline="always")
def sensed_reading(cfg, st, r: Reading) -> Reading:
    """The reading the inner loop and θ̂'s law see (``feedthrough``): ``r``, or ``r`` with the
    measured force low-passed (R6)."""
    if not cfg.feedthrough:
        return r
    w, dt = cfg.r_feedthrough_filter, cfg.dt
    st.feed_fx = feedthrough_force(st.feed_fx, r.fx, w, dt)
    st.feed_fy = feedthrough_force(st.feed_fy, r.fy, w, dt)
    return with_force(r, st.feed_fx, st.feed_fy)


# ---------------------------------------------------------------------- θ̂ in contact
@njit(cache=True, error_model="numpy", inline="always")
def theta_gain_in_contact(cfg, since_engage: float) -> float:
    """Γ_θ's multiplier in contact: 0 during the impact and the onset (the force transient
    would drive θ̂ away), ``theta_contact_gain`` afterwards."""
    return 0.0 if since_engage < cfg.r_theta_freeze else cfg.r_theta_contact


@njit(cache=True, error_model="numpy", inline="always")
def contact_gamma_theta(cfg, st, t: float) -> float:
    """Γ_θ this period (``theta_freeze``): the configured one, or frozen after engagement."""
    gamma_theta = cfg.gamma_theta
    if cfg.theta_freeze and st.mode == CONTACT:
        gamma_theta *= theta_gain_in_contact(cfg, t - st.t_engage)
    return gamma_theta
