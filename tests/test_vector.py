"""The native vector env ``gym.make_vec("forcetrack/TwoLinkWall-v0")`` and the batched controllers.

The reference for every equivalence is the obvious implementation: N single envs made with
``gym.make`` (so with ``TimeLimit``) inside Gymnasium's ``SyncVectorEnv``, with the same
constructor keywords, seeds, reset options and actions.
"""

from __future__ import annotations

import inspect
import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import push_policy
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

from forcetrack import envs
from forcetrack.envs import CallableTask, RandomizationConfig, SinusoidalTask
from forcetrack.envs.vector import TwoLinkWallVectorEnv
from forcetrack.envs.vector_kernel import PARALLEL_MIN_ENVS
from forcetrack.policies import AFTICPolicy, ANNPFTICPolicy
from forcetrack.policies.batch import PARALLEL_MIN_ROWS, controller_step_parallel
from forcetrack.policies.controller import controller_step_batch

RANDOMIZATION = RandomizationConfig(
    wall_stiffness=(500.0, 20000.0),
    wall_position=(0.98, 1.02),
    m1=(1.5, 2.5),
    m2=(2.5, 4.5),
    friction_scale=(0.5, 2.0),
    force_noise_std=(0.0, 1.0),
)
ATOL = 1e-12
# Numba keys a cache on the function's own file; the batch kernels flush theirs when envs/ or
# policies/ change (envs.jit_cache.invalidate_stale_caches), but other cached callers are not
# tracked.
STALE_CACHE_HINT = (
    "parallel and serial controllers disagree; if a numba cache is stale after an edit, "
    "delete its folder (envs.jit_cache.cache_folder())"
)
CONSTRUCTOR_DEFAULTS = {
    name: parameter.default
    for name, parameter in inspect.signature(TwoLinkWallVectorEnv).parameters.items()
}


def sync_reference(per_env_kwargs: list[dict], **shared) -> SyncVectorEnv:
    """N single envs via gym.make (TimeLimit included), one keyword set each."""
    return SyncVectorEnv(
        [
            lambda kw=kw: gym.make("forcetrack/TwoLinkWall-v0", **shared, **kw)
            for kw in per_env_kwargs
        ]
    )


def vector_from(per_env_kwargs: list[dict], **shared) -> gym.vector.VectorEnv:
    """The native vector env with each keyword given as a per-env list."""
    keys = sorted({k for kw in per_env_kwargs for k in kw})
    columns = {
        key: [kw.get(key, CONSTRUCTOR_DEFAULTS[key]) for kw in per_env_kwargs] for key in keys
    }
    return gym.make_vec(
        "forcetrack/TwoLinkWall-v0", num_envs=len(per_env_kwargs), **shared, **columns
    )


def assert_close(x: np.ndarray, y: np.ndarray, name: str = "") -> None:
    """Equal to ``ATOL``, NaN positions included (fast path: bitwise equal)."""
    if not np.array_equal(x, y):
        np.testing.assert_allclose(x, y, rtol=0, atol=ATOL, err_msg=name)


