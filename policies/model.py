"""The controller kernels' named data, Pinocchio-style: a *model* of constants and per-row *data*.

- ``ControllerModel``: what every row shares and nothing changes: the configuration record
  (``CONFIG_DTYPE``, packed from a ``ControllerConfig`` by ``build_model``), a fresh row
  (``initial_state``) and the RBF centres and widths.
- ``ControllerData``: one row per independent controller: the state record (``STATE_DTYPE``),
  the RBF weights Ŵ and the features φ.

Both are NamedTuples of NumPy arrays (structured dtypes for the records), which numba compiles to
direct loads and stores: ``cfg.lp``, ``st.theta[0]``, ``st.outer.pid.xi``. A field is added in
one place, its dtype here, and read by name wherever it is used.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from forcetrack.policies.components import COMPONENT_FIELDS, select_components
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.modes import FREE
from forcetrack.policies.outer_loop import (
    OUTER_GAINS_DTYPE,
    OUTER_STATE_DTYPE,
    outer_kind,
    pack_gains,
)
from forcetrack.policies.outer_pid import PIDImpedanceGains
from forcetrack.policies.wall_estimator import WALL_CONFIG, WALL_STATE

_F8, _B1 = np.float64, np.bool_

# The configuration record: the fields of ``ControllerConfig``, flattened; see its dataclasses.
CONFIG_DTYPE = np.dtype(
    [
        ("dt", _F8),
        ("outer_kind", np.int64),  # index into policies.outer_loop.OUTER_LOOPS
        ("outer", OUTER_GAINS_DTYPE),  # every outer loop's gains (only the selected one is set)
        ("literal", _B1),  # ContactLogicConfig.literal
        # The nominal model (NominalModel; use_model = InnerLoopGains.use_nominal_model).
        ("use_model", _B1), ("m1", _F8), ("m2", _F8), ("l1", _F8), ("l2", _F8), ("g", _F8),
        # The assumed wall (EnvironmentModel).
        ("ke", _F8), ("be", _F8), ("xe", _F8),
        # The contact logic (ContactLogicConfig).
        ("wf", _F8), ("onset_rate", _F8), ("engage_force", _F8), ("engage_margin", _F8),
        ("release_margin", _F8), ("release_time", _F8), ("detect_tau", _F8),
        # The inner loop (InnerLoopGains): L_p, L_v, Λ, ρ, boundary layer ε.
        ("lp", _F8), ("lv", _F8), ("lam", _F8), ("rho", _F8), ("bl", _F8),
        # Adaptation (AdaptationConfig): Γ_θ, the projection box, θ̂(0), Γ_W.
        ("gamma_theta", _F8), ("theta_lo", _F8), ("theta_hi", _F8), ("theta0", _F8, (2,)),
        ("gamma_w", _F8),
        # The wall estimate (EnvironmentEstimation or RobustConfig).
        ("use_estimator", _B1), ("blend_time", _F8),
        ("estimator", WALL_CONFIG),  # the wall estimator's (WallEstimatorConfig.to_record)
        # The optional components' variants (policies.components.select_components).
        *COMPONENT_FIELDS,
        # annpftic-robust's parameters (RobustConfig).
        ("r_schedule_exp", _F8), ("r_schedule_exp_i", _F8),
        ("r_estimator_delay", _F8), ("r_theta_freeze", _F8), ("r_theta_contact", _F8),
        ("r_approach_band", _F8), ("r_approach_speed", _F8), ("r_approach_decel", _F8),
        ("r_feedthrough_filter", _F8),
        ("r_change_threshold", _F8), ("r_change_time", _F8),  # a wall that changes
        # A moving wall (policies.wall_motion): ω_o, delay, σ_n, σ̂_F's time constant, F_m.
        ("r_motion_bandwidth", _F8), ("r_motion_delay", _F8), ("r_motion_noise", _F8),
        ("r_motion_noise_time", _F8), ("r_motion_start", _F8),
    ],
    align=True,  # every float on its natural boundary (unaligned loads are slower)
)  # fmt: skip

# The residual-RL gain factors on the PID loop's (B, K, K_p, K_i, K_d), in that order.
FACTOR_FIELDS = ("factor_b", "factor_k", "factor_kp", "factor_ki", "factor_kd")
N_FACTORS = len(FACTOR_FIELDS)
# A factors row's entries (B, K, K_p, K_i, K_d), by name.
FACTOR_B, FACTOR_K, FACTOR_KP, FACTOR_KI, FACTOR_KD = range(N_FACTORS)
# The residual-RL factors on the motion observer (``policies.wall_update``, annpftic-robust-
# dynamic): its bandwidth ω_o and its noise gate σ_n. 1: the configured values, bit for bit.
OBSERVER_FIELDS = ("factor_bandwidth", "factor_gate")

# One row's state record.
STATE_DTYPE = np.dtype(
    [
        ("initialized", _B1),  # False: reset at the next step
        ("t_last", _F8),  # time of the last step (a time not advancing means a new episode)
        ("mode", _F8),  # policies.modes FREE, CONTACT, RELEASE
        ("armed", _B1),  # contact may engage (the path has been clear of the wall)
        ("force_detect", _F8),  # low-passed measured force, for the engage test
        ("t_engage", _F8), ("onset_e0", _F8), ("onset_de0", _F8),  # the contact onset
        ("t_release", _F8), ("release_d0", _F8), ("release_v0", _F8), ("release_a0", _F8),
        ("theta", _F8, (2,)),  # θ̂, the adaptive Jacobian's link lengths
        ("dx_normal", _F8),  # ẋ along the normal, n·Ĵq̇ this step (wall_update.normal_velocity)
        ("xc", _F8, (2,)), ("dxc", _F8, (2,)), ("ddxc", _F8, (2,)),  # last command X_c
        ("force_des", _F8),  # last F_d*
        ("tau", _F8, (2,)),  # last torque
        *((name, _F8) for name in FACTOR_FIELDS),  # set from outside; a reset keeps them
        ("force_offset", _F8),  # N added to F_d (residual RL); kept by a reset
        *((name, _F8) for name in OBSERVER_FIELDS),  # the same, on the motion observer
        ("wall_k", _F8), ("wall_b", _F8), ("wall_x", _F8),  # the wall the outer loop inverts
        ("wall_v", _F8),  # its velocity ẋ_e (privileged, or the motion observer's; else 0)
        ("motion_on", _B1),  # the motion observer runs (policies.wall_motion)
        ("motion_fitted", _B1),  # an estimate has been ready in this contact
        ("motion_x", _F8), ("motion_v", _F8),  # the observer's shadow state (before it runs)
        ("motion_f", _F8, (2,)), ("motion_var", _F8),  # the last two forces and σ̂_F² (M3)
        ("wall_k_true", _F8),  # the true local K_e read this step (privileged_transfer only)
        ("gov_active", _B1), ("gov_x", _F8), ("gov_v", _F8),  # annpftic-robust's governor
        ("feed_fx", _F8), ("feed_fy", _F8),  # annpftic-robust's fed-through force (R6)
        ("change_time", _F8),  # s the wall model's error has exceeded change_threshold
        ("change_following", _B1),  # a change was detected, no new estimate yet (RESTART_SOFTER)
        ("chi", _F8, (10,)),  # the RBFNN's input χ (scratch of the inner loop)
        ("estimator", WALL_STATE),  # the wall estimator's (policies.wall_estimator)
        ("outer", OUTER_STATE_DTYPE),  # every outer loop's state
    ],
    align=True,
)  # fmt: skip


class ControllerModel(NamedTuple):
    """Constants shared by every row."""

    config: np.ndarray  # (1,) CONFIG_DTYPE
    initial_state: np.ndarray  # (1,) STATE_DTYPE: a fresh row (factors aside)
    centres: np.ndarray  # (n_neurons, 10) RBF centres
    inverse_width_squared: np.ndarray  # (n_neurons,)


class ControllerData(NamedTuple):
    """Per-row data of a batch of independent controllers."""

    state: np.ndarray  # (n,) STATE_DTYPE
    rbf_weights: np.ndarray  # (n, n_neurons, 2) Ŵ
    phi: np.ndarray  # (n, n_neurons) φ(χ) of the last step


def pack_config(config: ControllerConfig) -> np.ndarray:
    """The (1,) configuration record of ``config``."""
    c = np.zeros(1, CONFIG_DTYPE)
    r = c[0]
    r["dt"] = config.dt
    r["outer_kind"] = outer_kind(config.outer)
    pack_gains(config.outer, r["outer"])
    r["literal"] = config.contact.literal
    n = config.nominal
    r["use_model"] = config.inner.use_nominal_model
    r["m1"], r["m2"], r["l1"], r["l2"], r["g"] = n.m1, n.m2, n.l1, n.l2, n.g
    e = config.environment
    r["ke"], r["be"], r["xe"] = e.stiffness, e.damping, e.position
    k = config.contact
    r["wf"], r["onset_rate"] = k.force_filter_frequency, k.onset_rate
    r["engage_force"], r["engage_margin"] = k.engage_force, k.engage_margin
    r["release_margin"], r["release_time"] = k.release_margin, k.release_time
    r["detect_tau"] = k.detect_time_constant
    i = config.inner
    r["lp"], r["lv"], r["lam"], r["rho"], r["bl"] = i.Lp, i.Lv, i.Lambda, i.rho, i.boundary_layer
    a = config.adaptation
    r["gamma_theta"], r["gamma_w"] = a.gamma_theta, a.rbf.learning_rate
    r["theta_lo"], r["theta_hi"] = a.theta_bounds
    r["theta0"] = a.theta0
    if config.estimation is not None:
        if not isinstance(config.outer, PIDImpedanceGains):
            raise ValueError("estimation needs the PID-impedance outer loop (ANNPFTIC)")
        r["use_estimator"] = True
        r["blend_time"] = config.estimation.blend_time
        r["estimator"] = config.estimation.estimator.to_record()
    if config.robust is not None:
        _pack_robust(config, r)
    select_components(config, r)
    return c


def _pack_robust(config: ControllerConfig, r: np.void) -> None:
    rb = config.robust
    r["use_estimator"] = True
    r["blend_time"] = rb.blend_time
    r["r_schedule_exp"] = rb.schedule_exponent
    r["r_schedule_exp_i"] = rb.integral_schedule_exponent
    r["r_estimator_delay"] = rb.estimator_delay
    r["r_theta_freeze"] = rb.theta_freeze_time
    r["r_theta_contact"] = rb.theta_contact_gain
    r["r_approach_band"] = rb.approach_band
    r["r_approach_speed"] = rb.approach_speed
    r["r_approach_decel"] = rb.approach_deceleration
    r["r_feedthrough_filter"] = rb.feedthrough_filter_frequency
    r["r_change_threshold"] = rb.change_threshold
    r["r_change_time"] = rb.change_time
    r["r_motion_bandwidth"] = rb.motion_bandwidth
    r["r_motion_delay"] = rb.motion_delay
    r["r_motion_noise"] = rb.motion_noise_scale
    r["r_motion_noise_time"] = rb.motion_noise_time
    r["r_motion_start"] = rb.motion_start_force
    r["estimator"] = rb.estimator.to_record()


def build_model(config: ControllerConfig) -> ControllerModel:
    """The kernels' constants for ``config``."""
    fresh = np.zeros(1, STATE_DTYPE)
    s = fresh[0]
    s["initialized"] = True
    s["t_last"] = -np.inf
    s["mode"] = FREE
    s["armed"] = True
    s["theta"] = config.adaptation.theta0
    rbf = config.adaptation.rbf
    return ControllerModel(pack_config(config), fresh, rbf.centres(), rbf.inverse_width_squared())


