"""ANNPFTIC and AFTIC as policies: the paper's claims as acceptance tests, SB3 compatibility."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.envs import unpack_obs
from forcetrack.envs.arm import jacobian
from forcetrack.policies import (
    AFTICPolicy,
    ANNPFTICConfig,
    ANNPFTICPolicy,
    ContactLogicConfig,
    InnerLoopGains,
    PIDImpedanceGains,
)
from forcetrack.train.metrics import compute_metrics
from forcetrack.train.rollout import rollout

_CACHE: dict[tuple[str, int], dict] = {}


def metrics(name: str, case: int) -> dict:
    if (name, case) not in _CACHE:
        policy = {
            "annpftic": ANNPFTICPolicy,
            "aftic": AFTICPolicy,
            "literal": lambda: ANNPFTICPolicy(literal=True),
        }[name]()
        _CACHE[name, case] = compute_metrics(rollout(policy, {"case": case}, seed=0))
    return _CACHE[name, case]


# ------------------------------------------------------------------ acceptance
def test_annpftic_case1_force_onset():
    m = metrics("annpftic", 1)
    assert m["overshoot_pct"] <= 2.0
    assert m["settling_time_s"] <= 0.25  # inside ±1 N within 0.25 s of contact, until release
    assert m["rms_force_error_N"] <= 0.1


def test_annpftic_case2_force_tracking():
    assert metrics("annpftic", 2)["rms_force_error_N"] <= 0.1


@pytest.mark.parametrize("case", [1, 2])
def test_annpftic_position_and_torque(case):
    m = metrics("annpftic", case)
    assert m["rms_y_error_contact_mm"] <= 2.0
    assert m["max_free_space_error_mm"] <= 6.0
    assert m["peak_torque_after_0.5s_Nm"] <= 150.0
    assert not m["torque_saturated"]


@pytest.mark.parametrize("case", [1, 2])
def test_annpftic_overshoots_less_than_aftic(case):
    """The paper's claim holds here with AFTIC tuned at its best overshoot/tracking trade-off."""
    assert metrics("annpftic", case)["overshoot_pct"] < metrics("aftic", case)["overshoot_pct"]


@pytest.mark.parametrize("name", ["annpftic", "aftic"])
@pytest.mark.parametrize("case", [1, 2])
def test_rollouts_stay_finite_and_in_contact_for_the_whole_window(name, case):
    m = metrics(name, case)
    assert not m["diverged"] and not m["no_contact"]
    assert m["lost_contact_s"] == 0.0
    assert 3.1 < m["contact_onset_s"] < 3.2 and m["release_s"] == pytest.approx(6.263, abs=2e-3)


def test_literal_onset_overshoots_and_spikes_the_torque():
    """Errata D2: with F_d stepped at contact the force overshoots and torques spike."""
    m = metrics("literal", 1)
    assert m["overshoot_pct"] > 10.0
    assert m["peak_torque_after_0.5s_Nm"] > 10 * metrics("annpftic", 1)["peak_torque_after_0.5s_Nm"]


def test_without_the_force_filter_the_pid_impedance_loop_diverges():
    """The loop has gain ≥ 2.5 at all high frequencies; a 1000 rad/s filter is not enough."""
    config = ANNPFTICConfig(contact=ContactLogicConfig(force_filter_frequency=1000.0))
    m = compute_metrics(rollout(ANNPFTICPolicy(config), {"case": 1}))
    assert m["diverged"] or m["lost_contact"] or m["rms_force_error_N"] > 10.0


# ------------------------------------------------------------------ eq. (58) sign (errata E2)
def _pd_torque(obs: np.ndarray, sign: float) -> np.ndarray:
    """A minimal free-space inner loop, θ̂ = true lengths, no model, no NN: ±Ĵᵀ(L_pE + L_vÊ) + u."""
    o = unpack_obs(obs)
    j = np.array(jacobian(o.q[0], o.q[1], 1.0, 1.0)).reshape(2, 2)
    ex, ehat = o.x_des - o.x, o.dx_des - j @ o.dq
    r = np.linalg.solve(j, o.dx_des + 5.0 * ex) - o.dq
    robust = 20.0 * r / np.linalg.norm(r) if np.linalg.norm(r) > 0 else 0.0
    return sign * j.T @ (1600.0 * ex + 400.0 * ehat + o.force) + robust


@pytest.mark.parametrize(("sign", "converges"), [(+1.0, True), (-1.0, False)])
def test_sign_of_the_task_space_pd_in_eq58(sign, converges):
    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", friction=False, disturbance=False, g=0.0
    )
    obs, _ = env.reset(seed=0, options={"q0": (1.2, 1.4)})
    error0 = np.linalg.norm(obs[4:6] - obs[8:10])
    error, terminated = error0, False
    for _ in range(1500):  # the slowest closed-loop pole is about −4 rad/s
        obs, _, terminated, _, _ = env.step(_pd_torque(obs, sign))
        error = np.linalg.norm(obs[4:6] - obs[8:10])
        if terminated:
            break
    if converges:
        assert error < 0.05 * error0
    else:
        assert terminated or error > 5 * error0


def test_kernel_matches_the_minimal_inner_loop_when_reduced_to_it():
    config = ANNPFTICConfig(inner=InnerLoopGains(use_nominal_model=False))
    config = config.replace(
        adaptation=config.adaptation.__class__(
            gamma_theta=0.0, rbf=config.adaptation.rbf.__class__(learning_rate=0.0)
        )
    )
    policy = ANNPFTICPolicy(config)
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        action, _ = policy.predict(obs)
        np.testing.assert_allclose(action, _pd_torque(obs, +1.0), rtol=1e-9, atol=1e-9)
        obs, *_ = env.step(action)


