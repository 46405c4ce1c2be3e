"""Residual RL: ``TwoLinkWallResidual-v0``, action parsing, a = 0 ≡ ANNPFTIC, smoke training."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs
from policies import ANNPFTICPolicy
from policies.residual.action import (
    DEFAULT_ACTION,
    GAIN_NAMES,
    ResidualActionConfig,
    parse_residual_action,
)
from policies.residual.agent import ResidualANNPFTICPolicy
from policies.residual.observation import observation_fields
from train.rollout import rollout
from train.scenarios import RANDOMIZED

ENV_ID = "policies.residual:TwoLinkWallResidual-v0"
RANDOM_WALL_SEED = 7  # a randomized wall far from the nominal one (checked below)


def zero_agent(obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
    return np.zeros((1, DEFAULT_ACTION.dim), dtype=np.float32)


def wobbly_agent(obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
    """A deterministic, observation-dependent agent that moves every gain (not a constant)."""
    obs = np.asarray(obs, dtype=np.float64).reshape(-1)
    phase = np.arange(1, DEFAULT_ACTION.dim + 1)
    return (0.6 * np.sin(phase * (obs[:13].sum() + 1.0))).astype(np.float32)[None, :]


# ---------------------------------------------------------------------------- action parsing
def test_zero_action_gives_exactly_unit_factors_and_no_offset():
    for config in (DEFAULT_ACTION, ResidualActionConfig(force_offset_limit=5.0)):
        for zero in (np.zeros(config.dim), -np.zeros(config.dim), np.zeros(config.dim, np.float32)):
            factors, offset = parse_residual_action(zero, config)
            assert factors.dtype == np.float64
            assert np.array_equal(factors, np.ones(5)) and factors.tolist() == [1.0] * 5
            assert offset == 0.0 and math.copysign(1.0, offset) == 1.0


def test_bounds_are_reached_at_the_box_corners_and_never_exceeded():
    low, high = DEFAULT_ACTION.factor_bounds()
    assert np.allclose(parse_residual_action(np.ones(5))[0], high)
    assert np.allclose(parse_residual_action(-np.ones(5))[0], low)
    # Beyond the box: clipped, so every reachable gain set stays inside the checked box.
    for sign in (1.0, -1.0):
        beyond, corner = (
            parse_residual_action(3 * sign * np.ones(5)),
            parse_residual_action(sign * np.ones(5)),
        )
        assert np.array_equal(beyond[0], corner[0])
    rng = np.random.default_rng(0)
    for a in rng.uniform(-2, 2, (200, 5)):
        factors, _ = parse_residual_action(a)
        assert np.all(factors >= low * (1 - 1e-12)) and np.all(factors <= high * (1 + 1e-12))
    expected = {"B": 2, "K": 2, "Kp": 1.5, "Ki": 400, "Kd": 1}
    assert dict(zip(GAIN_NAMES, high, strict=True)) == expected
    assert np.allclose(1 / low, [1, 4, 4, 4, 2])


def test_factors_are_monotone_and_continuous_in_each_entry():
    grid = np.linspace(-1, 1, 401)
    for i in range(5):
        values = []
        for v in grid:
            a = np.zeros(5)
            a[i] = v
            values.append(parse_residual_action(a)[0][i])
        values = np.array(values)
        assert np.all(np.diff(values) >= 0.0)  # non-decreasing (flat where a bound is 1)
        assert np.max(np.abs(np.diff(np.log(values)))) < 0.05  # no jumps (continuous at a = 0)
        others = [j for j in range(5) if j != i]
        assert np.all(parse_residual_action(np.eye(5)[i])[0][others] == 1.0)

    # strictly increasing on each half whose bound is > 1
    def factor(i: int, value: float) -> float:
        return parse_residual_action(np.eye(5)[i] * value)[0][i]

    assert factor(0, 0.5) < factor(0, 1.0) and factor(3, -1.0) < factor(3, -0.5)


def test_force_offset_entry():
    config = ResidualActionConfig(force_offset_limit=4.0)
    assert config.dim == 6
    assert parse_residual_action([0, 0, 0, 0, 0, 0.5], config)[1] == 2.0
    assert parse_residual_action([0, 0, 0, 0, 0, -7], config)[1] == -4.0


@pytest.mark.parametrize(
    "action",
    [np.zeros(4), np.zeros(6), np.zeros((1, 5)), [0, 0, math.nan, 0, 0], [0, math.inf, 0, 0, 0]],
)
def test_invalid_actions_raise_value_error_naming_the_action(action):
    with pytest.raises(ValueError, match="action"):
        parse_residual_action(action)
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.asarray(action, dtype=np.float32))


def test_invalid_configuration_raises_value_error():
    with pytest.raises(ValueError, match="up"):
        ResidualActionConfig(up=(2.0, 2.0, 0.5, 1.0, 1.0))
    with pytest.raises(ValueError, match="down"):
        ResidualActionConfig(down=(2.0, 2.0))
    with pytest.raises(ValueError, match="force_offset_limit"):
        ResidualActionConfig(force_offset_limit=-1.0)
    with pytest.raises(ValueError, match="scope"):
        gym.make(ENV_ID, scope="sometimes")
    with pytest.raises(ValueError, match="agent_period"):
        gym.make(ENV_ID, agent_period=0)
    with pytest.raises(ValueError, match="randomization"):
        gym.make(ENV_ID, randomization="everything")
    # Wrong types and impossible ranges are refused by name (not silently coerced), in the
    # single and the vector env alike.
    for make in (lambda **kw: gym.make(ENV_ID, **kw), lambda **kw: gym.make_vec(ENV_ID, 2, **kw)):
        with pytest.raises(ValueError, match="end_on_release"):
            make(end_on_release="no")
        with pytest.raises(ValueError, match="force_mean_range"):
            make(force_mean_range=(-100.0, -50.0))
        with pytest.raises(ValueError, match="force_amplitude_range"):
            make(force_amplitude_range=(-5.0, 5.0))
        with pytest.raises(ValueError, match="agent_period"):
            make(agent_period=2.5)


# ---------------------------------------------------------------------------------- the env
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"scope": "contact", "end_on_release": True},
        {"action_config": ResidualActionConfig(force_offset_limit=5.0)},
    ],
)
def test_stable_baselines3_env_checker_passes(kwargs):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught if "render" not in str(w.message)] == []
    k = DEFAULT_ACTION.dim + ("action_config" in kwargs)
    assert env.action_space == gym.spaces.Box(-1, 1, (k,), np.float32)
    assert env.observation_space.shape == (len(env.unwrapped.observation_fields),)


def test_spaces_layout_and_defaults():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.observation_fields == observation_fields(5)
    assert obs.dtype == np.float32 and obs.shape == (18,)
    assert env.unwrapped.inner.randomization == RANDOMIZED  # the suite's ranges by default
    assert info["reward_force"] == 0.0


def test_force_profile_randomization_is_seeded_and_leaves_the_wall_draws_alone():
    env = gym.make(ENV_ID, force_mean_range=(20.0, 80.0), force_amplitude_range=(0.0, 20.0))
    plain = gym.make(ENV_ID)
    means = []
    for seed in range(5):
        env.reset(seed=seed)
        plain.reset(seed=seed)
        task = env.unwrapped.inner.task
        assert 20.0 <= task.force_mean <= 80.0
        assert 0.0 <= task.force_amplitude <= min(20.0, task.force_mean / 2)
        assert env.unwrapped.inner.plant.wall == plain.unwrapped.inner.plant.wall
        means.append(task.force_mean)
    env.reset(seed=4)
    assert env.unwrapped.inner.task.force_mean == means[-1] and len(set(means)) == 5
    env.reset(seed=0, options={"case": 2})  # an explicit task wins
    assert env.unwrapped.inner.task == envs.paper_task(2)
    assert plain.unwrapped.inner.task == envs.paper_task(1)  # off by default


def plain_annpftic_observations(seed: int, **env_kwargs) -> list[np.ndarray]:
    env = gym.make("envs:TwoLinkWall-v0", **env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy = ANNPFTICPolicy()
    observations = [obs]
    done = False
    while not done:
        torque, _ = policy.predict(obs)
        obs, _, terminated, truncated, _ = env.step(torque)
        observations.append(obs)
        done = terminated or truncated
    return observations


@pytest.mark.parametrize("scope", ["always", "contact"])
def test_zero_action_reproduces_plain_annpftic_bit_for_bit(scope):
    plain = plain_annpftic_observations(RANDOM_WALL_SEED, randomization=RANDOMIZED)
    env = gym.make(ENV_ID, scope=scope)
    env.reset(seed=RANDOM_WALL_SEED)
    wall = env.unwrapped.inner.plant.wall
    assert abs(wall.position - 1.0) > 0.005 or abs(math.log(wall.stiffness / 2000.0)) > 0.5
    inner = env.unwrapped
    assert np.array_equal(inner.plant_observation, plain[inner.core.steps])
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        assert np.array_equal(inner.plant_observation, plain[info["inner_steps"]])  # each step
        done, steps = terminated or truncated, steps + 1
    assert info["inner_steps"] == len(plain) - 1 == 10_000 and truncated and not terminated
    if scope == "always":
        assert steps == 500
    else:  # the agent acts only in contact mode (≈ 3.1 s = 155 agent steps), plus the tail
        assert 150 <= steps <= 165


def test_zero_agent_policy_reproduces_the_annpftic_trajectory_bit_for_bit():
    for options in ({"case": 2}, {"wall_stiffness": 5000.0, "wall_position": 1.01}):
        a = rollout(ANNPFTICPolicy(), seed=0, options=options).to_dict()
        b = rollout(ResidualANNPFTICPolicy(zero_agent), seed=0, options=options).to_dict()
        for key, value in a.items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, b[key], equal_nan=True), key
            else:
                assert value == b[key], key


def test_env_and_evaluation_policy_share_one_code_path():
    """A non-trivial agent gives the same inner trajectory in the env and through the policy."""
    options = {"wall_stiffness": 800.0, "wall_position": 1.01}
    env = gym.make(ENV_ID, randomization=None)
    obs, _ = env.reset(seed=0, options=options)
    inner_obs, done = {}, False
    while not done:
        obs, _, terminated, truncated, info = env.step(wobbly_agent(obs)[0])
        inner_obs[info["inner_steps"]] = env.unwrapped.plant_observation
        done = terminated or truncated
    traj = rollout(ResidualANNPFTICPolicy(wobbly_agent), seed=0, options=options)
    for k, obs_k in inner_obs.items():
        assert np.array_equal(obs_k[4:6], traj.x[k - 1]) and obs_k[6] == traj.force_measured[k - 1]
    assert len(inner_obs) == 500


def test_determinism_and_reward_terms():
    def episode(seed: int) -> tuple[list[np.ndarray], list[float], dict]:
        env = gym.make(ENV_ID)
        env.action_space.seed(1)
        obs, _ = env.reset(seed=seed)
        observations, rewards, done = [obs], [], False
        while not done:
            obs, r, terminated, truncated, info = env.step(0.3 * env.action_space.sample())
            terms = sum(info[f"reward_{k}"] for k in ("force", "y", "action_rate", "failure"))
            assert r == pytest.approx(terms, abs=1e-12)
            observations.append(obs)
            rewards.append(r)
            done = terminated or truncated
        return observations, rewards, info

    a, b = episode(3), episode(3)
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True)) and a[1] == b[1]
    info = a[2]
    keys = ("contact_force", "in_contact", "time", "gain_factors", "failure_reason", "reward_y")
    assert all(key in info for key in keys)
    c = episode(4)
    assert not np.array_equal(a[0][200], c[0][200])  # another wall


def test_failure_terminates_with_a_large_penalty():
    # Plain ANNPFTIC (a = 0) goes unstable on a wall 10x stiffer than it assumes.
    env = gym.make(ENV_ID)
    env.reset(seed=0, options={"wall_stiffness": 20000.0})
    done = False
    while not done:
        _, r, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        done = terminated or truncated
    assert terminated and not truncated
    reason = info["failure_reason"]
    assert reason in ("force_limit", "lost_contact") or reason.startswith("diverged")
    assert info["reward_failure"] < -100.0 and r < -100.0


def test_end_on_release_truncates_at_release():
    env = gym.make(ENV_ID, scope="contact", end_on_release=True, randomization=None)
    obs, info = env.reset(seed=0)
    assert obs[3] == 1.0 and 3.1 < info["time"] < 3.2  # reset skipped to contact
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        done, steps = terminated or truncated, steps + 1
    assert truncated and 6.2 < info["time"] < 6.4 and 150 <= steps <= 160


# ---------------------------------------------------------------------------- smoke training
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_smoke_training_saves_loads_and_predicts(tmp_path, algo):
    from train.rl import train_residual

    out = tmp_path / algo
    hp = ["--hp", "n_steps=32", "--hp", "batch_size=64"] if algo == "ppo" else [
        "--hp", "learning_starts=64", "--hp", "batch_size=32", "--hp", "buffer_size=1000"
    ]  # fmt: skip
    # PPO on the native vector env (the default), SAC on SB3's DummyVecEnv.
    vec_env = ["--vec-env", "native", "--hp", "n_envs=4"] if algo == "ppo" else []
    common = [
        "--algo", algo, "--out", str(out), "--no-progress-bar", "--eval-freq", "128",
        "--checkpoint-freq", "128", *vec_env, *hp,
    ]  # fmt: skip
    assert train_residual.main(["--timesteps", "128", *common]) == 0
    files = ("model.zip", "vecnormalize.npz", "residual_config.json", "command.txt")
    assert all((out / name).is_file() for name in (*files, "training_curve.png"))
    assert "--timesteps 128" in (out / "command.txt").read_text()
    assert "# torch cpu capability " in (out / "command.txt").read_text()
    checkpoint = next((out / "checkpoints").glob(f"{algo}_*_steps.zip"))
    before = (out / "config.json").read_text()
    # Another run into the same folder is refused (nothing written); resuming it is not.
    assert train_residual.main(["--timesteps", "128", "--seed", "3", *common]) == 2
    assert (out / "config.json").read_text() == before
    assert train_residual.main(["--timesteps", "192", "--resume", str(checkpoint), *common]) == 0

    policy = ResidualANNPFTICPolicy(out / "model.zip")
    env = gym.make("envs:TwoLinkWall-v0", wall_stiffness=3000.0)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(3600):  # into the contact phase, where the agent acts
        torque, state = policy.predict(obs)
        assert state is None and torque.shape == (2,) and np.all(np.isfinite(torque))
        obs, _, terminated, _, _ = env.step(torque)
        assert not terminated
    assert policy.trace().mode[0] == 1.0
    low, high = DEFAULT_ACTION.factor_bounds()
    factors = policy.gain_factors
    assert np.all(factors >= low) and np.all(factors <= high)  # inside the checked box

    if algo == "ppo":  # forcetrack evaluate with a batched classical policy and the model
        from train.evaluate import evaluate
        from train.scenarios import get_suite

        runs = evaluate(
            ["annpftic-tuned", str(out / "model.zip")], get_suite("tiny"), seeds=1, workers=2,
            progress=False,
        )  # fmt: skip
        assert len(runs) == 4
        by = {(r["policy"], r["scenario"]): r["rms_force_error_N"] for r in runs}
        for scenario in {r["scenario"] for r in runs}:
            # A barely trained agent (actor mean started at exactly 0) is still ≈ its base,
            # annpftic-tuned (``--base tuned``, the default).
            plain, agent = by[("annpftic-tuned", scenario)], by[(str(out / "model.zip"), scenario)]
            assert abs(agent - plain) <= 0.25 * plain + 0.01, (scenario, agent, plain)


def test_the_initial_actor_is_exactly_annpftic():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from train.rl.config import ALGORITHMS, RunConfig, algo_config
    from train.rl.model import build_model

    run = RunConfig()
    for algo in ALGORITHMS:
        run.algo = algo
        hp = algo_config(algo, {"buffer_size": 100} if algo == "sac" else {})
        venv = DummyVecEnv([lambda: gym.make(ENV_ID)])
        model = build_model(run, hp, venv)
        obs = np.random.default_rng(0).normal(size=(8, 18)).astype(np.float32)
        action, _ = model.predict(obs, deterministic=True)
        assert np.array_equal(action, np.zeros((8, 5), np.float32)), algo


# ------------------------------------------------------------------- bad options lose nothing
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--hp", "learning_rate=abc"], "learning_rate must be a finite number"),
        (["--hp", "n_envs=0"], "n_envs must be in [1, inf)"),
        (["--hp", "net_arch=5"], "net_arch must be a tuple of positive ints"),
        (["--torch-threads", "0"], "torch_threads must be a positive integer"),
        (["--timesteps", "0"], "timesteps must be a positive integer"),
        (["--out", ""], "out must be a folder path"),
    ],
)
def test_bad_training_options_are_usage_errors_and_touch_nothing(tmp_path, capsys, argv, message):
    from train.rl import train_residual

    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("old")
    code = train_residual.main(["--out", str(out), "--overwrite", *argv])
    assert code == 2
    assert message in capsys.readouterr().err
    assert (out / "config.json").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]


def test_resume_refuses_another_schedule_or_an_older_target(tmp_path, capsys):
    import json

    from train.rl import train_residual
    from train.rl.config import RunConfig
    from train.rl.run_folder import schedule_record

    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    checkpoint = out / "checkpoints" / "ppo_4096_steps.zip"
    checkpoint.write_bytes(b"zip")
    (out / "checkpoints" / "ppo_vecnormalize_4096_steps.npz").write_bytes(b"npz")
    saved = schedule_record(RunConfig())
    (out / "residual_config.json").write_text(json.dumps(saved))
    common = ["--out", str(out), "--resume", str(checkpoint)]
    assert train_residual.main([*common, "--agent-period", "10", "--timesteps", "9000"]) == 2
    assert "agent_period=20" in capsys.readouterr().err
    assert train_residual.main([*common, "--algo", "sac", "--timesteps", "9000"]) == 2
    assert "algo='ppo'" in capsys.readouterr().err
    assert train_residual.main([*common, "--timesteps", "4096"]) == 2
    assert "not beyond the checkpoint's 4096 steps" in capsys.readouterr().err


# ------------------------------------------------------------------- residual model files
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny trained run folder (model.zip, vecnormalize.npz, residual_config.json)."""
    from train.rl import train_residual

    out = tmp_path_factory.mktemp("tiny") / "run"
    argv = [
        "--out", str(out), "--timesteps", "256", "--no-progress-bar", "--eval-freq", "100000",
        "--checkpoint-freq", "100000", "--hp", "n_envs=2", "--hp", "n_steps=64",
        "--hp", "batch_size=64", "--hp", "n_epochs=1",
    ]  # fmt: skip
    assert train_residual.main(argv) == 0
    return out


