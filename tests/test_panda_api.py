"""``forcetrack/PandaWall-v0``'s API: registration without MuJoCo, both checkers, determinism,
pickling, bad keywords, and the native vector env against ``SyncVectorEnv`` bit for bit.
Needs the ``panda`` extra (skipped without it)."""

from __future__ import annotations

import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
from forcetrack.envs.panda import model as panda_model  # noqa: E402

try:
    panda_model.asset_dir()
except ModuleNotFoundError:
    pytest.skip(
        "the Panda's assets (gymnasium-robotics) are not installed", allow_module_level=True
    )

from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

import forcetrack.envs  # noqa: E402, F401  (registers the ids)
from forcetrack.envs import RandomizationConfig  # noqa: E402
from forcetrack.envs.panda.env import PandaWallEnv  # noqa: E402
from forcetrack.envs.panda.plant import PandaRandomization  # noqa: E402
from forcetrack.envs.panda.task import Q_HOME  # noqa: E402
from forcetrack.envs.panda.vector import PandaWallVectorEnv  # noqa: E402

ENV_ID = "forcetrack/PandaWall-v0"
PRESSING = {"wall_position": 0.356, "force_noise_std": 0.5, "wall_friction": 0.3}
RANDOM = PandaRandomization(
    surface=RandomizationConfig(wall_stiffness=(500.0, 20_000.0), wall_position=(0.35, 0.36)),
    payload_mass=(0.0, 1.0),
    joint_friction=(0.0, 0.2),
    link_mass_scale=(0.8, 1.2),
)


def pd(obs: np.ndarray) -> np.ndarray:
    """A joint PD about home with a rough gravity feed-forward (obs or batch)."""
    q, dq = obs[..., :7], obs[..., 7:14]
    return 200.0 * (np.array(Q_HOME) - q) - 20.0 * dq + np.array([0, -30, 0, 15, 0, 1, 0.0])


def test_registering_imports_no_mujoco():
    code = (
        "import sys, gymnasium as gym, forcetrack.envs; "
        "spec = gym.spec('forcetrack/PandaWall-v0'); "
        "assert spec.max_episode_steps == 10_000, spec; assert 'mujoco' not in sys.modules; "
        "assert not any(m.startswith('forcetrack.envs.panda') for m in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_gymnasium_checkers_headless():
    check_env(PandaWallEnv(), skip_render_check=True)
    env = gym.make(ENV_ID)  # the passive checker wraps it
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(pd(obs))
    assert obs.dtype == np.float64 and obs.shape == (39,)


def rollout(env: gym.Env, seed: int, steps: int) -> list:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, _, _, info = env.step(pd(obs))
        out += [obs, reward, info["contact_force"]]
    return out


def test_same_seed_same_trajectory_bit_for_bit():
    """Noise and randomization (surface, payload, friction, link masses) drawn per seed."""
    a = rollout(gym.make(ENV_ID, randomization=RANDOM, **PRESSING), 7, 200)
    b = rollout(gym.make(ENV_ID, randomization=RANDOM, **PRESSING), 7, 200)
    c = rollout(gym.make(ENV_ID, randomization=RANDOM, **PRESSING), 8, 200)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-3], c[-3])


def test_pickled_env_continues_bit_for_bit_and_is_small():
    env = PandaWallEnv(randomization=RANDOM, **PRESSING)
    obs, _ = env.reset(seed=3)
    for _ in range(50):
        obs, *_ = env.step(pd(obs))
    blob = pickle.dumps(env)
    assert len(blob) < 200_000  # the model is rebuilt from the loader, not pickled
    copy = pickle.loads(blob)
    for _ in range(100):
        action = pd(obs)
        obs, r, *_ = env.step(action)
        obs2, r2, *_ = copy.step(action)
        assert np.array_equal(obs, obs2) and r == r2


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"wall_stiffness": -1.0}, "wall_stiffness"),
        ({"wall_damping": -1.0}, "wall_damping"),
        ({"wall_position": float("nan")}, "wall_position"),
        ({"wall_friction": -0.1}, "wall_friction"),
        ({"wall_motion": (0.01, -1.0, 0.0)}, "wall_motion"),
        ({"wall_stiffness_profile": ((0.1, 1.0), (0.0, 2.0))}, "wall_stiffness_profile"),
        ({"force_noise_std": -1.0}, "force_noise_std"),
        ({"payload_mass": -0.5}, "payload_mass"),
        ({"joint_friction": -0.5}, "joint_friction"),
        ({"link_mass_scale": (1.0, 1.0)}, "link_mass_scale"),
        ({"torque_limit": 0.0}, "torque_limit"),
        ({"dt": 0.0}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"q0": (0.0, 1.0)}, "q0"),
        ({"case": 3}, "case"),
        ({"randomization": {"payload_mas": (0.0, 1.0)}}, "randomization"),
        ({"randomization": "none"}, "randomization"),
        ({"wall_stiffnes": 10.0}, "wall_stiffnes"),
    ],
)
def test_bad_keywords_get_one_line_naming_the_field(kwargs, field):
    with pytest.raises((ValueError, TypeError)) as caught:
        PandaWallEnv(**kwargs)
    message = str(caught.value)
    assert field in message and "\n" not in message, message


