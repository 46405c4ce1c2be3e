"""Validated configuration objects of the simulated plant; the defaults are the paper's §5.

These describe the *true* plant. Controllers never read them: they carry their own nominal model
(``policies.NominalModel``), as a real controller would.

Every invalid value raises ``ValueError`` naming the field, at construction time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

# Layout of the flat parameter vector the numba kernels read (one row per arm in a batch).
P_M1, P_M2, P_L1, P_L2, P_G = 0, 1, 2, 3, 4
P_KE, P_BE, P_XE = 5, 6, 7
P_FRICTION, P_DISTURBANCE = 8, 9  # effective scales: 0 when switched off
P_NOISE = 10  # force-sensor noise standard deviation, N
N_PLANT_PARAMS = 11


def _is_real_scalar(value: object) -> bool:
    # A bool is an int to Python and a string converts with float(): both are almost always a
    # mistake (dt=True is 1 s, m1='2' a typo), so only genuine numbers pass.
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name`` if it is not a finite
    real number (bools, strings and complex numbers are refused, not converted)."""
    if not _is_real_scalar(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def check_positive(name: str, value: float) -> float:
    """``value`` as a float; ``ValueError`` naming ``name`` unless it is finite and > 0."""
    number = check_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return number


def check_non_negative(name: str, value: float) -> float:
    """``value`` as a float; ``ValueError`` naming ``name`` unless it is finite and ≥ 0."""
    number = check_finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return number


def check_positive_int(name: str, value: object) -> int:
    """``value`` as an int; ``ValueError`` naming ``name`` unless an integer ≥ 1 (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array; ``ValueError`` naming ``name`` unless its entries are real
    numbers (ints or floats: strings, bools, complex and objects are refused, not converted)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got dtype {array.dtype}: {value!r}")
    return array.astype(np.float64, copy=False)


def check_vector(name: str, value: object, size: int = 2) -> np.ndarray:
    """Return ``value`` as a finite float64 vector of ``size`` entries, or raise ``ValueError``."""
    array = check_real_array(name, value)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array.copy()


def check_mapping(name: str, value: object) -> dict:
    """``None`` as ``{}``, a mapping as a new dict; ``ValueError`` naming ``name`` otherwise."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict or None, got {value!r}")
    return dict(value)


