"""Study v3's splits: test_v3 of changing surfaces, held out from every fixed set by a tolerance;
variation per (scenario, seed); the scenario bootstrap of the headline."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.train.scenarios import DYNAMIC_TUNING_SUITE, NOMINAL_WALL
from forcetrack.train.splits_v3 import (
    SURFACE_VARIATION,
    TEST_V3,
    TEST_V3_GROUPS,
    TEST_V3_SEED_BASE,
    TRAINING_V3,
    VALIDATION_V3,
    VALIDATION_V3_SEED_BASE,
    SurfaceValues,
    fixed_surface_sets,
    held_out_surfaces,
    surface_values,
    surfaces_close,
)
from forcetrack.train.splits_v3 import test_v3_group_of as group_of_v3
from forcetrack.train.study.report import scenario_ratio_interval

EPISODES = 5  # seeds per test_v3 scenario the study scores (>= 5)


def _clashes(scenarios, sets) -> list[tuple[str, str]]:
    return [
        (s.name, name)
        for s in scenarios
        for name, surfaces in sets.items()
        for fixed in surfaces
        if surfaces_close(surface_values(s), fixed)
    ]


def test_test_v3_keeps_its_distance_from_every_fixed_surface_set():
    sets = fixed_surface_sets()
    assert set(sets) == {"dynamic", "dynamic-tuning", "robust-dynamic's own rows", "validation_v3"}
    assert all(len(v) >= 20 for v in sets.values()), {k: len(v) for k, v in sets.items()}
    assert _clashes(TEST_V3, sets) == []


@pytest.mark.parametrize("name", sorted(fixed_surface_sets()))
def test_the_check_catches_a_perturbed_copy_of_any_fixed_surface(name):
    """A copy of a fixed surface with its stiffnesses +5 %, amplitude +5 %, frequency +3 %, μ
    +5 %, at another offset, is flagged (an exact comparison would not flag it)."""
    for fixed in fixed_surface_sets()[name]:
        copy = SurfaceValues(
            offset=fixed.offset + 0.012,
            change=None if fixed.change is None else tuple(1.05 * k for k in fixed.change),
            motion=None
            if fixed.motion is None
            else (1.05 * fixed.motion[0], 1.03 * fixed.motion[1]),
            friction=fixed.friction * 1.05 if fixed.friction > 0 else 0.0,
        )
        if copy.change is None and copy.motion is None and copy.friction == 0.0:
            continue  # a static draw of the validation set: nothing dynamic to compare
        assert surfaces_close(copy, fixed), (name, fixed)


def test_surfaces_apart_in_any_shared_component_are_not_close():
    change = SurfaceValues(0.0, change=(2000.0, 6000.0))
    assert not surfaces_close(SurfaceValues(0.0, change=(2000.0, 7500.0)), change)
    assert not surfaces_close(SurfaceValues(0.0, motion=(0.001, 0.2)), change)  # nothing shared
    moving = SurfaceValues(0.0, change=(2000.0, 6000.0), motion=(0.004, 1.2))
    assert surfaces_close(moving, change)  # conservative: the shared change is near
    assert not surfaces_close(SurfaceValues(0.0, motion=(0.004, 1.6)), moving)


def test_test_v3_covers_the_groups_and_the_known_weak_spots():
    assert set(TEST_V3_GROUPS) == {"profile", "motion", "friction", "noise", "combined"}
    names = [s.name for s in TEST_V3]
    assert len(names) == len(set(names)) and all(group_of_v3(n) for n in names)
    values = [surface_values(s) for s in TEST_V3]
    # a wall moving faster than every frequency anything was tuned on (dynamic-tuning: 1.2 Hz)
    assert max(v.motion[1] for v in values if v.motion) > 2.0
    # motion under sensor noise, and a stiffness change combined with motion
    noisy = [s for s in TEST_V3_GROUPS["noise"] if "wall_motion" in s.options]
    assert noisy and all(s.options["force_noise_std"] >= 0.3 for s in noisy)
    assert any(v.change and v.motion for v in values)
    ratios = [max(v.change) / min(v.change) for v in values if v.change]
    assert min(ratios) >= 2.5 and max(ratios) >= 4.0


def test_every_episode_draws_its_own_variation_per_scenario_and_seed():
    first, second = TEST_V3[0], TEST_V3[1]
    a = SURFACE_VARIATION.options(first, TEST_V3_SEED_BASE)
    assert a == SURFACE_VARIATION.options(first, TEST_V3_SEED_BASE)
    b = SURFACE_VARIATION.options(first, TEST_V3_SEED_BASE + 1)
    c = SURFACE_VARIATION.options(second, TEST_V3_SEED_BASE)
    factor = lambda s, o: o["wall_stiffness"] / s.options["wall_stiffness"]  # noqa: E731
    assert len({factor(first, a), factor(first, b), factor(second, c)}) == 3
    assert a["q0"] != b["q0"] and a["wall_position"] != b["wall_position"]


def test_the_variation_spans_its_stated_range():
    """Over the study's episodes every drawn factor stays inside its range and covers most of
    it (v2's seed-only draw reached 0.982–1.011 of its stated ±3 %)."""
    s = SURFACE_VARIATION.stiffness
    factors, phases, shifts = [], [], []
    for scenario in TEST_V3:
        for k in range(EPISODES):
            o = SURFACE_VARIATION.options(scenario, TEST_V3_SEED_BASE + k)
            factors.append(o["wall_stiffness"] / scenario.options["wall_stiffness"])
            if "wall_motion" in o:
                phases.append(o["wall_motion"][2])
            if "wall_stiffness_profile" in o:
                ys = [y for y, _ in o["wall_stiffness_profile"]]
                base = [y for y, _ in scenario.options["wall_stiffness_profile"]]
                shifts.append(ys[0] - base[0])
    assert 1 - s <= min(factors) < 1 - 0.8 * s and 1 + 0.8 * s < max(factors) <= 1 + s
    assert min(phases) < 0.2 * 2 * math.pi and max(phases) > 0.8 * 2 * math.pi
    limit = SURFACE_VARIATION.change_shift
    assert -limit <= min(shifts) < -0.7 * limit and 0.7 * limit < max(shifts) <= limit


def test_a_varied_test_v3_episode_runs_and_its_seed_changes_it():
    scenario = TEST_V3_GROUPS["combined"][0]

    def first_steps(seed):
        env = gym.make("forcetrack/TwoLinkWall-v0")
        env.reset(seed=seed, options=SURFACE_VARIATION.options(scenario, seed))
        return np.array([env.step(np.zeros(2))[0] for _ in range(3)])

    one = first_steps(TEST_V3_SEED_BASE)
    assert np.array_equal(one, first_steps(TEST_V3_SEED_BASE))
    assert not np.array_equal(one, first_steps(TEST_V3_SEED_BASE + 1))


def test_validation_v3_and_training_draws_keep_away_from_the_held_out_surfaces():
    held_out = {"held out": held_out_surfaces()}
    assert _clashes(VALIDATION_V3, held_out) == []
    rng = np.random.default_rng(3)
    draws = [TRAINING_V3.sample(rng, held_out["held out"]) for _ in range(200)]
    from forcetrack.train.scenarios import Scenario

    assert _clashes([Scenario("d", options=o) for o in draws], held_out) == []
    kinds = [surface_values(Scenario("d", options=o)) for o in draws]
    assert sum(k.change is not None for k in kinds) > 40  # changes, motions, friction, static
    assert sum(k.motion is not None for k in kinds) > 40
    assert sum(k.friction > 0 for k in kinds) > 10
    assert sum(k.change is None and k.motion is None and k.friction == 0 for k in kinds) > 20


def test_test_v3_seeds_are_disjoint_from_every_other_seed_range():
    from forcetrack.train.splits import (
        TEST_SEED_BASE,
        TEST_V2_SEED_BASE,
        TRAIN_SEED_BASE,
        TUNING_SEED_BASE,
        VALIDATION,
        VALIDATION_SEED_BASE,
    )

    test = set(range(TEST_V3_SEED_BASE, TEST_V3_SEED_BASE + 100))
    others = (
        set(range(TEST_SEED_BASE, TEST_SEED_BASE + 100))  # evaluate's seeds (dynamic too)
        | set(range(TEST_V2_SEED_BASE, TEST_V2_SEED_BASE + 100))
        | set(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + len(VALIDATION)))
        | set(range(VALIDATION_V3_SEED_BASE, VALIDATION_V3_SEED_BASE + len(VALIDATION_V3)))
    )
    assert not test & others and max(test) < min(TRAIN_SEED_BASE, TUNING_SEED_BASE)


