"""A wall that moves under the tool: ``annpftic-robust-dynamic``'s motion observer
(``policies.wall_motion``, M1–M5) against its equations and on the plant.

Bounds: the observer's error on a prescribed motion is the filter's own steady-state response
(``sinusoid_tracking_error``, computed from its transfer function), a ramp is tracked without
error (a type-2 filter); on the plant, the 4 mm / 1.2 Hz tuning row must come within 2× of the
PRIVILEGED oracle (the per-scenario goal, docs/dynamic.md) and below a quarter of the controller
without the observer (measured 0.043 N vs 0.33 N, oracle 0.030 N); still walls must not see it
at all.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcetrack.policies import (
    ANNPFTICRobustConfig,
    ANNPFTICRobustPolicy,
    RobustConfig,
    WallEstimatorConfig,
)
from forcetrack.policies.wall_motion import (
    alpha_beta_gains,
    alpha_beta_step,
    force_noise_variance,
    observer_may_start,
    sinusoid_tracking_error,
    wall_moved,
    wall_position_measurement,
)
from forcetrack.train.metrics import compute_metrics, failed
from forcetrack.train.registry import build_policy
from forcetrack.train.rollout import rollout
from forcetrack.train.scenarios import DYNAMIC_TUNING_SUITE, WIDE_SUITE

DT = 1e-3
BANDWIDTH = 250.0  # rad/s, annpftic-robust-dynamic's


def test_measurement_inverts_the_wall_law():
    """(M1) With the wall's own K_e, B_e and ẋ_e, z is x_e: S2 solved for x_e."""
    rng = np.random.default_rng(0)
    for _ in range(100):
        k, b = rng.uniform(300.0, 30000.0), rng.uniform(0.0, 50.0)
        xe, ve = 1.0 + rng.uniform(-0.02, 0.02), rng.uniform(-0.1, 0.1)
        x, dx = xe + rng.uniform(0.0, 0.05), rng.uniform(-0.5, 0.5)
        force = k * (x - xe) + b * (dx - ve)
        assert wall_position_measurement(x, dx, force, k, b, ve) == pytest.approx(xe, abs=1e-12)


@pytest.mark.parametrize("bandwidth", [10.0, 250.0, 2000.0])
def test_alpha_beta_gains_put_a_double_pole_at_exp_minus_bandwidth_t(bandwidth):
    """(M2) z² − (2 − α − β)z + (1 − α) = (z − p)², p = e^(−ω_o T): critically damped."""
    alpha, beta = alpha_beta_gains(bandwidth, DT)
    p = math.exp(-bandwidth * DT)
    assert 2.0 - alpha - beta == pytest.approx(2.0 * p, abs=1e-14)
    assert 1.0 - alpha == pytest.approx(p * p, abs=1e-14)


