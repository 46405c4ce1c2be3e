"""ANNPFTIC's outer loop: PID-like impedance on the environment inverse (eq. 18–33).

The equations are in ``policies.impedance``; this file holds the loop's state record and its
three phases (engage, command, advance) as the controller kernel calls them through
``policies.outer_loop``. ``annpftic-ee`` and ``annpftic-robust`` use this loop with the wall the
controller inverts (``wall_k``, ``wall_b``, ``wall_x`` of the row state) taken from an estimate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from policies.impedance import (
    PIDLoop,
    environment_inverse_quasi_steady,
    environment_inverse_rates,
    environment_inverse_step,
    pid_impedance_acceleration,
    pid_impedance_step,
)
from policies.robust import stiffness_schedule, wall_target

NAME = "pid"
# Its gains (``policies.config.PIDImpedanceGains``) in the configuration record.
GAINS = np.dtype([(n, "f8") for n in ("M", "B", "K", "Kp", "Ki", "Kd")])
# Its state in the row record: the filtered force error u_f, ξ = G·u_f, ξ̇, η = ∫u_f, X_f.
STATE = np.dtype([(n, "f8") for n in ("uf", "xi", "dxi", "eta", "xf")])


def pack(gains, record: np.void) -> None:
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
    """(M, B, K, K_p, K_i, K_d): configured × residual factors (× the stiffness schedule)."""
    g = cfg.outer.pid
    kp = g.Kp * st.factor_kp
    ki = g.Ki * st.factor_ki
    kd = g.Kd * st.factor_kd
    if cfg.schedule_gains:
        # Keep the loop gain of G(s)(K_e + B_e s) at its design value (EnvironmentEstimation).
        c = cfg.ke / st.wall_k
        kp *= c
        ki *= c
        kd *= min(c, 1.0)
    elif cfg.robust:
        c = stiffness_schedule(cfg.ke, st.wall_k, cfg.r_schedule_exp)
        kp *= c
        ki *= stiffness_schedule(cfg.ke, st.wall_k, cfg.r_schedule_exp_i)
        kd *= min(c, 1.0)
    return g.M, g.B * st.factor_b, g.K * st.factor_k, kp, ki, kd


@njit(cache=True, error_model="numpy")
def engage(cfg, st, force: float, dforce: float, xc: float, dxc: float) -> None:
    """Bumpless start from the free-space command (xc, ẋc): X_f at its quasi-steady value."""
    s = st.outer.pid
    s.uf = s.xi = s.dxi = s.eta = 0.0
    ke, be, xe = cfg.ke, cfg.be, cfg.xe
    if cfg.privileged:  # the true wall of this step (policies.controller.read_privileged_wall)
        ke, be, xe = st.wall_k, st.wall_b, st.wall_x
    if cfg.literal:
        s.xf = xe  # eq. (30)'s filter at rest before contact; X_c jumps to it
        return
    if cfg.robust:
        s.xf, dxf = wall_target(force, dforce, ke, be, xe)
        if cfg.privileged:
            dxf += st.wall_v  # a moving wall: X_f moves with it
    else:
        s.xf = environment_inverse_quasi_steady(force, dforce, ke, be, xe)
        dxf, _ = environment_inverse_rates(s.xf, force, dforce, ke, be, xe)
    s.xi = xc - s.xf
    s.dxi = dxc - dxf


@njit(cache=True, error_model="numpy")
def command(cfg, st, force: float, dforce: float, measured: float) -> tuple[float, float, float]:
    """X_c = X_f + ξ and its two derivatives."""
    s = st.outer.pid
    ke, be, xe = st.wall_k, st.wall_b, st.wall_x
    if cfg.robust:
        xf, dxf = wall_target(force, dforce, ke, be, xe)
        if cfg.privileged:
            dxf += st.wall_v  # a moving wall: X_f moves with it
        ddxf = 0.0  # F̈_d* is not observed; the PID part absorbs it
    else:
        xf = s.xf
        dxf, ddxf = environment_inverse_rates(xf, force, dforce, ke, be, xe)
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
    if cfg.robust:  # X_f is algebraic (R2): recorded, not integrated
        s.xf, _ = wall_target(force, dforce, st.wall_k, st.wall_b, st.wall_x)
    else:
        s.xf = environment_inverse_step(s.xf, force, dforce, st.wall_k, st.wall_b, st.wall_x, h)
