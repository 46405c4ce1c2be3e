"""Issue 21: the envs work with the tools RL users already have (Gymnasium's checkers, wrappers,
pickling, specs, vector conventions, registration, rl-zoo)."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_same

from forcetrack import envs

ROOT = Path(__file__).resolve().parent.parent


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter on this tree, thread variables unset unless given."""
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "PYTHONPATH")}
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**base, "PYTHONPATH": str(ROOT), **env},
        capture_output=True,
        text=True,
        timeout=600,
    )


# ---------------------------------------------------------------------- item 2: threading
def test_the_vector_env_makes_numba_threads_wait_passively_even_after_torch():
    # torch first, as a training script does: numba's libgomp is its own, started later.
    result = run_python(
        "import torch, os, envs.vector; print(os.environ['OMP_WAIT_POLICY'])\n"
        "maps = open('/proc/self/maps').read()\n"
        "print(any('libgomp' in l and 'torch' not in l for l in maps.splitlines()))"
    )
    assert result.returncode == 0, result.stderr
    policy, numba_gomp_loaded = result.stdout.split()
    assert policy == "PASSIVE"
    assert numba_gomp_loaded == "False"  # so libgomp will read the setting when numba starts it


@pytest.mark.parametrize(
    "module",
    ["forcetrack.envs.vector_kernel", "forcetrack.policies.batch", "forcetrack.policies.residual"],
)
def test_every_module_with_parallel_kernels_sets_passive_waiting(module):
    name = (
        "forcetrack.policies.residual.kernel"
        if module == "forcetrack.policies.residual"
        else module
    )
    result = run_python(f"import os, {name}; print(os.environ['OMP_WAIT_POLICY'])")
    assert result.stdout.strip() == "PASSIVE", result.stderr


def test_import_envs_and_import_gymnasium_leave_the_wait_policy_alone():
    # Importing the packages must not change the OpenMP threading of programs that never run a
    # forcetrack kernel.
    result = run_python(
        "import os, gymnasium, forcetrack.envs, forcetrack.policies.residual\n"
        "print(os.environ.get('OMP_WAIT_POLICY', 'unset'))"
    )
    assert result.stdout.strip() == "unset", result.stderr


def test_a_wait_policy_the_user_set_wins():
    result = run_python(
        "import os, forcetrack.envs.vector; print(os.environ['OMP_WAIT_POLICY'])",
        OMP_WAIT_POLICY="ACTIVE",
    )
    assert result.stdout.strip() == "ACTIVE", result.stderr


# ---------------------------------------------------------------------- registration
def test_import_gymnasium_imports_nothing_of_forcetrack():
    result = run_python(
        "import sys, gymnasium as gym\n"
        "print([m for m in sys.modules if m == 'forcetrack' or m.startswith('forcetrack.')],"
        " [k for k in gym.registry if 'TwoLinkWall' in k])"
    )
    assert result.stdout.strip() == "[] []", result.stderr


def test_import_envs_is_cheap_and_registers_without_loading_numba():
    result = run_python(
        "import sys, gymnasium as gym, forcetrack.envs\n"
        "print('forcetrack/TwoLinkWall-v0' in gym.registry, 'numba' in sys.modules)"
    )
    assert result.stdout.split() == ["True", "False"], result.stderr


@pytest.mark.parametrize(
    "register",
    [
        "import forcetrack.envs, forcetrack.policies.residual",
        "import forcetrack.envs, forcetrack.policies.residual as r; gym.register_envs(r)",
    ],
)
def test_an_import_or_register_envs_registers_both_ids(register):
    result = run_python(
        f"import gymnasium as gym\n{register}\n"
        "print(sorted(k for k in gym.registry if 'TwoLinkWall' in k))"
    )
    assert result.stdout.strip() == str(sorted(IDS)), result.stderr


IDS = ["forcetrack/TwoLinkWall-v0", "forcetrack/TwoLinkWallResidual-v0"]
MODULE_IDS = [
    "forcetrack.envs:forcetrack/TwoLinkWall-v0",
    "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
]


