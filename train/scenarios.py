"""The scenario suite: named sets of env conditions every policy is scored on with shared seeds.

A scenario is data: constructor keywords for ``TwoLinkWall-v0`` (``env_kwargs``) plus
``reset(options=...)`` overrides (``options``). Controllers keep their own assumptions (wall at
1 m, K_e = 2000 N/m, §5's nominal arm), so every scenario that changes the true plant is a model
mismatch for them. To add one, append a ``Scenario`` to ``DEFAULT_SUITE`` (or build your own list
and pass it to ``train.evaluate.evaluate``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from envs import RandomizationConfig, SinusoidalTask
from envs.config import SUITE_RANDOMIZATION

NOMINAL_WALL = 1.0


@dataclass(frozen=True)
class Scenario:
    """One named condition. ``sweep``/``value`` place it on a plot axis (e.g. stiffness)."""

    name: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    sweep: str | None = None
    value: float | None = None
    description: str = ""


def _stiffness(value: float) -> Scenario:
    return Scenario(
        f"stiffness_{value:g}",
        options={"wall_stiffness": value},
        sweep="wall_stiffness",
        value=value,
        description=f"true K_e = {value:g} N/m (controllers assume 2000)",
    )


def _offset(cm: float) -> Scenario:
    return Scenario(
        f"wall_offset_{cm:+g}cm",
        options={"wall_position": NOMINAL_WALL + cm / 100.0},
        sweep="wall_offset_cm",
        value=cm,
        description=f"true wall at x = {NOMINAL_WALL + cm / 100:.2f} m (controllers assume 1 m)",
    )


RANDOMIZED: RandomizationConfig = SUITE_RANDOMIZATION  # K_e 500…20000 N/m, x_e 1 m ± 2 cm

DEFAULT_SUITE: tuple[Scenario, ...] = (
    Scenario(
        "nominal_case1",
        options={"case": 1},
        sweep="wall_stiffness",
        value=2000.0,
        description="the paper's Case 1: F_d = 50 N",
    ),
    Scenario(
        "nominal_case2", options={"case": 2}, description="the paper's Case 2: 50 + 20 sin 2t N"
    ),
    *(_stiffness(k) for k in (500.0, 1000.0, 5000.0, 10000.0, 20000.0)),
    *(_offset(cm) for cm in (-2.0, -1.0, 1.0, 2.0)),
    Scenario("payload_m2_+50pct", options={"m2": 4.5}, description="m2 = 4.5 kg (+50 %)"),
    Scenario("force_noise_0.5N", options={"force_noise_std": 0.5}, description="σ = 0.5 N noise"),
    Scenario("friction_x2", options={"friction_scale": 2.0}, description="joint friction ×2"),
    Scenario("disturbance_x3", options={"disturbance_scale": 3.0}, description="disturbance ×3"),
    Scenario("force_20N", options={"task": SinusoidalTask(force_mean=20.0)}, description="20 N"),
    Scenario("force_80N", options={"task": SinusoidalTask(force_mean=80.0)}, description="80 N"),
    Scenario(
        "randomized",
        env_kwargs={"randomization": RANDOMIZED},
        description="K_e log-uniform in [500, 20000] N/m, wall offset uniform in ±2 cm",
    ),
)

SUITES: dict[str, tuple[Scenario, ...]] = {
    "default": DEFAULT_SUITE,
    "nominal": DEFAULT_SUITE[:2],
    "tiny": (DEFAULT_SUITE[0], _stiffness(5000.0)),
}


def get_suite(name: str) -> tuple[Scenario, ...]:
    """A suite by name (``default``, ``nominal``, ``tiny``)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known: {sorted(SUITES)}")
    return SUITES[name]
