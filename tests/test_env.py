"""``forcetrack/TwoLinkWall-v0`` via the Gymnasium API: checkers, determinism, validation, failure
modes."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import push_policy

from forcetrack import envs
from forcetrack.envs import CallableTask, RandomizationConfig, SinusoidalTask, unpack_obs
from forcetrack.envs.arm import mechanical_energy
from forcetrack.envs.config import PlantParams
from forcetrack.envs.observation import OBS_DIM
from forcetrack.envs.simulation import N_AUX, measure
from forcetrack.policies import ANNPFTICPolicy

DEFAULT_RANDOMIZATION = RandomizationConfig(
    wall_stiffness=(500.0, 20000.0),
    wall_position=(0.98, 1.02),
    m1=(1.5, 2.5),
    m2=(2.5, 4.5),
    friction_scale=(0.5, 2.0),
    force_noise_std=(0.0, 1.0),
)


def rollout(env: gym.Env, seed: int, steps: int, options=None) -> tuple[np.ndarray, list[dict]]:
    obs, info = env.reset(seed=seed, options=options)
    observations, infos = [obs], [info]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(push_policy(obs))
        observations.append(obs)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), infos


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization=DEFAULT_RANDOMIZATION)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # By design, and as in Gymnasium's MuJoCo envs: the action is a physical torque in N·m (the
    # paper's controllers output torques) and the observed quantities have no finite bounds. The
    # checker's advice on those two points is the only acceptable remark.
    expected = ("normalized space", "is -infinity", "is infinity")
    remarks = [str(w.message) for w in caught if not any(e in str(w.message) for e in expected)]
    assert remarks == []


def test_stable_baselines3_env_checker_passes_on_the_float32_wrapper():
    from stable_baselines3.common.env_checker import check_env

    check_env(
        envs.Float32Observation(gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")), warn=True
    )
    check_env(gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0"), warn=True)


def test_make_without_prior_import_and_episode_length():
    code = (
        "import gymnasium as gym; env = gym.make('forcetrack.envs:forcetrack/TwoLinkWall-v0');"
        "print(env.spec.max_episode_steps, env.unwrapped.dt)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["10000", "0.001"]


def test_episode_truncates_after_ten_simulated_seconds():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", friction=True)
    env.reset(seed=0)
    hold = np.array([60.0, 20.0])
    steps = 0
    truncated = False
    while not truncated and steps < 20_000:
        _, _, terminated, truncated, info = env.step(hold)
        steps += 1
        assert not terminated
    assert steps == 10_000
    assert info["time"] == pytest.approx(10.0)


def test_same_seed_same_trajectory_bit_for_bit_with_randomization_and_noise():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization=DEFAULT_RANDOMIZATION)
    a, _ = rollout(env, seed=3, steps=4000)
    b, _ = rollout(env, seed=3, steps=4000)
    c, _ = rollout(env, seed=4, steps=4000)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[: len(c)], c[: len(a)])


def test_randomization_draws_within_absolute_ranges():
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization=DEFAULT_RANDOMIZATION
    ).unwrapped
    stiffness = []
    for seed in range(200):
        env.reset(seed=seed)
        plant = env.plant
        stiffness.append(plant.wall.stiffness)
        assert 500.0 <= plant.wall.stiffness <= 20000.0
        assert 0.98 <= plant.wall.position <= 1.02
        assert 2.5 <= plant.arm.m2 <= 4.5
        assert 0.0 <= plant.force_noise_std <= 1.0
    # log-uniform: the median is near the geometric mean, √(500·20000) ≈ 3162 N/m.
    assert 2000.0 < np.median(stiffness) < 5000.0


def test_reaching_the_wall_gives_a_consistent_contact_force():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    observations, infos = rollout(env, seed=0, steps=6000)
    in_contact = np.array([i["in_contact"] for i in infos])
    assert in_contact.sum() > 500
    force = np.array([i["contact_force"] for i in infos])
    obs = unpack_obs(observations)
    np.testing.assert_array_equal(force, obs.force)  # a perfect sensor by default
    assert np.all(force[~in_contact] == 0.0)
    assert np.all(force[:, 0] >= 0.0) and np.all(force[:, 1] == 0.0)
    # F_y = 0 is not just what the sensor reports: the simulated wall is frictionless. A passive
    # arm that hits it while sliding along it (ẏ = 0.5 m/s at impact) keeps its energy, which a
    # tangential force would dissipate.
    passive = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", g=0.0, friction=False, disturbance=False,
        wall_damping=0.0,
        wall_position=0.99, q0=(0.0, math.pi / 2), dq0=(0.5, 0.0),
    ).unwrapped  # fmt: skip
    passive.reset(seed=0)

    def energy() -> float:
        q1, q2, dq1, dq2 = passive._state
        spring = 0.5 * 2000.0 * max(0.0, math.cos(q1) + math.cos(q1 + q2) - 0.99) ** 2
        return mechanical_energy(q1, q2, dq1, dq2, 2.0, 3.0, 1.0, 1.0, 0.0) + spring

    start, slid = energy(), 0.0
    for _ in range(200):
        _, _, _, _, step_info = passive.step(np.zeros(2))
        if step_info["in_contact"]:
            slid += abs(step_info["ee_velocity"][1]) * passive.dt
    assert slid > 5e-3 and abs(energy() - start) < 1e-9 * start
    # Eq. (20), clamped: F = max(0, K_e(x − x_e) + B_e·ẋ) in the wall.
    velocity = np.array([i["ee_velocity"][0] for i in infos])
    expected = np.maximum(0.0, 2000.0 * (obs.x[:, 0] - 1.0) + 5.0 * velocity)
    np.testing.assert_allclose(force[in_contact, 0], expected[in_contact], rtol=1e-12, atol=1e-9)


def test_observation_layout_and_reference():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", case=2)
    obs, _ = env.reset(seed=0)
    for _ in range(1234):
        obs, *_ = env.step(np.zeros(2))
    o = unpack_obs(obs)
    t = 1.234
    assert o.time == pytest.approx(t)
    np.testing.assert_allclose(
        o.x_des, [1.4 * math.sin(0.5 * t - math.pi / 4), 1.4 * math.sin(0.5 * t + math.pi / 4)]
    )
    np.testing.assert_allclose(
        o.dx_des, [0.7 * math.cos(0.5 * t - math.pi / 4), 0.7 * math.cos(0.5 * t + math.pi / 4)]
    )
    np.testing.assert_allclose(
        o.ddx_des,
        [-0.35 * math.sin(0.5 * t - math.pi / 4), -0.35 * math.sin(0.5 * t + math.pi / 4)],
    )
    np.testing.assert_allclose(o.force_des, [50 + 20 * math.sin(2 * t), 0.0])
    np.testing.assert_allclose(o.dforce_des, [40 * math.cos(2 * t), 0.0])
    np.testing.assert_allclose(
        o.x, [math.cos(o.q[0]) + math.cos(o.q.sum()), math.sin(o.q[0]) + math.sin(o.q.sum())]
    )


def test_unpack_obs_works_on_batches_and_rejects_wrong_shapes():
    batch = np.arange(3 * OBS_DIM, dtype=float).reshape(3, OBS_DIM)
    o = unpack_obs(batch)
    assert o.q.shape == (3, 2) and o.time.shape == (3,)
    np.testing.assert_array_equal(o.force_des[1], batch[1, 14:16])
    with pytest.raises(ValueError, match="last dimension"):
        unpack_obs(np.zeros(18))


def test_masses_are_not_observed():
    """The masses change the motion but never enter the observation: the heavy arm's observation
    is exactly what the measurement of its state gives with any other masses."""
    base = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped
    heavy = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", m1=7.0, m2=9.0).unwrapped
    obs_base, _ = base.reset(seed=0)
    obs_heavy, _ = heavy.reset(seed=0)
    on_base, on_heavy = ANNPFTICPolicy(), ANNPFTICPolicy()
    for _ in range(4000):  # into the wall: the force reading is part of the check
        obs_base, *_ = base.step(on_base.predict(obs_base)[0])
        obs_heavy, _, _, _, info = heavy.step(on_heavy.predict(obs_heavy)[0])
    assert info["in_contact"] and np.abs(obs_heavy[:4] - obs_base[:4]).max() > 1e-4
    remeasured = np.zeros(OBS_DIM)
    light = PlantParams().to_array()  # m1 = 2, m2 = 3, same wall
    measure(heavy._state, heavy.time, light, 0.0, 0.0, heavy._ref, remeasured, np.zeros(N_AUX))
    np.testing.assert_array_equal(remeasured, obs_heavy)


def test_callable_task_matches_the_builtin_sinusoid():
    paper = envs.paper_task(2)

    def path(t):
        ref = paper.reference(t)
        return ref.x, ref.dx, ref.ddx

    def force(t):
        ref = paper.reference(t)
        return ref.force, ref.dforce

    a, _ = rollout(gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", case=2), seed=0, steps=500)
    b, _ = rollout(
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", task=CallableTask(path, force)),
        seed=0,
        steps=500,
    )
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_reset_options_apply_to_one_episode_only():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped
    obs, _ = env.reset(options={"q0": (0.1, 0.2), "wall_stiffness": 5000.0, "m2": 4.5, "case": 2})
    assert obs[:2].tolist() == [0.1, 0.2]
    assert env.plant.wall.stiffness == 5000.0 and env.plant.arm.m2 == 4.5
    assert env.task.force_amplitude == 20.0
    obs, _ = env.reset()
    assert obs[:2].tolist() == pytest.approx([math.pi / 2, math.pi / 3])
    assert env.plant.wall.stiffness == 2000.0 and env.plant.arm.m2 == 3.0
    assert env.task.force_amplitude == 0.0


def test_reward_terms_sum_to_the_reward():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    seen_contact = False
    for _ in range(5000):
        obs, r, _, _, info = env.step(push_policy(obs))
        terms = [
            info[k]
            for k in ("reward_force", "reward_position_x", "reward_position_y", "reward_effort")
        ]
        cost = -sum(terms)
        assert r == pytest.approx(-cost / (1.0 + cost))  # bounded
        assert all(term <= 0.0 for term in terms)
        if info["in_contact"]:
            seen_contact = True
            e_f = info["contact_force"][0] - 50.0
            assert info["reward_force"] == pytest.approx(-((e_f / 10.0) ** 2))
            assert info["reward_position_x"] == 0.0
    assert seen_contact


def test_torque_saturation_is_clipped_and_reported():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", torque_limit=100.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([250.0, -50.0]))
    assert info["torque_saturated"]
    np.testing.assert_array_equal(info["applied_torque"], [100.0, -50.0])
    _, _, _, _, info = env.step(np.array([99.0, -50.0]))
    assert not info["torque_saturated"]


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 1.0]])
def test_non_finite_action_raises(bad):
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad))


def test_wrong_action_shape_raises():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_runaway_ends_the_episode_cleanly():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", max_joint_speed=20.0)
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, r, terminated, _, info = env.step(np.array([3000.0, -3000.0]))
        assert np.all(np.isfinite(obs)) and math.isfinite(r)
        if terminated:
            break
    assert terminated and info["termination_reason"] == "joint_speed_limit"
    assert np.abs(obs[2:4]).max() <= 20.0


def test_non_finite_state_ends_the_episode_with_a_finite_observation():
    # Masses so small that M(q) is singular in floating point: the accelerations overflow.
    # (substeps given: "auto" would refuse a tip this light.)
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        m1=1e-300,
        m2=1e-300,
        max_joint_speed=1e308,
        substeps=1,
    )
    obs0, _ = env.reset(seed=0)
    obs, r, terminated, _, info = env.step(np.array([10.0, 10.0]))
    assert terminated and info["termination_reason"] == "non_finite_state"
    assert np.all(np.isfinite(obs)) and math.isfinite(r)
    np.testing.assert_array_equal(obs, obs0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"m1": 0.0}, "m1"),
        ({"m2": -3.0}, "m2"),
        ({"l1": float("nan")}, "l1"),
        ({"l2": 0.0}, "l2"),
        ({"g": -9.8}, "g"),
        ({"wall_stiffness": 0.0}, "wall_stiffness"),
        ({"wall_stiffness": float("inf")}, "wall_stiffness"),
        ({"wall_damping": -1.0}, "wall_damping"),
        ({"wall_position": float("nan")}, "wall_position"),
        ({"friction": "yes"}, "friction"),
        ({"disturbance": 1}, "disturbance"),
        ({"friction_scale": -1.0}, "friction_scale"),
        ({"disturbance_scale": float("nan")}, "disturbance_scale"),
        ({"force_noise_std": -0.1}, "force_noise_std"),
        ({"torque_limit": 0.0}, "torque_limit"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 1.5}, "substeps"),
        ({"dt": -0.001}, "dt"),
        ({"q0": (0.0,)}, "q0"),
        ({"dq0": (0.0, float("nan"))}, "dq0"),
        ({"case": 3}, "case"),
        ({"task": "sine"}, "task"),
        ({"max_joint_speed": 0.0}, "max_joint_speed"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"randomization": {"stiffness": (1, 2)}}, "randomization"),  # a mapping: fields only
    ],
)
def test_invalid_constructor_arguments_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **kwargs)


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"wall_stiffness": -5.0}, "wall_stiffness"),
        ({"q0": [1.0, 2.0, 3.0]}, "q0"),
        ({"case": 0}, "case"),
        ({"stiffness": 1.0}, "unknown reset option"),
    ],
)
def test_invalid_reset_options_raise_naming_the_field(options, field):
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    with pytest.raises(ValueError, match=field):
        env.reset(options=options)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: RandomizationConfig(wall_stiffness=(0.0, 10.0)), "wall_stiffness"),
        (lambda: RandomizationConfig(m2=(3.0, 2.0)), "m2"),
        (lambda: RandomizationConfig(wall_position=5.0), "wall_position"),
        (lambda: RandomizationConfig(force_noise_std=(-1.0, 1.0)), "force_noise_std"),
        (lambda: SinusoidalTask(amplitude=(1.0, 2.0, 3.0)), "amplitude"),
        (lambda: SinusoidalTask(force_mean=float("nan")), "force_mean"),
        (lambda: CallableTask(path=None, force=lambda t: None), "path"),
        (lambda: envs.RewardWeights(force_scale=0.0), "force_scale"),
    ],
)
def test_invalid_config_objects_raise_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_rgb_array_render_draws_the_scene():
    pytest.importorskip("pygame")
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (500, 500, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)[::97]}
    assert len(colours) >= 4  # background, wall, links, joints
    env.close()


def test_force_noise_is_zero_mean_with_the_requested_std():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", force_noise_std=0.5)
    env.reset(seed=11)
    noise = []
    for _ in range(3000):
        _, _, _, _, info = env.step(np.zeros(2))
        noise.append(env.unwrapped._obs[6:8] - info["contact_force"])
    noise = np.array(noise)
    assert abs(noise.mean()) < 0.05
    assert noise.std() == pytest.approx(0.5, rel=0.05)
