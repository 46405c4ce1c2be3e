"""The residual-RL study's data splits: training distribution, validation set, held-out test set.

How the splits were made (and the rules that keep them apart):

- **Training distribution** (``TRAINING``): what the agent trains on and what ``annpftic-tuned``
  is tuned on — every episode draws its wall stiffness log-uniformly over 300–30,000 N/m (100×),
  its wall offset uniformly in ±2 cm, its force profile F_d = mean + amplitude·sin 2t (mean
  20–80 N, amplitude 0–20 N capped at mean/2; Case 1 and Case 2 are members), force-sensor noise
  σ 0–0.5 N, the payload m2 3.0–4.5 kg (up to +50 %), friction ×0.5–2 and disturbance ×0–3.
  Episode seeds: ``TRAIN_SEED_BASE + 100·run_seed + i`` (≥ 100,000).
- **Validation set** (``VALIDATION``): 24 concrete draws from the training distribution, made
  once with their own generator (``VALIDATION_DRAW_SEED``), episode seeds
  ``VALIDATION_SEED_BASE + k`` (≥ 900,000). The only thing training callbacks, model selection
  (which checkpoint is released, which seed is shown) and baseline validation look at.
- **Held-out test set** (``TEST_GROUPS``): scored once the methods are frozen, seeds
  ``TEST_SEED_BASE + k`` (1,000 + k, as ``forcetrack evaluate``):
  - ``grid``: K_e ∈ {400, 1200, 4000, 12000, 25000} N/m × offsets {−1.5, 0, +1.5} cm × Case 1
    and Case 2 — inside the training ranges, on values no validation scenario uses;
  - ``conditions``: other force profiles, noise, payload, friction and disturbance on grid walls;
  - ``extrapolation``: a little beyond the training ranges (200 and 40,000 N/m, ±3 cm, F_d 90 N,
    σ = 0.7 N), marked as such;
  - ``suite``: the existing scenario suite (``train.scenarios.DEFAULT_SUITE``). Its walls predate
    the split and overlap the walls the residual gain box was checked on
    (``policies.residual.action``), so it is reported separately and the headline uses the other
    three groups.

``tests/test_splits.py`` asserts that no training or validation seed or scenario value appears in
the test set.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envs import RandomizationConfig, SinusoidalTask
from policies.residual.env import draw_task
from train.scenarios import DEFAULT_SUITE, NOMINAL_WALL, Scenario

TRAIN_SEED_BASE = 100_000  # + 100·run seed + sub-env index
TUNING_SEED_BASE = 200_000  # the baseline's sample of the training distribution
VALIDATION_SEED_BASE = 900_000
VALIDATION_DRAW_SEED = 424_242
TEST_SEED_BASE = 1_000
NOMINAL_M2 = 3.0  # kg, §5's true m2


@dataclass(frozen=True)
class TrainingDistribution:
    """Ranges of the per-episode draws (absolute values; stiffness log-uniform, rest uniform)."""

    wall_stiffness: tuple[float, float] = (300.0, 30_000.0)
    wall_offset: tuple[float, float] = (-0.02, 0.02)  # m, about the nominal 1 m
    force_mean: tuple[float, float] = (20.0, 80.0)
    force_amplitude: tuple[float, float] = (0.0, 20.0)
    force_noise_std: tuple[float, float] = (0.0, 0.5)
    m2: tuple[float, float] = (NOMINAL_M2, 1.5 * NOMINAL_M2)
    friction_scale: tuple[float, float] = (0.5, 2.0)
    disturbance_scale: tuple[float, float] = (0.0, 3.0)

    def randomization(self) -> RandomizationConfig:
        """The plant draws, made by the env's own generator at every reset."""
        low, high = self.wall_offset
        return RandomizationConfig(
            wall_stiffness=self.wall_stiffness,
            wall_position=(NOMINAL_WALL + low, NOMINAL_WALL + high),
            m2=self.m2,
            friction_scale=self.friction_scale,
            force_noise_std=self.force_noise_std,
            disturbance_scale=self.disturbance_scale,
        )

    def residual_env_kwargs(self) -> dict[str, Any]:
        """Keywords of ``TwoLinkWallResidual-v0`` that make its episodes draws of this."""
        return {
            "randomization": self.randomization(),
            "force_mean_range": self.force_mean,
            "force_amplitude_range": self.force_amplitude,
        }

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """One concrete draw as ``reset(options=...)`` (plant values and the task)."""
        options: dict[str, Any] = dict(self.randomization().sample(rng))
        options["task"] = draw_task(rng, self.force_mean, self.force_amplitude)
        return options


