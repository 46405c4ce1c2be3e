"""Outer loops: the PID-like impedance of ANNPFTIC (eq. 18–33) and AFTIC (Jung, Hsia & Bonitz 2004).

Both act along the wall normal x only; y keeps tracking y_d. Both are explicit discrete-time
state machines advanced once per 1 ms control step; nothing differentiates the measured force.

**Force-error filter.** Both loops see the force error u = F_d* − F_e through the same
first-order low-pass filter, u̇_f = ω_f(u − u_f). It is required, not cosmetic: with §5's gains the
PID-like loop G(s)(K_e + B_e s) keeps a gain of K_d·B_e/M = 2.5 up to arbitrarily high
frequencies (G has relative degree 1, the environment's damping adds a derivative), so with any
sampling delay the unfiltered loop is unstable (``docs/errata.md``; ω_f = 50 rad/s gives about
35° of phase margin at 1 kHz with up to 1.5 ms of delay). With the filter,
K_d·u̇_f = K_d·ω_f(u − u_f) is exact, so the derivative of the force error is never formed
numerically. F_d* is the desired force with the smooth contact onset of ``onset_transient``.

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

AFTIC
-----
Position-based impedance with zero stiffness and an adaptive term (errata D7):

    m ẍ_c + b(ẋ_c − Φ) = u_f,   Φ(t) = Φ(t − T) + η·u_f(t − T)/b.

With k = 0 the steady state has u_f = 0, i.e. F_e = F_d, whatever the wall stiffness: AFTIC needs
no environment model. Sign: the wall is at +x and F_e grows with x, so a force deficit (u > 0)
must drive x_c forward; with ẍ_c ∝ +u_f and Φ̇ ∝ +u_f the loop is stable (the opposite sign is
positive feedback). With an ideal inner loop and F_e = K_e(x_c − x_e), the characteristic
polynomial is m s³ + b s² + K_e s + K_e η/T: Routh gives η < b·T/m (= 0.07 for §5's m = 1,
b = 70, T = 1 ms).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def onset_transient(e0: float, de0: float, rate: float, tau: float) -> tuple[float, float]:
    """Critically damped decay e(τ) = (e0 + (ė0 + ωe0)τ)e^{−ωτ} and its rate, for τ ≥ 0.

    The contact onset: F_d*(t) = F_d(t) + e(t − t0) starts at the measured force with a slope
    matched to the arm's approach, and joins F_d smoothly (C¹ at t0, every derivative → 0).
    """
    b = de0 + rate * e0
    decay = math.exp(-rate * tau)
    return (e0 + b * tau) * decay, (b - rate * (e0 + b * tau)) * decay


@njit(cache=True, error_model="numpy", inline="always")
def onset_initial_slope(e0: float, estimated_slope: float, rate: float) -> float:
    """ė0 clipped so that e(τ) of ``onset_transient`` is monotone (no force overshoot).

    e(τ) keeps the sign of e0 iff ė0 + ωe0 has the sign of −e0 or is 0; moving towards zero
    (ė0·e0 ≤ 0) is also required.
    """
    if e0 < 0.0:
        return min(max(estimated_slope, 0.0), -rate * e0)
    if e0 > 0.0:
        return max(min(estimated_slope, 0.0), -rate * e0)
    return 0.0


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


@njit(cache=True, error_model="numpy", inline="always")
def force_error_filter_step(uf: float, u0: float, du: float, wf: float, h: float) -> float:
    """Exact step of u̇_f = ω_f(u − u_f) for an input linear over the step."""
    decay = math.exp(-wf * h)
    return u0 + du * (h - 1.0 / wf) + (uf - u0 + du / wf) * decay


@njit(cache=True, error_model="numpy", inline="always")
def aftic_acceleration(uf: float, dxc: float, phi: float, mass: float, damping: float) -> float:
    """ẍ_c from m ẍ_c + b(ẋ_c − Φ) = u_f."""
    return (uf - damping * (dxc - phi)) / mass


@njit(cache=True, error_model="numpy")
def aftic_step(
    state: tuple[float, float, float, float],
    u0: float,
    du: float,
    wf: float,
    mass: float,
    damping: float,
    rate: float,
    h: float,
) -> tuple[float, float, float, float]:
    """One sample of AFTIC on ``state`` = (u_f, x_c, ẋ_c, Φ): filter, impedance over h, then the
    adaptive term's update.

    Φ is updated from the error of the previous sample, as in Jung et al.'s Φ(t) = Φ(t − T) +
    η(f_d(t − T) − f_e(t − T))/b, and is held over the step.
    """
    uf, xc, dxc, phi = state
    new_uf = force_error_filter_step(uf, u0, du, wf, h)
    # m ẍ + b ẋ = u_f + bΦ, solved exactly with the step's mean input (trapezoid on u_f).
    terminal = (0.5 * (uf + new_uf) + damping * phi) / damping
    a = damping / mass
    decay = math.exp(-a * h)
    new_dxc = terminal + (dxc - terminal) * decay
    new_xc = xc + terminal * h + (dxc - terminal) * (1.0 - decay) / a
    return new_uf, new_xc, new_dxc, phi + rate * uf / damping


@njit(cache=True, error_model="numpy", inline="always")
def min_jerk_decay(
    d0: float, v0: float, a0: float, duration: float, tau: float
) -> tuple[float, float, float]:
    """Quintic from (d0, v0, a0) at τ = 0 to (0, 0, 0) at τ = duration; zero afterwards.

    Used for the bumpless release: the command returns to the free-space path X_d smoothly.
    """
    if tau >= duration:
        return 0.0, 0.0, 0.0
    t2 = duration * duration
    c3 = -(20.0 * d0 + 12.0 * v0 * duration + 3.0 * a0 * t2) / (2.0 * t2 * duration)
    c4 = (30.0 * d0 + 16.0 * v0 * duration + 3.0 * a0 * t2) / (2.0 * t2 * t2)
    c5 = -(12.0 * d0 + 6.0 * v0 * duration + a0 * t2) / (2.0 * t2 * t2 * duration)
    s = tau
    return (
        d0 + v0 * s + 0.5 * a0 * s * s + c3 * s**3 + c4 * s**4 + c5 * s**5,
        v0 + a0 * s + 3.0 * c3 * s * s + 4.0 * c4 * s**3 + 5.0 * c5 * s**4,
        a0 + 6.0 * c3 * s + 12.0 * c4 * s * s + 20.0 * c5 * s**3,
    )
