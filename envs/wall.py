"""The wall: a unilateral spring-damper (paper eq. 16, 17, 20), optionally one whose stiffness
varies along the surface, that moves, and that has Coulomb friction (``docs/surfaces.md``).

The wall is the half-plane x ≥ x_e(t) with its normal along +x. While the end-effector is in it,

    F_x = max(0, K_e(y)·(x − x_e(t)) + B_e·(ẋ − ẋ_e(t))),   F_y = μ·F_x·s(ẏ),

is the force the arm exerts on the wall (and the wall on the arm, with the opposite sign); the
reaction enters the joint dynamics as τ_e = Jᵀ F_e (eq. 8). With every surface option at its
default (uniform K_e, x_e(t) = x_e, μ = 0) this is the paper's static frictionless wall, and every
function below returns today's numbers exactly (adding 0.0 and multiplying by 1 are exact).

- **Stiffness along the surface** (``wall_stiffness_profile``): K_e(y) piecewise linear through
  up to ``PROFILE_MAX`` = 8 breakpoints (y_i, K_i), constant beyond the ends. A step is two
  breakpoints at the same y (the stiffness is right-continuous there). The integrator treats the
  breakpoints like the contact surface: the segment is fixed over an RK4 step and its crossing is
  located as an event (``envs.integrator``), so the profile's kinks and steps cost no accuracy.
- **Moving wall** (``wall_motion``): x_e(t) = x_e + A·sin(2πft + φ). The damper acts on the
  relative velocity ẋ − ẋ_e: a wall moving with the tool exerts no damping force.
- **Friction** (``wall_friction``): Coulomb, |F_y| = μ·F_x opposing the tool's sliding (the wall
  moves along x only, so the sliding velocity is ẏ), smoothed below ``FRICTION_SPEED``:
  s(v) = tanh(v / v_s). The force *on the tool* is −F_e, so F_y,tool = −μ·F_x·s(ẏ), the issue's
  form; the sensor (and τ_e = JᵀF_e) sees F_e, the force on the wall.

**Deviation from the paper.** Eq. (20) is a plain spring-damper. A spring-damper pulls on the arm
when it retracts faster than K_e(x − x_e)/B_e; a wall cannot pull, so the force is clamped at zero
(errata E6).

The integrator (``envs.integrator``) decides *whether* the arm is in the wall for a whole RK4
segment and locates the crossings of x = x_e(t), so these kernels take the contact mode (and the
profile segment) as arguments instead of testing them: inside one segment the right-hand side
stays smooth.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forcetrack.envs.config import P_KE, P_MOTION, P_MU, P_PROFILE, P_XE, PROFILE_MAX

# Sliding speed below which friction is smoothed (m/s): s(v) = tanh(v/v_s). Near v = 0 friction
# acts as a viscous damper of μF_x/v_s; at v_s = 5 cm/s, μ ≤ 1 and F_x ≤ 100 N that is
# ≤ 2000 N·s/m, a rate ≤ 670 /s on the 3 kg tip: inside RK4's stability at the default 1 ms
# (|λh| ≤ 0.67 < 2.8), while a tool sliding at the paper's ~0.6 m/s feels tanh(12) = 1 − 1e-10.
FRICTION_SPEED = 0.05
# Row layout of the profile: [n, y_1 … y_8, K_1 … K_8] (n = 0: no profile, the uniform K_e).
PROFILE_SLOTS = 1 + 2 * PROFILE_MAX
_Y0 = 1
_K0 = 1 + PROFILE_MAX
NO_SEGMENT = -1  # the segment argument when there is no profile (the uniform K_e)


@njit(cache=True, error_model="numpy", inline="always")
def wall_force(x: float, dx: float, stiffness: float, damping: float, position: float) -> float:
    """Normal force F_x ≥ 0 of a wall the end-effector is in contact with (clamped eq. 20);
    ``dx`` is the velocity relative to the wall, ẋ − ẋ_e."""
    force = stiffness * (x - position) + damping * dx
    return force if force > 0.0 else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def wall_motion(t: float, p: np.ndarray) -> tuple[float, float]:
    """(x_e(t), ẋ_e(t)) = (x_e + A·sin(2πft + φ), 2πf·A·cos(2πft + φ)); (x_e, 0) if A = 0."""
    amplitude = p[P_MOTION]
    if amplitude == 0.0:
        return p[P_XE], 0.0
    omega = 2.0 * math.pi * p[P_MOTION + 1]
    phase = omega * t + p[P_MOTION + 2]
    return p[P_XE] + amplitude * math.sin(phase), omega * amplitude * math.cos(phase)


@njit(cache=True, error_model="numpy", inline="always")
def profile_size(p: np.ndarray) -> int:
    """Breakpoints of the stiffness profile (0: none, the uniform ``wall_stiffness``)."""
    return int(p[P_PROFILE])


@njit(cache=True, error_model="numpy", inline="always")
def profile_segment(y: float, p: np.ndarray) -> int:
    """The profile's segment at ``y``: the number of breakpoints with y_i ≤ y (0 … n), or
    ``NO_SEGMENT`` without a profile. Segment s lies between breakpoints s−1 and s (0-based);
    the segment between the two breakpoints of a step is empty and never returned."""
    n = profile_size(p)
    if n == 0:
        return NO_SEGMENT
    segment = 0
    for i in range(n):
        if p[P_PROFILE + _Y0 + i] <= y:
            segment = i + 1
    return segment


@njit(cache=True, error_model="numpy", inline="always")
def segment_stiffness(y: float, segment: int, p: np.ndarray) -> float:
    """K_e on profile segment ``segment`` at ``y``: linear between its breakpoints (the fraction
    clamped to [0, 1], so trial states past an end see the end's value), constant beyond the
    profile's ends; the uniform K_e for ``NO_SEGMENT``."""
    if segment == NO_SEGMENT:
        return p[P_KE]
    n = profile_size(p)
    if segment == 0:
        return p[P_PROFILE + _K0]
    if segment >= n:
        return p[P_PROFILE + _K0 + n - 1]
    y0 = p[P_PROFILE + _Y0 + segment - 1]
    y1 = p[P_PROFILE + _Y0 + segment]
    k0 = p[P_PROFILE + _K0 + segment - 1]
    k1 = p[P_PROFILE + _K0 + segment]
    fraction = min(max((y - y0) / (y1 - y0), 0.0), 1.0)
    return k0 + fraction * (k1 - k0)


@njit(cache=True, error_model="numpy", inline="always")
def local_stiffness(y: float, p: np.ndarray) -> float:
    """K_e(y): the wall's stiffness at the contact point's y (the profile, or the uniform K_e)."""
    return segment_stiffness(y, profile_segment(y, p), p)


@njit(cache=True, error_model="numpy", inline="always")
def segment_boundary(segment: int, upward: bool, p: np.ndarray) -> float:
    """The y at which a tool on ``segment`` leaves it moving up (``upward``) or down."""
    index = segment if upward else segment - 1
    return p[P_PROFILE + _Y0 + index]


@njit(cache=True, error_model="numpy", inline="always")
def segment_after(boundary: float, upward: bool, p: np.ndarray) -> int:
    """The segment entered by crossing breakpoint y = ``boundary`` (past every breakpoint at that
    y, so a step's empty middle segment is skipped)."""
    n = profile_size(p)
    segment = 0
    for i in range(n):
        y = p[P_PROFILE + _Y0 + i]
        if y < boundary or (upward and y == boundary):
            segment = i + 1
    return segment


@njit(cache=True, error_model="numpy", inline="always")
def friction_force(normal_force: float, sliding_velocity: float, p: np.ndarray) -> float:
    """F_y = μ·F_x·tanh(ẏ/v_s): the tangential force the tool exerts on the wall (the wall's
    friction on the tool is its opposite, −μ·F_x·sign(ẏ) above v_s); 0 for μ = 0."""
    mu = p[P_MU]
    if mu == 0.0:
        return 0.0
    return coulomb_friction(mu, normal_force, sliding_velocity)


@njit(cache=True, error_model="numpy", inline="always")
def coulomb_friction(mu: float, normal_force: float, sliding_speed: float) -> float:
    """μ·F_n·tanh(v/v_s): the smoothed Coulomb friction's magnitude along the sliding velocity
    (signed: odd in ``sliding_speed``). One home for both arms: the two-link wall's F_y, and the
    Panda's table, where ``sliding_speed`` is the tangential speed |v_t| and the force acts along
    −v_t/|v_t| (``envs.panda.surface``)."""
    return mu * normal_force * math.tanh(sliding_speed / FRICTION_SPEED)
