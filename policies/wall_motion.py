"""A wall that moves under the tool: x_e(t) and ẋ_e(t) observed from each force sample.

``annpftic-robust-dynamic``'s component ``motion`` (``policies.components.select_components``,
on when ``RobustConfig.motion_bandwidth`` > 0). The RLS fit (``policies.wall_estimator``) sees the
wall's position only through its offset, with ~1 s of memory: on a wall moving x_e + A·sin(2πft)
it lags by most of a period, and K_e·A (20 N for 4 mm on 5000 N/m) is left to the force loop.

Model
-----
With the wall in use (K̂_e, B̂_e) — slowly varying, from the RLS fit — the wall law
F = K_e(x − x_e) + B_e(ẋ − ẋ_e) (``docs/surfaces.md``, S2) solved for x_e gives one measurement
of the wall's position per sample:

    (M1)  z = x − (F − B̂_e·(ẋ − ẋ̂_e)) / K̂_e.

A constant-velocity model of x_e (white acceleration) observed through z is tracked by the
α-β filter (the steady-state Kalman filter of that model; Kalata 1984, "The tracking index"):

    (M2)  predict x⁻ = x̂ + T·v̂;  ν = z − x⁻;  x̂ = x⁻ + α·ν;  v̂ ← v̂ + (β/T)·ν,

with α = 1 − p², β = (1 − p)², p = e^(−ω_o T): both poles of the error dynamics at p, i.e. the
critically damped observer of bandwidth ω_o (rad/s). The error transfer is (1 − z⁻¹)²-shaped:
a sinusoid of frequency ω ≪ ω_o is tracked with an error ≈ (ω/ω_o)²·A in position (0.77 of
that at ω_oT = 0.25) and ≈ 2(ω/ω_o)·ωA in velocity (``sinusoid_tracking_error``, exact), a ramp
with none: 10 µm (0.05 N on 5000 N/m) for 5 mm at 2 Hz at ω_o = 250 rad/s. The noise on z
(σ_F/K̂_e) passes with the filter's noise gain ≈ 1.25·ω_oT (M4).

Using it
--------
The controller inverts X_f = x̂_e + (F_d* − B̂_e Ḟ_d*/K̂_e)/K̂_e (R2) and feeds Ẋ_f = Ḟ_d*/K̂_e + ẋ̂_e
forward, as ``annpftic-oracle`` does with the true x_e(t), ẋ_e(t). The observer starts (bumplessly,
``policies.wall_update.observe_wall_motion``) once the RLS estimate is ready, so that
K̂_e is the wall's: the loop it closes, X_c ≈ x + (F_d* − F)/K̂_e + ξ, has the gain K_e/K̂_e.

Why it is stable: for K̂_e = K_e, x cancels out of X_c (x − F/K_e = x_e exactly), so X_c is the
oracle's command with x_e filtered by the observer; a mismatch leaves (1 − K_e/K̂_e)·x in X_c, a
position feedback that scales the servo's stiffness by K_e/K̂_e (> 0): stable for any K̂_e > 0 at
low frequency, and the loop's crossover moves by √(K_e/K̂_e).
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.jit import njit


@njit(cache=True, error_model="numpy", inline="always")
def wall_position_measurement(
    x: float, dx: float, force: float, stiffness: float, damping: float, wall_velocity: float
) -> float:
    """(M1) z = x − (F − B̂_e·(ẋ − ẋ̂_e))/K̂_e: the wall's position the sample implies, S2 solved
    for x_e with the wall in use."""
    return x - (force - damping * (dx - wall_velocity)) / stiffness


@njit(cache=True, error_model="numpy", inline="always")
def alpha_beta_gains(bandwidth: float, dt: float) -> tuple[float, float]:
    """(M2) α = 1 − p², β = (1 − p)², p = e^(−ω_o T): the α-β filter whose error dynamics
    z² − (2 − α − β)z + (1 − α) have a double pole at p (critically damped, bandwidth ω_o)."""
    p = math.exp(-bandwidth * dt)
    return 1.0 - p * p, (1.0 - p) * (1.0 - p)


@njit(cache=True, error_model="numpy", inline="always")
def alpha_beta_step(
    position: float, velocity: float, measurement: float, bandwidth: float, dt: float
) -> tuple[float, float]:
    """(M2) One α-β step: predict with the constant-velocity model, correct with the innovation."""
    alpha, beta = alpha_beta_gains(bandwidth, dt)
    predicted = position + dt * velocity
    innovation = measurement - predicted
    return predicted + alpha * innovation, velocity + beta / dt * innovation


@njit(cache=True, error_model="numpy", inline="always")
def force_noise_variance(
    variance: float, force: float, previous: float, before: float, time_constant: float, dt: float
) -> float:
    """(M3) σ̂_F² ← σ̂_F² + (T/(τ + T))·(d²/6 − σ̂_F²), d = F_k − 2F_(k−1) + F_(k−2): the second
    difference of white noise has variance 6σ², that of a smooth force (the wall's motion, the
    hold) ~ (F̈T²)², negligible; a fast change of the force (a stiffness change) raises it too."""
    d = force - 2.0 * previous + before
    return variance + dt / (time_constant + dt) * (d * d / 6.0 - variance)


@njit(cache=True, error_model="numpy", inline="always")
def observer_may_start(noise_std: float, noise_scale: float) -> bool:
    """(M4) The observer starts only on a quiet force, σ̂_F < σ_n (σ_n = 0: always). It passes z's
    noise σ_F/K̂_e into X_c with a noise gain ≈ 1.25·ω_oT, i.e. ~σ_F·√(1.25ω_oT) of force (0.28 N
    for σ_F = 0.5 N at 250 rad/s): on a noisy sensor the RLS fit's x̂_e, averaged over ~1 s, is
    the better estimate of a wall, and the controller keeps it."""
    return noise_scale <= 0.0 or noise_std < noise_scale


@njit(cache=True, error_model="numpy", inline="always")
def wall_moved(observed: float, fitted: float, stiffness: float, force: float) -> bool:
    """(M5) K̂_e·|x̂_e,observer − x̂_e,fit| ≥ F_m: the wall the force samples show has left the one
    the RLS fit holds by more than F_m of force (F_m = 0: at once). On a still wall the two agree
    to the fit's residual (K̂_e·(z − x̂_e) is its a-priori error, filtered), so the controller stays
    the RLS-fit one; a moving wall (or a stiffness change) drives them apart."""
    return stiffness * abs(observed - fitted) >= force


def sinusoid_tracking_error(
    amplitude: float, frequency: float, bandwidth: float, dt: float
) -> tuple[float, float]:
    """Steady-state error amplitudes (position [m], velocity [m/s]) of (M2) on a wall moving
    x_e = A·sin(2πft), observed without noise (z = x_e): |1 − H_x(e^(iωT))|·A and
    |H_v(e^(iωT)) − iω|·A, with H_x, H_v the filter's transfer functions from z to x̂ and v̂
    (state s_k = (I − g·cᵀ)·Φ·s_(k−1) + g·z_k, Φ = [[1, T], [0, 1]], g = (α, β/T), c = (1, 0)).
    For ω ≪ ω_o: ≈ (ω/ω_o)²·A (× 0.77 at ω_oT = 0.25) and ≈ 2(ω/ω_o)·ωA."""
    alpha, beta = alpha_beta_gains(bandwidth, dt)
    gain = np.array([alpha, beta / dt])
    transition = (np.eye(2) - np.outer(gain, [1.0, 0.0])) @ np.array([[1.0, dt], [0.0, 1.0]])
    w = 2.0 * math.pi * frequency
    shift = np.exp(-1j * w * dt)  # z⁻¹ on the unit circle
    response = np.linalg.solve(np.eye(2) - transition * shift, gain)
    return (
        float(abs(1.0 - response[0]) * amplitude),
        float(abs(response[1] - 1j * w) * amplitude),
    )