# ------------------------------------------------------------------ SB3 compatibility and API
def test_evaluate_policy_runs_classical_policies_on_a_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    vec = make_vec_env(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", n_envs=2, seed=0, env_kwargs={"case": 2}
    )
    mean, std = evaluate_policy(ANNPFTICPolicy(), vec, n_eval_episodes=2, deterministic=True)
    assert math.isfinite(mean) and std < 1e-6 * abs(mean)  # two identical episodes
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", case=2)
    obs, _ = env.reset(seed=0)
    policy, total, done = ANNPFTICPolicy(), 0.0, False
    while not done:
        obs, r, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        total += r
        done = terminated or truncated
    assert mean == pytest.approx(total, rel=1e-9)


def test_batch_rows_are_independent_controllers_and_reset_per_row():
    envs_ = [
        gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=k)
        for k in (2000.0, 5000.0, 800.0)
    ]
    singles = [ANNPFTICPolicy() for _ in envs_]
    batch = ANNPFTICPolicy()
    obs = np.array([e.reset(seed=i)[0] for i, e in enumerate(envs_)])
    starts = np.ones(3, dtype=bool)
    for k in range(3500):
        actions, state = batch.predict(obs, episode_start=starts)
        assert state is None and actions.shape == (3, 2)
        for i, policy in enumerate(singles):
            np.testing.assert_array_equal(actions[i], policy.predict(obs[i])[0])
        obs = np.array([e.step(a)[0] for e, a in zip(envs_, actions, strict=True)])
        starts = np.zeros(3, dtype=bool)
        if k == 3400:  # restart row 1 only (its env too)
            obs[1] = envs_[1].reset(seed=1)[0]
            singles[1].reset()
            starts[1] = True
    modes = batch.trace().mode
    assert modes[0] == 1.0 and modes[2] == 1.0  # rows 0 and 2 are in contact at t = 3.5 s
    assert modes[1] == 0.0  # row 1 restarted at t = 3.4 s: back in free space


def test_a_new_episode_is_detected_from_the_observed_time():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    policy = ANNPFTICPolicy()
    obs, _ = env.reset(seed=0)
    first = [policy.predict(obs)[0]]
    for _ in range(100):
        obs, *_ = env.step(first[-1])
        first.append(policy.predict(obs)[0])
    obs, _ = env.reset(seed=0)  # time goes back to 0: the controller must start afresh
    np.testing.assert_array_equal(policy.predict(obs)[0], first[0])


def test_unit_gain_factors_are_bit_identical():
    a = rollout(ANNPFTICPolicy(), {"case": 1})
    policy = ANNPFTICPolicy()

    class WithFactors:
        def reset(self):
            policy.reset()

        def predict(self, obs, **kwargs):
            policy.set_gain_factors(np.ones(5), 0.0)
            return policy.predict(obs)

    b = rollout(WithFactors(), {"case": 1})
    np.testing.assert_array_equal(a.torque, b.torque)


@pytest.mark.parametrize(
    ("bad", "match"),
    [(np.zeros(18), "shape"), (np.full(19, np.nan), "finite"), (np.zeros((2, 3, 19)), "shape")],
)
def test_bad_observations_raise(bad, match):
    with pytest.raises(ValueError, match=match):
        ANNPFTICPolicy().predict(bad)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: PIDImpedanceGains(M=0.0), "impedance.M"),
        (lambda: PIDImpedanceGains(Ki=-1.0), "impedance.Ki"),
        (lambda: InnerLoopGains(Lp=float("nan")), "inner.Lp"),
        (lambda: ContactLogicConfig(engage_force=0.0), "contact.engage_force"),
        (lambda: ANNPFTICConfig(dt=0.0), "dt"),
        (lambda: AFTICPolicy(ANNPFTICConfig()), "AFTICGains"),
        (lambda: ANNPFTICPolicy().set_gain_factors(np.zeros(5)), "positive"),
    ],
)
def test_invalid_configuration_raises_naming_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


# ------------------------------------------------------------------ annpftic-ee
def _ee_metrics(**options) -> dict:
    from forcetrack.policies import ANNPFTICEstimatorPolicy

    return compute_metrics(rollout(ANNPFTICEstimatorPolicy(), {}, seed=1000, options=options))


def test_estimator_variant_matches_annpftic_on_the_nominal_wall():
    ee, plain = _ee_metrics(case=1), metrics("annpftic", 1)
    assert ee["rms_force_error_N"] <= 1.1 * plain["rms_force_error_N"]
    assert ee["overshoot_pct"] <= 2.0 and ee["settling_time_s"] <= 0.25


@pytest.mark.parametrize(
    "options", [{"wall_stiffness": 500.0}, {"wall_position": 1.02}, {"wall_position": 0.98}]
)
def test_estimator_variant_removes_the_steady_error_of_a_wrong_wall_model(options):
    plain = compute_metrics(rollout(ANNPFTICPolicy(), {}, seed=1000, options=options))
    ee = _ee_metrics(**options)
    assert plain["rms_force_error_N"] > 0.3  # the mismatch hurts plain ANNPFTIC (errata D8) …
    assert ee["rms_force_error_N"] <= 2 * metrics("annpftic", 1)["rms_force_error_N"]  # … not -ee


def test_estimator_variant_survives_the_stiffest_wall_where_annpftic_diverges():
    plain = compute_metrics(
        rollout(ANNPFTICPolicy(), {}, seed=1000, options={"wall_stiffness": 2e4})
    )
    ee = _ee_metrics(wall_stiffness=2e4)
    assert plain["diverged"] or plain["lost_contact"]
    assert not (ee["diverged"] or ee["lost_contact"] or ee["torque_saturated"])
    assert ee["rms_force_error_N"] < 2.0