def assert_infos_equal(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for key in a:
        x, y = a[key], b[key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        if x.dtype == object:
            assert x.tolist() == y.tolist(), key
        elif x.dtype == np.bool_:
            assert np.array_equal(x, y), (key, x, y)
        else:
            assert_close(x, y, key)


def assert_same_rollout(vec, ref, steps: int, seed, options=None, policy=push_policy) -> dict:
    """Step both with the same actions; return counts of terminations/truncations seen."""
    obs_v, info_v = vec.reset(seed=seed, options=options)
    obs_r, info_r = ref.reset(seed=seed, options=options)
    assert_close(obs_v, obs_r, "obs")
    assert_infos_equal(info_v, info_r)
    seen = {"terminated": 0, "truncated": 0, "autoreset": 0, "reasons": set()}
    done = np.zeros(vec.num_envs, dtype=bool)
    for _ in range(steps):
        actions = policy(obs_r)
        obs_v, rew_v, term_v, trunc_v, info_v = vec.step(actions)
        obs_r, rew_r, term_r, trunc_r, info_r = ref.step(actions)
        assert_close(obs_v, obs_r, "obs")
        assert_close(rew_v, rew_r, "reward")
        assert np.array_equal(term_v, term_r) and np.array_equal(trunc_v, trunc_r)
        assert_infos_equal(info_v, info_r)
        seen["autoreset"] += int(done.sum())
        done = term_r | trunc_r
        seen["terminated"] += int(term_r.sum())
        seen["truncated"] += int(trunc_r.sum())
        if "termination_reason" in info_r:
            seen["reasons"] |= set(info_r["termination_reason"][info_r["_termination_reason"]])
    return seen


# ---------------------------------------------------------------------- API contract
def test_make_vec_gives_the_native_vector_env_with_gymnasium_conventions():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=3)
    single = gym.make("forcetrack/TwoLinkWall-v0")
    assert isinstance(vec, TwoLinkWallVectorEnv)
    assert vec.num_envs == 3
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert isinstance(vec.metadata["autoreset_mode"], AutoresetMode)
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space == batch_space(single.observation_space, 3)
    assert vec.action_space == batch_space(single.action_space, 3)
    # make_vec passes the spec's episode length to a vector entry point instead of a TimeLimit.
    assert vec.max_episode_steps == envs.MAX_EPISODE_STEPS == 10_000
    assert vec.spec.id == "forcetrack/TwoLinkWall-v0"
    obs, info = vec.reset(seed=0)
    assert obs.shape == (3, 19) and obs.dtype == np.float64
    assert vec.observation_space.contains(obs)
    obs, rewards, terminated, truncated, info = vec.step(np.zeros((3, 2)))
    assert rewards.shape == (3,) and rewards.dtype == np.float64
    assert terminated.dtype == truncated.dtype == np.bool_
    assert info["ee_velocity"].shape == (3, 2) and info["_ee_velocity"].all()
    # Gymnasium's sync vectorization of the single env remains available.
    sync = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=3, vectorization_mode="sync")
    assert isinstance(sync, SyncVectorEnv)
    vec.close()
    sync.close()


def test_returned_arrays_are_not_views_of_internal_buffers():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    obs0, info0 = vec.reset(seed=0)
    kept = obs0.copy(), info0["ee_velocity"].copy()
    obs1, *_ = vec.step(np.ones((2, 2)))
    vec.step(np.ones((2, 2)))
    np.testing.assert_array_equal(obs0, kept[0])
    np.testing.assert_array_equal(info0["ee_velocity"], kept[1])
    assert not np.shares_memory(obs1, vec.step(np.ones((2, 2)))[0])


def test_step_before_reset_and_bad_actions_raise():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.zeros((2, 2)))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"wall_stiffness": [1000.0, 0.0, 1000.0]}, "wall_stiffness"),
        ({"wall_stiffness": [1000.0, 2000.0]}, "wall_stiffness"),
        ({"m1": [[1.0], [2.0], [3.0]]}, "m1"),
        ({"q0": [(0.1, 0.2)] * 2}, "q0"),
        ({"q0": [(0.1, 0.2), (0.1, 0.2), (0.1, math.nan)]}, "q0"),
        ({"case": [1, 2, 3]}, "case"),
        ({"task": ["sine", None, None]}, "task"),
        ({"friction": [True, "yes", True]}, "friction"),
        ({"max_joint_speed": [1.0, 2.0, -1.0]}, "max_joint_speed"),
        ({"randomization": [None, {"not_a_field": (1, 2)}, None]}, "randomization"),
        ({"reward_weights": "x"}, "reward_weights"),
        ({"torque_limit": [1.0, 2.0, 3.0]}, "torque_limit"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"render_mode": "human"}, "render_mode"),
        ({"num_envs": 0}, "num_envs"),
    ],
)
def test_invalid_constructor_arguments_raise_naming_the_field(kwargs, field):
    kwargs = {"num_envs": 3, **kwargs}
    with pytest.raises(ValueError, match=field):
        TwoLinkWallVectorEnv(**kwargs)


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"stiffness": 1.0}, "unknown reset option"),
        ({"wall_stiffness": [1.0, 2.0]}, "wall_stiffness"),
        ({"wall_stiffness": [1.0, -2.0, 3.0]}, "wall_stiffness"),
        ({"q0": np.zeros((2, 2))}, "q0"),
        ({"dq0": (0.0, math.inf)}, "dq0"),
        ({"case": [1, 1, 5]}, "case"),
    ],
)
def test_invalid_reset_options_raise_naming_the_field(options, field):
    vec = TwoLinkWallVectorEnv(num_envs=3)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=field):
        vec.reset(seed=0, options=options)
    vec.reset(seed=0)  # and the env works again
    vec.step(np.zeros((3, 2)))


