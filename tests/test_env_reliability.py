"""The env's reliability: no silent garbage from bad or extreme inputs; a failed reset changes
nothing.

Each test is a reproducer (it failed before the fix it guards).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import error

from forcetrack import envs
from forcetrack.envs.arm import forward_kinematics, mechanical_energy
from forcetrack.envs.observation import TIME


def passive_wall_energy_error(stiffness: float, **env_kwargs) -> float:
    """The issue's bouncing arm: passive, no g, no damping; |ΔE| (J) over 10 s of impacts."""
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        wall_stiffness=stiffness,
        wall_damping=0.0,
        g=0.0,
        friction=False,
        disturbance=False,
        q0=(0.0, math.pi / 2),
        dq0=(-0.5, 0.0),
        wall_position=1.001,
        **env_kwargs,
    ).unwrapped
    env.reset(seed=0)

    def energy() -> float:
        q1, q2, dq1, dq2 = env._state
        x, _ = forward_kinematics(q1, q2, 1.0, 1.0)
        spring = 0.5 * stiffness * max(0.0, x - 1.001) ** 2
        return mechanical_energy(q1, q2, dq1, dq2, 2.0, 3.0, 1.0, 1.0, 0.0) + spring

    start = energy()
    worst = 0.0
    for _ in range(10_000):
        env.step(np.zeros(2))
        worst = max(worst, abs(energy() - start))
    return worst


@pytest.mark.slow
@pytest.mark.parametrize("stiffness", [1e6, 1e7])
def test_stiff_walls_get_enough_substeps_by_default(stiffness):
    # Before: 2.1e-3 J (1e6) and 0.129 J (1e7) at one substep. The energy exchanged is ~0.4 J.
    assert passive_wall_energy_error(stiffness) < 1e-5


def test_auto_substeps_keep_the_default_wall_at_one_and_refuse_the_impossible():
    assert gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped.substeps == 1
    assert (
        gym.make(
            "forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=20000.0
        ).unwrapped.substeps
        == 1
    )
    assert gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", substeps=3).unwrapped.substeps == 3
    with pytest.raises(ValueError, match="substeps"):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=1e15)
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped
    env.reset(options={"wall_stiffness": 1e6})
    assert env.substeps == 6  # per episode, from that episode's wall
    env.reset()
    assert env.substeps == 1


def test_a_reset_that_raises_changes_nothing():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0").unwrapped
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.array([60.0, 20.0]))
    before = (env.plant, env.task, env._state.copy(), env._obs.copy(), env.time)
    rng_state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="q0"):
        env.reset(seed=5, options={"wall_stiffness": 9999.0, "q0": [math.nan, 0.0]})
    assert env.plant.wall.stiffness == 2000.0
    assert (env.plant, env.task, env.time) == (before[0], before[1], before[4])
    np.testing.assert_array_equal(env._state, before[2])
    np.testing.assert_array_equal(env._obs, before[3])
    assert env.np_random.bit_generator.state == rng_state
    obs, *_ = env.step(np.array([60.0, 20.0]))
    assert obs[TIME] == pytest.approx(0.011)


def test_a_failed_randomized_reset_restores_the_generator():
    config = envs.RandomizationConfig(wall_stiffness=(500.0, 20000.0))
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization=config).unwrapped
    env.reset(seed=0)
    state = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match="dq0"):
        env.reset(options={"dq0": "fast"})
    assert env.np_random.bit_generator.state == state


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": True}, "dt"),
        ({"wall_stiffness": True}, "wall_stiffness"),
        ({"m1": "2"}, "m1"),
        ({"friction_scale": 1 + 0j}, "friction_scale"),
        ({"case": None}, "case"),
        ({"case": 1.0}, "case"),
        ({"q0": ("1", "2")}, "q0"),
        ({"substeps": True}, "substeps"),
    ],
)
def test_wrong_types_are_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=field):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **kwargs)
    with pytest.raises(ValueError, match=field):
        gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2, **kwargs)


@pytest.mark.parametrize("action", [np.array([1 + 5j, 0]), np.array(["1", "2"]), [True, False]])
def test_complex_string_and_bool_actions_are_refused(action):
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        vec.step(np.stack([action, action]))


def test_reset_options_and_seeds_of_the_wrong_type_are_named():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(options="str")
    with pytest.raises(ValueError, match="case"):
        env.reset(options={"case": None})
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    with pytest.raises(ValueError, match="options must be a dict"):
        vec.reset(options="str")
    with pytest.raises(error.Error, match=r"(?i)seed"):
        vec.reset(seed=1.0)
    with pytest.raises(error.Error, match=r"(?i)seed"):
        vec.reset(seed=[0, 1.5])


def test_rows_left_out_of_the_first_reset_cannot_step():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=3)
    vec.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(error.ResetNeeded, match=r"\[1\]"):
        vec.step(np.zeros((3, 2)))
    vec.reset(options={"reset_mask": np.array([False, True, False])})
    obs, *_ = vec.step(np.zeros((3, 2)))
    assert np.all(obs[:, 4] != 0.0)  # every row is a real arm, none the all-zero state


