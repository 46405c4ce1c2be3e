"""``annpftic-robust``: its targets on a representative subset of the ``wide`` group,
its equations, its configuration's validation, and the ``wide`` scenario group itself.

The subset is the group's extremes (300 and 30,000 N/m, −2 and +2 cm, Case 1 and 2, F_d = 80 N),
one noisy row, every noise-free Case 1 row (for the median) and §5's nominal Case 1, run as one
batch of 22 rollouts; the bounds are the targets it was designed to (docs/robustness.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from forcetrack.policies import (
    ANNPFTICConfig,
    ANNPFTICRobustConfig,
    ANNPFTICRobustPolicy,
    EnvironmentEstimation,
    PIDImpedanceGains,
    RobustConfig,
    WallEstimatorConfig,
)
from forcetrack.policies.robust import (
    approach_governor,
    approach_speed_limit,
    bumpless_shift,
    stiffness_schedule,
    wall_target,
)
from forcetrack.train.evaluate import EVAL_SEED_BASE, build_policy
from forcetrack.train.metrics import compute_metrics, failed
from forcetrack.train.rollout import rollout, rollout_batch
from forcetrack.train.scenarios import (
    DEFAULT_SUITE,
    WIDE_SUITE,
    get_suite,
)

SUBSET = (
    "wide_k300_-2cm_case2",
    "wide_k300_+2cm_case1",
    "wide_k30000_-2cm_case1",
    "wide_k30000_+2cm_case2",
    "wide_k3000_+0cm_case1_noise0.5",
    "wide_k30000_+0cm_fd80",
)


@pytest.fixture(scope="module")
def subset_metrics():
    """The subset and §5's nominal Case 1, one batched rollout of annpftic-robust."""
    by_name = {s.name: s for s in WIDE_SUITE}
    case1 = [s for s in WIDE_SUITE if s.name.endswith("case1") and s.name not in SUBSET]
    scenarios = [DEFAULT_SUITE[0], *(by_name[name] for name in SUBSET), *case1]
    runs = [(s.env_kwargs, s.options, EVAL_SEED_BASE) for s in scenarios]
    trajectories = rollout_batch(ANNPFTICRobustPolicy(), runs)
    return {
        s.name: (s, compute_metrics(traj)) for s, traj in zip(scenarios, trajectories, strict=True)
    }


def test_nominal_case1_keeps_the_papers_results(subset_metrics):
    _, m = subset_metrics["nominal_case1"]
    assert m["overshoot_pct"] <= 2.0
    assert m["settling_time_s"] <= 0.25
    assert m["rms_force_error_N"] <= 0.03


@pytest.mark.parametrize("name", SUBSET)
def test_targets_on_unknown_walls(subset_metrics, name):
    scenario, m = subset_metrics[name]
    assert not failed(m)
    assert m["rms_force_error_N"] <= (0.2 if scenario.noisy else 0.15)
    assert m["overshoot_pct"] <= 5.0
    assert m["rms_y_error_contact_mm"] <= 1.0
    assert m["peak_torque_after_0.5s_Nm"] <= 800.0


def test_median_and_worst_rms_over_the_noise_free_case1_rows(subset_metrics):
    case1 = [m for name, (_, m) in subset_metrics.items() if name.startswith("wide_") and
             name.endswith("case1")]  # fmt: skip
    assert len(case1) == 15
    assert np.median([m["rms_force_error_N"] for m in case1]) <= 0.05
    assert max(m["rms_force_error_N"] for m in case1) <= 0.15
    assert not any(failed(m) for m in case1)


def test_build_policy_and_batch_equals_single_rollout():
    policy = build_policy("annpftic-robust")
    assert isinstance(policy, ANNPFTICRobustPolicy)
    scenario = next(s for s in WIDE_SUITE if s.name == "wide_k10000_+2cm_case2")
    single = rollout(policy, scenario.env_kwargs, seed=5, options=scenario.options)
    batch = rollout_batch(policy, [(scenario.env_kwargs, scenario.options, 5)] * 2)
    for traj in batch:
        assert np.array_equal(traj.torque, single.torque)
        assert np.array_equal(traj.force, single.force)


# ---------------------------------------------------------------------- the equations
def test_stiffness_schedule_keeps_the_loop_gain():
    assert stiffness_schedule(2000.0, 2000.0, 1.0) == 1.0
    assert stiffness_schedule(2000.0, 20000.0, 1.0) * 20000.0 == pytest.approx(2000.0)
    assert stiffness_schedule(2000.0, 8000.0, 0.5) == pytest.approx(0.5)


def test_wall_target_inverts_the_wall_model():
    k, b, xe, f, df = 3000.0, 5.0, 1.01, 40.0, 30.0
    xf, dxf = wall_target(f, df, k, b, xe)
    assert dxf == pytest.approx(df / k)
    # A wall at X_f moving at Ẋ_f gives exactly F: K(X_f − x_e) + B·Ẋ_f = F.
    assert k * (xf - xe) + b * dxf == pytest.approx(f)