def test_each_package_registers_its_own_envs_by_module_prefix():
    result = run_python(
        "import gymnasium as gym\n"
        f"e = gym.make({MODULE_IDS[1]!r})\n"
        "print(type(e.unwrapped).__name__, e.spec.id)\n"
        f"e = gym.make({MODULE_IDS[0]!r})\n"
        "print(type(e.unwrapped).__name__, e.spec.max_episode_steps)"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [
        "TwoLinkWallResidualEnv", "forcetrack/TwoLinkWallResidual-v0", "TwoLinkWallEnv", "10000"
    ]  # fmt: skip


def test_a_foreign_envs_package_in_the_working_directory_changes_nothing(tmp_path):
    """RL projects often have their own ``envs/`` (or ``envs.py``, ``policies.py``) beside their
    scripts; the working directory comes first on ``sys.path``."""
    (tmp_path / "envs").mkdir()
    (tmp_path / "envs" / "__init__.py").write_text("raise ImportError('the user envs')\n")
    (tmp_path / "policies.py").write_text("raise ImportError('the user policies')\n")
    (tmp_path / "train.py").write_text("raise ImportError('the user train')\n")
    script = (
        "import gymnasium as gym, forcetrack.envs, forcetrack.policies.residual\n"
        f"for env_id in {IDS + MODULE_IDS!r}:\n"
        "    env = gym.make(env_id); env.reset(seed=0)\n"
        "    print(env.spec.id)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == IDS + IDS


def test_nothing_generic_is_declared_for_site_packages():
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "entry-points" not in config["project"]  # no Gymnasium plugin hooks
    assert all(p.startswith("forcetrack.") for p in config["tool"]["setuptools"]["packages"])
    assert "py-modules" not in config["tool"]["setuptools"]
    on_disk = {
        "forcetrack." + ".".join(init.parent.relative_to(ROOT).parts)
        for layer in ("envs", "policies", "train")
        for init in (ROOT / layer).rglob("__init__.py")
    }
    packages = set(config["tool"]["setuptools"]["packages"])
    # The data packages (the released files, rl-zoo's hyperparameters) hold no code.
    data = {p for p in packages if p.split(".")[1] in ("results", "hyperparams")}
    for package in data:
        folder = ROOT.joinpath(*package.split(".")[1:])
        assert folder.is_dir() and not list(folder.glob("*.py")), package
    assert packages - data == on_disk  # none left out of a wheel


# ---------------------------------------------------------------------- item 4: checkers
def _headless(monkeypatch) -> None:
    for variable in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(variable, raising=False)


@pytest.mark.parametrize(
    "env_id",
    [
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
    ],
)
def test_gymnasium_check_env_passes_headless_with_default_arguments(env_id, monkeypatch):
    pytest.importorskip("pygame")
    from gymnasium.utils.env_checker import check_env

    _headless(monkeypatch)
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", 'render_mode="human" found no display')
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize(
    "env_id",
    [
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
    ],
)
def test_sb3_check_env_passes(env_id):
    sb3_check_env = pytest.importorskip("stable_baselines3.common.env_checker").check_env
    env = gym.make(env_id)
    if env_id.startswith(
        "forcetrack.envs:"
    ):  # SB3 wants float32 observations (its warning otherwise)
        env = envs.Float32Observation(env)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    advice = [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
    if env_id.startswith(
        "forcetrack.envs:"
    ):  # raw float64 torques in N·m: SB3 advises on the action box
        advice = [m for m in advice if "action space" not in m]
    assert advice == []


# ---------------------------------------------------------------------- item 5: video
def test_a_recorded_ten_second_episode_is_real_time_and_small():
    pytest.importorskip("pygame")
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode="rgb_array_list")
    fps = env.metadata["render_fps"]
    assert fps == pytest.approx(25.0)  # a sane video rate, not 1/dt = 1000
    env.reset(seed=0)
    frames = env.render()
    steps, truncated, terminated = 0, False, False
    while not (truncated or terminated):
        _, _, terminated, truncated, _ = env.step(np.array([60.0, 20.0]))
        steps += 1
        frames += env.render()  # what RecordVideo does after every step
    assert steps == 10_000 and not terminated
    duration = len(frames) / fps  # what the video plays for
    assert duration == pytest.approx(10.0, abs=1.0 / fps + 1e-9)  # the reset frame + 250
    assert sum(f.nbytes for f in frames) < 300e6
    assert len({id(f) for f in frames}) == len(frames)  # distinct frames, each a snapshot
    assert not np.array_equal(frames[0], frames[-1])


def test_record_video_writes_a_real_time_video(tmp_path):
    pytest.importorskip("moviepy")
    pytest.importorskip("pygame")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make(
            "forcetrack.envs:forcetrack/TwoLinkWall-v0",
            render_mode="rgb_array_list",
            max_episode_steps=1000,
        ),
        str(tmp_path),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    frames = 0
    for _ in range(1000):  # 1 s of simulated time
        _, _, terminated, truncated, _ = env.step(np.array([60.0, 20.0]))
        frames = max(frames, len(env.recorded_frames))
        if terminated or truncated:
            break
    assert frames == 26  # 25 fps of simulated time and the reset's frame
    assert env.frames_per_sec == pytest.approx(25.0)
    env.close()
    assert list(tmp_path.glob("*.mp4"))


def test_rgb_array_still_draws_the_current_state_on_every_call():
    pytest.importorskip("pygame")
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    env.step(np.array([3000.0, 0.0]))
    assert isinstance(first, np.ndarray) and first.shape == (500, 500, 3)
    assert not np.array_equal(first, env.render())


# ---------------------------------------------------------------------- item 6: specs
@pytest.mark.parametrize(
    "env_id", ["forcetrack/TwoLinkWall-v0", "forcetrack/TwoLinkWallResidual-v0"]
)
def test_specs_round_trip_through_json_with_configs(env_id):
    from gymnasium.envs.registration import EnvSpec

    import forcetrack.policies.residual  # noqa: F401  (registers the residual id)

    randomization = envs.RandomizationConfig(wall_stiffness=(500.0, 20000.0))
    kwargs: dict = {"randomization": randomization, "q0": (1.5, 1.0)}
    if env_id == "forcetrack/TwoLinkWall-v0":
        kwargs["reward_weights"] = envs.RewardWeights(effort=0.01)
    env = gym.make(env_id, **kwargs)
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    for name, value in (
        ("randomization", randomization),
        ("reward_weights", kwargs.get("reward_weights")),
    ):
        if value is not None:
            inner = (
                again.unwrapped if env_id == "forcetrack/TwoLinkWall-v0" else again.unwrapped.inner
            )
            assert getattr(inner, name) == value
    first, _ = env.reset(seed=3)
    second, _ = again.reset(seed=3)
    np.testing.assert_array_equal(first, second)
    action = env.action_space.sample() * 0
    np.testing.assert_array_equal(env.step(action)[0], again.step(action)[0])


def test_plain_mappings_and_lists_are_accepted_where_configs_are():
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        randomization={"wall_stiffness": [500, 20000], "wall_position": [0.99, 1.01]},
        reward_weights={"effort": 0.01},
        q0=[1.5, 1.0],
    ).unwrapped
    assert env.randomization == envs.RandomizationConfig(
        wall_stiffness=(500.0, 20000.0), wall_position=(0.99, 1.01)
    )
    assert env.reward_weights == envs.RewardWeights(effort=0.01)
    vec = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        num_envs=2,
        randomization={"wall_stiffness": [500, 900]},
    )
    vec.reset(seed=0)
    assert all(500.0 <= p.wall.stiffness <= 900.0 for p in vec.unwrapped.plants())
    residual = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
        randomization={"wall_stiffness": [500, 900]},
        action_config={"up": [2, 2, 1.5, 400, 1], "down": [1, 4, 4, 4, 2]},
    ).unwrapped
    assert residual.inner.randomization.wall_stiffness == (500.0, 900.0)
    assert residual.settings.action_config.up == (2.0, 2.0, 1.5, 400.0, 1.0)


