"""Configuration of the Panda's controllers: the n-joint inner loop, its adaptation and the task
geometry it knows; the outer loop and contact logic are the two-link arm's ``ControllerConfig``
along the surface normal (``docs/panda-controllers.md``). Gains marked *ours* were tuned on our
own scenarios (``docs/panda-controllers.md``), never on the ``panda`` evaluation group."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from forcetrack.envs.checks import check_bool, check_non_negative, check_positive
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.rbf import RBFConfig


@dataclass(frozen=True)
class PandaInnerGains:
    """Eq. (58) for n joints (*ours*): L_p (N/m), L_v (N·s/m), Λ (1/s) along the position;
    L_o (N·m/rad), L_ω (N·m·s/rad), Λ_o (1/s) on the orientation; the posture gain k_0 (1/s), the
    joint damping k_r (1/s, applied as M̂k_r r_q), ρ (N·m) with its boundary layer ε (rad/s),
    the right inverse's
    damping λ², the bound on the outer loop's Ẍ_c along the normal (m/s²) and whether Ĥ_0 (the
    nominal model) is used."""

    Lp: float = 2000.0
    Lv: float = 60.0
    Lambda: float = 20.0
    Lo: float = 60.0
    Lw: float = 2.0
    Lambda_o: float = 20.0
    posture_gain: float = 2.0
    Kr: float = 20.0
    rho: float = 0.5
    boundary_layer: float = 0.5
    damping: float = 1e-6
    max_normal_acceleration: float = 20.0
    use_nominal_model: bool = True

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "use_nominal_model":
                check_bool(f"inner.{f.name}", self.use_nominal_model)
            elif f.name == "damping":
                check_positive("inner.damping", self.damping)
            else:
                check_non_negative(f"inner.{f.name}", getattr(self, f.name))


@dataclass(frozen=True)
class PandaAdaptation:
    """θ̂'s law (64) (Γ_θ, the projection box θ_nominal ± ``theta_margin`` m) and the RBF
    network (eq. 65) over χ = (q, q̇, q̇_v, q̈_v, θ̂) ∈ ℝ³⁵ with §5's centres and width."""

    gamma_theta: float = 0.01
    theta_margin: float = 0.02
    rbf: RBFConfig = field(default_factory=lambda: RBFConfig(learning_rate=2.0))

    def __post_init__(self) -> None:
        check_non_negative("adaptation.gamma_theta", self.gamma_theta)
        check_non_negative("adaptation.theta_margin", self.theta_margin)
        if not isinstance(self.rbf, RBFConfig):
            raise ValueError(f"adaptation.rbf must be an RBFConfig, got {self.rbf!r}")


@dataclass(frozen=True)
class PandaGeometry:
    """What the controller knows of the task (``envs.panda.task.PandaTask``) and the tool: the
    home configuration (the posture), the desired tool rotation, the base position, the tool
    length (nominal) and the surface normal n (the depth coordinate is −n·x)."""

    q_home: tuple[float, ...]
    r_des: tuple[tuple[float, ...], ...]
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_length: float = 0.1
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if np.shape(self.q_home) != (7,) or not np.isfinite(self.q_home).all():
            raise ValueError(f"geometry.q_home must be 7 finite angles, got {self.q_home!r}")
        if np.shape(self.r_des) != (3, 3) or not np.allclose(
            np.asarray(self.r_des) @ np.asarray(self.r_des).T, np.eye(3), atol=1e-9
        ):
            raise ValueError("geometry.r_des must be a 3×3 rotation matrix")
        check_non_negative("geometry.tool_length", self.tool_length)
        if not np.isclose(np.linalg.norm(self.normal), 1.0):
            raise ValueError(f"geometry.normal must be a unit vector, got {self.normal!r}")


@dataclass(frozen=True)
class PandaControllerConfig:
    """A whole Panda controller: ``normal`` is the two-link ``ControllerConfig`` whose outer loop,
    contact logic, assumed surface (``environment.position`` = the depth −n·x of the assumed
    surface) and robust components act along the normal; the rest is the n-joint inner loop."""

    normal: ControllerConfig
    geometry: PandaGeometry
    inner: PandaInnerGains = field(default_factory=PandaInnerGains)
    adaptation: PandaAdaptation = field(default_factory=PandaAdaptation)

    def __post_init__(self) -> None:
        for name, kind in (
            ("normal", ControllerConfig),
            ("geometry", PandaGeometry),
            ("inner", PandaInnerGains),
            ("adaptation", PandaAdaptation),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} has the wrong type: {type(getattr(self, name)).__name__}")
        if self.normal.environment.privileged:
            raise ValueError("normal.environment.privileged: the Panda's bound is panda-osc-oracle")

    def replace(self, **changes: object) -> PandaControllerConfig:
        return dataclasses.replace(self, **changes)
