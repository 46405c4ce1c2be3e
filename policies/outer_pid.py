"""ANNPFTIC's outer loop: PID-like impedance on the environment inverse (eq. 18–33).

This file holds the loop's equations (below), its gains (``PIDImpedanceGains``), the records of
those gains and of its state, and its three phases (engage, command, advance) as the controller
kernel calls them through ``policies.outer_loop``. ``annpftic-ee`` and ``annpftic-robust`` use
this loop with the wall the controller inverts (``wall_k``, ``wall_b``, ``wall_x`` of the row
state) taken from an estimate.

ANNPFTIC (PID-like impedance)
-----------------------------
Eq. (30) and (33) each contain a ramp K_i·∫F dt/K that grows without bound; they cancel in
X_c = X_r − Z (errata E5). Combining (30), (31) and (33):

    X_c = X_f + G(s)·(F_d − F_e),
    B_e·Ẋ_f + K_e·X_f = K_e·x_e + F_d,                                   (the environment inverse)
    G(s) = (K_d s² + K_p s + K_i) / (s·(M s² + B s + K)).

Check: from (30), X_r = (K_e x_e/s + F_d)/(B_e s + K_e) + [T(s)/(s(B_e s + K_e)(Ms² + Bs + K)) −
1/(B_e s + K_e)]·F_d, and with T(s) of (28) the bracket is exactly G(s); (33) is Z = G(s)F_e. We
realize G with ξ = G·u_f and the integral η = ∫u_f:

    M ξ̈ + B ξ̇ + K ξ = K_d u̇_f + K_p u_f + K_i η,   η̇ = u_f,

which is eq. (32) written for the filtered force error. Then X_c = X_f + ξ, Ẋ_c = Ẋ_f + ξ̇,
Ẍ_c = Ẍ_f + ξ̈ are all explicit (ξ̈ uses the current measurement through K_d·u̇_f). X_f is
integrated exactly (a first-order filter whose input is linear over the step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from forcetrack.envs.checks import check_non_negative, check_positive
from forcetrack.envs.jit import njit
from forcetrack.policies.components import scheduled_gains
from forcetrack.policies.outer_gains import OuterGains
from forcetrack.policies.wall_inverse import feedforward, feedforward_at_engage, feedforward_next


class PIDLoop(NamedTuple):
    """The PID-like impedance's constants: the force filter ω_f and eq. (18)'s M, B, K, K_p, K_i,
    K_d (after any residual factors and gain schedule)."""

    wf: float
    M: float
    B: float
    K: float
    Kp: float
    Ki: float
    Kd: float


@njit(cache=True, error_model="numpy", inline="always")
def pid_impedance_acceleration(
    uf: float, u: float, xi: float, dxi: float, eta: float, g: PIDLoop
) -> float:
    """ξ̈ from M ξ̈ + B ξ̇ + K ξ = K_d u̇_f + K_p u_f + K_i η, with u̇_f = ω_f(u − u_f) exact."""
    return (g.Kd * g.wf * (u - uf) + g.Kp * uf + g.Ki * eta - g.B * dxi - g.K * xi) / g.M


@njit(cache=True, error_model="numpy", inline="always")
def _pid_rhs(
    uf: float, xi: float, dxi: float, eta: float, u: float, g: PIDLoop
) -> tuple[float, float, float, float]:
    """Right-hand side of (u_f, ξ, ξ̇, η)."""
    return g.wf * (u - uf), dxi, pid_impedance_acceleration(uf, u, xi, dxi, eta, g), uf


@njit(cache=True, error_model="numpy")
def pid_impedance_step(
    state: tuple[float, float, float, float], u0: float, du: float, g: PIDLoop, h: float
) -> tuple[float, float, float, float]:
    """RK4 step of ``state`` = (u_f, ξ, ξ̇, η) with the force error u(τ) = u0 + du·τ."""
    uf, xi, dxi, eta = state
    hh = 0.5 * h
    a = _pid_rhs(uf, xi, dxi, eta, u0, g)
    b = _pid_rhs(uf + hh * a[0], xi + hh * a[1], dxi + hh * a[2], eta + hh * a[3], u0 + du * hh, g)
    c = _pid_rhs(uf + hh * b[0], xi + hh * b[1], dxi + hh * b[2], eta + hh * b[3], u0 + du * hh, g)
    d = _pid_rhs(uf + h * c[0], xi + h * c[1], dxi + h * c[2], eta + h * c[3], u0 + du * h, g)
    s = h / 6.0
    return (
        uf + s * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]),
        xi + s * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1]),
        dxi + s * (a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2]),
        eta + s * (a[3] + 2.0 * b[3] + 2.0 * c[3] + d[3]),
    )


NAME = "pid"
# Its gains (``PIDImpedanceGains``, below) in the configuration record.
GAINS = np.dtype([(n, "f8") for n in ("M", "B", "K", "Kp", "Ki", "Kd")])
# Its state in the row record: the filtered force error u_f, ξ = G·u_f, ξ̇, η = ∫u_f, X_f.
STATE = np.dtype([(n, "f8") for n in ("uf", "xi", "dxi", "eta", "xf")])


@dataclass(frozen=True)
class PIDImpedanceGains(OuterGains):
    """Eq. (18): M, B, K and the PID-like K_p, K_i, K_d (§5 step 2)."""

    M: float = 1.0
    B: float = 70.0
    K: float = 330.0
    Kp: float = 8.0
    Ki: float = 0.025
    Kd: float = 0.5

    def __post_init__(self) -> None:
        check_positive("impedance.M", self.M)
        for name in ("B", "K", "Kp", "Ki", "Kd"):
            check_non_negative(f"impedance.{name}", getattr(self, name))


def pack(gains: PIDImpedanceGains, record: np.void) -> None:
    """Write a ``PIDImpedanceGains`` into its configuration record."""
    for name in GAINS.names:
        record[name] = getattr(gains, name)


@njit(cache=True, error_model="numpy", inline="always")
def pid_loop(cfg, st) -> PIDLoop:
    """The loop's constants this period (``pid_gains`` with the force filter)."""
    m, b, k, kp, ki, kd = pid_gains(cfg, st)
    return PIDLoop(cfg.wf, m, b, k, kp, ki, kd)