def test_extreme_finite_task_and_plant_values_are_flagged():
    with pytest.raises(ValueError, match="ddx_des"):
        envs.SinusoidalTask(omega=1e300)
    with pytest.raises(ValueError, match="dforce_des"):
        envs.SinusoidalTask(force_amplitude=1e200, force_omega=1e200)
    with pytest.raises(ValueError, match="l1 must be at most 10 m"):
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", l1=1e300).reset(seed=0)
    # A value no keyword bounds (a callable path far away) is still caught at reset.
    far = envs.CallableTask(
        lambda t: (np.array([1e200, 0.0]), np.zeros(2), np.zeros(2)),
        lambda t: (np.zeros(2), np.zeros(2)),
    )
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", task=far)
    with pytest.raises(ValueError, match="non-finite reward"):
        env.reset(seed=0)


def test_a_step_whose_reward_overflows_terminates_with_a_finite_observation():
    def path(t):
        return np.array([1e200 * t, 0.0]), np.zeros(2), np.zeros(2)

    task = envs.CallableTask(path, lambda t: (np.zeros(2), np.zeros(2)))
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", task=task)
    obs0, _ = env.reset(seed=0)
    obs, r, terminated, _, info = env.step(np.zeros(2))
    assert terminated and info["termination_reason"] == "non_finite_output"
    assert np.all(np.isfinite(obs)) and math.isfinite(r)
    np.testing.assert_array_equal(obs, obs0)


def test_callable_tasks_of_the_wrong_arity_or_return_are_named():
    def force(t):
        return np.zeros(2), np.zeros(2)

    with pytest.raises(ValueError, match=r"task\.path must take one argument"):
        envs.CallableTask(lambda: None, force)
    with pytest.raises(ValueError, match=r"task\.force must take one argument"):
        envs.CallableTask(lambda t: (0, 0, 0), lambda t, u: None)
    task = envs.CallableTask(lambda t: (np.zeros(2), np.zeros(2)), force)
    with pytest.raises(ValueError, match=r"task.path\(t\) must return \(x, dx, ddx\)"):
        task.reference(0.0)


def test_episode_steps_gives_ten_seconds_at_any_dt():
    assert envs.episode_steps() == 10_000 == gym.spec("forcetrack/TwoLinkWall-v0").max_episode_steps
    assert envs.episode_steps(0.0005) == 20_000


def test_human_rendering_without_a_display_warns_draws_nowhere_and_starts_no_audio(monkeypatch):
    # Headless checkers (gymnasium's check_env, rl-zoo's enjoy) make every declared
    # render mode; "human" must not raise there (as in Gymnasium's classic-control envs).
    pygame = pytest.importorskip("pygame")
    for variable in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(variable, raising=False)
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode="human")
    with pytest.warns(RuntimeWarning, match="found no display"):
        env.reset(seed=0)
    assert env.render() is None
    env.step(np.zeros(2))
    assert pygame.mixer.get_init() is None  # only the display was initialized
    env.close()


def test_rgb_frames_carry_a_legend_and_a_time_and_force_readout():
    pytest.importorskip("pygame")
    from forcetrack.envs.rendering import DESIRED_COLOUR, MEASURED_COLOUR, TARGET_COLOUR

    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(500):
        env.step(np.zeros(2))
    later = env.render()
    legend = first[30:90, 8:30].reshape(-1, 3)
    for colour in (MEASURED_COLOUR, DESIRED_COLOUR, TARGET_COLOUR):
        assert (legend == colour).all(axis=1).any()
    readout = (slice(8, 24), slice(8, 400))
    assert (first[readout] != 255).any()  # text drawn on the white background
    assert not np.array_equal(first[readout], later[readout])  # the time changed


def test_a_vector_reset_with_a_bad_option_changes_nothing():
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2, force_noise_std=0.5)
    vec.reset(seed=0)
    for _ in range(5):
        vec.step(np.full((2, 2), 30.0))
    seeds, times = vec.unwrapped.np_random_seed, vec.unwrapped.time.copy()
    states = [rng.bit_generator.state for rng in vec.unwrapped.np_random]
    with pytest.raises(ValueError, match="q0"):
        vec.reset(seed=7, options={"wall_stiffness": 9999.0, "q0": [[0.1, 0.2], [math.nan, 0]]})
    assert vec.unwrapped.np_random_seed == seeds
    assert [rng.bit_generator.state for rng in vec.unwrapped.np_random] == states
    np.testing.assert_array_equal(vec.unwrapped.time, times)
    assert np.all(vec.unwrapped.plant_parameters[:, 5] == 2000.0)
    obs, *_ = vec.step(np.full((2, 2), 30.0))  # the episode goes on
    np.testing.assert_allclose(obs[:, TIME], times + 0.001)
