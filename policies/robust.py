"""``annpftic-robust``: one classical force-tracking controller for a 100× range of unknown walls.

ANNPFTIC (``policies.controller``) with five additions, each an equation in a named function
below (R1–R6), that let it hold walls from 300 to 30,000 N/m within ±2 cm of where it assumes
them, knowing only §5's nominal arm and the nominal wall (2000 N/m, B_e = 5 N·s/m, at 1 m).

Model
-----
Along the wall normal the force loop is X_c = X_f + G(s)(F_d* − F_e) with
G(s) = (K_d s² + K_p s + K_i)/(s(M s² + B s + K)) (``policies.impedance``), closed through the
inner loop (which tracks X_c like a spring of some thousand N/m) and the wall F = K_e(x − x_e) +
B_e ẋ. Two things go wrong when the wall is not the assumed one: X_f (the feed-forward, the
inverse of the assumed wall) is off by Δx_e + F_d(1/K_e − 1/K̂_e), which only the integral
removes; and the loop gain grows with K_e until the loop rings or diverges (§5 gains: divergence
from ~18,000 N/m).

Algorithm
---------
- **Wall estimate.** The RLS estimator with directional forgetting (``policies.wall_estimator``)
  runs in contact (from ``estimator_delay`` after engagement) and its ready estimate is blended
  into (K̂_e, B̂_e, x̂_e) with time constant ``blend_time``.
- **(R2) Algebraic wall inverse with feed-forward.** X_f = x̂_e + (F_d* − B̂_e·Ḟ_d*/K̂_e)/K̂_e,
  Ẋ_f = Ḟ_d*/K̂_e (Case 2's moving reference fed forward rather than left to the integral).
- **(R3) Bumpless transfer.** Each change of the estimate moves X_f by Δ; ξ ← ξ − Δ and
  η ← η − K·Δ/K_i keep X_c and ξ's equilibrium where they were, and η is rescaled when the
  schedule changes K_i (K_i·η, the integral force, is kept). The estimate thus never kicks the
  arm; it hands the offset the integral had found to the feed-forward.
- **(R1) Gain schedule** on K̂_e: K_p × c, K_d × min(1, c), c = K_e,nom/K̂_e (p = 1), and
  K_i × (K_e,nom/K̂_e)^0.5. Outer gains at the nominal wall: ``annpftic-retuned``'s.
- **Protecting the adaptation.** θ̂ (adaptive Jacobian, eq. 64) is frozen for
  ``theta_freeze_time`` = 0.3 s after each engagement (the impact's force transient drives θ̂
  away).
- **(R4, R5) Approach governor.** From 3 cm before the nominal wall on (``approach_band``), the
  free-space x command's speed is bounded by v_lim(x) = √(v_a² + 2a(x_b − x)), braking at
  a = 5 m/s² to v_a = 0.1 m/s at x_b: the wall is met at ≤ 0.1 m/s wherever it is in the band or
  beyond, instead of the path's 0.49 m/s. Outside the band (and in y) the command is the path.
- **(R6) Force feed-through filter.** The measured force the inner loop feeds through (Ĵᵀ·F_e)
  and θ̂'s law use is low-passed at 50 rad/s.

Why each part is there, the values tried, what was rejected, how it was tuned (never on the
``wide`` group it is scored on) and its limits: ``docs/robustness.md``, beside the results it was
measured with (``results/eval_wide``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from forcetrack.envs.checks import check_bool, check_non_negative, check_positive
from forcetrack.envs.jit import njit
from forcetrack.policies.wall_estimator import WallEstimatorConfig


def _robust_estimator() -> WallEstimatorConfig:
    # The ready test must be passable at the smallest force asked for: with F_d = 20 N only
    # 18 N lie above the 2 N threshold, so the default 20 N spread was never reached there and
    # the controller stayed on the nominal wall for the whole contact (docs/robustness.md).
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
    - ``change_threshold`` (N; 0 = off) and ``change_time`` (s): a wall that changes under the
      tool (``annpftic-robust-dynamic``). Once the estimate is ready, an a-priori error
      of the wall model |F − K̂(x − x̂_e) − B̂ẋ| above the threshold for ``change_time`` means the
      wall is no longer the one estimated: the estimator restarts from the wall in use (which the
      controller keeps until the new estimate is ready). Without it the least-squares fit of two
      walls at once drifts and the gain schedule then destabilises the loop (docs/dynamic.md).
    - ``motion_bandwidth`` (rad/s; 0 = off): a wall that moves under the tool. Once the
      estimate is ready, x̂_e(t) and ẋ̂_e(t) are observed from each force sample
      (``policies.wall_motion``, critically damped α-β filter of this bandwidth) and inverted and
      fed forward in place of the RLS fit's slowly following x̂_e. ``motion_delay`` (s): it
      starts no earlier than this after engagement (the onset is the RLS fit's);
      ``motion_noise_scale`` σ_n (N; 0 = off): it starts, and stays in charge, only while
      σ̂_F < σ_n, σ̂_F the force noise seen in the measured force's second differences (time
      constant ``motion_noise_time``, s); ``motion_start_force`` F_m (N): and only once its
      x̂_e has left the fit's by F_m/K̂_e (the wall is seen to move; 0 = at once).
    - ``change_softer``: from such a restart until the new estimate is ready, a wall the force
      says is softer, K = F/(x − x̂_e) < K̂_e at the surface in use, is handed to the controller
      at once (bumplessly, R3), so the gain schedule raises K_p, K_i while the force sags.
    - ``change_surge``: at such a restart with the force *above* the model's, a higher K =
      F/(x − x̂_e) is handed over at once too (a surge reflex: the gains drop before the soft
      wall's gains throw the arm off a much stiffer one).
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
    change_threshold: float = 0.0
    change_time: float = 0.005
    motion_bandwidth: float = 0.0
    motion_delay: float = 0.0
    motion_noise_scale: float = 0.0
    motion_noise_time: float = 0.05
    motion_start_force: float = 0.0
    change_softer: bool = False
    change_surge: bool = False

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
        check_non_negative("robust.change_threshold", self.change_threshold)
        check_non_negative("robust.change_time", self.change_time)
        check_non_negative("robust.motion_bandwidth", self.motion_bandwidth)
        check_non_negative("robust.motion_delay", self.motion_delay)
        check_non_negative("robust.motion_noise_scale", self.motion_noise_scale)
        check_positive("robust.motion_noise_time", self.motion_noise_time)
        check_non_negative("robust.motion_start_force", self.motion_start_force)
        check_bool("robust.change_softer", self.change_softer)
        check_bool("robust.change_surge", self.change_surge)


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
    path: tuple[float, float, float],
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
    otherwise; back to inactive (exactly the path) once it has caught up with it. ``path`` is
    the ungoverned command (x_d, ẋ_d, ẍ_d).
    """
    xd, dxd, ddxd = path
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
