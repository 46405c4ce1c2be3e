"""Free-space ↔ contact mode logic (errata D2, D3; the paper gives none beyond eq. 31).

Three modes along the wall normal x (y always tracks y_d; the wall is frictionless):

- ``FREE``: X_c,x = x_d.
- ``CONTACT``: X_c,x from the outer loop (PID impedance or AFTIC). Entered when the filtered
  measured force reaches the engage threshold while the path is at, near (``engage_margin``) or
  beyond the assumed wall, so a wall met early or late is handled the same way.
- ``RELEASE``: the path has come back out; X_c,x = x_d + Δ(t) where Δ decays from the contact
  command's offset (position, velocity, acceleration) to zero with a minimum-jerk quintic: the
  transfer is bumpless and y is untouched. Then ``FREE``.

The onset (``onset_transient``: F_d* starts at the measured force and joins F_d) and the
release (``min_jerk_decay``) are the transitions between the modes, so they live here.

Re-engagement is *armed* only once the path has been clear of the wall band, so the force that
remains for a few milliseconds after release cannot re-trigger contact.
"""

from __future__ import annotations

import math

from forcetrack.envs.jit import njit

FREE = 0.0
CONTACT = 1.0
RELEASE = 2.0


@njit(cache=True, error_model="numpy", inline="always")
def path_clear_of_wall(x_des: float, wall: float, engage_margin: float) -> bool:
    """The path is out of the engage band: contact may be re-armed."""
    return x_des < wall - engage_margin


@njit(cache=True, error_model="numpy", inline="always")
def should_engage(
    armed: bool,
    detected_force: float,
    x_des: float,
    wall: float,
    engage_force: float,
    margin: float,
) -> bool:
    """Contact detected while the path is at or into the (assumed) wall, or within the margin."""
    return armed and detected_force >= engage_force and x_des >= wall - margin


@njit(cache=True, error_model="numpy", inline="always")
def should_release(x_des: float, dx_des: float, wall: float, release_margin: float) -> bool:
    """The path has come back out of the (assumed) wall and is moving away from it."""
    return x_des < wall - release_margin and dx_des < 0.0


# ---------------------------------------------------------------------- onset and release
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