def test_a_mapping_with_an_unknown_field_is_a_clear_error():
    with pytest.raises(ValueError, match=r"randomization: unknown field\(s\) \['stiffness'\]"):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization={"stiffness": [1, 2]})
    with pytest.raises(ValueError, match="reward_weights must be a RewardWeights or a mapping"):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", reward_weights=[1, 2])


# ---------------------------------------------------------------------- item 7: autoreset modes
@pytest.mark.parametrize("mode", ["NEXT_STEP", "SAME_STEP", "DISABLED"])
def test_the_native_vector_env_autoresets_as_sync_vector_env(mode):
    from gymnasium.vector import AutoresetMode

    autoreset = AutoresetMode[mode]
    # Row 1 runs away (joint-speed limit, a termination); every row truncates at 60 steps.
    kwargs = {"max_joint_speed": [100.0, 2.0, 100.0], "force_noise_std": [0.0, 0.2, 0.1]}
    native = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        num_envs=3,
        max_episode_steps=60,
        autoreset_mode=autoreset,
        **kwargs,
    )
    reference = gym.vector.SyncVectorEnv(
        [
            (lambda i=i: gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", max_episode_steps=60,
                                  **{k: v[i] for k, v in kwargs.items()}))
            for i in range(3)
        ],
        autoreset_mode=autoreset,
    )  # fmt: skip
    assert native.metadata["autoreset_mode"] == autoreset
    results = [env.reset(seed=[1, 2, 3]) for env in (native, reference)]
    assert_same(*results, "reset")
    rng = np.random.default_rng(0)
    finished = 0
    done = np.zeros(3, dtype=bool)
    for step in range(150):
        actions = rng.uniform(-200.0, 200.0, (3, 2))
        if autoreset == AutoresetMode.DISABLED and done.any():
            for env in (native, reference):
                with pytest.raises(AssertionError):
                    env.step(actions)
            results = [env.reset(options={"reset_mask": done}) for env in (native, reference)]
            assert_same(*results, f"reset_mask at {step}")
            done[:] = False
            continue
        results = [env.step(actions) for env in (native, reference)]
        names = ("obs", "reward", "terminated", "truncated", "info")
        for name, a, b in zip(names, *results, strict=True):
            assert_same(a, b, f"{name} at step {step}")
        done = results[1][2] | results[1][3]
        finished += int(done.sum())
    assert finished >= 6  # truncations and the runaway's terminations, each compared


