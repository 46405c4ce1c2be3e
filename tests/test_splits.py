"""The study's splits: no seed and no scenario value of the test set in training or validation."""

from __future__ import annotations

import numpy as np

from forcetrack.train.rl import venvs as residual_venvs
from forcetrack.train.rl.config import RunConfig
from forcetrack.train.splits import (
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
from forcetrack.train.study import tune_baseline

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
    # the callback's re-seed: the run's validation set and its seed base
    assert residual_venvs.validation_set(RunConfig()) == (VALIDATION, VALIDATION_SEED_BASE)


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


# ------------------------------------------------------------------------------ study v2
def fixed_wall_sets() -> dict[str, list[tuple[float, float]]]:
    """Every fixed set of walls any method, box or gain was tuned, checked or developed on, as
    (stiffness N/m, offset m), enumerated from the code that defines them."""
    from forcetrack.train.rl.gain_box import ROBUST_CHECK, plain_check_conditions
    from forcetrack.train.scenarios import DEFAULT_SUITE, TUNING_SUITE, WIDE_SUITE, Scenario
    from forcetrack.train.splits import DEVELOPMENT_SET, scenario_wall
    from forcetrack.train.study.tune_baseline import tuning_sample

    def walls(scenarios) -> list[tuple[float, float]]:
        return [w for s in scenarios if (w := scenario_wall(s)) is not None]

    by_name = {s.name: s for s in WIDE_SUITE}
    return {
        "robust's tuning group": walls(TUNING_SUITE),
        "wide": walls(WIDE_SUITE),
        "default suite": walls(DEFAULT_SUITE),
        "development (first test) set": walls(DEVELOPMENT_SET),
        "validation": walls(VALIDATION),
        "baseline's tuning sample": walls(Scenario("t", options=o) for _, o, _ in tuning_sample()),
        "plain gain box check": walls(Scenario(n, options=o) for n, o in plain_check_conditions()),
        "robust gain box check": walls(by_name[n] for n in ROBUST_CHECK),
    }


def _clashes(test_scenarios, sets) -> list[tuple[str, str, tuple[float, float]]]:
    from forcetrack.train.splits import EPISODE_VARIATION, scenario_wall, too_close

    return [
        (s.name, name, wall)
        for s in test_scenarios
        for name, walls in sets.items()
        for wall in walls
        if too_close(scenario_wall(s), wall, EPISODE_VARIATION)
    ]


def test_test_v2_keeps_its_distance_from_every_fixed_set():
    """No test_v2 wall (with every episode's variation) within 10 % in stiffness and 3 mm in
    offset of any wall of the sets above."""
    from forcetrack.train.splits import TEST_V2

    sets = fixed_wall_sets()
    assert all(sets.values()), {k: len(v) for k, v in sets.items()}
    assert _clashes(TEST_V2, sets) == []


def test_the_disjointness_check_catches_a_perturbed_copy_of_any_fixed_wall():
    """Insert, into the test set, a copy of a wall of each fixed set perturbed by +5 % stiffness
    and +2 mm: the check must flag it (an exact-float comparison would not)."""
    from forcetrack.train.scenarios import NOMINAL_WALL, Scenario
    from forcetrack.train.splits import TEST_V2

    for name, walls in fixed_wall_sets().items():
        for k, x in (walls[0], walls[-1]):
            copy = Scenario("v2_copy", options={
                "wall_stiffness": k * 1.05, "wall_position": NOMINAL_WALL + x + 0.002})  # fmt: skip
            clashes = _clashes((*TEST_V2, copy), {name: walls})
            assert clashes and {c[0] for c in clashes} == {"v2_copy"}, name


def test_test_v2_seeds_draw_distinct_episodes():
    """Two episode seeds of one (noise-free) test_v2 scenario give different walls, starts and
    trajectories; the same seed gives the same episode."""
    import gymnasium as gym

    from forcetrack.train.splits import EPISODE_VARIATION, TEST_V2, TEST_V2_SEED_BASE

    scenario = TEST_V2[0]
    a, b = (EPISODE_VARIATION.options(scenario, TEST_V2_SEED_BASE + k) for k in (0, 1))
    assert a == EPISODE_VARIATION.options(scenario, TEST_V2_SEED_BASE)
    for key in ("wall_stiffness", "wall_position", "q0"):
        assert a[key] != b[key]
    assert a["force_noise_std"] == b["force_noise_std"] == 0.05
    k0 = scenario.options["wall_stiffness"]
    assert abs(a["wall_stiffness"] / k0 - 1) <= 0.03 and abs(b["wall_position"] - 0.99) < 0.01

    def first_steps(options, seed):
        env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
        env.reset(seed=seed, options=options)
        return [env.step(np.zeros(2))[0] for _ in range(5)]

    one = first_steps(a, TEST_V2_SEED_BASE)
    assert not np.array_equal(one, first_steps(b, TEST_V2_SEED_BASE + 1))
    assert np.array_equal(one, first_steps(a, TEST_V2_SEED_BASE))


def test_test_v2_seeds_are_disjoint_from_every_other_seed_range():
    from forcetrack.train.splits import TEST_V2_SEED_BASE

    test = set(range(TEST_V2_SEED_BASE, TEST_V2_SEED_BASE + TEST_EPISODES))
    others = set(range(TEST_SEED_BASE, TEST_SEED_BASE + TEST_EPISODES)) | set(
        range(TUNING_SEED_BASE, TUNING_SEED_BASE + tune_baseline.EPISODES_PER_TRIAL)
    )
    assert not test & others and max(test) < TRAIN_SEED_BASE
