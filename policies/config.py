"""Configuration of the controllers; every default is the paper's §5 unless marked *ours*.

A controller carries its own **nominal model** (``NominalModel``) and **environment model**
(``EnvironmentModel``), like a real controller: nothing here is ever read from the simulator.
``policies.model.build_model`` packs it into the kernels' configuration record.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from forcetrack.envs.checks import (
    check_bool,
    check_finite,
    check_non_negative,
    check_positive,
    check_range,
    check_vector,
)
from forcetrack.policies.outer_gains import OuterGains
from forcetrack.policies.outer_pid import PIDImpedanceGains
from forcetrack.policies.rbf import RBFConfig
from forcetrack.policies.robust import RobustConfig
from forcetrack.policies.wall_estimator import WallEstimatorConfig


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
    """What ANNPFTIC assumes about the wall (§5 step 1): K_e, B_e (must be > 0), x_e.

    ``privileged=True`` (PRIVILEGED, a bound, not a deployable controller): in contact the wall
    the outer loop inverts is, at every step, the *true* local wall read from the privileged
    observation (``envs.privileged``: K_e(y), x_e(t), ẋ_e(t); B_e stays ``damping``) instead of
    ``stiffness``/``position`` or an estimate; the policy then takes (22,) observations. With
    ``RobustConfig`` this is ``annpftic-oracle``, and the true K_e enters through robust's
    transfer (a drop at once, a rise with ``blend_time``, bumpless; component
    ``privileged_transfer``) while x_e(t), ẋ_e(t) enter directly.
    """

    stiffness: float = 2000.0
    damping: float = 5.0
    position: float = 1.0
    privileged: bool = False

    def __post_init__(self) -> None:
        check_positive("environment.stiffness", self.stiffness)
        check_positive("environment.damping", self.damping)
        check_finite("environment.position", self.position)
        check_bool("environment.privileged", self.privileged)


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

    ``theta0`` = [1, 1] as printed (errata D6: these equal the *true* link lengths; pass the nominal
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
    """Free space ↔ contact switching and the smooth onset (errata D2, D3); all *ours*.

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


@dataclass(frozen=True)
class ControllerConfig:
    """A whole controller: an outer loop (its gains' type picks it: PID impedance, AFTIC,
    admittance), the shared inner loop, the contact logic and the controller's models."""

    outer: OuterGains = field(default_factory=PIDImpedanceGains)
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
            "outer": OuterGains,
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