def check_bool(name: str, value: object) -> bool:
    """Return ``value`` if it is a bool (numpy bools included), else raise ``ValueError``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class ArmParams:
    """Masses (kg), link lengths (m) and gravity (m/s²) of the two-link arm.

    Defaults are the *actual* parameters of §5: m1 = 2, m2 = 3, l1 = l2 = 1, g = 9.8.
    """

    m1: float = 2.0
    m2: float = 3.0
    l1: float = 1.0
    l2: float = 1.0
    g: float = 9.8

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        object.__setattr__(self, "g", check_non_negative("g", self.g))


@dataclass(frozen=True)
class WallParams:
    """The wall of eq. (20): stiffness K_e (N/m), damping B_e (N·s/m), position x_e (m).

    Defaults are §5's K_e = 2000, B_e = 5, x_e = 1.
    """

    stiffness: float = 2000.0
    damping: float = 5.0
    position: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", check_positive("wall_stiffness", self.stiffness))
        object.__setattr__(self, "damping", check_non_negative("wall_damping", self.damping))
        object.__setattr__(self, "position", check_finite("wall_position", self.position))


@dataclass(frozen=True)
class PlantParams:
    """Everything that defines the true plant: arm, wall, friction, disturbance, sensor noise.

    - ``friction`` / ``friction_scale``: the joint friction of §5, switched and scaled.
    - ``disturbance`` / ``disturbance_scale``: the disturbance torque of §5, switched and scaled.
    - ``force_noise_std``: standard deviation (N) of white Gaussian noise on each component of the
      measured contact force; 0 (a perfect sensor, as in the paper) by default.
    """

    arm: ArmParams = field(default_factory=ArmParams)
    wall: WallParams = field(default_factory=WallParams)
    friction: bool = True
    friction_scale: float = 1.0
    disturbance: bool = True
    disturbance_scale: float = 1.0
    force_noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmParams):
            raise ValueError(f"arm must be an ArmParams, got {self.arm!r}")
        if not isinstance(self.wall, WallParams):
            raise ValueError(f"wall must be a WallParams, got {self.wall!r}")
        object.__setattr__(self, "friction", check_bool("friction", self.friction))
        object.__setattr__(self, "disturbance", check_bool("disturbance", self.disturbance))
        for name in ("friction_scale", "disturbance_scale", "force_noise_std"):
            object.__setattr__(self, name, check_non_negative(name, getattr(self, name)))

    def to_array(self, out: np.ndarray | None = None) -> np.ndarray:
        """The flat parameter vector read by the numba kernels (layout: the ``P_*`` constants)."""
        p = np.empty(N_PLANT_PARAMS) if out is None else out
        p[P_M1], p[P_M2], p[P_L1], p[P_L2], p[P_G] = (
            self.arm.m1,
            self.arm.m2,
            self.arm.l1,
            self.arm.l2,
            self.arm.g,
        )
        p[P_KE], p[P_BE], p[P_XE] = self.wall.stiffness, self.wall.damping, self.wall.position
        p[P_FRICTION] = self.friction_scale if self.friction else 0.0
        p[P_DISTURBANCE] = self.disturbance_scale if self.disturbance else 0.0
        p[P_NOISE] = self.force_noise_std
        return p


def check_range(name: str, value: object, positive: bool = False) -> tuple[float, float] | None:
    """``None``, or ``value`` as a finite ``(low, high)`` pair with low ≤ high (> 0 if positive)."""
    if value is None:
        return None
    try:
        low, high = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be None or a (low, high) pair, got {value!r}") from None
    check = check_positive if positive else check_finite
    low, high = check(f"{name}[0]", low), check(f"{name}[1]", high)
    if low > high:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return low, high


@dataclass(frozen=True)
class RandomizationConfig:
    """Optional domain randomization, drawn at every ``reset`` from the env's ``np_random``.

    Each field is ``None`` (not randomized) or an absolute ``(low, high)`` range:

    - ``wall_stiffness`` (N/m): drawn log-uniformly (stiffness spans decades);
    - ``wall_position`` (m), ``m1``, ``m2`` (kg), ``friction_scale``, ``force_noise_std`` (N),
      ``disturbance_scale``: drawn uniformly.

    Explicit ``reset(options=...)`` overrides win over randomized values.
    """

    wall_stiffness: tuple[float, float] | None = None
    wall_position: tuple[float, float] | None = None
    m1: tuple[float, float] | None = None
    m2: tuple[float, float] | None = None
    friction_scale: tuple[float, float] | None = None
    force_noise_std: tuple[float, float] | None = None
    disturbance_scale: tuple[float, float] | None = None  # last: earlier fields' draws unchanged

    def __post_init__(self) -> None:
        positive = {"wall_stiffness", "m1", "m2"}
        for f in fields(self):
            value = check_range(f.name, getattr(self, f.name), positive=f.name in positive)
            if value is not None and f.name in (
                "friction_scale",
                "force_noise_std",
                "disturbance_scale",
            ):
                check_non_negative(f"{f.name}[0]", value[0])
            object.__setattr__(self, f.name, value)

    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw one set of overrides (keys as in ``reset(options=...)``) from ``rng``."""
        draws: dict[str, float] = {}
        for f in fields(self):
            bounds = getattr(self, f.name)
            if bounds is None:
                continue
            low, high = bounds
            if f.name == "wall_stiffness":
                draws[f.name] = float(np.exp(rng.uniform(np.log(low), np.log(high))))
            else:
                draws[f.name] = float(rng.uniform(low, high))
        return draws


@dataclass(frozen=True)
class RewardWeights:
    """Weights and normalizing scales of the reward terms (see ``TwoLinkWallEnv``'s docstring).

    r = −( force·((F_x − F_d,x)/force_scale)²   while in contact
         + position·((x − x_d)/position_scale)²   while not in contact
         + position·((y − y_d)/position_scale)²   always
         + effort·(‖τ‖/torque_scale)² )
    """

    force: float = 1.0
    position: float = 1.0
    effort: float = 1e-3
    force_scale: float = 10.0
    position_scale: float = 0.01
    torque_scale: float = 100.0

    def __post_init__(self) -> None:
        for name in ("force", "position", "effort"):
            object.__setattr__(
                self, name, check_non_negative(f"reward.{name}", getattr(self, name))
            )
        for name in ("force_scale", "position_scale", "torque_scale"):
            object.__setattr__(self, name, check_positive(f"reward.{name}", getattr(self, name)))

    def to_array(self) -> np.ndarray:
        """``[w_force/s_F², w_pos/s_x², w_effort/s_τ²]``: the kernel's pre-divided weights."""
        return np.array(
            [
                self.force / self.force_scale**2,
                self.position / self.position_scale**2,
                self.effort / self.torque_scale**2,
            ]
        )


# The walls a residual agent is trained on by default and the suite's ``randomized`` scenario:
# stiffness log-uniform over 500…20000 N/m, position 1 m ± 2 cm. Defined here, the lowest layer
# that needs it, so the residual env (``policies``) and the suite (``train``) share one home.
SUITE_RANDOMIZATION = RandomizationConfig(
    wall_stiffness=(500.0, 20000.0), wall_position=(0.98, 1.02)
)