def _copy_run(tiny_run, tmp_path, drop=()):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(tiny_run, target, ignore=shutil.ignore_patterns("checkpoints", "monitor"))
    for name in drop:
        (target / name).unlink()
    return target


def test_a_run_folder_loads_and_its_missing_files_are_errors(tiny_run, tmp_path):
    ResidualANNPFTICPolicy(tiny_run / "model.zip")  # complete: loads
    no_stats = _copy_run(tiny_run, tmp_path, drop=["vecnormalize.npz"])
    with pytest.raises(ValueError, match=r"vecnormalize\.npz does not exist"):
        ResidualANNPFTICPolicy(no_stats / "model.zip")
    ResidualANNPFTICPolicy(no_stats / "model.zip", unnormalized=True)  # the explicit opt-out
    with pytest.raises(ValueError, match=r"typo\.npz does not exist"):
        ResidualANNPFTICPolicy(tiny_run / "model.zip", vecnormalize_path=tmp_path / "typo.npz")
    (no_stats / "vecnormalize.npz").write_bytes(b"PK\x03\x04 not an npz")
    with pytest.raises(ValueError, match=r"not a readable \.npz"):
        ResidualANNPFTICPolicy(no_stats / "model.zip")


def test_a_missing_or_bad_schedule_file_is_an_error(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path, drop=["residual_config.json"])
    with pytest.raises(ValueError, match=r"residual_config\.json does not exist"):
        ResidualANNPFTICPolicy(run / "model.zip")
    # The schedule given in full needs no file.
    ResidualANNPFTICPolicy(
        run / "model.zip", agent_period=20, scope="contact", action_config=DEFAULT_ACTION
    )
    (run / "residual_config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        ResidualANNPFTICPolicy(run / "model.zip")


def test_truncated_mismatched_or_foreign_model_files_fail_at_load(tiny_run, tmp_path):
    import json

    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run = _copy_run(tiny_run, tmp_path)
    data = (run / "model.zip").read_bytes()
    (run / "model.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="could not load an SB3 model"):
        ResidualANNPFTICPolicy(run / "model.zip")
    (run / "model.zip").write_bytes(data)
    config = json.loads((run / "residual_config.json").read_text())
    config["action"]["force_offset_limit"] = 5.0  # a 6-entry action: not this model's
    (run / "residual_config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match=r"needs \(19,\) to \(6,\)"):
        ResidualANNPFTICPolicy(run / "model.zip")
    (run / "residual_config.json").write_text((tiny_run / "residual_config.json").read_text())
    from policies.residual.saved import save_normalization

    foreign = VecNormalize(DummyVecEnv([lambda: gym.make("envs:TwoLinkWall-v0")]))
    save_normalization(foreign, run / "vecnormalize.npz")
    with pytest.raises(ValueError, match="another env"):
        ResidualANNPFTICPolicy(run / "model.zip")


def test_a_center_moves_a_zero_and_keeps_the_box():
    center = (1.99, 0.34, 1.04, 195.0, 0.5)
    config = ResidualActionConfig(center=center)
    low, high = config.factor_bounds()
    assert np.allclose(parse_residual_action(np.zeros(5), config)[0], center, rtol=1e-15)
    assert np.allclose(parse_residual_action(np.ones(5), config)[0], high)
    assert np.allclose(parse_residual_action(-np.ones(5), config)[0], low)
    grid = np.linspace(-1, 1, 41)
    for i in range(5):
        values = [parse_residual_action(np.eye(5)[i] * a, config)[0][i] for a in grid]
        assert np.all(np.diff(values) >= 0)  # non-decreasing in a_i
    with pytest.raises(ValueError, match="center must lie in the box"):
        ResidualActionConfig(center=(3.0, 1.0, 1.0, 1.0, 1.0))
    # The default center (1) is the first agent's map, bit for bit.
    a = np.random.default_rng(0).uniform(-1, 1, 5)
    log_r = np.where(a >= 0, np.log(DEFAULT_ACTION.up), np.log(DEFAULT_ACTION.down))
    assert np.array_equal(parse_residual_action(a)[0], np.exp(a * log_r))


def test_ctrl_c_saves_a_checkpoint_and_says_how_to_resume(tmp_path, monkeypatch, capsys):
    from stable_baselines3.common.callbacks import BaseCallback

    from train.rl import train_residual
    from train.rl.run_folder import checkpoint_steps

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 128:
                raise KeyboardInterrupt
            return True

    original = train_residual._make_callbacks
    monkeypatch.setattr(
        train_residual, "_make_callbacks", lambda *a, **k: [*original(*a, **k), Interrupt()]
    )
    out = tmp_path / "run"
    common = [
        "--out", str(out), "--no-progress-bar", "--eval-freq", "100000",
        "--checkpoint-freq", "100000", "--hp", "n_envs=2", "--hp", "n_steps=64",
        "--hp", "batch_size=64", "--hp", "n_epochs=1",
    ]  # fmt: skip
    assert train_residual.main(["--timesteps", "100000", *common]) == 130  # no traceback
    saved = sorted((out / "checkpoints").glob("ppo_*_steps.zip"))
    assert len(saved) == 1
    steps = checkpoint_steps(saved[0])
    assert steps is not None and steps >= 128
    assert (out / "checkpoints" / f"ppo_vecnormalize_{steps}_steps.npz").is_file()
    assert f"--resume {saved[0]}" in capsys.readouterr().out
    monkeypatch.setattr(train_residual, "_make_callbacks", original)
    resume = ["--timesteps", str(steps + 128), "--resume", str(saved[0])]
    assert train_residual.main([*resume, *common]) == 0
    assert (out / "model.zip").is_file()


def test_failure_rate_logger_counts_finished_episodes_by_reason():
    from train.rl.callbacks import FailureRateLogger

    class Recorder:  # SB3's logger, as far as the callback uses it
        def __init__(self) -> None:
            self.values: dict[str, float] = {}

        def record(self, key: str, value: float) -> None:
            self.values[key] = value

    class Model:
        logger = Recorder()

    callback = FailureRateLogger()
    callback.model = Model()  # BaseCallback.logger is the model's logger
    infos = [{"failure_reason": "force_limit"}, {"failure_reason": None}, {}, {}]
    callback.locals = {"dones": np.array([True, True, False, True]), "infos": infos}
    callback._on_step()
    callback._on_rollout_end()
    assert Model.logger.values == {
        "rollout/failure_rate": 1 / 3,
        "rollout/failures_force_limit": 1 / 3,
    }
