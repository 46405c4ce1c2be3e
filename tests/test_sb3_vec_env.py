"""``train.rl.sb3_vec_env.NativeVecEnv``: SB3's VecEnv contract over the native residual
vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from forcetrack import envs  # noqa: F401
from forcetrack.train.rl.sb3_vec_env import NativeVecEnv

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
KWARGS = {"scope": "contact", "end_on_release": True, "episode_time": 4.0}


def _native(n: int, **kwargs) -> NativeVecEnv:
    vector = gym.make_vec(
        ENV_ID, num_envs=n, autoreset_mode=AutoresetMode.SAME_STEP, **KWARGS, **kwargs
    )
    return NativeVecEnv(vector)


def test_matches_dummy_vec_env_of_single_envs_with_terminal_observations():
    n, seed = 3, 11
    native = _native(n)
    dummy = make_vec_env(ENV_ID, n_envs=n, env_kwargs=KWARGS, vec_env_cls=DummyVecEnv)
    native.seed(seed)
    dummy.seed(seed)
    obs_n, obs_d = native.reset(), dummy.reset()
    assert obs_n.dtype == np.float32 and obs_n.shape == (n, 18)
    assert np.array_equal(obs_n, obs_d)
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(300):
        actions = rng.uniform(-1, 1, (n, 5)).astype(np.float32)
        o_n, r_n, d_n, i_n = native.step(actions)
        o_d, r_d, d_d, i_d = dummy.step(actions)
        assert o_n.shape == (n, 18) and r_n.shape == (n,) and d_n.dtype == np.bool_
        assert np.array_equal(o_n, o_d) and np.allclose(r_n, r_d, rtol=0, atol=0)
        assert np.array_equal(d_n, d_d)
        for i in np.flatnonzero(d_n):
            assert np.array_equal(i_n[i]["terminal_observation"], i_d[i]["terminal_observation"])
            assert i_n[i]["TimeLimit.truncated"] == i_d[i].get("TimeLimit.truncated", False)
            assert i_n[i]["failure_reason"] == i_d[i]["failure_reason"]
            dones_seen += 1
    assert dones_seen >= n  # every sub-env finished at least one episode


def test_refuses_a_next_step_vector_env():
    vector = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(ValueError, match="SAME_STEP"):
        NativeVecEnv(vector)


def test_attributes_methods_and_wrappers(tmp_path):
    venv = _native(2)
    assert venv.get_attr("num_envs") == [2, 2]
    assert venv.get_attr("num_envs", indices=1) == [2]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    venv.set_attr("custom_flag", 3)
    assert venv.get_attr("custom_flag", indices=[0, 1]) == [3, 3]
    assert venv.env_method("__getattribute__", "num_envs", indices=[0]) == [2]
    monitored = VecMonitor(venv, info_keywords=("failure_reason",))
    norm = VecNormalize(monitored, norm_obs=True, norm_reward=True, clip_obs=10.0)
    norm.seed(0)
    norm.reset()
    for _ in range(50):
        obs, _, _, _ = norm.step(np.zeros((2, 5), np.float32))
        assert np.all(np.abs(obs) <= 10.0)
    from forcetrack.policies.residual.saved import restore_normalization, save_normalization

    path = tmp_path / "vecnormalize.npz"  # plain arrays, no pickle (policies.residual.saved)
    save_normalization(norm, path)
    loaded = restore_normalization(path, VecMonitor(_native(2)))
    assert np.array_equal(loaded.obs_rms.mean, norm.obs_rms.mean)
    assert np.array_equal(loaded.obs_rms.var, norm.obs_rms.var)
    assert loaded.ret_rms.count == norm.ret_rms.count and loaded.clip_obs == norm.clip_obs
    norm.close()
    loaded.close()
