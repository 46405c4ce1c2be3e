"""X_f, the inverse of the wall the PID loop feeds forward (one component, ``wall_inverse``).

ANNPFTIC's environment inverse B_e·Ẋ_f + K_e·X_f = K_e·x_e + F_d (eq. 30, a first-order filter
integrated exactly), or ``annpftic-robust``'s algebraic quasi-steady inverse with the reference's
rate fed forward (R2, ``policies.robust.wall_target``); ``policies.components.select_components``
picks one, ``policies.outer_pid`` calls the hooks.
"""

from __future__ import annotations

import math

from forcetrack.envs.jit import njit
from forcetrack.policies.components import INVERSE_ALGEBRAIC, wall_moves
from forcetrack.policies.robust import wall_target


@njit(cache=True, error_model="numpy", inline="always")
def environment_inverse_rates(
    xf: float, force: float, dforce: float, stiffness: float, damping: float, position: float
) -> tuple[float, float]:
    """Ẋ_f and Ẍ_f of B_e·Ẋ_f + K_e·X_f = K_e·x_e + F (the inverse of eq. 17)."""
    dxf = (force - stiffness * (xf - position)) / damping
    return dxf, (dforce - stiffness * dxf) / damping


@njit(cache=True, error_model="numpy", inline="always")
def environment_inverse_quasi_steady(
    force: float, dforce: float, stiffness: float, damping: float, position: float
) -> float:
    """The X_f at which the filter is in its quasi-steady state for a force ramp (no transient)."""
    return position + (force - damping / stiffness * dforce) / stiffness


@njit(cache=True, error_model="numpy", inline="always")
def environment_inverse_step(
    xf: float,
    force: float,
    dforce: float,
    stiffness: float,
    damping: float,
    position: float,
    h: float,
) -> float:
    """Exact solution after ``h`` of Ẋ_f = a(x_e + F(t)/K_e − X_f), a = K_e/B_e, F linear in t."""
    a = stiffness / damping
    target = position + force / stiffness
    slope = dforce / stiffness
    return target + slope * (h - 1.0 / a) + (xf - target + slope / a) * math.exp(-a * h)


@njit(cache=True, error_model="numpy", inline="always")
def feedforward_at_engage(
    cfg, st, force: float, dforce: float, ke: float, be: float, xe: float
) -> tuple[float, float]:
    """X_f and Ẋ_f when contact begins (``wall_inverse``): quasi-steady for both variants."""
    if cfg.wall_inverse == INVERSE_ALGEBRAIC:
        xf, dxf = wall_target(force, dforce, ke, be, xe)
        if wall_moves(cfg):
            dxf += st.wall_v  # a moving wall: X_f moves with it
        return xf, dxf
    xf = environment_inverse_quasi_steady(force, dforce, ke, be, xe)
    dxf, _ = environment_inverse_rates(xf, force, dforce, ke, be, xe)
    return xf, dxf


@njit(cache=True, error_model="numpy", inline="always")
def feedforward(
    cfg, st, xf: float, force: float, dforce: float, ke: float, be: float, xe: float
) -> tuple[float, float, float]:
    """X_f, Ẋ_f, Ẍ_f now, from the loop's state ``xf`` (filtered) or algebraically (R2)."""
    if cfg.wall_inverse == INVERSE_ALGEBRAIC:
        xf, dxf = wall_target(force, dforce, ke, be, xe)
        if wall_moves(cfg):
            dxf += st.wall_v  # a moving wall: X_f moves with it
        return xf, dxf, 0.0  # F̈_d* is not observed; the PID part absorbs it
    dxf, ddxf = environment_inverse_rates(xf, force, dforce, ke, be, xe)
    return xf, dxf, ddxf


@njit(cache=True, error_model="numpy", inline="always")
def feedforward_next(
    cfg, xf: float, force: float, dforce: float, ke: float, be: float, xe: float, h: float
) -> float:
    """X_f one period on: the filter integrated (eq. 30), or the algebraic value recorded."""
    if cfg.wall_inverse == INVERSE_ALGEBRAIC:
        xf, _ = wall_target(force, dforce, ke, be, xe)
        return xf
    return environment_inverse_step(xf, force, dforce, ke, be, xe, h)