def test_reset_mask_validation_matches_sync_vector_env():
    vec = TwoLinkWallVectorEnv(num_envs=3)
    vec.reset(seed=0)
    with pytest.raises(TypeError):
        vec.reset(options={"reset_mask": [True, False, True]})
    with pytest.raises(ValueError):
        vec.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(TypeError):
        vec.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError):
        vec.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(ValueError, match="length"):
        vec.reset(seed=[1, 2])


# ---------------------------------------------------------------------- equivalence
def test_per_env_plants_noise_randomization_termination_and_autoreset_match_single_envs():
    per_env = [
        {},  # the paper's plant
        {"wall_stiffness": 8000.0, "wall_position": 0.98, "m1": 2.5, "force_noise_std": 0.7},
        {"randomization": RANDOMIZATION},  # noise std and plant drawn at every reset
        {"max_joint_speed": 1.5, "case": 2},  # runaway: terminates over and over
        {"m1": 1e-300, "m2": 1e-300, "max_joint_speed": 1e308},  # non-finite at once
        {"friction": False, "disturbance_scale": 2.0, "q0": (1.3, 1.2), "wall_damping": 0.0},
    ]
    # substeps given: "auto" refuses the 1e-300 kg tip (it would need ~1e150 substeps).
    vec = vector_from(per_env, max_episode_steps=700, substeps=1)
    ref = sync_reference(per_env, max_episode_steps=700, substeps=1)
    seen = assert_same_rollout(vec, ref, steps=1600, seed=11)
    assert seen["truncated"] >= 8  # rows 0–2 and 5 truncated at steps 700 and 1401
    assert seen["terminated"] >= 10
    assert seen["reasons"] == {"joint_speed_limit", "non_finite_state"}
    assert seen["autoreset"] >= 18


def test_auto_substeps_per_sub_env_match_single_envs():
    # Each row picks its own substeps from its wall (1, 6 and 19 here), as the single env does.
    per_env = [{}, {"wall_stiffness": 1e6}, {"wall_stiffness": 1e7, "wall_damping": 0.0}]
    vec = vector_from(per_env, max_episode_steps=300)
    ref = sync_reference(per_env, max_episode_steps=300)
    vec.reset(seed=0)
    assert vec.unwrapped.substeps.tolist() == [1, 6, 19]
    assert_same_rollout(vec, ref, steps=400, seed=3)
    assert [e.unwrapped.substeps for e in ref.envs] == [1, 6, 19]


@pytest.mark.parametrize("whole_chunk_rows", [256, 0])
@pytest.mark.parametrize("n", [1, 2])
def test_noise_alone_matches_single_envs_over_several_noise_chunks(
    n, whole_chunk_rows, monkeypatch
):
    # 4096-row chunks in the single env; here blocks of the whole chunk (a batch this small) or,
    # forced, of 256 rows (a large batch's): 9000 steps cross both boundaries, and the truncation
    # at 4500 discards a partly used chunk.
    monkeypatch.setattr("forcetrack.envs.noise.WHOLE_CHUNK_ROWS", whole_chunk_rows)
    per_env = [{"force_noise_std": 0.5 + i} for i in range(n)]
    vec = vector_from(per_env, max_episode_steps=4500)
    assert vec.unwrapped._noise.block == (4096 if whole_chunk_rows else 256)
    ref = sync_reference(per_env, max_episode_steps=4500)
    seen = assert_same_rollout(vec, ref, steps=9001, seed=21, policy=lambda obs: obs[:, :2] * 0)
    assert seen["truncated"] == 2 * n