def test_bad_randomization_ranges_name_the_field():
    with pytest.raises(ValueError, match="m1"):  # the two-link arm's, not the Panda's
        PandaRandomization(surface=RandomizationConfig(m1=(1.0, 2.0)))
    with pytest.raises(ValueError, match="payload_mass"):
        PandaRandomization(payload_mass=(1.0, 0.0))
    with pytest.raises(ValueError, match="link_mass_scale"):
        PandaRandomization(link_mass_scale=(0.0, 1.0))


def test_bad_reset_option_names_it():
    env = PandaWallEnv()
    with pytest.raises(ValueError, match="q00"):
        env.reset(options={"q00": Q_HOME})
    with pytest.raises(RuntimeError):
        env.step(np.zeros(7))


def assert_same_infos(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for key in a:
        if key == "final_info":
            assert_same_infos(a[key], b[key])
        elif key == "final_obs":
            for x, y in zip(a[key], b[key], strict=True):
                assert (x is None and y is None) or np.array_equal(x, y)
        else:
            assert a[key].dtype == b[key].dtype, key
            assert np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_is_sync_vector_env_bit_for_bit(mode):
    """Truncation (a short horizon), termination (a low joint-speed limit on one setting),
    noise, friction and randomization, through autoresets."""
    kwargs = {**PRESSING, "randomization": RANDOM, "max_joint_speed": 0.6}
    n, horizon = 4, 40
    vec = PandaWallVectorEnv(n, autoreset_mode=mode, max_episode_steps=horizon, **kwargs)
    ref = SyncVectorEnv(
        [lambda: gym.make(ENV_ID, max_episode_steps=horizon, **kwargs) for _ in range(n)],
        autoreset_mode=mode,
    )
    from forcetrack.envs.panda import native

    assert (vec._native is not None) == native.available()  # the compiled loop where it can
    a, info_a = vec.reset(seed=11)
    b, info_b = ref.reset(seed=11)
    assert np.array_equal(a, b)
    assert_same_infos(info_a, info_b)
    finished = terminated_any = 0
    for k in range(130):
        actions = pd(a)
        if k % 50 == 20:  # a kick on row 1's wrist: faster than 0.6 rad/s, a termination
            actions[1, 6] += 12.0
        a, ra, ta, tra, info_a = vec.step(actions)
        b, rb, tb, trb, info_b = ref.step(actions)
        for x, y in ((a, b), (ra, rb), (ta, tb), (tra, trb)):
            assert np.array_equal(x, y)
        assert_same_infos(info_a, info_b)
        finished += int(np.sum(ta | tra))
        terminated_any += int(np.sum(ta))
    assert finished >= n and terminated_any >= 1


def test_make_vec_gives_the_native_vector_env_and_disabled_mode_refuses_finished_rows():
    vec = gym.make_vec(ENV_ID, num_envs=3)
    assert isinstance(vec, PandaWallVectorEnv)
    assert vec.observation_space.shape == (3, 39) and vec.action_space.shape == (3, 7)
    vec = PandaWallVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED, max_episode_steps=2)
    obs, _ = vec.reset(seed=0)
    for _ in range(2):
        obs, *_ = vec.step(pd(obs))
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(pd(obs))
    obs, _ = vec.reset(options={"reset_mask": np.array([True, True])})
    vec.step(pd(obs))


def test_per_env_keyword_lists_match_single_envs_with_those_keywords():
    rows = [
        {"wall_stiffness": 300.0, "payload_mass": 0.0, "wall_position": 0.356},
        {"wall_stiffness": 30_000.0, "payload_mass": 1.0, "wall_position": 0.352},
        {"wall_stiffness": 2000.0, "payload_mass": 0.5, "wall_position": 0.36},
    ]
    columns = {key: [row[key] for row in rows] for key in rows[0]}
    vec = gym.make_vec(ENV_ID, num_envs=3, q0=Q_HOME, **columns)
    ref = SyncVectorEnv([lambda row=row: gym.make(ENV_ID, q0=Q_HOME, **row) for row in rows])
    a, _ = vec.reset(seed=5)
    b, _ = ref.reset(seed=5)
    for _ in range(60):
        actions = pd(a)
        a, ra, *_, info_a = vec.step(actions)
        b, rb, *_, info_b = ref.step(actions)
        assert np.array_equal(a, b) and np.array_equal(ra, rb)
        assert_same_infos(info_a, info_b)
    assert len(set(info_a["surface_stiffness"])) == 3
    with pytest.raises(ValueError, match="wall_stiffness"):
        PandaWallVectorEnv(2, wall_stiffness=[1.0, 2.0, 3.0])