def test_test_v2_overlaps_dynamic_tuning_in_exactly_the_known_scenarios():
    """test_v2 was built before dynamic-tuning existed: 10 of its 36 walls lie within its static
    tolerance of dynamic-tuning's walls. A controller tuned there (robust-dynamic) is scored on
    test_v2 with and without them (docs/study-v3.md)."""
    from forcetrack.train.splits import EPISODE_VARIATION, TEST_V2, scenario_wall, too_close

    walls = [
        (float(s.options["wall_stiffness"]), float(s.options["wall_position"]) - NOMINAL_WALL)
        for s in DYNAMIC_TUNING_SUITE
    ]
    near = sorted(
        {
            t.name
            for t in TEST_V2
            for w in walls
            if too_close(scenario_wall(t), w, EPISODE_VARIATION)
        }
    )
    from forcetrack.train.splits_v3 import TEST_V2_NEAR_DYNAMIC_TUNING

    assert near == sorted(TEST_V2_NEAR_DYNAMIC_TUNING) and len(near) == 10


def test_the_scenario_bootstrap_resamples_scenarios_in_pairs():
    method, reference = np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 2.0, 4.0, 4.0])
    ratio, low, high = scenario_ratio_interval(method, reference)
    assert ratio == pytest.approx(10 / 12)
    assert 0.5 <= low < ratio < high <= 1.0  # a scenario's own ratio is 0.5 … 1.0
    same = scenario_ratio_interval(reference, reference)
    assert same == (1.0, 1.0, 1.0)  # paired: resampling cannot move a ratio of equals
    with pytest.raises(ValueError, match="one value per scenario"):
        scenario_ratio_interval([1.0, 2.0], [1.0])