def test_a_partial_masked_reset_leaves_the_other_rows_running_bit_for_bit():
    from gymnasium.vector import AutoresetMode

    # Full reverse torque on row 1 hits the joint-speed limit in ~22 steps; rows 0 and 2 truncate
    # at 60: the masks are partial both ways. Each row is checked against its own single env,
    # which resets only when the row does (so continuing rows must not notice the others'
    # resets, the noisy row's random stream included).
    noise = [0.0, 0.2, 0.1]

    def single(i: int) -> gym.Env:
        return gym.make(
            "forcetrack.envs:forcetrack/TwoLinkWall-v0",
            max_episode_steps=60,
            force_noise_std=noise[i],
        )

    native = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", num_envs=3, max_episode_steps=60,
        autoreset_mode=AutoresetMode.DISABLED, force_noise_std=noise,
    )  # fmt: skip
    singles = [single(i) for i in range(3)]
    obs, _ = native.reset(seed=[1, 2, 3])
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset(seed=i + 1)[0], obs[i])
    rng = np.random.default_rng(0)
    partial = 0
    for step in range(130):
        actions = rng.uniform(-200.0, 200.0, (3, 2))
        actions[1] = -5000.0
        obs, reward, terminated, truncated, _ = native.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], o, err_msg=f"row {i} at step {step}")
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr), (i, step)
        done = terminated | truncated
        if not done.any():
            continue
        assert not done.all()  # the point: some rows reset, the others continue
        # A list of seeds (None for the rows that continue) or one int (row i gets seed + i).
        seeds = [200 + step + i if done[i] else None for i in range(3)] if partial % 2 else step
        before = obs.copy()
        obs, info = native.reset(seed=seeds, options={"reset_mask": done.copy()})
        np.testing.assert_array_equal(obs[~done], before[~done])
        assert not info["_time"][~done].any()
        for i in np.flatnonzero(done):
            seed = seeds[i] if isinstance(seeds, list) else seeds + i
            fresh = single(i).reset(seed=seed)[0]  # a brand-new env, same seed
            np.testing.assert_array_equal(obs[i], fresh, err_msg=f"row {i} reset at {step}")
            np.testing.assert_array_equal(singles[i].reset(seed=seed)[0], fresh)
        partial += 1
    assert partial >= 6  # row 1 alone (~22 steps) and rows 0, 2 alone (60 steps), both seedings


# ---------------------------------------------------------------------- item 3: pickle, deepcopy
def _copies(env):
    import copy
    import pickle

    return {"pickle": pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy(env)}