def observe(xe: np.ndarray, ve: np.ndarray, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Run (M1, M2) on a prescribed wall motion with the arm pressing 50 N into a 5000 N/m wall
    and wiggling ±0.2 mm at 7 Hz on its own; returns the observer's x̂_e and ẋ̂_e."""
    t = np.arange(xe.size) * DT
    x = xe + 50.0 / 5000.0 + 2e-4 * np.sin(2 * math.pi * 7.0 * t)
    dx = ve + 2e-4 * 2 * math.pi * 7.0 * np.cos(2 * math.pi * 7.0 * t)
    force = 5000.0 * (x - xe) + damping * (dx - ve)
    m, v = xe[0] + 1e-3, 0.0  # a 1 mm wrong start
    out = np.empty((xe.size, 2))
    for k in range(xe.size):
        z = wall_position_measurement(x[k], dx[k], force[k], 5000.0, damping, v)
        m, v = alpha_beta_step(m, v, z, BANDWIDTH, DT)
        out[k] = m, v
    return out[:, 0], out[:, 1]


@pytest.mark.parametrize(("amplitude", "frequency"), [(0.005, 2.0), (0.004, 1.2), (0.001, 0.2)])
def test_observer_follows_a_sinusoidal_wall_within_its_steady_state_error(amplitude, frequency):
    t = np.arange(0.0, 3.0, DT)
    phase = 2 * math.pi * frequency * t + 0.3
    xe = 1.0 + amplitude * np.sin(phase)
    ve = 2 * math.pi * frequency * amplitude * np.cos(phase)
    position_error, velocity_error = sinusoid_tracking_error(amplitude, frequency, BANDWIDTH, DT)
    # The bound is tight (B_e = 0: z = x_e exactly), and small: 10 µm for 5 mm at 2 Hz.
    assert position_error < 0.003 * amplitude
    m, v = observe(xe, ve, damping=0.0)
    settled = t > 0.5  # the 1 mm start error has decayed (e^(−ω_o·0.5 s))
    assert np.max(np.abs(m - xe)[settled]) <= 1.001 * position_error
    assert np.max(np.abs(m - xe)[settled]) >= 0.99 * position_error
    assert np.max(np.abs(v - ve)[settled]) <= 1.001 * velocity_error
    # With the wall's damping, z uses ẋ̂_e: its error enters z as B_e/K_e·(ẋ̂_e − ẋ_e) = 1 ms·that.
    m, _ = observe(xe, ve, damping=5.0)
    coupling = 5.0 / 5000.0 * velocity_error
    assert np.max(np.abs(m - xe)[settled]) <= position_error + coupling


def test_observer_tracks_a_ramp_without_error():
    t = np.arange(0.0, 1.0, DT)
    m, v = observe(1.0 + 0.02 * t, np.full(t.size, 0.02), damping=5.0)
    assert np.max(np.abs(m - (1.0 + 0.02 * t))[t > 0.2]) < 1e-12
    assert np.max(np.abs(v - 0.02)[t > 0.2]) < 1e-9


def test_force_noise_variance_from_second_differences():
    """(M3) White noise of σ on a smooth, moving force: σ̂² → σ² (the mean over 2 s within 3 %,
    ~1/√(2000/4) statistically); the smooth force alone gives σ̂ ≈ 0 (its F̈T² ≪ 1 mN)."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 3.0, DT)
    smooth = 50.0 + 10.0 * np.sin(2 * math.pi * 1.2 * t)
    for sigma, check in ((0.5, lambda s: abs(s / 0.25 - 1.0) < 0.03), (0.0, lambda s: s < 1e-6)):
        force = smooth + sigma * rng.standard_normal(t.size)
        var, trace = 0.0, []
        for k in range(2, t.size):
            var = force_noise_variance(var, force[k], force[k - 1], force[k - 2], 0.05, DT)
            trace.append(var)
        assert check(np.mean(trace[1000:]))


def test_start_conditions():
    """(M4) quiet force; (M5) the observed wall has left the fit's by F_m of force."""
    assert observer_may_start(0.03, 0.15) and not observer_may_start(0.5, 0.15)
    assert observer_may_start(5.0, 0.0)  # σ_n = 0: no gate
    assert wall_moved(1.0005, 1.0, 5000.0, 2.0) and not wall_moved(1.0003, 1.0, 5000.0, 2.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("motion_bandwidth", -1.0),
        ("motion_bandwidth", math.nan),
        ("motion_delay", -0.1),
        ("motion_noise_scale", -0.1),
        ("motion_noise_time", 0.0),
        ("motion_start_force", -1.0),
    ],
)
def test_bad_motion_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"robust\.{field}"):
        RobustConfig(**{field: value})


# ---------------------------------------------------------------------- on the plant
def without_observer() -> ANNPFTICRobustPolicy:
    """annpftic-robust-dynamic as it was before the observer (its registry entry, motion off)."""
    estimator = WallEstimatorConfig(min_force_spread=10.0, stiffness_bounds=(300.0, 30000.0))
    robust = RobustConfig(estimator=estimator, change_threshold=20.0)
    return ANNPFTICRobustPolicy(ANNPFTICRobustConfig(robust=robust))


def scenario_run(policy, scenario, seed):
    return rollout(policy, scenario.env_kwargs, seed, scenario.options)


@pytest.mark.slow
def test_robust_dynamic_tracks_a_moving_tuning_wall_near_the_oracle():
    (scenario,) = [s for s in DYNAMIC_TUNING_SUITE if s.name.endswith("motion4mm_1.2hz_+1cm_case2")]
    policy = build_policy("annpftic-robust-dynamic")
    rms = {}
    for name, p in (("new", policy), ("old", without_observer()), ("oracle", None)):
        p = p or build_policy("annpftic-oracle")
        m = compute_metrics(scenario_run(p, scenario, 2000))
        assert not failed(m), name
        rms[name] = m["rms_force_error_N"]
    assert policy.data.state["motion_on"][0]  # the observer was in charge at the end
    assert rms["new"] <= 2.0 * rms["oracle"]
    assert rms["new"] <= 0.25 * rms["old"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wide_k30000_+2cm_case1", "wide_k3000_+0cm_case1_noise0.5"])
def test_still_walls_never_hand_the_wall_to_the_observer(name):
    """(M4, M5) On a still wall (a quiet or a noisy sensor) the trajectory is bit for bit the one
    without the observer: §5 and ``wide`` stay as they were."""
    (scenario,) = [s for s in WIDE_SUITE if s.name == name]
    policy = build_policy("annpftic-robust-dynamic")
    new = scenario_run(policy, scenario, 1000)
    old = scenario_run(without_observer(), scenario, 1000)
    assert not policy.data.state["motion_on"][0]
    np.testing.assert_array_equal(new.torque, old.torque)
    np.testing.assert_array_equal(new.force, old.force)
