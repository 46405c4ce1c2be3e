"""The Panda loop's named data (as ``policies.model``'s for the two-link arm): a configuration
record shared by every row, one state record per row, the RBF weights (n, neurons, 7) and φ.

The normal axis keeps the two-link arm's records (``policies.model.build_model`` of
``PandaControllerConfig.normal``): the outer loop, the modes and the robust components read and
write them unchanged."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from forcetrack.policies.model import ControllerData, ControllerModel, allocate_data, build_model
from forcetrack.policies.panda.config import PandaControllerConfig
from forcetrack.policies.panda.dynamics import nominal_rigid_body_model
from forcetrack.policies.panda.inner_loop import N_CHI
from forcetrack.policies.panda.kinematics import N_JOINTS, N_THETA, nominal_theta

_F8, _B1 = np.float64, np.bool_
PANDA_CONFIG = np.dtype(
    [
        ("lp", _F8), ("lv", _F8), ("lam", _F8), ("lo", _F8), ("lw", _F8), ("lam_o", _F8),
        ("k_posture", _F8), ("kr", _F8), ("rho", _F8), ("bl", _F8), ("dls", _F8),
        ("use_model", _B1), ("max_accel", _F8),
        ("gamma_theta", _F8), ("theta0", _F8, (N_THETA,)), ("theta_lo", _F8, (N_THETA,)),
        ("theta_hi", _F8, (N_THETA,)), ("gamma_w", _F8),
        ("q_home", _F8, (N_JOINTS,)), ("r_des", _F8, (3, 3)), ("base", _F8, (3,)),
        ("normal", _F8, (3,)),
        # The nominal rigid-body model (policies.panda.dynamics.RigidBodyModel).
        ("origin", _F8, (N_JOINTS, 3)), ("mass", _F8, (N_JOINTS,)), ("moment", _F8, (N_JOINTS, 3)),
        ("inertia", _F8, (N_JOINTS, 3, 3)), ("g", _F8),
    ],
    align=True,
)  # fmt: skip
PANDA_STATE = np.dtype(
    [
        ("theta", _F8, (N_THETA,)),  # θ̂
        ("chi", _F8, (N_CHI,)),  # the RBF input (scratch)
        ("feed_f", _F8, (3,)),  # annpftic-robust's low-passed force (R6), per component
        ("xc", _F8, (3,)),  # last command X_c
        ("tau", _F8, (N_JOINTS,)),  # last torque
    ],
    align=True,
)


class PandaModel(NamedTuple):
    normal: ControllerModel  # the normal axis' (two-link) constants
    config: np.ndarray  # (1,) PANDA_CONFIG
    centres: np.ndarray  # (neurons, 35)
    inverse_width_squared: np.ndarray  # (neurons,)


class PandaData(NamedTuple):
    normal: ControllerData  # the normal axis' rows
    state: np.ndarray  # (n,) PANDA_STATE
    rbf_weights: np.ndarray  # (n, neurons, 7)
    phi: np.ndarray  # (n, neurons)


def build_panda_model(config: PandaControllerConfig) -> PandaModel:
    """The kernels' constants for ``config``."""
    c = np.zeros(1, PANDA_CONFIG)
    r = c[0]
    i, a, g = config.inner, config.adaptation, config.geometry
    r["lp"], r["lv"], r["lam"] = i.Lp, i.Lv, i.Lambda
    r["lo"], r["lw"], r["lam_o"] = i.Lo, i.Lw, i.Lambda_o
    r["k_posture"], r["kr"], r["rho"], r["bl"], r["dls"] = (
        i.posture_gain, i.Kr, i.rho, i.boundary_layer, i.damping,
    )  # fmt: skip
    r["use_model"] = i.use_nominal_model
    r["max_accel"] = i.max_normal_acceleration
    theta = nominal_theta(g.tool_length)
    r["gamma_theta"], r["theta0"] = a.gamma_theta, theta
    r["theta_lo"], r["theta_hi"] = theta - a.theta_margin, theta + a.theta_margin
    r["gamma_w"] = a.rbf.learning_rate
    r["q_home"], r["r_des"], r["base"], r["normal"] = g.q_home, g.r_des, g.base, g.normal
    body = nominal_rigid_body_model(theta)
    r["origin"], r["mass"], r["moment"], r["inertia"], r["g"] = body
    rbf = a.rbf
    # Γ_θ lives in the normal axis' record too: robust's freeze (contact_gamma_theta) reads it.
    normal = config.normal.replace(
        adaptation=dataclasses.replace(config.normal.adaptation, gamma_theta=a.gamma_theta)
    )
    return PandaModel(build_model(normal), c, rbf.centres(N_CHI), rbf.inverse_width_squared())


def allocate_panda_data(model: PandaModel, n: int) -> PandaData:
    """``n`` fresh rows."""
    neurons = model.centres.shape[0]
    return PandaData(
        allocate_data(model.normal, n),
        np.zeros(n, PANDA_STATE),
        np.zeros((n, neurons, N_JOINTS)),
        np.zeros((n, neurons)),
    )
