"""The native vector ``forcetrack/TwoLinkWallResidual-v0``: bit-identical to N single residual
envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_same
from gymnasium.vector import AutoresetMode

from forcetrack import envs
from forcetrack.envs.vector import AutoresetDisabledError
from forcetrack.policies.residual.vector_env import TwoLinkWallResidualVectorEnv

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
INFO_KEYS = (
    "reward_force",
    "reward_y",
    "reward_action_rate",
    "reward_failure",
    "inner_steps",
    "controller_mode",
    "force_offset",
    "time",
    "contact_force",
)


def _singles(n: int, per_env: dict[str, list], **kwargs) -> list[gym.Env]:
    return [
        gym.make(ENV_ID, **kwargs, **{k: v[i] for k, v in per_env.items()}).unwrapped
        for i in range(n)
    ]


def _random_actions(rng: np.random.Generator, n: int, k: int, scale: float) -> np.ndarray:
    return (scale * rng.standard_normal((n, k))).astype(np.float32)


def _compare(n, steps, per_env, action_scale=0.6, seed=3, **kwargs):
    """Step N single envs (autoresetting as SyncVectorEnv's NEXT_STEP) and the vector env."""
    singles = _singles(n, per_env, **kwargs)
    vec = gym.make_vec(ENV_ID, num_envs=n, **kwargs, **per_env)
    assert isinstance(vec.unwrapped, TwoLinkWallResidualVectorEnv)
    obs_v, info_v = vec.reset(seed=seed)
    obs_s = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    assert np.array_equal(obs_v, np.stack([o for o, _ in obs_s]))
    rng = np.random.default_rng(0)
    k = vec.single_action_space.shape[0]
    done = np.zeros(n, dtype=bool)
    ends = 0
    for _ in range(steps):
        actions = _random_actions(rng, n, k, action_scale)
        obs_v, r_v, term_v, trunc_v, info_v = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                o, info = env.reset()
                r, term, trunc = 0.0, False, False
            else:
                o, r, term, trunc, info = env.step(actions[i])
            assert np.array_equal(obs_v[i], o), f"row {i}"
            assert r_v[i] == r and term_v[i] == term and trunc_v[i] == trunc, f"row {i}"
            for key in INFO_KEYS:
                assert np.array_equal(info_v[key][i], info[key]), (key, i)
            assert info_v["failure_reason"][i] == info.get("failure_reason")
            assert np.array_equal(info_v["gain_factors"][i], info["gain_factors"])
        done = term_v | trunc_v
        ends += int(done.sum())
    vec.close()
    return ends


@pytest.mark.parametrize("whole_chunk_rows", [256, 0])
def test_vector_matches_single_envs_through_autoresets_scope_contact(whole_chunk_rows, monkeypatch):
    # Soft to stiff walls (the stiffest fails under random gains), noise on one row,
    # randomized force profiles, short episodes so that autoresets happen. Noise blocks of the
    # whole 4096-row chunk (a batch this small), or of 256 rows (a large batch's): the rows
    # pause for a fresh block inside agent blocks and approaches either way.
    monkeypatch.setattr("forcetrack.envs.noise.WHOLE_CHUNK_ROWS", whole_chunk_rows)
    per_env = {
        "wall_stiffness": [700.0, 2000.0, 16000.0, 30000.0],
        "force_noise_std": [0.0, 0.5, 0.0, 0.0],
    }
    ends = _compare(
        4, 260, per_env, scope="contact", end_on_release=True, randomization=None,
        force_mean_range=(20.0, 80.0), force_amplitude_range=(0.0, 20.0), episode_time=4.0,
    )  # fmt: skip
    assert ends >= 4  # several episodes ended and were reset


def test_vector_matches_single_envs_scope_always_with_failures():
    per_env = {"wall_position": [0.99, 1.0, 1.01]}
    ends = _compare(
        3, 240, per_env, action_scale=2.0, scope="always", episode_time=4.0,
        force_margin=5.0, randomization="suite",
    )  # fmt: skip
    assert ends >= 3


def test_same_step_autoreset_reports_the_final_observation():
    kwargs = dict(scope="contact", end_on_release=True, episode_time=4.0)
    nxt = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    same = gym.make_vec(ENV_ID, num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    nxt.reset(seed=5)
    same.reset(seed=5)
    zeros = np.zeros((2, 5), dtype=np.float32)
    for _ in range(400):
        o_n, r_n, t_n, tr_n, _ = nxt.step(zeros)
        o_s, r_s, t_s, tr_s, info = same.step(zeros)
        assert np.array_equal(r_n, r_s) and np.array_equal(t_n | tr_n, t_s | tr_s)
        if (t_s | tr_s).any():
            rows = np.flatnonzero(t_s | tr_s)
            assert info["_final_obs"][rows].all()
            for i in rows:
                assert np.array_equal(info["final_obs"][i], o_n[i])  # NEXT_STEP's last obs
            o_n, _, _, _, _ = nxt.step(zeros)  # NEXT_STEP resets now
            assert np.array_equal(o_n[rows], o_s[rows])  # the same fresh episode
            return
    pytest.fail("no episode ended")


def test_disabled_autoreset_matches_sync_vector_env_through_masked_resets():
    import copy

    disabled = AutoresetMode.DISABLED
    # Row 2's stiff wall ends its episodes early (force_limit: terminations), rows 0 and 1
    # truncate at the 3.5 s horizon: masked resets of one row mid-way through the others' episodes.
    per_env = {"wall_stiffness": [700.0, 16000.0, 30000.0]}
    kwargs = dict(
        scope="contact", end_on_release=True, randomization=None, episode_time=3.5,
        force_mean_range=(20.0, 80.0), force_amplitude_range=(0.0, 20.0),
    )  # fmt: skip
    native = gym.make_vec(ENV_ID, num_envs=3, autoreset_mode=disabled, **kwargs, **per_env)
    reference = gym.vector.SyncVectorEnv(
        [
            (lambda i=i: gym.make(ENV_ID, **kwargs, **{k: v[i] for k, v in per_env.items()}))
            for i in range(3)
        ],
        autoreset_mode=disabled,
    )
    assert native.metadata["autoreset_mode"] == disabled
    assert_same(native.reset(seed=[1, 2, 3]), reference.reset(seed=[1, 2, 3]), "reset")
    rng = np.random.default_rng(0)
    terminations = truncations = partial_resets = 0
    for step in range(30):
        actions = _random_actions(rng, 3, 5, 0.6)
        results = [env.step(actions) for env in (native, reference)]
        assert_same(*results, f"step {step}")
        obs, _, terminated, truncated, _ = results[1]
        done = terminated | truncated
        if not done.any():
            continue
        terminations += int(terminated.sum())
        truncations += int(truncated.sum())
        # Stepping a finished row is refused, as SyncVectorEnv's assert (checked once, on a
        # copy: Sync steps the rows before the first finished one, then asserts).
        if terminations + truncations == int(done.sum()):
            with pytest.raises(AssertionError):
                copy.deepcopy(reference).step(actions)
        with pytest.raises(AutoresetDisabledError, match="reset them first") as refused:
            native.step(actions)
        assert isinstance(refused.value, gym.error.ResetNeeded | AssertionError)
        # Only the masked rows reset (every other masked reset seeded); the refused step
        # changed nothing, or the next steps would differ.
        seeds = [100 + step + i if done[i] and step % 2 else None for i in range(3)]
        results = [
            env.reset(seed=seeds, options={"reset_mask": done.copy()})
            for env in (native, reference)
        ]
        assert_same(*results, f"reset_mask {done} after step {step}")
        assert np.array_equal(results[0][0][~done], obs[~done])
        partial_resets += int(not done.all())
    assert terminations >= 3 and truncations >= 2 and partial_resets >= 3


def test_bad_inputs_raise_clear_errors_and_change_nothing():
    vec = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.zeros((2, 5)))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0, 0, 0, 0, np.nan], [0, 0, 0, 0, 0]]))
    with pytest.raises(ValueError, match="scope"):
        gym.make_vec(ENV_ID, num_envs=2, scope="sometimes")
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec(ENV_ID, num_envs=2, autoreset_mode="Never")
    # After the refused steps, the env steps on exactly like a fresh one with the same seed.
    fresh = gym.make_vec(ENV_ID, num_envs=2)
    fresh.reset(seed=0)
    a = np.full((2, 5), 0.3, dtype=np.float32)
    assert np.array_equal(vec.step(a)[0], fresh.step(a)[0])


