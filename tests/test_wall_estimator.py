"""The online wall estimator (``policies.wall_estimator``): accuracy, anti-windup, fallback, bounds.

Synthetic traces mimic the real contact onset of ANNPFTIC on ``forcetrack/TwoLinkWall-v0``: the arm
reaches
the wall at 0.5 m/s, the penetration rises to its steady value 50 N/K_e (a fast part matching the
impact velocity and a slow critically damped part, ~0.15 s), the force follows the unilateral
wall F = max(0, K_e(x − x_e) + B_e·ẋ), then x holds for 3 s with ±0.1 mm wiggles.

Accuracy reached (default config: B_e fixed at its nominal 5 N·s/m, μ = 0.999), as maximum
errors; "since ready" is from the first reported estimate (30–50 ms after contact) to the end:

| trace                                   | K_e since ready | K_e over hold | x_e over hold |
|-----------------------------------------|-----------------|---------------|---------------|
| synthetic, noise-free, 9 walls          | 0.34 %          | 0.02 %        | 0.001 mm      |
| synthetic, σ_F = 0.5 N, 3 K_e, 60 seeds | 4.7 %           | 0.77 %        | 0.36 mm       |
| real plant 5000 N/m at 1.01 m           | 0.01 %          | 0.00 %        | 0.000 mm      |
| real plant, σ_F = 0.5 N                 | 1.4 %           | 0.15 % (end)  | 0.05 mm       |

(The synthetic errors do not depend on x_e: the model is linear in the offset.) Under noise the
final error matches the estimator's own covariance, σ_K ≈ √P_KK·σ_F = 0.15 % (500 N/m) … 0.27 %
(20 kN/m) and σ_xe ≈ 0.14 mm (500 N/m) … 0.007 mm (20 kN/m).
"""

from __future__ import annotations

from typing import NamedTuple

import gymnasium as gym
import numpy as np
import pytest

from forcetrack import policies
from forcetrack.envs import unpack_obs
from forcetrack.policies.wall_estimator import (
    WALL_CONFIG,
    WALL_STATE,
    WallEstimatorConfig,
    wall_estimator_reset,
    wall_estimator_run,
    wall_estimator_stiffness_std,
    wall_estimator_update,
    wall_estimator_values,
)

DT = 1e-3
NOMINAL = (2000.0, 5.0, 1.0)  # what ANNPFTIC assumes: K_e, B_e, x_e
WALLS = [(k, xe) for k in (500.0, 2000.0, 20000.0) for xe in (0.98, 1.0, 1.02)]
HOLD_START = 0.4  # s after contact: the onset is over (penetration within 1 % of steady)


class Trace(NamedTuple):
    t: np.ndarray  # s, contact at t = 0
    x: np.ndarray  # m
    dx: np.ndarray  # m/s
    force: np.ndarray  # measured force, N


def contact_trace(
    stiffness: float,
    position: float,
    damping: float = 5.0,
    noise: float = 0.0,
    seed: int = 0,
    hold: float = 3.0,
    speed: float = 0.5,
    force: float = 50.0,
) -> Trace:
    """Approach at ``speed``, onset to ``force`` N, hold with ±0.1 mm wiggles (see the module)."""
    t = np.arange(-0.1, HOLD_START + hold, DT)
    tp = np.maximum(t, 0.0)
    depth = force / stiffness
    # Half the penetration with the time constant that matches the impact speed, half with a
    # slow critically damped rise (τ = 40 ms: 80 % after 0.15 s), as ANNPFTIC's onset does.
    tau_fast, tau_slow = 0.5 * depth / speed, 0.04
    d = depth * (
        0.5 * (1.0 - np.exp(-tp / tau_fast))
        + 0.5 * (1.0 - (1.0 + tp / tau_slow) * np.exp(-tp / tau_slow))
    )
    wiggle = 1e-4 * (np.sin(2 * np.pi * 1.3 * tp) + 0.5 * np.sin(2 * np.pi * 7.0 * tp))
    d += wiggle * (1.0 - np.exp(-tp / 0.1))
    x = np.where(t < 0.0, position + speed * t, position + d)
    dx = np.gradient(x, DT)
    true_force = np.where(t >= 0.0, np.maximum(0.0, stiffness * (x - position) + damping * dx), 0.0)
    rng = np.random.default_rng(seed)
    return Trace(t, x, dx, true_force + noise * rng.standard_normal(t.size))