def test_a_sweep_large_enough_for_the_parallel_kernel_matches_single_envs():
    n = 2 * PARALLEL_MIN_ENVS
    per_env = [
        {
            "wall_stiffness": float(k),
            "wall_position": 0.98 + 0.002 * i,
            "m2": 2.5 + 0.05 * i,
            "force_noise_std": 0.1 * (i % 3),
            "randomization": RANDOMIZATION if i % 5 == 0 else None,
            "max_joint_speed": 2.0 if i == 7 else 100.0,
        }
        for i, k in enumerate(np.geomspace(500.0, 20000.0, n))
    ]
    vec = vector_from(per_env, max_episode_steps=250)
    ref = sync_reference(per_env, max_episode_steps=250)
    seen = assert_same_rollout(vec, ref, steps=600, seed=100)
    assert seen["truncated"] >= 2 * (n - 1) and seen["terminated"] > 0


def test_contact_phase_with_per_env_reset_options_matches_single_envs():
    # Reset options, one value per env, for the first episode only: after truncation at step
    # 3400 the autoreset returns every env to its constructor defaults, as SyncVectorEnv does.
    n = 4
    options = {
        "wall_stiffness": np.array([500.0, 2000.0, 6000.0, 20000.0]),
        "wall_position": [1.0, 1.01, 0.99, 1.0],
        "m2": np.array([3.0, 3.5, 2.5, 4.0]),
        "force_noise_std": [0.0, 0.3, 0.0, 1.0],
        "friction": [True, False, True, True],
        "case": [1, 2, 2, 1],
        "q0": np.array([[math.pi / 2, math.pi / 3]] * 2 + [[1.4, 1.1]] * 2),
    }
    per_env = [{"force_noise_std": 0.2 * i} for i in range(n)]
    vec = vector_from(per_env, max_episode_steps=3400)
    ref = options_reference(per_env, max_episode_steps=3400)
    seen = assert_same_rollout(vec, ref, steps=3600, seed=[5, 6, 7, 8], options=options)
    assert seen["truncated"] == n


class OptionsPerEnv(gym.Wrapper):
    """Picks entry ``index`` of per-env reset options: what each single env is given."""

    def __init__(self, env: gym.Env, index: int) -> None:
        super().__init__(env)
        self.index = index

    def reset(self, *, seed=None, options=None):
        if options:
            options = {k: pick(k, v, self.index) for k, v in options.items()}
        return self.env.reset(seed=seed, options=options)


def options_reference(per_env_kwargs: list[dict], **shared) -> SyncVectorEnv:
    """``sync_reference`` whose env ``i`` takes entry ``i`` of per-env reset options."""
    return SyncVectorEnv(
        [
            lambda kw=kw, i=i: OptionsPerEnv(
                gym.make("forcetrack/TwoLinkWall-v0", **shared, **kw), i
            )
            for i, kw in enumerate(per_env_kwargs)
        ]
    )


def pick(key: str, value, index: int):
    if key in ("q0", "dq0"):
        return value[index] if np.ndim(value) == 2 else value
    if key == "task":
        return value[index] if isinstance(value, (list, tuple)) else value
    return value[index] if np.ndim(value) == 1 else value


def test_reset_mask_resets_only_the_masked_envs_like_sync_vector_env():
    per_env = [{"force_noise_std": 0.5}, {"randomization": RANDOMIZATION}, {}]
    vec = vector_from(per_env)
    ref = options_reference(per_env)
    assert_same_rollout(vec, ref, steps=300, seed=3)
    mask = np.array([True, False, True])
    options = {"reset_mask": mask, "wall_position": [0.99, 5.0, 1.01]}
    obs_v, info_v = vec.reset(options=dict(options))
    obs_r, info_r = ref.reset(options=dict(options))
    np.testing.assert_array_equal(obs_v, obs_r)
    assert_infos_equal(info_v, info_r)
    assert not info_v["_time"][1] and info_v["time"][1] == 0.0
    for _ in range(300):
        actions = push_policy(obs_r)
        obs_v, *_, info_v = vec.step(actions)
        obs_r, *_, info_r = ref.step(actions)
        np.testing.assert_array_equal(obs_v, obs_r)
        assert_infos_equal(info_v, info_r)


