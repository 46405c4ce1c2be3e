"""Configuration of the controllers; every default is the paper's §5 unless marked *ours*.

A controller carries its own **nominal model** (``NominalModel``) and **environment model**
(``EnvironmentModel``), like a real controller: nothing here is ever read from the simulator.
``ControllerConfig.to_array()`` packs it for the numba kernel (layout: the ``C_*`` constants).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from envs.config import (
    check_bool,
    check_finite,
    check_non_negative,
    check_positive,
    check_range,
    check_vector,
)
from policies.rbf import RBFConfig
from policies.robust import RobustConfig
from policies.wall_estimator import N_WALL_CONFIG, WallEstimatorConfig


@dataclass(frozen=True)
class NominalModel:
    """The controller's model of the arm: §5's "parameters of robot for simulation"."""

    m1: float = 1.6
    m2: float = 3.3
    l1: float = 1.1
    l2: float = 0.9
    g: float = 9.8

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2"):
            check_positive(f"nominal.{name}", getattr(self, name))
        check_non_negative("nominal.g", self.g)


@dataclass(frozen=True)
class EnvironmentModel:
    """What ANNPFTIC assumes about the wall (§5 step 1): K_e, B_e (must be > 0), x_e."""

    stiffness: float = 2000.0
    damping: float = 5.0
    position: float = 1.0

    def __post_init__(self) -> None:
        check_positive("environment.stiffness", self.stiffness)
        check_positive("environment.damping", self.damping)
        check_finite("environment.position", self.position)


@dataclass(frozen=True)
class PIDImpedanceGains:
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


@dataclass(frozen=True)
class AFTICGains:
    """AFTIC (NOTES 15): impedance m, b (the paper's M, B, for a fair comparison) and the update
    rate η of Φ, bounded by η < b·T/m = 0.07 for stability; η = 0.02 is *ours* (tuned in that
    range, see docs/errata.md)."""

    m: float = 1.0
    b: float = 70.0
    eta: float = 0.02

    def __post_init__(self) -> None:
        check_positive("aftic.m", self.m)
        check_positive("aftic.b", self.b)
        check_non_negative("aftic.eta", self.eta)


@dataclass(frozen=True)
class InnerLoopGains:
    """Eq. (40)–(63): L_p, L_v, Λ, ρ (§5 step 5); ``boundary_layer`` ε for u_rss (0: as printed);
    ``use_nominal_model``: add Ĥ_0 = M̂q̈̂_v + Ĉq̇_v + Ĝ (*ours*; False is the printed structure)."""

    Lp: float = 1600.0
    Lv: float = 400.0
    Lambda: float = 5.0
    rho: float = 20.0
    boundary_layer: float = 0.0
    use_nominal_model: bool = True

    def __post_init__(self) -> None:
        for name in ("Lp", "Lv", "Lambda", "rho", "boundary_layer"):
            check_non_negative(f"inner.{name}", getattr(self, name))
        check_bool("inner.use_nominal_model", self.use_nominal_model)


@dataclass(frozen=True)
class AdaptationConfig:
    """Adaptive Jacobian (eq. 64, §5 step 3) and RBFNN (eq. 65, §5 step 4).

    ``theta0`` = [1, 1] as printed (NOTES 9: these equal the *true* link lengths; pass the nominal
    (1.1, 0.9) for a controller that does not know them). ``theta_bounds`` is the projection box
    (*ours*: [0.5, 1.5] m per link).
    """

    gamma_theta: float = 0.01
    theta0: tuple[float, float] = (1.0, 1.0)
    theta_bounds: tuple[float, float] = (0.5, 1.5)
    rbf: RBFConfig = field(default_factory=RBFConfig)

    def __post_init__(self) -> None:
        check_non_negative("adaptation.gamma_theta", self.gamma_theta)
        if self.theta_bounds is None:
            raise ValueError("adaptation.theta_bounds must be a (low, high) pair, got None")
        low, high = check_range("adaptation.theta_bounds", self.theta_bounds, positive=True)
        theta0 = check_vector("adaptation.theta0", self.theta0)
        if np.any(theta0 < low) or np.any(theta0 > high):
            raise ValueError("adaptation.theta0 must lie inside adaptation.theta_bounds")
        if not isinstance(self.rbf, RBFConfig):
            raise ValueError(f"adaptation.rbf must be an RBFConfig, got {self.rbf!r}")


@dataclass(frozen=True)
class ContactLogicConfig:
    """Free space ↔ contact switching and the smooth onset (NOTES 13, 14); all *ours*.

    - Engage when the filtered measured force (time constant ``detect_time_constant``) reaches
      ``engage_force`` while the path is within ``engage_margin`` of the assumed wall or beyond.
    - At engagement the desired force becomes F_d* = F_d + e(t − t0), a critically damped
      transient with rate ``onset_rate`` (1/s) that starts at the measured force with the slope
      the arm's approach implies, and never overshoots F_d. ``literal=True`` skips it: F_d is
      stepped and the outer-loop states start at zero, as printed.
    - Release when the path comes back out (x_d < x_e − ``release_margin`` and moving out); the
      command returns to X_d over ``release_time`` s (minimum-jerk, bumpless). Re-engagement
      needs the path to have left the ``engage_margin`` band first.
    - The force error is filtered by a first-order low-pass (``force_filter_frequency`` rad/s)
      before both outer loops; see ``policies.impedance`` for why the PID-like loop needs it.
    """

    engage_force: float = 2.0
    engage_margin: float = 0.05
    release_margin: float = 0.0
    release_time: float = 0.3
    onset_rate: float = 30.0
    detect_time_constant: float = 0.002
    force_filter_frequency: float = 50.0
    literal: bool = False

    def __post_init__(self) -> None:
        check_positive("contact.engage_force", self.engage_force)
        check_non_negative("contact.engage_margin", self.engage_margin)
        check_finite("contact.release_margin", self.release_margin)
        check_positive("contact.release_time", self.release_time)
        check_positive("contact.onset_rate", self.onset_rate)
        check_non_negative("contact.detect_time_constant", self.detect_time_constant)
        check_positive("contact.force_filter_frequency", self.force_filter_frequency)
        check_bool("contact.literal", self.literal)


@dataclass(frozen=True)
class EnvironmentEstimation:
    """ANNPFTIC with an online wall estimator (*ours*, beyond the paper; ``annpftic-ee``).

    While in contact, ``estimator`` (RLS with directional forgetting, ``policies.wall_estimator``)
    identifies K_e and x_e. Once it is ready its values replace the assumed ones in the
    environment inverse X_f, blended in with time constant ``blend_time`` (s) so X_f moves
    smoothly. With ``schedule_gains`` the PID-like gains are rescaled by c = K_e,assumed/K̂_e
    (K_p, K_i by c; K_d by min(1, c)) so the force loop keeps its designed gain and phase margin:
    the loop gain of G(s)(K_e + B_e s) is proportional to K_e in its middle band.
    """

    estimator: WallEstimatorConfig = field(default_factory=WallEstimatorConfig)
    blend_time: float = 0.03
    schedule_gains: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.estimator, WallEstimatorConfig):
            raise ValueError(
                f"estimation.estimator must be a WallEstimatorConfig, got {self.estimator!r}"
            )
        check_non_negative("estimation.blend_time", self.blend_time)
        check_bool("estimation.schedule_gains", self.schedule_gains)


OUTER_PID_IMPEDANCE = 0
OUTER_AFTIC = 1

# Layout of the packed configuration vector.
(
    C_DT,
    C_OUTER,
    C_LITERAL,
    C_MODEL_USE,
    C_M1,
    C_M2,
    C_L1,
    C_L2,
    C_G,
    C_KE,
    C_BE,
    C_XE,
    C_IMP_M,
    C_IMP_B,
    C_IMP_K,
    C_KP,
    C_KI,
    C_KD,
    C_AF_M,
    C_AF_B,
    C_AF_ETA,
    C_WF,
    C_ONSET_RATE,
    C_ENGAGE_FORCE,
    C_ENGAGE_MARGIN,
    C_RELEASE_MARGIN,
    C_RELEASE_TIME,
    C_DETECT_TAU,
    C_LP,
    C_LV,
    C_LAM,
    C_RHO,
    C_BL,
    C_GAMMA_THETA,
    C_THETA_LO,
    C_THETA_HI,
    C_THETA0_1,
    C_THETA0_2,
    C_GAMMA_W,
    C_USE_ESTIMATOR,
    C_BLEND_TIME,
    C_SCHEDULE_GAINS,
    C_ROBUST,  # 1.0: annpftic-robust (``RobustConfig``); the C_R_* slots below are its tuning
    C_R_SCHEDULE_EXP,
    C_R_SCHEDULE_EXP_I,
    C_R_ESTIMATOR_DELAY,
    C_R_THETA_FREEZE,
    C_R_THETA_CONTACT,
    C_R_APPROACH_BAND,
    C_R_APPROACH_SPEED,
    C_R_APPROACH_DECEL,
    C_R_FEEDTHROUGH_FILTER,
    C_ESTIMATOR,  # first of the N_WALL_CONFIG entries of the wall estimator's configuration
) = range(53)
N_CONFIG = C_ESTIMATOR + N_WALL_CONFIG


@dataclass(frozen=True)
class ControllerConfig:
    """A whole controller: outer loop (PID impedance or AFTIC), the shared inner loop, models."""

    outer: PIDImpedanceGains | AFTICGains = field(default_factory=PIDImpedanceGains)
    inner: InnerLoopGains = field(default_factory=InnerLoopGains)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    contact: ContactLogicConfig = field(default_factory=ContactLogicConfig)
    nominal: NominalModel = field(default_factory=NominalModel)
    environment: EnvironmentModel = field(default_factory=EnvironmentModel)
    estimation: EnvironmentEstimation | None = None
    robust: RobustConfig | None = None
    dt: float = 0.001

    def __post_init__(self) -> None:
        expected = {
            "outer": (PIDImpedanceGains, AFTICGains),
            "inner": InnerLoopGains,
            "adaptation": AdaptationConfig,
            "contact": ContactLogicConfig,
            "nominal": NominalModel,
            "environment": EnvironmentModel,
            "estimation": (EnvironmentEstimation, type(None)),
            "robust": (RobustConfig, type(None)),
        }
        for name, kind in expected.items():
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} has the wrong type: {type(getattr(self, name)).__name__}")
        check_positive("dt", self.dt)
        if self.robust is not None:
            if self.estimation is not None:
                raise ValueError("robust and estimation are exclusive (robust has its estimator)")
            if not isinstance(self.outer, PIDImpedanceGains) or self.outer.Ki <= 0.0:
                raise ValueError("robust needs the PID-impedance outer loop with impedance.Ki > 0")

    def replace(self, **changes: object) -> ControllerConfig:
        """A copy with some top-level fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def to_array(self) -> np.ndarray:
        """The packed vector read by ``policies.controller`` (layout: the ``C_*`` constants)."""
        c = np.zeros(N_CONFIG)
        c[C_DT] = self.dt
        c[C_LITERAL] = float(self.contact.literal)
        n = self.nominal
        c[C_MODEL_USE : C_G + 1] = [
            float(self.inner.use_nominal_model),
            n.m1,
            n.m2,
            n.l1,
            n.l2,
            n.g,
        ]
        e = self.environment
        c[C_KE], c[C_BE], c[C_XE] = e.stiffness, e.damping, e.position
        if isinstance(self.outer, PIDImpedanceGains):
            c[C_OUTER] = OUTER_PID_IMPEDANCE
            o = self.outer
            c[C_IMP_M : C_KD + 1] = [o.M, o.B, o.K, o.Kp, o.Ki, o.Kd]
        else:
            c[C_OUTER] = OUTER_AFTIC
            c[C_AF_M], c[C_AF_B], c[C_AF_ETA] = self.outer.m, self.outer.b, self.outer.eta
        k = self.contact
        c[C_WF] = k.force_filter_frequency
        c[C_ONSET_RATE] = k.onset_rate
        c[C_ENGAGE_FORCE], c[C_ENGAGE_MARGIN] = k.engage_force, k.engage_margin
        c[C_RELEASE_MARGIN], c[C_RELEASE_TIME] = k.release_margin, k.release_time
        c[C_DETECT_TAU] = k.detect_time_constant
        i = self.inner
        c[C_LP], c[C_LV], c[C_LAM], c[C_RHO], c[C_BL] = (
            i.Lp,
            i.Lv,
            i.Lambda,
            i.rho,
            i.boundary_layer,
        )
        a = self.adaptation
        c[C_GAMMA_THETA] = a.gamma_theta
        c[C_THETA_LO], c[C_THETA_HI] = a.theta_bounds
        c[C_THETA0_1], c[C_THETA0_2] = a.theta0
        c[C_GAMMA_W] = a.rbf.learning_rate
        if self.estimation is not None:
            if not isinstance(self.outer, PIDImpedanceGains):
                raise ValueError("estimation needs the PID-impedance outer loop (ANNPFTIC)")
            c[C_USE_ESTIMATOR] = 1.0
            c[C_BLEND_TIME] = self.estimation.blend_time
            c[C_SCHEDULE_GAINS] = float(self.estimation.schedule_gains)
            c[C_ESTIMATOR:] = self.estimation.estimator.to_array()
        if self.robust is not None:
            r = self.robust
            c[C_USE_ESTIMATOR] = c[C_ROBUST] = 1.0
            c[C_BLEND_TIME] = r.blend_time
            c[C_R_SCHEDULE_EXP] = r.schedule_exponent
            c[C_R_SCHEDULE_EXP_I] = r.integral_schedule_exponent
            c[C_R_ESTIMATOR_DELAY] = r.estimator_delay
            c[C_R_THETA_FREEZE] = r.theta_freeze_time
            c[C_R_THETA_CONTACT] = r.theta_contact_gain
            c[C_R_APPROACH_BAND] = r.approach_band
            c[C_R_APPROACH_SPEED] = r.approach_speed
            c[C_R_APPROACH_DECEL] = r.approach_deceleration
            c[C_R_FEEDTHROUGH_FILTER] = r.feedthrough_filter_frequency
            c[C_ESTIMATOR:] = r.estimator.to_array()
        return c