def _continue(env, steps: int, seed: int, n: int | None = None) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        shape = env.action_space.shape
        action = rng.uniform(-1.0, 1.0, shape).astype(env.action_space.dtype)
        if not np.issubdtype(env.action_space.dtype, np.float32):  # torques: around the hold
            action = 60.0 + 40.0 * action
        result = env.step(action)
        out.append(result[:4])
        if n is None and (result[2] or result[3]):
            env.reset()
    return out


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(
            lambda: gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", force_noise_std=0.3),
            id="wrapped",
        ),
        pytest.param(
            lambda: (
                gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", force_noise_std=0.3).unwrapped
            ),
            id="unwrapped",
        ),
        pytest.param(
            lambda: envs.Float32Observation(
                gym.make(
                    "forcetrack.envs:forcetrack/TwoLinkWall-v0",
                    randomization={"wall_stiffness": [500, 5000]},
                )
            ),
            id="float32",
        ),
        pytest.param(
            lambda: gym.make(
                "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
                force_noise_std=0.2,
            ),
            id="residual",
        ),
        pytest.param(  # the kernel applies a = 0 itself between contacts
            lambda: gym.make(
                "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
                force_noise_std=0.2,
                scope="contact",
            ),
            id="residual-contact",
        ),
    ],
)
def test_single_envs_pickle_and_deepcopy_mid_episode_and_continue_bit_for_bit(make):
    env = make()
    env.reset(seed=5)
    _continue(env, 30, seed=1)  # mid-episode, noise and generators advanced
    copies = _copies(env)
    original = _continue(env, 40, seed=3)
    for how, copy in copies.items():  # each copy continues exactly as the original does
        for x, y in zip(original, _continue(copy, 40, seed=3), strict=True):
            np.testing.assert_array_equal(x[0], y[0], err_msg=how)
            assert x[1:] == y[1:], how


@pytest.mark.parametrize(
    "env_id",
    [
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
    ],
)
def test_vector_envs_pickle_and_deepcopy_mid_episode_and_continue_bit_for_bit(env_id):
    env = gym.make_vec(env_id, num_envs=3, force_noise_std=[0.0, 0.2, 0.4])
    env.reset(seed=[1, 2, 3])
    _continue(env, 25, seed=1, n=3)
    copies = _copies(env)
    original = _continue(env, 30, 5, 3)
    for how, copy in copies.items():
        for x, y in zip(original, _continue(copy, 30, 5, 3), strict=True):
            for u, v in zip(x, y, strict=True):
                np.testing.assert_array_equal(u, v, err_msg=how)


def test_an_env_that_rendered_still_pickles_and_deepcopies():
    pytest.importorskip("pygame")
    for mode in ("rgb_array", "rgb_array_list"):
        env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode=mode)
        env.reset(seed=0)
        env.step(np.array([60.0, 20.0]))
        env.render()
        for copy in _copies(env).values():
            copy.step(np.array([60.0, 20.0]))
            frame = copy.render()
            assert frame is not None


# ---------------------------------------------------------------------- item 1: crashing never pays
def _episode_return(policy) -> tuple[float, int, bool, float]:
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    total, steps, worst = 0.0, 0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, r, terminated, truncated, _ = env.step(policy(obs))
        total += r
        steps += 1
        if not terminated:
            worst = min(worst, r)
    return total, steps, terminated, worst


def test_crashing_the_arm_scores_below_any_full_episode():
    from forcetrack.policies import ANNPFTICPolicy

    annpftic = ANNPFTICPolicy()
    annpftic.reset()
    crash = _episode_return(lambda obs: np.array([-5000.0, -5000.0]))
    zero = _episode_return(lambda obs: np.zeros(2))
    tracked = _episode_return(lambda obs: annpftic.predict(obs)[0])
    horizon = 10_000
    assert crash[2] and crash[1] < 100  # the joint-speed limit within ~22 steps
    assert not zero[2] and zero[1] == horizon and not tracked[2] and tracked[1] == horizon
    for _, _, _, worst in (crash, zero, tracked):
        assert -1.0 < worst <= 0.0  # every non-terminating step's reward is bounded
    # The bound: a full episode returns > -H, a terminated one <= -H.
    assert crash[0] <= -horizon < zero[0] < tracked[0] <= 0.0
