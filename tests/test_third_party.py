"""The third-party tools' recipes of docs/third-party.md, each on a tiny budget; a test skips
cleanly where its tool is not installed. rl-zoo's are in tests/test_rl_zoo.py."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import forcetrack.envs
import forcetrack.policies.residual  # registers the residual env
from forcetrack.policies import AFTICPolicy

PLANT_ID = "forcetrack/TwoLinkWall-v0"
RESIDUAL_ID = "forcetrack/TwoLinkWallResidual-v0"
HORIZON = 10_000  # steps of a 10 s episode at 1 ms: the termination reward is −HORIZON


def test_the_pages_record_video_one_liner_is_the_one_tested():
    from test_rl_zoo import RECORD_VIDEO  # the one-liner tests/test_rl_zoo.py runs

    page = (Path(__file__).resolve().parent.parent / "docs" / "third-party.md").read_text()
    assert f'python -c "{RECORD_VIDEO}"' in page


def test_register_envs_is_the_import():
    assert gym.register_envs(forcetrack.envs) is None
    assert PLANT_ID in gym.registry and RESIDUAL_ID in gym.registry


def test_sb3_make_vec_env_with_a_classical_policy():
    env_util = pytest.importorskip("stable_baselines3.common.env_util")
    from stable_baselines3.common.evaluation import evaluate_policy

    vec = env_util.make_vec_env(PLANT_ID, n_envs=2, seed=0, env_kwargs={"case": 1})
    mean, std = evaluate_policy(AFTICPolicy(), vec, n_eval_episodes=2)
    # Each step's reward lies in (−1, 0]; an episode that lasts the 10 s (AFTIC holds §5's wall)
    # returns more than −HORIZON, a terminated one at most −HORIZON.
    assert -HORIZON < mean < 0.0
    assert std == 0.0  # no noise, no randomization: the two envs' seeds give the same episode


@pytest.fixture(scope="module")
def residual_venv():
    env_util = pytest.importorskip("stable_baselines3.common.env_util")
    return env_util.make_vec_env(RESIDUAL_ID, n_envs=2, seed=0)


def _assert_a_residual_action(model, venv) -> None:
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2, 5)
    assert np.all(np.abs(action) <= 1.0)  # the residual's box: a ∈ [−1, 1]⁵


@pytest.mark.slow
def test_sb3_contrib_recurrent_ppo_on_the_residual_env(residual_venv):
    sb3_contrib = pytest.importorskip("sb3_contrib")
    model = sb3_contrib.RecurrentPPO(
        "MlpLstmPolicy", residual_venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
        device="cpu", policy_kwargs={"lstm_hidden_size": 16, "net_arch": [16]},
    )  # fmt: skip
    model.learn(256)
    assert model.num_timesteps >= 256
    _assert_a_residual_action(model, residual_venv)


@pytest.mark.slow
def test_sb3_contrib_tqc_on_the_residual_env(residual_venv):
    sb3_contrib = pytest.importorskip("sb3_contrib")
    model = sb3_contrib.TQC(
        "MlpPolicy", residual_venv, learning_starts=64, batch_size=32, buffer_size=1_000,
        seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16], "n_critics": 2},
    )  # fmt: skip
    model.learn(300)
    assert model.num_timesteps >= 300
    _assert_a_residual_action(model, residual_venv)


def test_a_cleanrl_style_loop_on_make_vec():
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    n, steps = 8, 64
    vec = gym.make_vec(PLANT_ID, num_envs=n, max_joint_speed=2.0)  # NEXT_STEP autoreset
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs_dim, act_dim = vec.single_observation_space.shape[0], vec.single_action_space.shape[0]
    actor = torch.nn.Sequential(torch.nn.Linear(obs_dim, 16), torch.nn.Tanh(),
                                torch.nn.Linear(16, act_dim))  # fmt: skip
    log_std = torch.nn.Parameter(torch.full((act_dim,), 6.0))  # σ ≈ 400 N·m: the arm runs away
    optimizer = torch.optim.Adam([*actor.parameters(), log_std], lr=1e-3)

    obs, _ = vec.reset(seed=0)
    log_probs, rewards, ended_before, resets = [], [], np.zeros(n, bool), 0
    for _ in range(steps):
        dist = torch.distributions.Normal(actor(torch.as_tensor(obs, dtype=torch.float32)),
                                          log_std.exp())  # fmt: skip
        action = dist.sample()
        log_probs.append(dist.log_prob(action).sum(-1))
        obs, reward, terminated, truncated, _ = vec.step(action.double().numpy())
        # NEXT_STEP: a row that ended on the previous step is reset now (reward 0, time 0).
        time = forcetrack.envs.unpack_obs(obs).time
        assert np.all(time[ended_before] == 0.0) and np.all(reward[ended_before] == 0.0)
        rewards.append(torch.as_tensor(reward, dtype=torch.float32))
        resets += int(ended_before.sum())
        ended_before = terminated | truncated
    returns = torch.stack(rewards).flip(0).cumsum(0).flip(0)
    loss = -(torch.stack(log_probs) * returns).mean()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    assert resets > 0  # the loop saw rows end (the joint-speed limit) and start again
    assert torch.isfinite(loss) and all(torch.isfinite(p).all() for p in actor.parameters())
    # a terminated step is rewarded −HORIZON, every other step lies in (−1, 0]
    every = torch.stack(rewards).numpy()
    assert np.all((every > -1.0) & (every <= 0.0) | (every == -HORIZON))
    vec.close()
