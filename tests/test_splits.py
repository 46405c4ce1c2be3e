"""The study's splits: no seed and no scenario value of the test set in training or validation."""

from __future__ import annotations

import numpy as np

from train.rl import train_residual
from train.rl import venvs as residual_venvs
from train.rl.config import RunConfig
from train.splits import (
    HEADLINE_GROUPS,
    TEST_GROUPS,
    TEST_SEED_BASE,
    TEST_SET,
    TRAIN_SEED_BASE,
    TRAINING,
    TUNING_SEED_BASE,
    VALIDATION,
    VALIDATION_SEED_BASE,
    group_of,
    scenario_values,
)
from train.study import tune_baseline

MAX_RUN_SEEDS = 1000  # run seeds 0…999, each with fewer than 100 sub-envs
TEST_EPISODES = 100  # the test set's episode seeds 1000…1099 at most


def _values(scenarios) -> set[tuple[str, float]]:
    return {(k, v) for s in scenarios for k, v in scenario_values(s).items()}


def test_seed_ranges_are_disjoint():
    test = set(range(TEST_SEED_BASE, TEST_SEED_BASE + TEST_EPISODES))
    train = set(range(TRAIN_SEED_BASE, TRAIN_SEED_BASE + 100 * MAX_RUN_SEEDS))
    validation = set(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + len(VALIDATION)))
    tuning = set(range(TUNING_SEED_BASE, TUNING_SEED_BASE + tune_baseline.EPISODES_PER_TRIAL))
    assert not test & train and not test & validation and not test & tuning
    # The jobs use exactly these bases.
    assert residual_venvs.TRAIN_SEED_BASE == TRAIN_SEED_BASE
    assert residual_venvs.VALIDATION_SEED_BASE == VALIDATION_SEED_BASE
    assert train_residual.VALIDATION_SEED_BASE == VALIDATION_SEED_BASE  # the callback's re-seed


def test_validation_and_tuning_share_no_scenario_value_with_the_test_set():
    test_values = _values(TEST_SET)
    assert not _values(VALIDATION) & test_values
    rng_sample = [s for _, s, _ in tune_baseline.tuning_sample()]
    tuning_values = {
        (k, float(v)) for options in rng_sample for k, v in options.items()
        if isinstance(v, float)
    }  # fmt: skip
    assert not tuning_values & test_values
    # The validation set is the training distribution's own draws.
    for scenario in VALIDATION:
        k = scenario.options["wall_stiffness"]
        assert TRAINING.wall_stiffness[0] <= k <= TRAINING.wall_stiffness[1]


def test_test_groups_cover_the_ranges_and_mark_extrapolation():
    stiffness = [scenario_values(s)["wall_stiffness"] for s in TEST_GROUPS["grid"]]
    assert min(stiffness) <= 500 and max(stiffness) >= 20_000  # most of the 100× range
    low, high = TRAINING.wall_stiffness
    for s in TEST_GROUPS["extrapolation"]:
        v = scenario_values(s)
        outside = (
            not low <= v.get("wall_stiffness", 2000.0) <= high
            or abs(v.get("wall_position", 1.0) - 1.0) > TRAINING.wall_offset[1] + 1e-9
            or v.get("force_mean", 50.0) > TRAINING.force_mean[1]
            or v.get("force_noise_std", 0.0) > TRAINING.force_noise_std[1]
        )
        assert outside, s.name
    for s in (*TEST_GROUPS["grid"], *TEST_GROUPS["conditions"]):
        v = scenario_values(s)
        assert low <= v["wall_stiffness"] <= high, s.name
    assert set(HEADLINE_GROUPS) < set(TEST_GROUPS)
    assert all(group_of(s.name) in TEST_GROUPS for s in TEST_SET)
    names = [s.name for s in TEST_SET]
    assert len(names) == len(set(names))


def test_training_callbacks_see_the_validation_set_only():
    venv = residual_venvs.make_validation_venv(RunConfig())
    plants = venv.venv.inner.plants()
    walls = {p.wall.stiffness for p in plants}
    assert walls == {s.options["wall_stiffness"] for s in VALIDATION}
    assert not walls & {v for k, v in _values(TEST_SET) if k == "wall_stiffness"}
    assert venv.num_envs == len(VALIDATION)
    venv.close()


def test_training_distribution_draws_are_reproducible_and_in_range():
    a = TRAINING.sample(np.random.default_rng(1))
    b = TRAINING.sample(np.random.default_rng(1))
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)
    lo, hi = TRAINING.m2
    assert lo <= a["m2"] <= hi
    assert a["task"].force_amplitude <= 0.5 * a["task"].force_mean
