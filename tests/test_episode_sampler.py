"""The residual envs' episode sampler: every episode a draw of a surface mixture (study v3's
training distribution), from the row's own generator, single and vector env bit for bit."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.envs.config import P_KE, P_MU, P_XE
from forcetrack.policies.residual.surfaces import (
    COMPONENT_DEFAULTS,
    SurfaceDistribution,
    SurfaceSampler,
    episode_generator,
    options_surface_values,
    surfaces_close,
)
from forcetrack.train.splits_v3 import TRAINING_V3, held_out_surfaces, training_sampler_v3

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
SHORT = {"scope": "always", "episode_time": 0.2, "randomization": None}  # 10 agent steps


def test_sampler_draws_set_every_key_and_stay_away_from_the_test_set():
    sampler, rng = training_sampler_v3(), np.random.default_rng(0)
    draws = [sampler.sample(rng) for _ in range(300)]
    keys = {tuple(sorted(d)) for d in draws}
    assert len(keys) == 1 and set(COMPONENT_DEFAULTS) <= set(draws[0])
    held_out = held_out_surfaces()
    assert not any(
        surfaces_close(options_surface_values(d), fixed) for d in draws for fixed in held_out
    )
    # the mixture: static walls, changes, motions and friction all appear
    assert sum(d["wall_stiffness_profile"] is None and d["wall_motion"] is None for d in draws) > 30
    assert sum(d["wall_stiffness_profile"] is not None for d in draws) > 90
    assert sum(d["wall_motion"] is not None for d in draws) > 90
    assert sum(d["wall_friction"] > 0.0 for d in draws) > 30


def test_the_exclusion_redraws():
    # a distribution of motions only, excluding the one motion it is centred on: never drawn
    narrow = SurfaceDistribution(weights=(0, 0, 1, 0, 0), amplitude=(0.003, 0.0031),
                                 frequency=(1.0, 1.01))  # fmt: skip
    fixed = options_surface_values({"wall_motion": (0.003, 1.0, 0.0)})
    wide = SurfaceDistribution(weights=(0, 0, 1, 0, 0))
    sampler = SurfaceSampler(wide, (fixed,))
    rng = np.random.default_rng(1)
    assert surfaces_close(options_surface_values(narrow.draw(rng)), fixed)  # the test is live
    assert not any(
        surfaces_close(options_surface_values(sampler.sample(rng)), fixed) for _ in range(200)
    )


def test_sampler_json_record_rebuilds_the_same_sampler():
    sampler = training_sampler_v3()
    record = json.loads(json.dumps(sampler.to_dict()))
    again = SurfaceSampler.from_dict(record)
    assert again == sampler and again.distribution == TRAINING_V3
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    assert [sampler.sample(a) for _ in range(20)] == [again.sample(b) for _ in range(20)]
    with pytest.raises(ValueError, match="unknown episode_sampler"):
        SurfaceSampler.from_dict({**record, "extra": 1})
    with pytest.raises(ValueError, match="episode_sampler must be"):
        gym.make(ENV_ID, episode_sampler=3)
    env = gym.make(ENV_ID, episode_sampler=record, **SHORT).unwrapped  # a record is accepted
    assert env.settings.episode_sampler == sampler


def _plant_single(env) -> np.ndarray:
    return env.inner.arm_batch().plant[0].copy()


def test_single_env_episode_is_the_samplers_draw_and_seeds_reproduce():
    sampler = training_sampler_v3()
    env = gym.make(ENV_ID, episode_sampler=sampler, **SHORT).unwrapped
    env.reset(seed=11)
    expected_rng = episode_generator(11)
    first = sampler.sample(expected_rng)
    plant = _plant_single(env)
    assert plant[P_KE] == first["wall_stiffness"] and plant[P_XE] == first["wall_position"]
    assert plant[P_MU] == first["wall_friction"]
    env.reset()  # an unseeded reset continues the sampler's stream
    second = sampler.sample(expected_rng)
    assert _plant_single(env)[P_KE] == second["wall_stiffness"]
    env.reset(seed=11)  # a seeded one restarts it
    assert np.array_equal(_plant_single(env), plant)
    env.reset(seed=12)
    assert _plant_single(env)[P_KE] != plant[P_KE]
    # the options given to reset win over the draw
    env.reset(seed=11, options={"wall_stiffness": 1234.0})
    assert _plant_single(env)[P_KE] == 1234.0


def test_vector_env_rows_match_single_envs_through_autoresets():
    n, seed = 3, 40
    kwargs = {**SHORT, "episode_sampler": training_sampler_v3(), "force_noise_std": 0.0}
    singles = [gym.make(ENV_ID, **kwargs).unwrapped for _ in range(n)]
    vec = gym.make_vec(ENV_ID, num_envs=n, **kwargs)
    obs_v, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs, obs_v[i])
    rng = np.random.default_rng(0)
    done, episodes, walls = np.zeros(n, bool), 0, set()
    for _ in range(45):  # ~4 episodes per row
        actions = (0.5 * rng.standard_normal((n, 5))).astype(np.float32)
        obs_v, r_v, term_v, trunc_v, _ = vec.step(actions)
        plants = vec.unwrapped.inner.plant_parameters  # a copy of this episode's rows
        for i, env in enumerate(singles):
            if done[i]:
                obs, r = env.reset()[0], 0.0
                assert np.array_equal(_plant_single(env), plants[i]), f"row {i}'s new surface"
                walls.add(float(plants[i][P_KE]))
                episodes += 1
            else:
                obs, r, *_ = env.step(actions[i])
            assert np.array_equal(obs, obs_v[i]) and r == r_v[i], f"row {i}"
        done = term_v | trunc_v
    assert episodes >= 3 * n and len(walls) == episodes  # every episode its own surface
    vec.close()


def test_forcetrack_train_v3_trains_on_the_sampler_and_validates_on_validation_v3(tmp_path):
    from forcetrack.policies.policy import ANNPFTICRobustDynamicConfig
    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.venvs import make_validation_venv, validation_set
    from forcetrack.train.splits import VALIDATION
    from forcetrack.train.splits_v3 import VALIDATION_V3, VALIDATION_V3_SEED_BASE

    env = EnvConfig(distribution="v3", base="robust-dynamic")
    kwargs = env.env_kwargs()
    assert kwargs["episode_sampler"] == training_sampler_v3()
    assert kwargs["randomization"] is None
    assert kwargs["controller_config"] == ANNPFTICRobustDynamicConfig()
    run = RunConfig(out=str(tmp_path / "run"), env=env)
    assert validation_set(run) == (VALIDATION_V3, VALIDATION_V3_SEED_BASE)
    assert validation_set(RunConfig(out=str(tmp_path / "b")))[0] == VALIDATION
    venv = make_validation_venv(run)
    assert venv.num_envs == len(VALIDATION_V3)
    venv.reset()
    plants = venv.venv.unwrapped.inner.plant_parameters
    for k, scenario in enumerate(VALIDATION_V3):  # each sub-env its scenario, no sampler draw
        assert plants[k][P_KE] == scenario.options["wall_stiffness"]
        assert plants[k][P_XE] == scenario.options["wall_position"]
