"""Changing surfaces as values, their closeness rule, and a training distribution over them.

The residual envs draw each episode's surface from an *episode sampler* (their
``episode_sampler`` keyword: a plain-data object with ``sample(rng) -> reset options``), so the
distribution lives here, below the envs that draw from it; study v3's splits
(``train.splits_v3``) use these definitions and hold the values of its sets.

- ``SurfaceValues``: what defines a changing surface (a stiffness change along the path, a motion
  along the normal, friction, the wall's offset); ``options_surface_values`` reads them from
  reset options;
- ``surfaces_close``: the disjointness rule — two surfaces are close when they share a component
  and every shared component is within its tolerance after the episode variation
  (``SurfaceVariation``);
- ``SurfaceDistribution``: a mixture of static walls and changing surfaces, redrawn while close
  to any excluded surface;
- ``SurfaceSampler``: a distribution and the surfaces it must stay away from, as an episode
  sampler whose every draw sets the same keys (the vector env resets rows with one option list
  per key).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Protocol

import numpy as np

from forcetrack.envs.config import PLANT_DEFAULTS

NOMINAL_WALL = PLANT_DEFAULTS["wall_position"]  # m: where the controllers assume the wall
VARIATION_KEY_V3 = 23  # the variation's own stream: SeedSequence((KEY, crc32(name), seed))
CHANGE_SHIFT_V3 = 0.02  # m: the variation moves a change by up to this much either way

# Tolerances of the disjointness rule (per component shared by two surfaces, after variation).
STIFFNESS_TOLERANCE = 0.10  # relative, each stiffness of a change
AMPLITUDE_TOLERANCE = 0.15  # relative
FREQUENCY_TOLERANCE = 0.10  # relative
FRICTION_TOLERANCE = 0.10  # relative
# The surface components a draw may leave out, at the plant's defaults (a still, frictionless
# wall of uniform stiffness): a ``SurfaceSampler`` sets them all in every draw.
COMPONENT_DEFAULTS = {
    key: PLANT_DEFAULTS[key] for key in ("wall_stiffness_profile", "wall_motion", "wall_friction")
}


class NamedScenario(Protocol):
    """What a variation needs of a scenario (``train.scenarios.Scenario`` is one)."""

    name: str
    options: Mapping[str, Any]


@dataclass(frozen=True)
class SurfaceVariation:
    """What each episode seed draws around its scenario (uniform): initial joints ± ``joints``
    rad; every stiffness (the wall's and each breakpoint of a change) × [1 − s, 1 + s], each its
    own factor; the change moved along y by ± ``change_shift``; the wall ± ``position`` m; the
    motion's amplitude × [1 ± ``amplitude``], frequency × [1 ± ``frequency``], phase in [0, 2π);
    μ ± ``friction``; the sensor noise σ at least ``min_noise_std`` N."""

    joints: float = 0.02
    stiffness: float = 0.03
    change_shift: float = CHANGE_SHIFT_V3
    position: float = 0.001
    amplitude: float = 0.05
    frequency: float = 0.03
    friction: float = 0.01
    min_noise_std: float = 0.05

    def rng(self, scenario: NamedScenario, seed: int) -> np.random.Generator:
        """The stream of one (scenario, seed): keyed on the name, so scenarios never share it."""
        return np.random.default_rng((VARIATION_KEY_V3, zlib.crc32(scenario.name.encode()), seed))

    def options(self, scenario: NamedScenario, seed: int) -> dict[str, Any]:
        """The reset options of ``scenario``'s episode ``seed``."""
        from forcetrack.envs.two_link_wall import DEFAULT_Q0

        rng, o = self.rng(scenario, seed), dict(scenario.options)
        s = self.stiffness
        o["q0"] = tuple(
            float(v) for v in np.add(DEFAULT_Q0, rng.uniform(-self.joints, self.joints, 2))
        )
        o["wall_stiffness"] = float(o["wall_stiffness"] * rng.uniform(1 - s, 1 + s))
        o["wall_position"] = float(o["wall_position"] + rng.uniform(-self.position, self.position))
        if o.get("wall_stiffness_profile") is not None:
            shift = rng.uniform(-self.change_shift, self.change_shift)
            o["wall_stiffness_profile"] = tuple(
                (float(y + shift), float(k * rng.uniform(1 - s, 1 + s)))
                for y, k in o["wall_stiffness_profile"]
            )
        if o.get("wall_motion") is not None:
            a, f, _ = o["wall_motion"]
            o["wall_motion"] = (
                float(a * rng.uniform(1 - self.amplitude, 1 + self.amplitude)),
                float(f * rng.uniform(1 - self.frequency, 1 + self.frequency)),
                float(rng.uniform(0.0, 2.0 * math.pi)),
            )
        if o.get("wall_friction", 0.0) > 0.0:
            mu = o["wall_friction"]
            o["wall_friction"] = float(mu + rng.uniform(-self.friction, self.friction))
        o["force_noise_std"] = max(float(o.get("force_noise_std", 0.0)), self.min_noise_std)
        return o


SURFACE_VARIATION = SurfaceVariation()


@dataclass(frozen=True)
class SurfaceValues:
    """The values that define a changing surface, compared by ``surfaces_close``: a change
    (K before, K after) along the path, a motion (A m, f Hz) along the normal, a friction μ,
    and the wall's offset from where the controllers assume it (m)."""

    offset: float
    change: tuple[float, float] | None = None
    motion: tuple[float, float] | None = None
    friction: float = 0.0

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SurfaceValues:
        """From ``asdict``'s mapping (JSON: pairs as lists)."""
        pair = lambda v: None if v is None else (float(v[0]), float(v[1]))  # noqa: E731
        return cls(float(data["offset"]), pair(data.get("change")), pair(data.get("motion")),
                   float(data.get("friction", 0.0)))  # fmt: skip


def options_surface_values(options: Mapping[str, Any]) -> SurfaceValues:
    """The surface of an episode's reset options (``wall_position``, ``wall_stiffness_profile``,
    ``wall_motion``, ``wall_friction``; the plant's defaults where absent)."""
    change = None
    if (profile := options.get("wall_stiffness_profile")) is not None:
        ordered = sorted(profile)  # by y: the tool meets the highest y first
        change = (float(ordered[-1][1]), float(ordered[0][1]))
    motion = options.get("wall_motion")
    return SurfaceValues(
        offset=float(options.get("wall_position", NOMINAL_WALL)) - NOMINAL_WALL,
        change=change,
        motion=None if motion is None or motion[0] == 0.0 else (float(motion[0]), float(motion[1])),
        friction=float(options.get("wall_friction", 0.0)),
    )


def _near(a: float, b: float, relative: float, variation: float) -> bool:
    """Whether ``a`` varied by ± ``variation`` (relative) lies within ``relative`` of ``b``."""
    return a * (1 - variation) <= b * (1 + relative) and a * (1 + variation) >= b * (1 - relative)


def surfaces_close(
    test: SurfaceValues, fixed: SurfaceValues, variation: SurfaceVariation = SURFACE_VARIATION
) -> bool:
    """Whether a test surface (any of its episodes' variations) is within the tolerance of a fixed
    one: at least one component (change, motion, friction) in both, and every component in both
    near. The offset is not compared: a known change at another offset is not a new surface
    (the estimator finds the offset within a few hundred ms). Conservative: a test change with
    motion is close to a fixed change alone with the same stiffnesses."""
    shared = []
    if test.change is not None and fixed.change is not None:
        shared.append(
            all(
                _near(k, kf, STIFFNESS_TOLERANCE, variation.stiffness)
                for k, kf in zip(test.change, fixed.change, strict=True)
            )
        )
    if test.motion is not None and fixed.motion is not None:
        (a, f), (af, ff) = test.motion, fixed.motion
        shared.append(
            _near(a, af, AMPLITUDE_TOLERANCE, variation.amplitude)
            and _near(f, ff, FREQUENCY_TOLERANCE, variation.frequency)
        )
    if test.friction > 0.0 and fixed.friction > 0.0:
        limit = FRICTION_TOLERANCE * fixed.friction + variation.friction
        shared.append(abs(test.friction - fixed.friction) <= limit)
    return bool(shared) and all(shared)


@dataclass(frozen=True)
class SurfaceDistribution:
    """A training distribution of surfaces: each episode is a static wall or a changing surface.

    Kinds (probabilities ``weights``): static, change, motion, friction, combined (a change and
    a motion, with friction half the time). Stiffness log-uniform over ``stiffness``; a change
    multiplies it by a log-uniform factor within ``change_ratio`` either way (clipped to the
    stiffness range), over ``width`` m centred in ``change_y``; motion amplitude uniform over
    ``amplitude`` m, frequency log-uniform over ``frequency`` Hz, phase uniform; μ uniform; noise
    σ uniform over ``noise`` N; offset uniform; Case 1 or 2.
    Draws within the tolerance of an ``exclude`` surface are redrawn."""

    weights: tuple[float, ...] = (0.2, 0.25, 0.2, 0.1, 0.25)
    stiffness: tuple[float, float] = (300.0, 30_000.0)
    change_ratio: float = 10.0
    width: tuple[float, float] = (0.01, 0.06)
    change_y: tuple[float, float] = (0.0, 0.4)
    amplitude: tuple[float, float] = (0.0005, 0.006)
    frequency: tuple[float, float] = (0.1, 3.0)
    friction: tuple[float, float] = (0.05, 0.7)
    noise: tuple[float, float] = (0.0, 0.6)
    offset: tuple[float, float] = (-0.02, 0.02)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SurfaceDistribution:
        """From ``asdict``'s mapping (JSON: tuples as lists); unknown keys are refused."""
        known = {f.name for f in fields(cls)}
        if unknown := set(data) - known:
            raise ValueError(f"unknown SurfaceDistribution field(s) {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's reset options (no exclusion)."""
        kind = rng.choice(len(self.weights), p=np.divide(self.weights, sum(self.weights)))
        log_k = np.log(self.stiffness)
        k = float(np.exp(rng.uniform(*log_k)))
        options: dict[str, Any] = {
            "wall_stiffness": k,
            "wall_position": float(NOMINAL_WALL + rng.uniform(*self.offset)),
            "case": int(rng.integers(1, 3)),
            "force_noise_std": float(rng.uniform(*self.noise)),
        }
        if kind in (1, 4):
            ratio = float(np.exp(rng.uniform(-1.0, 1.0) * np.log(self.change_ratio)))
            after = float(np.clip(k * ratio, *self.stiffness))
            y, half = rng.uniform(*self.change_y), rng.uniform(*self.width) / 2.0
            options["wall_stiffness_profile"] = ((float(y - half), after), (float(y + half), k))
        if kind in (2, 4):
            a = float(rng.uniform(*self.amplitude))
            f = float(np.exp(rng.uniform(*np.log(self.frequency))))
            options["wall_motion"] = (a, f, float(rng.uniform(0.0, 2.0 * math.pi)))
        if kind == 3 or (kind == 4 and rng.uniform() < 0.5):
            options["wall_friction"] = float(rng.uniform(*self.friction))
        return options

    def sample(
        self, rng: np.random.Generator, exclude: Iterable[SurfaceValues] = ()
    ) -> dict[str, Any]:
        """One episode's reset options, redrawn while within the tolerance of ``exclude``."""
        excluded = tuple(exclude)
        while True:
            options = self.draw(rng)
            values = options_surface_values(options)
            if not any(surfaces_close(values, fixed) for fixed in excluded):
                return options


@dataclass(frozen=True)
class SurfaceSampler:
    """An episode sampler (the residual envs' ``episode_sampler``): each episode's reset options
    drawn from ``distribution``, away from every ``exclude`` surface, with every component key
    set (``COMPONENT_DEFAULTS`` where the draw has none). Plain data: ``to_dict`` is its JSON
    record and ``from_dict`` rebuilds it."""

    distribution: SurfaceDistribution = SurfaceDistribution()
    exclude: tuple[SurfaceValues, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.distribution, SurfaceDistribution):
            raise ValueError(
                f"distribution must be a SurfaceDistribution, got {self.distribution!r}"
            )
        object.__setattr__(self, "exclude", tuple(self.exclude))
        if not all(isinstance(s, SurfaceValues) for s in self.exclude):
            raise ValueError("exclude must hold SurfaceValues")

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's reset options (the same keys every time)."""
        return {**COMPONENT_DEFAULTS, **self.distribution.sample(rng, self.exclude)}

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "surface", **asdict(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SurfaceSampler:
        data = dict(data)
        if data.pop("kind", "surface") != "surface":
            raise ValueError(f"episode_sampler kind must be 'surface', got {data!r}")
        if unknown := set(data) - {"distribution", "exclude"}:
            raise ValueError(f"unknown episode_sampler field(s) {sorted(unknown)}")
        return cls(
            SurfaceDistribution.from_dict(data.get("distribution", {})),
            tuple(SurfaceValues.from_dict(s) for s in data.get("exclude", ())),
        )


# The generator of an env row's episode draws: its own stream of the row's seed (the plant's
# generator is seeded with the seed itself), so the surface draws share nothing with the noise.
EPISODE_SAMPLER_KEY = 29


def episode_generator(seed: int | None) -> np.random.Generator:
    """A row's episode-sampler generator for reset seed ``seed`` (fresh entropy for None)."""
    return np.random.default_rng(None if seed is None else (EPISODE_SAMPLER_KEY, int(seed)))


def check_episode_sampler(value: Any) -> Any:
    """The residual envs' ``episode_sampler`` keyword: None, an object with ``sample(rng)``
    returning reset options, or a ``SurfaceSampler``'s JSON record (a mapping)."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        return SurfaceSampler.from_dict(value)
    if not callable(getattr(value, "sample", None)):
        raise ValueError(
            f"episode_sampler must be None, a mapping or have sample(rng), got {value!r}"
        )
    return value