def test_reset_rows_reads_only_the_masked_rows_and_resets_as_reset():
    """``reset_rows`` (composing envs: placeholders in the other rows) resets the masked rows as
    ``reset`` with the mask does, bit for bit, and ignores the other rows' values, which
    ``reset`` refuses."""
    per_env = [{"force_noise_std": 0.5}, {"randomization": RANDOMIZATION}, {}]
    vec, ref = vector_from(per_env), vector_from(per_env)
    for env in (vec, ref):
        env.reset(seed=3)
    mask = np.array([True, False, True])
    options = {"wall_stiffness": [2000.0, -1.0, 5000.0]}  # row 1's: a placeholder here
    with pytest.raises(ValueError, match="wall_stiffness"):
        ref.reset(options={**options, "reset_mask": mask})
    good = {"wall_stiffness": [2000.0, 3000.0, 5000.0]}
    info_v = vec.reset_rows(mask, options)
    obs_r, info_r = ref.reset(options={**good, "reset_mask": mask})
    np.testing.assert_array_equal(vec.arm_batch().obs, obs_r)
    assert_infos_equal(info_v, info_r)
    for _ in range(200):
        actions = push_policy(obs_r)
        obs_v, *_ = vec.step(actions)
        obs_r, *_ = ref.step(actions)
        np.testing.assert_array_equal(obs_v, obs_r)


def test_python_tasks_fall_back_per_env_and_match_single_envs():
    paper = envs.paper_task(2)

    def path(t):
        ref = paper.reference(t)
        return ref.x, ref.dx, ref.ddx

    def force(t):
        ref = paper.reference(t)
        return ref.force, ref.dforce

    tasks = [CallableTask(path, force), SinusoidalTask(force_mean=30.0), None]
    per_env = [{"task": t} for t in tasks]
    vec = vector_from(per_env, max_episode_steps=400)
    ref = sync_reference(per_env, max_episode_steps=400)
    assert_same_rollout(vec, ref, steps=500, seed=0)
    # A per-env task in the reset options switches rows between kernel and Python references.
    options = {"task": [None, CallableTask(path, force), SinusoidalTask(force_mean=10.0)]}
    ref = options_reference(per_env)
    vec = vector_from(per_env)
    assert_same_rollout(vec, ref, steps=200, seed=1, options=options)


def test_truncation_at_the_registered_ten_thousand_steps_like_time_limit():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    vec.reset(seed=0)
    hold = np.array([[60.0, 20.0], [60.0, 20.0]])
    for step in range(1, 10_001):
        obs, _, terminated, truncated, info = vec.step(hold)
        assert not terminated.any()
        assert truncated.all() == (step == 10_000)
    assert info["time"] == pytest.approx([10.0, 10.0])
    obs, rewards, terminated, truncated, info = vec.step(hold)  # NEXT_STEP autoreset
    assert (obs[:, 18] == 0.0).all() and (rewards == 0.0).all()
    assert not terminated.any() and not truncated.any()
    assert (info["applied_torque"] == 0.0).all()


def test_seeding_is_deterministic_and_per_env():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=3, randomization=RANDOMIZATION)
    first = vec.reset(seed=4)[0]
    again = vec.reset(seed=[4, 5, 6])[0]
    np.testing.assert_array_equal(first, again)
    assert vec.np_random_seed == (4, 5, 6)

    def roll(seed):
        obs, _ = vec.reset(seed=seed)
        out = [obs]
        for _ in range(300):
            obs, *_ = vec.step(push_policy(obs))
            out.append(obs)
        return np.array(out)

    a, b = roll(9), roll(9)
    np.testing.assert_array_equal(a, b)
    c = roll([9, 10, 99])
    np.testing.assert_array_equal(a[:, :2], c[:, :2])  # same seeds, same rows
    assert not np.array_equal(a[:, 2], c[:, 2])
    # Seeds leave the other rows' generators alone; None keeps a generator going.
    vec.reset(seed=[None, 10, None])
    assert vec.np_random_seed == (9, 10, 99)
    single = gym.make("forcetrack/TwoLinkWall-v0", randomization=RANDOMIZATION).unwrapped
    single.reset(seed=10)
    np.testing.assert_array_equal(vec.unwrapped.plant_parameters[1], single._p)