@njit(cache=True, error_model="numpy", inline="always")
def pid_gains(cfg, st) -> tuple[float, float, float, float, float, float]:
    """(M, B, K, K_p, K_i, K_d): configured × residual factors (× the gain schedule)."""
    g = cfg.outer.pid
    kp, ki, kd = scheduled_gains(
        cfg, st, g.Kp * st.factor_kp, g.Ki * st.factor_ki, g.Kd * st.factor_kd
    )
    return g.M, g.B * st.factor_b, g.K * st.factor_k, kp, ki, kd


@njit(cache=True, error_model="numpy")
def engage(cfg, st, force: float, dforce: float, xc: float, dxc: float) -> None:
    """Bumpless start from the free-space command (xc, ẋc): X_f at its quasi-steady value."""
    s = st.outer.pid
    s.uf = s.xi = s.dxi = s.eta = 0.0
    ke, be, xe = st.wall_k, st.wall_b, st.wall_x  # the wall it starts from (engaged_wall)
    if cfg.literal:
        s.xf = xe  # eq. (30)'s filter at rest before contact; X_c jumps to it
        return
    s.xf, dxf = feedforward_at_engage(cfg, st, force, dforce, ke, be, xe)
    s.xi = xc - s.xf
    s.dxi = dxc - dxf


@njit(cache=True, error_model="numpy")
def command(cfg, st, force: float, dforce: float, measured: float) -> tuple[float, float, float]:
    """X_c = X_f + ξ and its two derivatives."""
    s = st.outer.pid
    ke, be, xe = st.wall_k, st.wall_b, st.wall_x
    xf, dxf, ddxf = feedforward(cfg, st, s.xf, force, dforce, ke, be, xe)
    ddxi = pid_impedance_acceleration(s.uf, force - measured, s.xi, s.dxi, s.eta, pid_loop(cfg, st))
    return xf + s.xi, dxf + s.dxi, ddxf + ddxi


@njit(cache=True, error_model="numpy")
def advance(cfg, st, force: float, dforce: float, measured: float) -> None:
    """The states one period on, with the error u = F_d* − F_e."""
    s = st.outer.pid
    h = cfg.dt
    u0 = force - measured
    state = (s.uf, s.xi, s.dxi, s.eta)
    s.uf, s.xi, s.dxi, s.eta = pid_impedance_step(state, u0, dforce, pid_loop(cfg, st), h)
    s.xf = feedforward_next(cfg, s.xf, force, dforce, st.wall_k, st.wall_b, st.wall_x, h)
