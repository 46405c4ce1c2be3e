"""Online estimation of the wall (K_e, B_e, x_e) for ANNPFTIC's environment inverse.

ANNPFTIC's reference X_f inverts the wall model with *assumed* K_e, B_e, x_e
(``policies.wall_inverse.environment_inverse_*``). This module estimates them from the measured
contact force, the end-effector position and its velocity, as standalone numba kernels meant to
be called once per control period inside the controller kernel.

Model
-----
In contact the wall is the spring-damper of eq. (20),

    F = K_e·(x − x_e) + B_e·ẋ = θᵀφ,   φ = [x − x_ref, ẋ, 1],   θ = [K_e, B_e, c'],

linear in θ once the unknown rest position is folded into the offset c' = K_e·(x_ref − x_e), so
x_e = x_ref − c'/K_e (RLS on this model is the classic approach, compared with others in [4]).
x_ref is the assumed wall position: centring x there keeps the regressor's entries O(1 cm) and
the offset O(10 N) instead of O(K_e·1 m), which keeps P well conditioned.
c' also absorbs any bias of the force sensor (it then shows up as an x_e error of bias/K_e).

Algorithm: recursive least squares with directional forgetting
----------------------------------------------------------------
With P the covariance of θ per unit measurement-noise variance (information R = P⁻¹) and a
forgetting factor 0 < μ ≤ 1, each accepted sample does

    r  = φᵀPφ                                   (variance of the prediction φᵀθ)
    P̄  = P + (1 − μ)/μ · PφφᵀP / r              (forget:  R̄ = R − (1 − μ)·φφᵀ/r)
    ε  = F − φᵀθ                                (a-priori error)
    g  = P̄φ / (1 + φᵀP̄φ) = Pφ / (μ + r)
    θ ← θ + g·ε,   P ← P̄ − g·(P̄φ)ᵀ = P − (r + μ − 1)/(r(μ + r)) · PφφᵀP.

The forgetting step divides the variance of φᵀθ by μ (φᵀP̄φ = r/μ) and leaves the variance of
every combination wᵀθ with wᵀPφ = 0 unchanged: old information is discounted only *along the
direction the new sample re-measures* (R̄ ⪰ 0 because φφᵀ/r ⪯ R, Cauchy–Schwarz). This is
Kulhavý's restricted exponential ("directional") forgetting [1, 2]; with μ = 1 it is plain RLS.

Anti-windup: why directional forgetting
---------------------------------------
In steady contact with a constant F_d, x and F are nearly constant, so φ stays (almost) the same
vector φ_ss = [x_ss − x_ref, 0, 1]: the data only say φ_ssᵀθ = F_ss. K_e and x_e are separable only
from the contact onset (F rising 0 → 50 N within ~0.15 s while x moves 50 N/K_e). Exponential
forgetting P ← P/μ inflates P in *every* direction at each step but the data shrink it only along
φ_ss: after the onset, the covariance of the K_e/x_e split grows like μ^−t (windup), the estimate
there follows noise and round-off, and the gain explodes at the next excitation. Directional
forgetting discounts only along φ, so:

- the variance of the prediction φ_ssᵀθ converges to (1 − μ)·σ² (the usual memory of 1/(1 − μ)
  samples: the estimator keeps tracking the force level, e.g. a slow drift of the offset), and
- the onset's information about the split between K_e and x_e is kept until a sample excites
  that direction again; it is never forgotten for lack of excitation.

P stays bounded: it grows only along Pφ and only while φᵀPφ < 1 − μ, and |φ| ≥ 1 thanks to the
constant regressor. Alternatives weighed, and the measurements: docs/robustness.md.

Bounds, gating and fallback
---------------------------
- A sample is used only if the caller says the arm is in contact *and* F ≥ ``force_threshold``
  (the unilateral clamp F = max(0, ·) makes the linear model wrong near F = 0), and the inputs
  and the update are finite (a NaN or an overflow would poison P for good).
- The reported values are clamped to K_e ∈ [K_min, K_max], B_e ∈ [B_min, B_max] and
  |x_e − x_ref| ≤ ``position_range``. The internal θ is left unconstrained on purpose: it is the
  exact (weighted, regularized) least-squares solution, and clipping it in the Euclidean metric
  breaks its consistency with P (an early clip left K_e stuck at its bound:
  docs/robustness.md).
- Until ``min_samples`` samples were used *and* they span at least ``min_force_spread`` in F and
  ``min_position_spread`` in x (running min/max), ``wall_estimator_values`` reports the nominal
  wall and ``ready = False``; once ready, the flag latches until the next reset. How soon and how
  accurately the defaults report: docs/robustness.md.

B_e fixed by default
--------------------
A zero initial damping variance (``initial_damping_std = 0``, the default) removes B_e from the
estimation exactly: row and column 1 of P stay zero, θ[1] stays at the nominal B_e, and the
prediction still uses it. B_e·ẋ is ~2.5 N for a few ms of a 0.5 m/s impact and ~0 in the hold,
and during a smooth onset ẋ ≈ (x_ss − x)/τ is nearly collinear with the other two regressors:
only K_e − B_e/τ is well identified, and freeing B_e costs K_e accuracy (docs/robustness.md).
The price of fixing it: a wrong nominal B_e biases K_e by about ΔB_e/τ. Set
``initial_damping_std`` ≈ 20–200 when the wall's damping is really unknown.

Limits (identifiability)
------------------------
- K_e and x_e come from the onset (and any later change of force level). The hold alone only
  identifies F_ss = K_e(x_ss − x_e); a ±0.1 mm wiggle adds very little. A wall that changes
  during contact is re-identified only partly, because the old onset's information is
  forgotten only along the new regressors. Reset the estimator at every new contact.
- The accuracy of K_e scales like σ_F / (√N · spread of x); the estimator's own covariance
  predicts the final error well (docs/robustness.md). Position-sensor noise (not simulated) is
  an errors-in-variables problem that would bias K_e low, most for stiff walls (2.5 mm of
  travel at 20 kN/m).
- ẋ must be the velocity the wall sees; an error there mainly hurts B_e (fixed by default).

Using it in the controller
--------------------------
Reset at engagement with the nominal wall; update every period with the measured force, x and
the controller's ẋ estimate; use ``wall_estimator_values`` for K_e, B_e, x_e. The switch from the
nominal to the estimated wall at ``ready`` moves the inverse's target x_e + F/K_e in one step
(by up to several cm for a soft wall), so blend it in (e.g. low-pass the parameters over
~20–50 ms) rather than switching. ``error_var`` (≈ σ_F² when the model fits) and
``wall_estimator_stiffness_std`` tell how far to trust the estimate; μ = 0.999 (1 s of memory
along the regressor) is a good default: smaller μ only makes the force-level part noisier.

References
----------
[1] R. Kulhavý, "Restricted exponential forgetting in real-time identification,"
    Automatica 23(5):589–600, 1987.
[2] S. Bittanti, P. Bolzern, M. Campi, "Convergence and exponential convergence of
    identification algorithms with directional forgetting factor," Automatica 26(5):929–932, 1990.
[3] G. C. Goodwin, K. S. Sin, *Adaptive Filtering, Prediction and Control*, Prentice Hall, 1984
    (constant-trace algorithms).
[4] D. Erickson, M. Weber, I. Sharf, "Contact stiffness and damping estimation for robotic
    systems," Int. J. Robotics Research 22(1):41–57, 2003 (RLS and others on this wall model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcetrack.envs.checks import (
    check_finite,
    check_non_negative,
    check_positive,
    check_positive_int,
)
from forcetrack.envs.jit import njit

# The estimator's state record (one per estimator; all float64).
WALL_STATE = np.dtype(
    [
        ("theta", np.float64, (3,)),  # θ = [K_e, B_e, c']
        ("P", np.float64, (9,)),  # P, 3×3 row-major
        ("x_ref", np.float64),  # the assumed (nominal) wall position, the regressor's centre
        ("k_nom", np.float64),  # nominal K_e, B_e, x_e: reported until ready
        ("b_nom", np.float64),
        ("xe_nom", np.float64),
        ("count", np.float64),  # samples used since the reset
        ("x_min", np.float64),  # running extremes of x and F over the samples used (excitation)
        ("x_max", np.float64),
        ("f_min", np.float64),
        ("f_max", np.float64),
        ("ready", np.float64),  # 1.0 once the excitation test has passed (latched until reset)
        ("error", np.float64),  # last a-priori error ε = F − φᵀθ, N
        ("error_var", np.float64),  # mean of ε² since ready, weighted (1 − μ), N²: residual monitor
        ("ready_count", np.float64),  # samples used since ready (the residual monitor's count)
    ],
    align=True,
)

# The estimator's configuration record (``WallEstimatorConfig.to_record``).
WALL_CONFIG = np.dtype(
    [
        (name, np.float64)
        for name in (
            "forgetting", "force_threshold", "min_samples", "min_force_spread",
            "min_position_spread", "k_min", "k_max", "b_min", "b_max", "position_range",
            "var_k", "var_b", "var_c",
        )
    ],
    align=True,
)  # fmt: skip

_R_TINY = 1e-300  # φᵀPφ below this: Pφ ≈ 0, the sample carries no information


@dataclass(frozen=True)
class WallEstimatorConfig:
    """Tuning of the wall estimator (all *ours*); ``to_record()`` packs it for the kernels.

    - ``forgetting`` μ ∈ (0, 1]: directional forgetting factor per sample (memory 1/(1 − μ)
      samples along the current regressor; 0.999 = 1 s at 1 kHz). 1 = no forgetting.
    - ``force_threshold`` (N): samples with a smaller measured force are not used.
    - ``min_samples``, ``min_force_spread`` (N), ``min_position_spread`` (m): the excitation test
      before the estimate is reported (``ready``).
    - ``stiffness_bounds`` (N/m), ``damping_bounds`` (N·s/m), ``position_range`` (m, around the
      nominal wall): the box the reported values are clamped to.
    - ``initial_stiffness_std`` (N/m), ``initial_damping_std`` (N·s/m; 0 = B_e fixed at its
      nominal value), ``initial_offset_std`` (N, the std of c' = K_e(x_ref − x_e)): the prior, in
      units of a 1 N force-noise std (only the ratio to the noise matters). Large = weak prior.
    """

    forgetting: float = 0.999
    force_threshold: float = 2.0
    min_samples: int = 30
    min_force_spread: float = 20.0
    min_position_spread: float = 2e-4
    stiffness_bounds: tuple[float, float] = (100.0, 1e5)
    damping_bounds: tuple[float, float] = (0.0, 200.0)
    position_range: float = 0.05
    initial_stiffness_std: float = 1e4
    initial_damping_std: float = 0.0
    initial_offset_std: float = 500.0

    def __post_init__(self) -> None:
        mu = check_positive("wall_estimator.forgetting", self.forgetting)
        if mu > 1.0:
            raise ValueError(f"wall_estimator.forgetting must be <= 1, got {self.forgetting!r}")
        check_non_negative("wall_estimator.force_threshold", self.force_threshold)
        check_positive_int("wall_estimator.min_samples", self.min_samples)
        check_non_negative("wall_estimator.min_force_spread", self.min_force_spread)
        check_non_negative("wall_estimator.min_position_spread", self.min_position_spread)
        _check_bounds("wall_estimator.stiffness_bounds", self.stiffness_bounds, positive=True)
        _check_bounds("wall_estimator.damping_bounds", self.damping_bounds, positive=False)
        check_positive("wall_estimator.position_range", self.position_range)
        check_positive("wall_estimator.initial_stiffness_std", self.initial_stiffness_std)
        check_non_negative("wall_estimator.initial_damping_std", self.initial_damping_std)
        check_positive("wall_estimator.initial_offset_std", self.initial_offset_std)

    def to_record(self) -> np.void:
        """The configuration record read by the kernels (``WALL_CONFIG``)."""
        c = np.zeros(1, WALL_CONFIG)[0]
        c["forgetting"] = self.forgetting
        c["force_threshold"] = self.force_threshold
        c["min_samples"] = float(self.min_samples)
        c["min_force_spread"] = self.min_force_spread
        c["min_position_spread"] = self.min_position_spread
        c["k_min"], c["k_max"] = self.stiffness_bounds
        c["b_min"], c["b_max"] = self.damping_bounds
        c["position_range"] = self.position_range
        c["var_k"] = self.initial_stiffness_std**2
        c["var_b"] = self.initial_damping_std**2
        c["var_c"] = self.initial_offset_std**2
        return c

    def new_state(self, stiffness: float, damping: float, position: float) -> np.void:
        """A freshly reset state record for a nominal wall (convenience for Python callers)."""
        check_positive("stiffness", stiffness)
        check_non_negative("damping", damping)
        check_finite("position", position)
        est = np.zeros(1, WALL_STATE)[0]
        wall_estimator_reset(est, self.to_record(), stiffness, damping, position)
        return est


def _check_bounds(name: str, bounds: object, positive: bool) -> None:
    """``bounds`` must be a finite pair (low, high) with low ≤ high (and low > 0 if positive)."""
    try:
        low, high = bounds  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {bounds!r}") from None
    check = check_positive if positive else check_non_negative
    low, high = check(name, low), check(name, high)
    if low > high:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {bounds!r}")


@njit(cache=True, error_model="numpy")
def wall_estimator_reset(
    est: np.void, cfg: np.void, stiffness: float, damping: float, position: float
) -> None:
    """Start from the nominal wall: θ = [K_e, B_e, 0], P = diag(var_K, var_B, var_c).

    ``position`` becomes x_ref, the centre of the regressor. The prior variances come from
    ``cfg`` (``var_k``, ``var_b``, ``var_c``); var_B = 0 keeps B_e fixed at ``damping`` for good.
    """
    est.theta[0] = stiffness
    est.theta[1] = damping
    est.theta[2] = 0.0  # x_e = x_ref
    for k in range(9):
        est.P[k] = 0.0
    est.P[0] = cfg.var_k
    est.P[4] = cfg.var_b
    est.P[8] = cfg.var_c
    est.x_ref = position
    est.k_nom = stiffness
    est.b_nom = damping
    est.xe_nom = position
    est.count = 0.0
    est.x_min = np.inf
    est.x_max = -np.inf
    est.f_min = np.inf
    est.f_max = -np.inf
    est.ready = 0.0
    est.error = 0.0
    est.error_var = 0.0
    est.ready_count = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _clip(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


@njit(cache=True, error_model="numpy")
def wall_estimator_update(
    est: np.void,
    cfg: np.void,
    x: float,
    dx: float,
    force: float,
    in_contact: bool,
    forgetting: float,
) -> bool:
    """One RLS step with directional forgetting ``forgetting`` (μ; pass ``cfg.forgetting``
    unless scheduling it). Returns whether the sample was used (in contact, F ≥ threshold,
    finite). No allocation: P is updated in place from scalars.
    """
    if not in_contact or not force >= cfg.force_threshold:
        return False
    if not (np.isfinite(x) and np.isfinite(dx) and np.isfinite(force)):
        return False
    mu = min(max(forgetting, 1e-6), 1.0)
    p = est.P
    f0 = x - est.x_ref
    f1 = dx
    # Pφ (P is symmetric; its row-major layout is read directly).
    h0 = p[0] * f0 + p[1] * f1 + p[2]
    h1 = p[3] * f0 + p[4] * f1 + p[5]
    h2 = p[6] * f0 + p[7] * f1 + p[8]
    r = f0 * h0 + f1 * h1 + h2
    theta = est.theta
    error = force - (theta[0] * f0 + theta[1] * f1 + theta[2])
    # r ≈ 0: Pφ ≈ 0, nothing to learn. Overflowing data would poison P for good: skip them.
    if not (r > _R_TINY and np.isfinite(r) and np.isfinite(error)):
        return False
    # Forgetting along φ then the measurement update, combined (see the module docstring).
    gain = 1.0 / (mu + r)
    theta[0] += h0 * gain * error
    theta[1] += h1 * gain * error
    theta[2] += h2 * gain * error
    a = (r + mu - 1.0) / (r * (mu + r))
    h = (h0, h1, h2)
    for i in range(3):
        for j in range(i, 3):
            value = p[3 * i + j] - a * h[i] * h[j]
            p[3 * i + j] = value
            p[3 * j + i] = value  # keep P exactly symmetric
    est.count += 1.0
    est.x_min = min(est.x_min, x)
    est.x_max = max(est.x_max, x)
    est.f_min = min(est.f_min, force)
    est.f_max = max(est.f_max, force)
    est.error = error
    if est.ready != 0.0:
        # Residual monitor, only once ready: before that the a-priori errors measure the distance
        # from the nominal wall, not the noise. A plain mean until 1/(1 − μ) samples.
        est.ready_count += 1.0
        weight = max(1.0 - mu, 1.0 / est.ready_count)
        est.error_var += weight * (error * error - est.error_var)
    elif (
        est.count >= cfg.min_samples
        and est.f_max - est.f_min >= cfg.min_force_spread
        and est.x_max - est.x_min >= cfg.min_position_spread
    ):
        est.ready = 1.0
    return True


@njit(cache=True, error_model="numpy")
def wall_estimator_values(est: np.void, cfg: np.void) -> tuple[float, float, float, bool]:
    """(K_e, B_e, x_e, ready): the estimate within the bounds, or the nominal wall if not ready."""
    if est.ready == 0.0:
        return est.k_nom, est.b_nom, est.xe_nom, False
    stiffness = _clip(est.theta[0], cfg.k_min, cfg.k_max)
    damping = _clip(est.theta[1], cfg.b_min, cfg.b_max)
    x_ref = est.x_ref
    span = cfg.position_range
    position = _clip(x_ref - est.theta[2] / stiffness, x_ref - span, x_ref + span)
    return stiffness, damping, position, True


@njit(cache=True, error_model="numpy")
def wall_estimator_stiffness_std(est: np.void) -> float:
    """Approximate standard deviation of K̂_e: √(P₀₀·σ̂²) with σ̂² the residual monitor.

    Only meaningful after the onset (P is the covariance per unit noise variance, and the
    residual monitor needs a few dozen samples); a diagnostic, not part of the ready test.
    """
    return np.sqrt(max(est.P[0], 0.0) * est.error_var)


@njit(cache=True, error_model="numpy")
def wall_estimator_run(
    est: np.void,
    cfg: np.void,
    x: np.ndarray,
    dx: np.ndarray,
    force: np.ndarray,
    in_contact: np.ndarray,
    out: np.ndarray,
) -> None:
    """Feed a whole trace (offline analysis, tests): ``out[k] = (K_e, B_e, x_e, ready)`` after
    sample k, with the forgetting factor of ``cfg``."""
    mu = cfg.forgetting
    for k in range(x.shape[0]):
        wall_estimator_update(est, cfg, x[k], dx[k], force[k], in_contact[k], mu)
        stiffness, damping, position, ready = wall_estimator_values(est, cfg)
        out[k, 0] = stiffness
        out[k, 1] = damping
        out[k, 2] = position
        out[k, 3] = 1.0 if ready else 0.0