def test_rgb_array_render_gives_one_frame_per_env():
    pytest.importorskip("pygame")
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (500, 500, 3) and frames[0].dtype == np.uint8
    vec.close()


# ---------------------------------------------------------------------- batched controllers
def start_near_the_wall() -> dict:
    """Constructor keywords: the paper's path shifted to start at x_d = 0.9 m, the arm on it."""
    shift = math.asin(0.9 / 1.4) + math.pi / 4
    task = SinusoidalTask(phase=(-math.pi / 4 + shift, math.pi / 4 + shift))
    x, y = task.reference(0.0).x
    c2 = (x * x + y * y - 2.0) / 2.0  # inverse kinematics with l1 = l2 = 1
    q2 = math.acos(c2)
    return {"task": task, "q0": (math.atan2(y, x) - math.atan2(math.sin(q2), 1.0 + c2), q2)}


@pytest.mark.parametrize("policy_class", [ANNPFTICPolicy, AFTICPolicy])
def test_batched_predict_equals_serial_loop_and_single_policies(policy_class):
    n = 2 * PARALLEL_MIN_ROWS  # large enough for the parallel kernel
    # Walls stiff and soft, near and far: the rows engage at different steps (~160–250); the
    # truncation at 450 restarts every row during contact (observed time goes back).
    vec = gym.make_vec(
        "forcetrack/TwoLinkWall-v0",
        num_envs=n,
        wall_stiffness=np.geomspace(500.0, 20000.0, n),
        wall_position=np.linspace(0.98, 1.03, n),
        max_episode_steps=450,
        **start_near_the_wall(),
    )
    batched = policy_class()
    fresh = policy_class()
    fresh.reset(n)
    serial = fresh.data  # the serial loop's rows
    singles = [policy_class() for _ in range(n)]
    obs, _ = vec.reset(seed=0)
    modes = set()
    for _ in range(600):
        actions, _ = batched.predict(obs)
        serial_actions = np.empty((n, 2))
        controller_step_batch(obs, batched.model, serial, serial_actions)
        single_actions = np.array([p.predict(o)[0] for p, o in zip(singles, obs, strict=True)])
        assert np.array_equal(actions, serial_actions), STALE_CACHE_HINT
        assert np.array_equal(actions, single_actions), STALE_CACHE_HINT
        modes |= set(batched.trace().mode.tolist())
        obs, *_ = vec.step(actions)
    for mine, theirs in zip(batched.data, serial, strict=True):
        assert mine.tobytes() == theirs.tobytes(), STALE_CACHE_HINT
    assert modes == {0.0, 1.0}  # free space and contact were both exercised


def test_parallel_kernel_is_bit_identical_to_the_serial_one_on_random_batches():
    policy = ANNPFTICPolicy()
    n = 257
    rng = np.random.default_rng(0)
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n)
    obs, _ = vec.reset(seed=0)
    policy.reset(n)
    a_state = type(policy.data)(*(x.copy() for x in policy.data))
    b_state = type(policy.data)(*(x.copy() for x in policy.data))
    a = np.empty((n, 2))
    b = np.empty((n, 2))
    for _ in range(50):
        noisy = obs + rng.normal(0.0, 1e-3, obs.shape) * (np.arange(19) != 18)
        controller_step_parallel(noisy, policy.model, a_state, a)
        controller_step_batch(noisy, policy.model, b_state, b)
        assert np.array_equal(a, b), STALE_CACHE_HINT
        for x, y in zip(a_state, b_state, strict=True):
            assert x.tobytes() == y.tobytes(), STALE_CACHE_HINT
        obs, *_ = vec.step(a)
