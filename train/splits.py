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

**Study v2** (docs/study-v2.md): that test set has been seen, so it is now the *development* set
(``DEVELOPMENT_GROUPS``), and the held-out test set is ``TEST_V2_GROUPS``: walls more than 10 %
in stiffness or 3 mm in offset (``too_close``) from every fixed set any method, box or gain was
tuned, checked or developed on, and episode seeds that each draw a small variation of their
scenario (``EPISODE_VARIATION``), so that counts are over distinct episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from forcetrack.envs import RandomizationConfig, SinusoidalTask
from forcetrack.policies.residual.env import draw_task
from forcetrack.train.scenarios import DEFAULT_SUITE, NOMINAL_WALL, Scenario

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
        """Keywords of ``forcetrack/TwoLinkWallResidual-v0`` that make its episodes draws of
        this."""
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


# ------------------------------------------------------------------------------ study v2
# The first test set above has been seen (its numbers were published and a method, the gain box
# and the robust controller were developed beside it): from study v2 on it is the *development*
# set, and the held-out test set is ``TEST_V2_GROUPS``, whose every wall lies — by a tolerance —
# away from each fixed set any method, box or gain was tuned, checked or developed on
# (``tests/test_splits.py`` enumerates those sets from the code).
DEVELOPMENT_GROUPS = TEST_GROUPS
DEVELOPMENT_SET = TEST_SET
TEST_V2_SEED_BASE = 5_000  # episode seeds of test_v2: 5000 + k
VARIATION_KEY = 17  # the variation draws' own stream (numpy SeedSequence entropy (KEY, seed))
# Tolerance of the disjointness rule: a test wall is too close to a fixed wall when it is within
# this relative stiffness *and* this offset of it (after the episode variation below).
DISJOINT_STIFFNESS = 0.10
DISJOINT_OFFSET = 0.003  # m
NOMINAL_STIFFNESS = 2000.0  # N/m, the plant's default wall


@dataclass(frozen=True)
class EpisodeVariation:
    """What each episode seed of a study-v2 scenario draws around the scenario's values.

    Uniform draws: initial joints ± ``joints`` rad (each), wall stiffness × [1 − s, 1 + s], wall
    position ± ``position`` m; the force sensor's noise σ is at least ``min_noise_std`` N (with
    its own stream per seed). So two seeds of one scenario are two different episodes, and counts
    and intervals are over distinct episodes (the first test set's noise-free seeds were inert).
    """

    joints: float = 0.02
    stiffness: float = 0.03
    position: float = 0.001
    min_noise_std: float = 0.05

    def options(self, scenario: Scenario, seed: int) -> dict[str, Any]:
        """The reset options of ``scenario``'s episode ``seed`` (its own options, varied)."""
        from forcetrack.envs.two_link_wall import DEFAULT_Q0

        rng = np.random.default_rng((VARIATION_KEY, seed))
        values = {**scenario.env_kwargs, **scenario.options}
        options = dict(scenario.options)
        q0 = np.asarray(values.get("q0", DEFAULT_Q0), dtype=float)
        options["q0"] = tuple(float(v) for v in q0 + rng.uniform(-self.joints, self.joints, 2))
        stiffness = float(values.get("wall_stiffness", NOMINAL_STIFFNESS))
        options["wall_stiffness"] = stiffness * rng.uniform(1 - self.stiffness, 1 + self.stiffness)
        position = float(values.get("wall_position", NOMINAL_WALL))
        options["wall_position"] = position + rng.uniform(-self.position, self.position)
        noise = float(values.get("force_noise_std", 0.0))
        options["force_noise_std"] = max(noise, self.min_noise_std)
        return options


EPISODE_VARIATION = EpisodeVariation()


def _v2(name: str, stiffness: float, offset_cm: float, case: int = 1, **extra: Any) -> Scenario:
    options = _wall(stiffness, offset_cm, case, **extra)
    if "task" in extra:
        options.pop("case")
    text = f"K_e = {stiffness:g} N/m, wall {offset_cm:+g} cm" + (
        f", Case {case}" if "task" not in extra else ""
    )
    return Scenario(f"v2_{name}", options=options, description=text)


# (K_e N/m, offset cm) of the grid: the training ranges' span, each wall > 10 % (stiffness) or
# > 3 mm (offset) from every fixed set's, after the episode variation — mostly at ±0.75 to ±1.1 cm,
# between the fixed sets' offsets (0, ±1, ±1.5, ±2 cm) and away from the validation draws.
GRID_V2_WALLS = (
    (350.0, -0.75), (350.0, 0.75), (900.0, -1.0), (900.0, 0.9), (2500.0, -0.75), (2900.0, 0.5),
    (7000.0, -0.75), (7000.0, 0.75), (21000.0, -0.75), (20000.0, 1.1),
)  # fmt: skip
GRID_V2_CENTRE = (575.0, 2400.0, 7500.0)  # on the assumed wall: stiffnesses between the fixed