TRAINING = TrainingDistribution()


def _validation_set(n: int = 24) -> tuple[Scenario, ...]:
    rng = np.random.default_rng(VALIDATION_DRAW_SEED)
    return tuple(
        Scenario(f"validation_{k:02d}", options=TRAINING.sample(rng), description="training draw")
        for k in range(n)
    )


VALIDATION: tuple[Scenario, ...] = _validation_set()

CASE2 = SinusoidalTask(force_mean=50.0, force_amplitude=20.0)


def _wall(stiffness: float, offset_cm: float, case: int, **extra: Any) -> dict[str, Any]:
    return {
        "wall_stiffness": stiffness,
        "wall_position": round(NOMINAL_WALL + offset_cm / 100.0, 6),
        "case": case,
        **extra,
    }


def _grid() -> tuple[Scenario, ...]:
    return tuple(
        Scenario(
            f"grid_K{k:g}_x{cm:+g}cm_case{case}",
            options=_wall(k, cm, case),
            sweep="wall_stiffness",
            value=k,
            description=f"K_e = {k:g} N/m, wall {cm:+g} cm, Case {case}",
        )
        for k in (400.0, 1200.0, 4000.0, 12000.0, 25000.0)
        for cm in (-1.5, 0.0, 1.5)
        for case in (1, 2)
    )


def _conditions() -> tuple[Scenario, ...]:
    def task(mean: float, amplitude: float) -> dict[str, Any]:
        return {"task": SinusoidalTask(force_mean=mean, force_amplitude=amplitude)}

    rows = (
        ("F30_K1200_x-1.5", 1200.0, -1.5, task(30.0, 0.0)),
        ("F70sin10_K12000_x+1.5", 12000.0, 1.5, task(70.0, 10.0)),
        ("noise0.3_K4000", 4000.0, 0.0, {"force_noise_std": 0.3}),
        ("payload40_K12000", 12000.0, 0.0, {"m2": 1.4 * NOMINAL_M2}),
        ("friction1.5_dist2_K400", 400.0, 0.0, {"friction_scale": 1.5, "disturbance_scale": 2.0}),
        ("F25sin10_noise0.3_K25000_x-1.5", 25000.0, -1.5,
         {**task(25.0, 10.0), "force_noise_std": 0.3}),
    )  # fmt: skip
    scenarios = []
    for name, k, cm, extra in rows:
        options = _wall(k, cm, 1, **extra)
        if "task" in extra:
            options.pop("case")
        scenarios.append(Scenario(f"cond_{name}", options=options, description=name))
    return tuple(scenarios)


def _extrapolation() -> tuple[Scenario, ...]:
    rows = (
        ("K200", _wall(200.0, 0.0, 1)),
        ("K40000", _wall(40000.0, 0.0, 1)),
        ("K40000_case2", _wall(40000.0, 0.0, 2)),
        ("x-3cm", _wall(2000.0, -3.0, 1)),
        ("x+3cm", _wall(2000.0, 3.0, 2)),
        ("F90", {**_wall(4000.0, 0.0, 1), "task": SinusoidalTask(force_mean=90.0)}),
        ("noise0.7", _wall(1200.0, 0.0, 1, force_noise_std=0.7)),
    )
    scenarios = []
    for name, options in rows:
        if "task" in options:
            options.pop("case")
        scenarios.append(Scenario(f"extra_{name}", options=options, description="extrapolation"))
    return tuple(scenarios)


TEST_GROUPS: dict[str, tuple[Scenario, ...]] = {
    "grid": _grid(),
    "conditions": _conditions(),
    "extrapolation": _extrapolation(),
    "suite": tuple(DEFAULT_SUITE),
}
HEADLINE_GROUPS = ("grid", "conditions", "extrapolation")
TEST_SET: tuple[Scenario, ...] = tuple(s for group in TEST_GROUPS.values() for s in group)


def group_of(name: str) -> str:
    """The test group a test scenario belongs to."""
    for group, scenarios in TEST_GROUPS.items():
        if any(s.name == name for s in scenarios):
            return group
    raise KeyError(f"{name!r} is not a test scenario")


def scenario_values(scenario: Scenario) -> dict[str, float]:
    """The numeric conditions of a scenario (plant values, the force profile's mean/amplitude)."""
    values: dict[str, float] = {}
    for key, value in {**scenario.env_kwargs, **scenario.options}.items():
        if isinstance(value, SinusoidalTask):
            values["force_mean"] = value.force_mean
            values["force_amplitude"] = value.force_amplitude
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key != "case":
            values[key] = float(value)
    return values
