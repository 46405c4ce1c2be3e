"""``policies.residual.action``: the agent's action and its map to gain factors (the gain box)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.residual.action import (
    DEFAULT_ACTION,
    GAIN_NAMES,
    ResidualActionConfig,
    parse_residual_action,
)

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
RANDOM_WALL_SEED = 7  # a randomized wall far from the nominal one (checked below)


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
