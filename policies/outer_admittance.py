"""``annpftic-admittance``: a classical admittance (PI force-feedback) outer loop, *ours*.

A baseline beside ANNPFTIC and AFTIC on the same inner loop, modes and contact onset: the force
error moves the position command through a PI law, with the assumed wall's compliance as feed-
forward,

    X_c = x_0 + (F_d* − F_0)/K_e + K_p·u_f + K_i·η,   η̇ = u_f,   u̇_f = ω_f(u − u_f),

where u = F_d* − F_e, (x_0, F_0) are the command and F_d* at engagement (so X_c starts where
free space left it) and K_e is the controller's assumed stiffness. Then
Ẋ_c = Ḟ_d*/K_e + K_p·u̇_f + K_i·u_f and Ẍ_c = K_i·u̇_f (u̇_f exact from the filter; F̈_d* and
ü_f are not formed). With an ideal inner loop on a wall of stiffness K the force loop is
F = K·X_c: its gain K·K_p and integral rate K·K_i set the bandwidth, and the integral removes
the steady error on any wall, the feed-forward only shortens the transient when K ≈ K_e.

Gains (tuned on the nominal wall, 2000 N/m, only; ``tests/test_admittance.py``): K_p = 5e-5 m/N
(loop gain K_e·K_p = 0.1) and K_i = 0.01 m/(N·s) (integral rate K_e·K_i = 20 1/s, well below
the inner loop's ~Λ·L_v bandwidth and the force filter's 50 rad/s).

The loop is registered in ``policies.outer_loop`` and the policy in ``train.registry``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrack.envs.checks import check_non_negative
from forcetrack.envs.jit import njit
from forcetrack.policies.impedance import force_error_filter_step
from forcetrack.policies.outer_gains import OuterGains

NAME = "admittance"
GAINS = np.dtype([("Kp", "f8"), ("Ki", "f8")])
# Its state: the filtered force error u_f, its integral η, and the command and F_d* at engagement.
STATE = np.dtype([(n, "f8") for n in ("uf", "eta", "x0", "f0")])


@dataclass(frozen=True)
class AdmittanceGains(OuterGains):
    """K_p (m/N) and K_i (m/(N·s)) of the PI force feedback (*ours*, see the module docstring)."""

    Kp: float = 5e-5
    Ki: float = 0.01

    def __post_init__(self) -> None:
        check_non_negative("admittance.Kp", self.Kp)
        check_non_negative("admittance.Ki", self.Ki)


def pack(gains: AdmittanceGains, record: np.void) -> None:
    """Write the gains into their configuration record."""
    record["Kp"], record["Ki"] = gains.Kp, gains.Ki


@njit(cache=True, error_model="numpy")
def engage(cfg, st, force: float, dforce: float, xc: float, dxc: float) -> None:
    """Start from the free-space command x_0 and the current F_d* (bumpless)."""
    s = st.outer.admittance
    s.uf = s.eta = 0.0
    s.x0 = xc
    s.f0 = force


@njit(cache=True, error_model="numpy")
def command(cfg, st, force: float, dforce: float, measured: float) -> tuple[float, float, float]:
    """X_c, Ẋ_c, Ẍ_c of the PI law with the compliance feed-forward."""
    s = st.outer.admittance
    g = cfg.outer.admittance
    duf = cfg.wf * (force - measured - s.uf)
    x = s.x0 + (force - s.f0) / cfg.ke + g.Kp * s.uf + g.Ki * s.eta
    return x, dforce / cfg.ke + g.Kp * duf + g.Ki * s.uf, g.Ki * duf


@njit(cache=True, error_model="numpy")
def advance(cfg, st, force: float, dforce: float, measured: float) -> None:
    """u_f exactly over the period (input linear in t), η by the trapezoid rule."""
    s = st.outer.admittance
    uf = force_error_filter_step(s.uf, force - measured, dforce, cfg.wf, cfg.dt)
    s.eta += 0.5 * cfg.dt * (s.uf + uf)
    s.uf = uf