def estimate(config: WallEstimatorConfig, trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """(K_e, B_e, x_e, ready) after every sample, and the final state; contact flag F > 2 N."""
    est = config.new_state(*NOMINAL)
    out = np.zeros((trace.t.size, 4))
    in_contact = trace.force > 2.0
    wall_estimator_run(est, config.to_record(), trace.x, trace.dx, trace.force, in_contact, out)
    return out, est


def errors(out: np.ndarray, stiffness: float, position: float) -> tuple[np.ndarray, np.ndarray]:
    """Relative K_e error and absolute x_e error (m) per sample."""
    return np.abs(out[:, 0] / stiffness - 1.0), np.abs(out[:, 2] - position)


def ready_index(out: np.ndarray) -> int:
    ready = out[:, 3] > 0.0
    assert ready.any(), "the estimator never became ready"
    first = int(np.argmax(ready))
    assert ready[first:].all(), "ready must latch"
    return first


@pytest.mark.parametrize(("stiffness", "position"), WALLS)
def test_converges_on_noise_free_onset_and_does_not_drift(stiffness, position):
    trace = contact_trace(stiffness, position)
    out, _ = estimate(WallEstimatorConfig(), trace)
    first = ready_index(out)
    assert trace.t[first] < 0.06  # ready within 60 ms of the first contact
    k_err, x_err = errors(out[first:], stiffness, position)
    # From the moment it is reported until the end of the 3 s hold (no windup drift).
    assert k_err.max() < 0.05
    assert x_err.max() < 2e-3
    # Noise-free data are exactly linear in θ: only the (weak) prior remains.
    assert k_err[-1] < 1e-3
    assert x_err[-1] < 1e-5


@pytest.mark.parametrize(("stiffness", "position"), WALLS)
def test_converges_with_force_noise(stiffness, position):
    """σ_F = 0.5 N. Over 60 seeds the error over the hold stays below 0.8 % / 0.4 mm, and the final
    error has the spread the estimator's own covariance P·σ_F² predicts (z-score std ≈ 0.85):
    the bounds here are 1.5 % / 0.5 mm over the hold and 4 predicted σ at the end."""
    sigma = 0.5
    trace = contact_trace(stiffness, position, noise=sigma, seed=7)
    out, est = estimate(WallEstimatorConfig(), trace)
    first = ready_index(out)
    assert trace.t[first] < 0.06
    k_err, x_err = errors(out, stiffness, position)
    assert k_err[first:].max() < 0.05
    assert x_err[first:].max() < 2e-3
    hold = trace.t >= HOLD_START
    assert k_err[hold].max() < 0.015
    assert x_err[hold].max() < 5e-4

    p = est["P"].reshape(3, 3) * sigma**2
    k, c = est["theta"][0], est["theta"][2]
    grad_xe = np.array([c / k**2, 0.0, -1.0 / k])  # x_e = x_ref − c'/K_e
    std_k, std_xe = np.sqrt(p[0, 0]), np.sqrt(grad_xe @ p @ grad_xe)
    assert abs(out[-1, 0] - stiffness) < 4.0 * std_k
    assert abs(out[-1, 2] - position) < 4.0 * std_xe
    assert std_k < 0.005 * stiffness  # the onset really pins K_e down
    # The residual monitor sees the sensor noise, and the built-in σ_K diagnostic agrees.
    assert np.sqrt(est["error_var"]) == pytest.approx(sigma, rel=0.1)
    assert wall_estimator_stiffness_std(est) == pytest.approx(std_k, rel=0.1)


def exponential_forgetting_p_kk(trace: Trace, forgetting: float) -> np.ndarray:
    """P_KK of plain exponential-forgetting RLS with B_e fixed, as a reference (per sample)."""
    p = np.diag([1e4**2, 0.0, 500.0**2])
    history = np.empty(trace.t.size)
    for k in range(trace.t.size):
        if trace.force[k] > 2.0:
            phi = np.array([trace.x[k] - NOMINAL[2], trace.dx[k], 1.0])
            h = p @ phi
            p = (p - np.outer(h, h) / (forgetting + phi @ h)) / forgetting
        history[k] = p[0, 0]
    return history


def test_directional_forgetting_does_not_wind_up_in_the_hold():
    trace = contact_trace(2000.0, 1.0, noise=0.5, seed=3, hold=30.0)
    config = WallEstimatorConfig()
    cfg = config.to_record()
    est = config.new_state(*NOMINAL)
    p_kk, k_hat = np.empty(trace.t.size), np.empty(trace.t.size)
    for k in range(trace.t.size):
        wall_estimator_update(
            est, cfg, trace.x[k], trace.dx[k], trace.force[k], trace.force[k] > 2.0, cfg[0]
        )
        p_kk[k] = est["P"][0]
        k_hat[k] = wall_estimator_values(est, cfg)[0]
    hold = trace.t >= HOLD_START
    onset_end = p_kk[np.argmax(hold)]
    # Directional forgetting: the K_e variance never grows again once the onset is over ...
    assert p_kk[hold].max() <= 1.001 * onset_end
    # ... and P stays a bounded, positive semi-definite covariance over 30 s (30,000 updates).
    p = est["P"].reshape(3, 3)
    np.testing.assert_array_equal(p, p.T)
    assert np.linalg.eigvalsh(p).min() > -1e-12
    assert np.all(np.abs(k_hat[hold] / 2000.0 - 1.0) < 0.015)
    # The same check on plain exponential forgetting fails: P_KK winds up like μ^−t.
    reference = exponential_forgetting_p_kk(trace, config.forgetting)
    assert reference[-1] > 100.0 * reference[np.argmax(hold)]  # measured: ×1500


def test_fixed_damping_is_more_accurate_than_estimated_under_noise():
    """Why B_e is fixed by default: with σ_F = 0.5 N, freeing B_e multiplies the K_e error by
    ~10 (B_e·ẋ is a few N for a few ms of the impact, and ẋ ≈ (x_ss − x)/τ during a smooth
    onset, nearly collinear with x − x_ref and 1)."""
    hold_errors = {}
    for damping_std in (0.0, 20.0):
        trace = contact_trace(2000.0, 1.0, noise=0.5, seed=0)
        out, _ = estimate(WallEstimatorConfig(initial_damping_std=damping_std), trace)
        k_err, _ = errors(out, 2000.0, 1.0)
        hold_errors[damping_std] = k_err[trace.t >= HOLD_START].max()
    assert hold_errors[0.0] < 0.01
    assert hold_errors[20.0] > 3.0 * hold_errors[0.0]


def test_estimated_damping_recovers_a_wrong_nominal_without_noise():
    """True B_e = 20 while 5 is assumed. With B_e fixed the mismatch ΔB_e·ẋ biases K_e by about
    ΔB_e/τ_onset (here 10–15 %); with B_e free and a weak prior the noise-free fit is exact again.
    (A tighter prior, σ_B = 5–20 N·s/m, leaves up to 9 % / 1.5 % of that bias on this trace: the
    data barely inform B_e, P_BB·σ_F² ≈ (8.6 N·s/m)² per N of force noise.)"""
    trace = contact_trace(2000.0, 1.01, damping=20.0)
    fixed, _ = estimate(WallEstimatorConfig(), trace)
    assert errors(fixed, 2000.0, 1.01)[0][-1] > 0.05
    out, _ = estimate(WallEstimatorConfig(initial_damping_std=200.0), trace)
    k_err, x_err = errors(out, 2000.0, 1.01)
    assert k_err[-1] < 1e-3
    assert x_err[-1] < 1e-5
    assert out[-1, 1] == pytest.approx(20.0, abs=0.1)


def test_fixed_damping_stays_fixed():
    out, est = estimate(WallEstimatorConfig(), contact_trace(500.0, 1.0, noise=0.5))
    assert np.all(out[:, 1] == NOMINAL[1])
    p = est["P"].reshape(3, 3)
    assert np.all(p[1, :] == 0.0) and np.all(p[:, 1] == 0.0)


def test_fallback_reports_the_nominal_wall_before_enough_data():
    config = WallEstimatorConfig()
    cfg = config.to_record()
    est = config.new_state(*NOMINAL)
    assert wall_estimator_values(est, cfg) == (*NOMINAL, False)
    # A few informative samples of a very different wall: still fewer than min_samples.
    n = config.min_samples
    for k in range(1, n):
        x = 1.0 + 1e-3 * k
        assert wall_estimator_update(est, cfg, x, 0.0, 30.0 * k, True, config.forgetting)
    assert est["count"] == n - 1
    assert wall_estimator_values(est, cfg) == (*NOMINAL, False)
    assert wall_estimator_update(est, cfg, 1.0 + 1e-3 * n, 0.0, 30.0 * n, True, 0.999)
    stiffness, damping, position, ready = wall_estimator_values(est, cfg)
    assert ready
    assert stiffness == pytest.approx(30e3, rel=1e-4)  # F = 30 kN/m·(x − 1 m); weak prior
    assert position == pytest.approx(1.0, abs=1e-6)
    assert damping == NOMINAL[1]


def test_hold_without_onset_never_becomes_ready():
    # Already pressing when the estimator starts: 5000 samples of a constant contact are not
    # informative (no spread of x or F), whatever their number.
    config = WallEstimatorConfig()
    cfg = config.to_record()
    est = config.new_state(*NOMINAL)
    rng = np.random.default_rng(0)
    for _ in range(5000):
        force = 50.0 + 0.5 * rng.standard_normal()
        wall_estimator_update(est, cfg, 1.01, 0.0, force, True, config.forgetting)
    assert est["count"] == 5000
    assert wall_estimator_values(est, cfg) == (*NOMINAL, False)


@pytest.mark.parametrize(
    ("x", "dx", "force", "in_contact"),
    [
        (1.01, 0.0, 30.0, False),  # the caller says free space
        (1.01, 0.0, 1.0, True),  # below the force threshold (the unilateral clamp region)
        (np.nan, 0.0, 30.0, True),
        (1.01, np.inf, 30.0, True),
        (1.01, 0.0, np.nan, True),
        (1e200, 0.0, 30.0, True),  # φᵀPφ overflows
    ],
)
def test_rejected_samples_leave_the_state_untouched(x, dx, force, in_contact):
    config = WallEstimatorConfig()
    cfg = config.to_record()
    est = config.new_state(*NOMINAL)
    wall_estimator_update(est, cfg, 1.005, 0.1, 10.0, True, config.forgetting)
    before = est.copy()
    assert not wall_estimator_update(est, cfg, x, dx, force, in_contact, config.forgetting)
    assert est.tobytes() == before.tobytes()


def run_samples(config: WallEstimatorConfig, x, dx, force) -> tuple[np.ndarray, np.ndarray]:
    est = config.new_state(*NOMINAL)
    out = np.zeros((len(x), 4))
    contact = np.ones(len(x), dtype=np.bool_)
    wall_estimator_run(est, config.to_record(), np.asarray(x), np.asarray(dx), force, contact, out)
    return out, est


@pytest.mark.parametrize("damping_std", [0.0, 20.0])
def test_bounds_hold_with_absurd_data(damping_std):
    config = WallEstimatorConfig(initial_damping_std=damping_std)
    k_lo, k_hi = config.stiffness_bounds
    b_lo, b_hi = config.damping_bounds
    span = config.position_range
    n = 400
    x = 1.0 + np.linspace(0.0, 0.02, n)
    cases = {
        # Force falling as x rises (a negative stiffness).
        "negative stiffness": (x, np.zeros(n), 60.0 - 2500.0 * (x - 1.0)),
        # 1e7 N/m: far stiffer than K_max.
        "too stiff": (x, np.zeros(n), 10.0 + 1e7 * (x - 1.0)),
        # A wall 40 cm behind the assumed one.
        "far wall": (x, np.zeros(n), 2000.0 * (x - 0.6)),
        # A damping of -1e4 N·s/m.
        "negative damping": (x, np.linspace(1.0, 0.0, n), 50.0 + 1e4 * np.linspace(-1, 0, n)),
    }
    rng = np.random.default_rng(1)
    cases["garbage"] = (
        1.0 + rng.uniform(-0.5, 0.5, n),
        rng.uniform(-10.0, 10.0, n),
        rng.uniform(2.0, 1e4, n),
    )
    for name, (xs, dxs, forces) in cases.items():
        out, est = run_samples(config, xs, dxs, forces)
        assert np.all(np.isfinite(out)), name
        assert np.all(np.isfinite(np.frombuffer(est.tobytes()))), name
        assert np.all((out[:, 0] >= k_lo) & (out[:, 0] <= k_hi)), name
        assert np.all((out[:, 1] >= b_lo) & (out[:, 1] <= b_hi)), name
        assert np.all(np.abs(out[:, 2] - NOMINAL[2]) <= span + 1e-15), name
    out, _ = run_samples(config, *cases["negative stiffness"])
    assert out[-1, 0] == k_lo
    out, _ = run_samples(config, *cases["too stiff"])
    assert out[-1, 0] == k_hi
    out, _ = run_samples(config, *cases["far wall"])
    assert out[-1, 2] == pytest.approx(NOMINAL[2] - span)


def test_reset_restores_the_nominal_state():
    config = WallEstimatorConfig(initial_damping_std=3.0)
    cfg = config.to_record()
    out, est = estimate(config, contact_trace(500.0, 1.02))
    assert out[-1, 3] == 1.0
    wall_estimator_reset(est, cfg, 3000.0, 7.0, 0.99)
    assert est.dtype == WALL_STATE
    assert wall_estimator_values(est, cfg) == (3000.0, 7.0, 0.99, False)
    assert est["k_nom"] == 3000.0 and est["b_nom"] == 7.0 and est["xe_nom"] == 0.99
    assert est["x_ref"] == 0.99 and est["ready"] == 0.0 and est["count"] == 0.0
    np.testing.assert_array_equal(est["theta"], [3000.0, 7.0, 0.0])
    np.testing.assert_array_equal(est["P"].reshape(3, 3), np.diag([1e4**2, 3.0**2, 500.0**2]))


def test_to_record_fields():
    config = WallEstimatorConfig(
        forgetting=0.995,
        force_threshold=3.0,
        min_samples=40,
        min_force_spread=15.0,
        min_position_spread=1e-4,
        stiffness_bounds=(200.0, 5e4),
        damping_bounds=(1.0, 100.0),
        position_range=0.03,
        initial_stiffness_std=5e3,
        initial_damping_std=10.0,
        initial_offset_std=300.0,
    )
    c = config.to_record()
    assert c.dtype == WALL_CONFIG
    expected = {
        "forgetting": 0.995,
        "force_threshold": 3.0,
        "min_samples": 40.0,
        "min_force_spread": 15.0,
        "min_position_spread": 1e-4,
        "k_min": 200.0,
        "k_max": 5e4,
        "b_min": 1.0,
        "b_max": 100.0,
        "position_range": 0.03,
        "var_k": 5e3**2,
        "var_b": 100.0,
        "var_c": 300.0**2,
    }
    assert sorted(expected) == sorted(WALL_CONFIG.names)
    for name, value in expected.items():
        assert c[name] == value


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("forgetting", 0.0),
        ("forgetting", 1.01),
        ("forgetting", float("nan")),
        ("force_threshold", -1.0),
        ("min_samples", 0),
        ("min_samples", 2.5),
        ("min_samples", True),
        ("min_force_spread", -1.0),
        ("min_position_spread", float("inf")),
        ("stiffness_bounds", (0.0, 1e5)),
        ("stiffness_bounds", (1e5, 100.0)),
        ("stiffness_bounds", (100.0,)),
        ("damping_bounds", (-1.0, 200.0)),
        ("damping_bounds", (10.0, 1.0)),
        ("position_range", 0.0),
        ("initial_stiffness_std", 0.0),
        ("initial_damping_std", -1.0),
        ("initial_offset_std", float("nan")),
    ],
)
def test_invalid_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"wall_estimator.{field}"):
        WallEstimatorConfig(**{field: value})


