"""The Panda's plant keywords: the table's (validated and packed as the two-link wall's), the
arm's own (payload, joint friction, link masses), and their randomization.

The ``wall_*`` keywords and ``force_noise_std`` mean what they mean for ``TwoLinkWall-v0``
(``envs.config.PLANT_PARAMETERS``), along the table's normal; they are checked by the same
validators and packed into the same kernel row (``PlantParams.to_array``), which the shared wall
functions read (``envs.panda.surface``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from forcetrack.envs.checks import (
    check_non_negative,
    check_positive,
    check_range,
    check_vector,
    dataclass_from,
)
from forcetrack.envs.config import PlantParams, RandomizationConfig, WallParams
from forcetrack.envs.panda.model import N_JOINTS
from forcetrack.envs.panda.task import SURFACE_HEIGHT

# The table's keywords, as the two-link wall's (name -> WallParams field), and the sensor's.
WALL_KEYS = {
    "wall_stiffness": "stiffness",
    "wall_damping": "damping",
    "wall_position": "position",
    "wall_friction": "friction",
    "wall_motion": "motion",
    "wall_stiffness_profile": "stiffness_profile",
}
PLANT_DEFAULTS: dict[str, Any] = {
    "wall_stiffness": 2000.0,  # N/m
    "wall_damping": 5.0,  # N·s/m
    "wall_position": SURFACE_HEIGHT,  # m: the table's height z_e (the task's nominal one)
    "wall_friction": 0.0,
    "wall_motion": None,  # (A m, f Hz, φ rad) along the normal
    "wall_stiffness_profile": None,  # up to 8 (y m, K_e N/m) breakpoints along the path
    "force_noise_std": 0.0,  # N, per component of the measured force
    "payload_mass": 0.0,  # kg, a point mass at the tool tip (unknown to the controllers)
    "joint_friction": 0.0,  # N·m, Coulomb friction on every joint
    "link_mass_scale": None,  # 7 factors on links 1–7's masses and inertias; None: 1
}
PLANT_KEYS = tuple(PLANT_DEFAULTS)


@dataclass(frozen=True)
class PandaPlant:
    """The true plant of one episode: the table (``wall``: a ``WallParams``), the sensor noise,
    and the arm's payload, joint friction and link-mass factors."""

    wall: WallParams
    force_noise_std: float
    payload_mass: float
    joint_friction: float
    link_mass_scale: tuple[float, ...] | None

    @classmethod
    def from_keywords(cls, values: Mapping[str, Any]) -> PandaPlant:
        """A validated plant from flat keywords (``PLANT_KEYS``); ``ValueError`` names a bad
        field."""
        wall = WallParams(**{field: values[key] for key, field in WALL_KEYS.items()})
        noise = check_non_negative("force_noise_std", values["force_noise_std"])
        scale = values["link_mass_scale"]
        if scale is not None:
            scale = tuple(float(s) for s in check_vector("link_mass_scale", scale, N_JOINTS))
            for i, factor in enumerate(scale):
                check_positive(f"link_mass_scale[{i}]", factor)
        return cls(
            wall=wall,
            force_noise_std=noise,
            payload_mass=check_non_negative("payload_mass", values["payload_mass"]),
            joint_friction=check_non_negative("joint_friction", values["joint_friction"]),
            link_mass_scale=scale,
        )

    def wall_row(self) -> np.ndarray:
        """The kernel row the shared wall functions read (``envs.config`` ``P_*`` slots)."""
        return PlantParams(wall=self.wall, force_noise_std=self.force_noise_std).to_array()

    def keywords(self) -> dict[str, Any]:
        """This plant as flat keywords: ``from_keywords``' inverse."""
        values = {key: getattr(self.wall, field) for key, field in WALL_KEYS.items()}
        return {
            **values,
            "force_noise_std": self.force_noise_std,
            "payload_mass": self.payload_mass,
            "joint_friction": self.joint_friction,
            "link_mass_scale": self.link_mass_scale,
        }