def _grid_v2() -> tuple[Scenario, ...]:
    rows = [
        _v2(f"grid_K{k:g}_x{cm:+g}cm_case{case}", k, cm, case)
        for k, cm in GRID_V2_WALLS
        for case in (1, 2)
    ]
    rows += [_v2(f"grid_K{k:g}_x+0cm_case1", k, 0.0, 1) for k in GRID_V2_CENTRE]
    return tuple(rows)


def _conditions_v2() -> tuple[Scenario, ...]:
    def task(mean: float, amplitude: float) -> dict[str, Any]:
        return {"task": SinusoidalTask(force_mean=mean, force_amplitude=amplitude)}

    return (
        _v2("cond_F35_K1730_x-0.75", 1730.0, -0.75, **task(35.0, 0.0)),
        _v2("cond_F60sin15_K9000_x+0.75", 9000.0, 0.75, **task(60.0, 15.0)),
        _v2("cond_noise0.25_K5500_x+0.75", 5500.0, 0.75, force_noise_std=0.25),
        _v2("cond_payload30_K14000_x-0.75", 14000.0, -0.75, m2=1.3 * NOMINAL_M2),
        _v2("cond_friction1.7_dist2.5_K600_x-0.6", 600.0, -0.6, friction_scale=1.7,
            disturbance_scale=2.5),
        _v2("cond_F75_noise0.4_K27000_x+0.75", 27000.0, 0.75, force_noise_std=0.4,
            **task(75.0, 0.0)),
    )  # fmt: skip


def _extrapolation_v2() -> tuple[Scenario, ...]:
    return (
        _v2("extra_K250_x+0.5", 250.0, 0.5),
        _v2("extra_K35000_x-0.5", 35000.0, -0.5),
        _v2("extra_K35000_x+0.5_case2", 35000.0, 0.5, 2),
        _v2("extra_x-2.5cm_K2500", 2500.0, -2.5),
        _v2("extra_x+2.5cm_K6000_case2", 6000.0, 2.5, 2),
        _v2("extra_F95_K3500_x+0.75", 3500.0, 0.75, task=SinusoidalTask(force_mean=95.0)),
        _v2("extra_noise0.8_K1100_x-0.75", 1100.0, -0.75, force_noise_std=0.8),
    )


TEST_V2_GROUPS: dict[str, tuple[Scenario, ...]] = {
    "grid": _grid_v2(),
    "conditions": _conditions_v2(),
    "extrapolation": _extrapolation_v2(),
}
HEADLINE_V2_GROUPS = ("grid", "conditions", "extrapolation")
TEST_V2: tuple[Scenario, ...] = tuple(s for group in TEST_V2_GROUPS.values() for s in group)


def scenario_wall(scenario: Scenario) -> tuple[float, float] | None:
    """(stiffness N/m, offset m) of a scenario's fixed wall; None for a randomized scenario."""
    values = {**scenario.env_kwargs, **scenario.options}
    if values.get("randomization") is not None:
        return None
    stiffness = float(values.get("wall_stiffness", NOMINAL_STIFFNESS))
    return stiffness, float(values.get("wall_position", NOMINAL_WALL)) - NOMINAL_WALL


def too_close(
    test: tuple[float, float], fixed: tuple[float, float], variation: EpisodeVariation
) -> bool:
    """Whether a test wall (any of its episodes' variations) is within the disjointness tolerance
    (``DISJOINT_STIFFNESS`` relative **and** ``DISJOINT_OFFSET``) of a fixed wall."""
    (k, x), (kf, xf) = test, fixed
    low, high = k * (1 - variation.stiffness), k * (1 + variation.stiffness)
    near_k = low <= kf * (1 + DISJOINT_STIFFNESS) and high >= kf * (1 - DISJOINT_STIFFNESS)
    near_x = abs(x - xf) <= DISJOINT_OFFSET + variation.position
    return near_k and near_x


def test_v2_group_of(name: str) -> str:
    """The test_v2 group a test_v2 scenario belongs to."""
    for group, scenarios in TEST_V2_GROUPS.items():
        if any(s.name == name for s in scenarios):
            return group
    raise KeyError(f"{name!r} is not a test_v2 scenario")