def test_bumpless_shift_keeps_the_command_and_the_equilibrium():
    xi, eta, delta, stiffness, ki = 0.002, 0.3, -0.01, 82.5, 10.0
    new_xi, new_eta = bumpless_shift(xi, eta, delta, stiffness, ki)
    assert new_xi + delta == pytest.approx(xi)  # X_f + ξ unchanged
    assert ki * new_eta - stiffness * new_xi == pytest.approx(ki * eta - stiffness * xi)


def test_approach_speed_limit_brakes_to_the_approach_speed():
    assert approach_speed_limit(0.97, 0.97, 0.1, 5.0, 0.03) == pytest.approx(0.1)
    assert approach_speed_limit(1.2, 0.97, 0.1, 5.0, 0.03) == pytest.approx(0.1)
    far = approach_speed_limit(0.90, 0.97, 0.1, 5.0, 0.03)
    assert far == pytest.approx(math.sqrt(0.01 + 2 * 5.0 * 0.07))
    assert approach_speed_limit(0.99, 0.97, 0.1, 5.0, 0.0) == math.inf  # band 0: off


def test_approach_governor_is_the_path_when_unconstrained_and_bounds_the_speed():
    # Far from the wall and slow: exactly the path, inactive.
    out = approach_governor(False, 0.0, 0.0, (0.5, 0.2, 0.1), 0.97, 0.1, 5.0, 0.03, 0.001)
    assert out == (0.5, 0.2, 0.1, 0.5, 0.2, False)
    # Into the band at 0.49 m/s: the command's speed falls to the bound and stays there.
    active, xg, vg = False, 0.96, 0.49
    xd, dxd = 0.96, 0.49
    for _ in range(300):
        x, v, _, xg, vg, active = approach_governor(
            active, xg, vg, (xd, dxd, 0.0), 0.97, 0.1, 5.0, 0.03, 0.001
        )
        xd += dxd * 0.001
    assert active and x < xd and v == pytest.approx(0.1, abs=0.01)


# ---------------------------------------------------------------------- configuration
@pytest.mark.parametrize(
    "field, value",
    [
        ("blend_time", -1.0),
        ("schedule_exponent", -0.5),
        ("integral_schedule_exponent", math.nan),
        ("estimator_delay", -0.1),
        ("theta_freeze_time", -1.0),
        ("theta_contact_gain", -1.0),
        ("approach_band", -0.01),
        ("approach_speed", 0.0),
        ("approach_deceleration", -5.0),
        ("feedthrough_filter_frequency", math.inf),
        ("change_softer", "yes"),
        ("change_surge", 1),
    ],
)
def test_bad_robust_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"robust\.{field}"):
        RobustConfig(**{field: value})


def test_robust_config_rejects_a_wrong_estimator_and_bad_combinations():
    with pytest.raises(ValueError, match=r"robust\.estimator"):
        RobustConfig(estimator=EnvironmentEstimation())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="robust and estimation"):
        ANNPFTICRobustConfig(estimation=EnvironmentEstimation())
    with pytest.raises(ValueError, match=r"impedance\.Ki"):
        ANNPFTICRobustConfig(outer=PIDImpedanceGains(Ki=0.0))
    with pytest.raises(ValueError, match=r"config\.robust"):
        ANNPFTICRobustPolicy(ANNPFTICConfig())
    with pytest.raises(ValueError, match="robust"):
        ANNPFTICRobustConfig(robust="fast")  # type: ignore[arg-type]
    cfg = ANNPFTICRobustConfig()
    tuned = cfg.replace(robust=replace(cfg.robust, estimator=WallEstimatorConfig(forgetting=1.0)))
    assert ANNPFTICRobustPolicy(tuned).config.robust.estimator.forgetting == 1.0


# ---------------------------------------------------------------------- the wide group
def test_wide_group_is_the_issues_table():
    suite = get_suite("wide")
    names = [s.name for s in suite]
    assert len(names) == len(set(names)) == 41
    grid = {
        (s.options["wall_stiffness"], round(s.options["wall_position"] - 1.0, 6), s.options["case"])
        for s in suite
        if "case" in s.options and not s.noisy
    }
    assert len(grid) == 5 * 3 * 2
    noisy = [s for s in suite if s.noisy]
    assert len(noisy) == 5 and all("noise" in s.name for s in noisy)
    assert all(s.options["force_noise_std"] == 0.5 for s in noisy)
    forces = sorted({s.options["task"].force_mean for s in suite if "task" in s.options})
    assert forces == [20.0, 80.0]


def test_tuning_group_shares_no_wall_with_the_wide_group():
    def walls(name: str) -> set[tuple[float, float]]:
        return {(s.options["wall_stiffness"], s.options["wall_position"]) for s in get_suite(name)}

    tuning = get_suite("tuning")
    assert not {s.options["wall_stiffness"] for s in tuning} & {
        s.options["wall_stiffness"] for s in WIDE_SUITE
    }
    assert not walls("tuning") & walls("wide")