def test_callable_tasks_are_refused_with_a_clear_error():
    task = envs.CallableTask(
        lambda t: (np.array([1.0, 1.0]), np.zeros(2), np.zeros(2)),
        lambda t: (np.array([50.0, 0.0]), np.zeros(2)),
    )
    vec = gym.make_vec(ENV_ID, num_envs=2, task=task)
    with pytest.raises(ValueError, match="CallableTask"):
        vec.reset(seed=0)


def test_vector_matches_single_envs_with_a_tuned_center():
    from forcetrack.policies.residual.action import ResidualActionConfig

    center = ResidualActionConfig(center=(1.99, 0.34, 1.04, 195.0, 0.5))
    per_env = {"wall_stiffness": [900.0, 22000.0]}
    ends = _compare(
        2, 200, per_env, scope="contact", end_on_release=True, episode_time=4.0,
        action_config=center, randomization=None,
    )  # fmt: skip
    assert ends >= 2


def test_a_reset_that_raises_changes_nothing():
    kwargs = dict(scope="contact", force_mean_range=(20.0, 80.0), force_amplitude_range=(0.0, 20.0))
    vec = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    fresh = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    vec.reset(seed=4)
    fresh.reset(seed=4)
    with pytest.raises(ValueError, match="wall_stiffness"):
        vec.reset(options={"wall_stiffness": -1.0})
    # The next (unseeded) reset draws the same walls and force profiles as if nothing happened.
    a, _ = vec.reset()
    b, _ = fresh.reset()
    assert np.array_equal(a, b)
    step = np.full((2, 5), 0.2, dtype=np.float32)
    assert np.array_equal(vec.step(step)[0], fresh.step(step)[0])
