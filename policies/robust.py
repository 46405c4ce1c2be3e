"""``annpftic-robust``: ANNPFTIC for walls it does not know (issue 13). DESIGN NOTE BELOW.

(The design note is completed in the module docstring at the end of the work.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from numba import njit

from envs.config import check_non_negative, check_positive
from policies.wall_estimator import WallEstimatorConfig


def _robust_estimator() -> WallEstimatorConfig:
    # The ready test must be passable at the smallest force asked for: with F_d = 20 N only
    # 18 N lie above the 2 N threshold, so the default 20 N spread was never reached there and
    # the controller stayed on the nominal wall for the whole contact (see the docstring).
    return WallEstimatorConfig(min_force_spread=10.0)


@dataclass(frozen=True)
class RobustConfig:
    """Tuning of ``annpftic-robust`` beyond ANNPFTIC's (all *ours*; see the module docstring).

    - ``estimator``: the RLS wall estimator (``policies.wall_estimator``).
    - ``blend_time`` (s): time constant with which a ready estimate enters the controller.
    - ``schedule_exponent`` p ≥ 0: K_p × c and K_d × min(1, c), c = (K_e,nominal/K̂_e)^p;
      ``integral_schedule_exponent`` p_i: K_i × (K_e,nominal/K̂_e)^p_i.
    - ``estimator_delay`` (s): contact samples of the first instants after engagement (the impact)
      are not given to the estimator.
    - ``theta_freeze_time`` (s): θ̂ (adaptive Jacobian) is frozen for this long after engagement;
      ``theta_contact_gain``: Γ_θ's multiplier in contact afterwards (1 = unchanged).
    - ``approach_band`` (m; 0 = off), ``approach_speed`` (m/s), ``approach_deceleration``
      (m/s²): the approach governor, the x command's speed bound from ``approach_band`` before
      the nominal wall on, reached with a braking curve of the given deceleration.
    - ``feedthrough_filter_frequency`` (rad/s; 0 = raw): the measured force the inner loop feeds
      through (Ĵᵀ·F_e in eq. 58) and θ̂'s law (64) use is low-passed at this frequency.
    """

    estimator: WallEstimatorConfig = field(default_factory=_robust_estimator)
    blend_time: float = 0.03
    schedule_exponent: float = 1.0
    integral_schedule_exponent: float = 0.5
    estimator_delay: float = 0.0
    theta_freeze_time: float = 0.3
    theta_contact_gain: float = 1.0
    approach_band: float = 0.03
    approach_speed: float = 0.1
    approach_deceleration: float = 5.0
    feedthrough_filter_frequency: float = 50.0

    def __post_init__(self) -> None:
        if not isinstance(self.estimator, WallEstimatorConfig):
            raise ValueError(
                f"robust.estimator must be a WallEstimatorConfig, got {self.estimator!r}"
            )
        check_non_negative("robust.blend_time", self.blend_time)
        check_non_negative("robust.schedule_exponent", self.schedule_exponent)
        check_non_negative("robust.integral_schedule_exponent", self.integral_schedule_exponent)
        check_non_negative("robust.estimator_delay", self.estimator_delay)
        check_non_negative("robust.theta_freeze_time", self.theta_freeze_time)
        check_non_negative("robust.theta_contact_gain", self.theta_contact_gain)
        check_non_negative("robust.approach_band", self.approach_band)
        check_positive("robust.approach_speed", self.approach_speed)
        check_positive("robust.approach_deceleration", self.approach_deceleration)
        check_non_negative("robust.feedthrough_filter_frequency", self.feedthrough_filter_frequency)


# ---------------------------------------------------------------------- the equations
@njit(cache=True, error_model="numpy", inline="always")
def stiffness_schedule(nominal: float, estimate: float, exponent: float) -> float:
    """(R1) c = (K_e,nominal / K̂_e)^p: the force loop's gain G(s)·K_e is ∝ K_e in its middle band,
    so K_p, K_i × c (and K_d × min(1, c)) keep it at its design value for p = 1."""
    return (nominal / estimate) ** exponent


@njit(cache=True, error_model="numpy", inline="always")
def wall_target(
    force: float, dforce: float, stiffness: float, damping: float, position: float
) -> tuple[float, float]:
    """(R2) X_f = x̂_e + (F_d* − B̂_e·Ḟ_d*/K̂_e)/K̂_e and Ẋ_f = Ḟ_d*/K̂_e: the quasi-steady inverse
    of the wall (eq. 20) for the estimated wall, with the reference's rate fed forward."""
    xf = position + (force - damping / stiffness * dforce) / stiffness
    return xf, dforce / stiffness