def plant_trace(stiffness: float, position: float, noise: float) -> Trace:
    """ANNPFTIC (nominal wall 2000 N/m at 1 m) pressing on the true wall until the hold ends."""
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0",
        wall_stiffness=stiffness,
        wall_position=position,
        force_noise_std=noise,
    )
    policy = policies.ANNPFTICPolicy()
    obs, _ = env.reset(seed=0)
    policy.reset()
    rows = []
    for _ in range(6000):  # contact at t ≈ 3.18 s, release at t ≈ 6.3 s
        obs, _, terminated, truncated, info = env.step(policy(obs))
        o = unpack_obs(obs)
        rows.append((float(o.time), o.x[0], info["ee_velocity"][0], o.force[0]))
        assert not (terminated or truncated)
    t, x, dx, force = np.array(rows).T
    return Trace(t, x, dx, force)


@pytest.mark.parametrize("noise", [0.0, 0.5])
def test_real_plant_trace(noise):
    stiffness, position = 5000.0, 1.01
    trace = plant_trace(stiffness, position, noise)
    out, _ = estimate(WallEstimatorConfig(), trace)
    contact = trace.t[np.argmax(trace.force > 2.0)]
    first = ready_index(out)
    assert 0.0 < trace.t[first] - contact < 0.05
    k_err, x_err = errors(out[first:], stiffness, position)
    assert k_err.max() < 0.05
    assert x_err.max() < 2e-3
    # Measured: 0.00 % / 0.000 mm noise-free, 0.15 % / 0.014 mm with σ_F = 0.5 N.
    assert k_err[-1] < (1e-3 if noise == 0.0 else 0.01)
    assert x_err[-1] < (1e-5 if noise == 0.0 else 1e-4)