def check_plant_keywords(plant: Mapping[str, Any], caller: str) -> dict[str, Any]:
    """``plant`` with the defaults filled in; ``TypeError`` for an unknown keyword, one line
    naming it, as Python raises for a function's keyword parameters."""
    for name in plant:
        if name not in PLANT_DEFAULTS:
            raise TypeError(f"{caller}() got an unexpected keyword argument {name!r}")
    return {**PLANT_DEFAULTS, **plant}


# The two-link RandomizationConfig fields that carry over to the table (the others are the
# two-link arm's and are refused).
SURFACE_RANDOMIZED = (*WALL_KEYS, "force_noise_std")


@dataclass(frozen=True)
class PandaRandomization:
    """Domain randomization of the Panda, drawn at every ``reset`` from the env's ``np_random``.

    ``surface``: a two-link ``RandomizationConfig`` of the table's fields only (``wall_*``,
    ``force_noise_std``), drawn first and as there; then ``payload_mass`` (kg), ``joint_friction``
    (N·m) uniformly in their ``(low, high)``, then ``link_mass_scale``: 7 factors, each uniform in
    its ``(low, high)`` (e.g. ``(0.8, 1.2)``: link masses off by up to ±20 %). ``None``: not
    randomized. Explicit ``reset(options=...)`` values win.
    """

    surface: RandomizationConfig | None = None
    payload_mass: tuple[float, float] | None = None
    joint_friction: tuple[float, float] | None = None
    link_mass_scale: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.surface is not None:
            if not isinstance(self.surface, RandomizationConfig):
                raise ValueError(f"randomization.surface must be a RandomizationConfig, "
                                 f"got {self.surface!r}")  # fmt: skip
            for f in fields(self.surface):
                if getattr(self.surface, f.name) is not None and f.name not in SURFACE_RANDOMIZED:
                    raise ValueError(
                        f"randomization.surface.{f.name}: the Panda has no such parameter "
                        f"(it randomizes {', '.join(SURFACE_RANDOMIZED)})"
                    )
        for name in ("payload_mass", "joint_friction"):
            bounds = check_range(f"randomization.{name}", getattr(self, name), positive=False)
            if bounds is not None:
                check_non_negative(f"randomization.{name}[0]", bounds[0])
            object.__setattr__(self, name, bounds)
        scale = check_range("randomization.link_mass_scale", self.link_mass_scale, positive=True)
        object.__setattr__(self, "link_mass_scale", scale)

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """One set of overrides (keys as in ``reset(options=...)``) drawn from ``rng``."""
        draws = {} if self.surface is None else self.surface.sample(rng)
        for name in ("payload_mass", "joint_friction"):
            bounds = getattr(self, name)
            if bounds is not None:
                draws[name] = float(rng.uniform(*bounds))
        if self.link_mass_scale is not None:
            low, high = self.link_mass_scale
            draws["link_mass_scale"] = tuple(rng.uniform(low, high, N_JOINTS).tolist())
        return draws


def check_randomization(config: object) -> PandaRandomization | None:
    """``config`` as a ``PandaRandomization``: one, a two-link ``RandomizationConfig`` of table
    fields (the surface alone), a mapping of its fields (a JSON spec's form: ``surface`` a
    mapping of ``RandomizationConfig``'s, lists for pairs), or ``None``; else ``ValueError``."""
    if config is None or isinstance(config, PandaRandomization):
        return config
    if isinstance(config, RandomizationConfig):
        return PandaRandomization(surface=config)
    if isinstance(config, Mapping):
        known = {f.name for f in fields(PandaRandomization)}
        unknown = sorted(set(config) - known)
        if unknown:
            raise ValueError(f"randomization: unknown field(s) {unknown}; known: {sorted(known)}")
        values = dict(config)
        surface = dataclass_from(
            RandomizationConfig, "randomization.surface", values.get("surface")
        )
        values["surface"] = surface
        for name in ("payload_mass", "joint_friction", "link_mass_scale"):
            if values.get(name) is not None:
                values[name] = tuple(values[name])
        return PandaRandomization(**values)
    raise ValueError(f"randomization must be a PandaRandomization or None, got {config!r}")