@njit(cache=True, error_model="numpy", inline="always")
def bumpless_shift(
    xi: float, eta: float, delta: float, stiffness: float, ki: float
) -> tuple[float, float]:
    """(R3) X_c = X_f + ξ is kept continuous when the estimate moves X_f by Δ: ξ ← ξ − Δ, and the
    integral η ← η − K·Δ/K_i so that ξ's equilibrium (K_p·u_f + K_i·η)/K moves with it."""
    return xi - delta, eta - stiffness * delta / ki


@njit(cache=True, error_model="numpy", inline="always")
def approach_speed_limit(
    x: float, start: float, speed: float, deceleration: float, band: float
) -> float:
    """(R4) v_lim(x) = √(v_a² + 2a·(x_b − x)) before x_b = x_e,nominal − band, v_a from x_b on:
    the braking curve that reaches the approach speed v_a at x_b with deceleration a."""
    if band <= 0.0:
        return math.inf
    gap = start - x
    return math.sqrt(speed * speed + 2.0 * deceleration * gap) if gap > 0.0 else speed


@njit(cache=True, error_model="numpy", inline="always")
def feedthrough_force(filtered: float, measured: float, frequency: float, dt: float) -> float:
    """(R6) The force the inner loop feeds through: F̄̇ = ω_t(F_e − F̄) (exact for a held input);
    ω_t = 0 passes F_e unchanged. Sensor noise fed through Ĵᵀ·F_e moves the arm, and a stiff
    wall turns each micrometre into newtons."""
    if frequency <= 0.0:
        return measured
    return measured + (filtered - measured) * math.exp(-frequency * dt)


GOVERNOR_FREQUENCY = 50.0  # rad/s: the governed command's return to the path (critically damped)
GOVERNOR_SPEED_TIME = 0.01  # s: time constant with which the speed follows the bound


@njit(cache=True, error_model="numpy")
def approach_governor(
    active: bool,
    xg: float,
    vg: float,
    xd: float,
    dxd: float,
    ddxd: float,
    start: float,
    speed: float,
    deceleration: float,
    band: float,
    dt: float,
) -> tuple[float, float, float, float, float, bool]:
    """(R5) The governed x command (x_c, ẋ_c, ẍ_c) now, the governor's state (x_g, ẋ_g) at the
    next period, and whether it is active.

    Inactive (on the path) while the path's speed is within the bound v_lim(x_d) (R4); active:
    ẍ_g = min(ẍ_d + 2ω(ẋ_d − ẋ_g) + ω²(x_d − x_g), (v_lim(x_g) − ẋ_g)/τ_v), i.e. the path,
    critically damped, where the bound allows and the bound followed with time constant τ_v
    otherwise; back to inactive (exactly the path) once it has caught up with it.
    """
    if not active:
        if dxd <= approach_speed_limit(xd, start, speed, deceleration, band):
            return xd, dxd, ddxd, xd, dxd, False
        xg, vg = xd, dxd  # the bound starts to act: leave the path bumplessly
    limit = approach_speed_limit(xg, start, speed, deceleration, band)
    w = GOVERNOR_FREQUENCY
    track = ddxd + 2.0 * w * (dxd - vg) + w * w * (xd - xg)
    accel = min(track, (limit - vg) / GOVERNOR_SPEED_TIME)
    v_next = vg + accel * dt
    x_next = xg + 0.5 * (vg + v_next) * dt
    caught_up = abs(xd - xg) < 1e-6 and abs(dxd - vg) < 1e-4 and track <= accel
    return xg, vg, accel, x_next, v_next, not caught_up