def allocate_data(model: ControllerModel, n: int) -> ControllerData:
    """``n`` rows, all fresh (reset at their first step), unit gain factors, no force offset."""
    neurons = model.centres.shape[0]
    data = ControllerData(
        np.zeros(n, STATE_DTYPE), np.zeros((n, neurons, 2)), np.zeros((n, neurons))
    )
    forget_rows(data, slice(None))
    return data


def forget_rows(data: ControllerData, rows: int | slice | np.ndarray) -> None:
    """Mark rows fresh (reset at their next step) with unit gain factors and no offset."""
    state = data.state
    state["initialized"][rows] = False
    set_gain_factors(data, rows, np.ones(N_FACTORS), 0.0)
    set_observer_factors(data, rows, np.ones(len(OBSERVER_FIELDS)))


def set_gain_factors(
    data: ControllerData, rows: int | slice | np.ndarray, factors: np.ndarray, offset: object
) -> None:
    """Rows' (B, K, K_p, K_i, K_d) factors (shape (5,) or (n, 5)) and F_d offset (no checks)."""
    factors = np.asarray(factors, dtype=np.float64)
    for k, name in enumerate(FACTOR_FIELDS):
        data.state[name][rows] = factors[..., k]
    data.state["force_offset"][rows] = offset


def set_observer_factors(
    data: ControllerData, rows: int | slice | np.ndarray, factors: np.ndarray
) -> None:
    """Rows' motion-observer factors (bandwidth, noise gate), shape (2,) or (n, 2) (no checks)."""
    factors = np.asarray(factors, dtype=np.float64)
    for k, name in enumerate(OBSERVER_FIELDS):
        data.state[name][rows] = factors[..., k]


def gain_factors(data: ControllerData) -> np.ndarray:
    """(n, 5) copy of every row's factors."""
    return np.stack([data.state[name] for name in FACTOR_FIELDS], axis=-1)