def test_randomization_as_a_plain_mapping_is_the_dataclass():
    plain = {"surface": {"wall_stiffness": [500.0, 20_000.0]}, "payload_mass": [0.0, 1.0]}
    a = rollout(gym.make(ENV_ID, randomization=plain), 4, 20)
    b = rollout(gym.make(ENV_ID, randomization=PandaRandomization(
        surface=RandomizationConfig(wall_stiffness=(500.0, 20_000.0)), payload_mass=(0.0, 1.0)
    )), 4, 20)  # fmt: skip
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_threads_change_no_number_and_the_vector_env_pickles():
    kwargs = {**PRESSING, "randomization": RANDOM}
    one = PandaWallVectorEnv(4, threads=1, **kwargs)
    two = PandaWallVectorEnv(4, threads=2, **kwargs)
    a, _ = one.reset(seed=2)
    b, _ = two.reset(seed=2)
    for _ in range(30):
        actions = pd(a)
        a, ra, *_ = one.step(actions)
        b, rb, *_ = two.step(actions)
        assert np.array_equal(a, b) and np.array_equal(ra, rb)
    copy = pickle.loads(pickle.dumps(two))
    actions = pd(b)
    assert np.array_equal(two.step(actions)[0], copy.step(actions)[0])
    two.close()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_row_workers_change_no_number_through_autoresets_and_stop_on_close(mode):
    """Three threads claiming rows of an odd batch (more threads than rows per thread), with
    noise, randomization and episodes that end (both autoreset modes): threads=1's numbers."""
    import gc
    import threading

    kwargs = {**PRESSING, "randomization": RANDOM, "max_episode_steps": 17,
              "autoreset_mode": mode}  # fmt: skip
    one = PandaWallVectorEnv(5, threads=1, **kwargs)
    before = threading.active_count()
    three = PandaWallVectorEnv(5, threads=3, **kwargs)
    if three._native is not None:  # the compiled loop's two row workers
        assert threading.active_count() - before == 2
    a, info_a = one.reset(seed=4)
    b, info_b = three.reset(seed=4)
    for _ in range(40):
        actions = pd(a)
        a, ra, ta, tra, info_a = one.step(actions)
        b, rb, tb, trb, info_b = three.step(actions)
        for x, y in ((a, b), (ra, rb), (ta, tb), (tra, trb)):
            assert np.array_equal(x, y)
        assert_same_infos(info_a, info_b)
    three.close()
    assert threading.active_count() == before
    dropped = PandaWallVectorEnv(5, threads=3, **kwargs)
    dropped.reset(seed=0)
    del dropped  # never closed: its workers stop when it is collected
    gc.collect()
    assert threading.active_count() == before


def test_row_workers_asleep_or_polling_step_every_row_once():
    """A worker polls for the next step, then sleeps: steps that come while it polls and
    after it has gone to sleep (its polls last ~1 ms) give threads=1's numbers, and each
    step's rows are all counted done."""
    import time

    one = PandaWallVectorEnv(6, threads=1, **PRESSING)
    two = PandaWallVectorEnv(6, threads=2, **PRESSING)
    a, _ = one.reset(seed=3)
    b, _ = two.reset(seed=3)
    for k in range(24):
        if k % 6 == 5:
            time.sleep(0.02)  # longer than the worker's polls: it is asleep at the next step
        actions = pd(a)
        a, ra, *_ = one.step(actions)
        b, rb, *_ = two.step(actions)
        assert np.array_equal(a, b) and np.array_equal(ra, rb)
    if two._workers is not None:
        assert two._workers.done[0] == 6 and two._workers.claims[0] >= 6
    two.close()


def test_a_row_reset_behind_the_vector_envs_back_is_readdressed():
    """The compiled loop addresses each row's MuJoCo data; a row env reset directly gets a new
    one, which the next step must use (not the freed old one)."""
    vec = PandaWallVectorEnv(2, **PRESSING)
    obs, _ = vec.reset(seed=0)
    for _ in range(3):
        obs, *_ = vec.step(pd(obs))
    vec.envs[1].reset(seed=9, options={"wall_position": 0.353})
    single = PandaWallEnv(**PRESSING)
    obs[1], _ = single.reset(seed=9, options={"wall_position": 0.353})
    for _ in range(5):
        actions = pd(obs)
        obs, *_ = vec.step(actions)
        expected, *_ = single.step(actions[1])
        assert np.array_equal(obs[1], expected)
