"""The scenario suite, the metric definitions and ``forcetrack evaluate``'s outputs."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.envs.config import PLANT_KEYS, PlantParams
from forcetrack.envs.episode import build_plant
from forcetrack.train.evaluate import evaluate, main, summarize, write_outputs
from forcetrack.train.metrics import compute_metrics
from forcetrack.train.rollout import Trajectory
from forcetrack.train.scenarios import DEFAULT_SUITE, get_suite


@pytest.mark.parametrize("scenario", DEFAULT_SUITE, ids=lambda s: s.name)
def test_every_scenario_builds_a_valid_env(scenario):
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **scenario.env_kwargs)
    obs, _ = env.reset(seed=1000, options=scenario.options)
    assert obs.shape == (19,) and np.all(np.isfinite(obs))
    # Every plant option reaches the plant (not just the few this test used to look at).
    unwrapped = env.unwrapped
    plant_options = {k: v for k, v in scenario.options.items() if k in PLANT_KEYS}
    if scenario.name != "randomized":
        assert unwrapped.plant == build_plant({**unwrapped._plant_defaults, **plant_options})
    assert unwrapped.plant != PlantParams() or not plant_options
    expected_force = {"task": lambda task: task.force_mean, "case": lambda case: 50.0}
    for key, force in expected_force.items():
        if key in scenario.options:
            assert obs[14] == force(scenario.options[key])
    if scenario.name == "randomized":
        draws = set()
        for seed in range(1000, 1005):
            env.reset(seed=seed, options=scenario.options)
            wall = env.unwrapped.plant.wall
            assert 500.0 <= wall.stiffness <= 20000.0 and abs(wall.position - 1.0) <= 0.02
            draws.add(wall.stiffness)
        assert len(draws) == 5
    obs, *_ = env.step(np.zeros(2))
    assert obs[18] == pytest.approx(0.001) and np.all(np.isfinite(obs))


def test_suite_names_are_unique_and_sweeps_have_values():
    names = [s.name for s in DEFAULT_SUITE]
    assert len(names) == len(set(names)) == 18
    assert all(s.value is not None for s in DEFAULT_SUITE if s.sweep)
    with pytest.raises(ValueError, match="unknown suite"):
        get_suite("huge")


def _synthetic(force: np.ndarray, x_des_x: np.ndarray) -> Trajectory:
    n = force.size
    t = 0.001 * np.arange(1, n + 1)
    zeros2 = np.zeros((n, 2))
    x_des = np.c_[x_des_x, np.zeros(n)]
    return Trajectory(
        t=t, q=zeros2, x=x_des.copy(), velocity=zeros2, x_des=x_des, dx_des=zeros2,
        force=force, force_measured=force, force_des=np.full(n, 50.0), torque=zeros2 + 1.0,
        saturated=np.zeros(n, dtype=bool), mode=np.zeros(n), command=zeros2,
        force_command=np.zeros(n), theta=zeros2 + 1.0, terminated=False,
        termination_reason=None, wall_position=1.0,
    )  # fmt: skip


def test_metric_definitions_on_a_handmade_trajectory():
    n = 5000
    x_des = np.where((np.arange(n) >= 1000) & (np.arange(n) < 4000), 1.1, 0.9)
    force = np.zeros(n)
    force[1000:4000] = 50.0
    force[1000:1100] = np.linspace(0.0, 55.0, 100)  # ramp with a 5 N (10 %) overshoot
    force[1100:1200] = 50.5
    force[2500:2520] = 0.0  # 20 ms of lost contact
    m = compute_metrics(_synthetic(force, x_des))
    assert m["contact_onset_s"] == pytest.approx(1.002)  # first positive force (index 1001)
    assert m["release_s"] == pytest.approx(4.001)
    assert m["peak_force_N"] == 55.0 and m["overshoot_pct"] == pytest.approx(10.0, rel=1e-2)
    assert m["lost_contact"] and m["lost_contact_s"] == pytest.approx(0.020)
    # The dropout leaves the ±1 N band: settling counts from the last re-entry (t = 2.52 s).
    assert m["settling_time_s"] == pytest.approx(2.521 - 1.002, abs=1e-9)
    force[2500:2520] = 50.0
    m = compute_metrics(_synthetic(force, x_des))
    assert not m["lost_contact"]
    assert m["settling_time_s"] == pytest.approx(1.101 - 1.002, abs=1e-9)  # end of the overshoot
    assert m["rms_force_error_N"] == 0.0 and m["torque_chatter_Nm_per_step"] == 0.0


def test_evaluate_on_a_tiny_suite_writes_well_formed_outputs(tmp_path):
    suite = get_suite("tiny")
    runs = evaluate(["annpftic", "aftic"], suite, seeds=2, workers=2, progress=False)
    assert len(runs) == 2 * len(suite) * 2
    assert {r["seed"] for r in runs} == {1000, 1001}
    rows = write_outputs(runs, suite, tmp_path)
    assert len(rows) == 4 and all(r["seeds"] == 2 for r in rows)
    nominal = next(
        r for r in rows if r["policy"] == "annpftic" and r["scenario"] == "nominal_case1"
    )
    assert nominal["rms_force_error_N_mean"] < 0.1 and nominal["failures"] == 0
    with open(tmp_path / "summary.csv") as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == 4 and "overshoot_pct_mean" in table[0]
    assert len(json.loads((tmp_path / "runs.json").read_text())) == len(runs)
    markdown = (tmp_path / "summary.md").read_text()
    # Overview: header + 2 policies; table: header + 4 rows (the first line follows a blank line).
    assert markdown.count("\n| ") == (1 + 2) + (1 + 4) and "stiffness_5000" in markdown
    assert (tmp_path / "vs_stiffness.png").stat().st_size > 10_000
    assert summarize(runs)[0].keys() == rows[0].keys()


def test_batched_rollouts_reproduce_single_rollouts_bit_for_bit():
    from forcetrack.policies import AFTICPolicy
    from forcetrack.train.rollout import rollout, rollout_batch

    suite = [s for s in DEFAULT_SUITE if s.name in ("randomized", "force_noise_0.5N", "force_80N")]
    runs = [(s.env_kwargs, s.options, 1000 + k) for s in suite for k in range(2)]
    batch = rollout_batch(AFTICPolicy(), runs)
    for (kwargs, options, seed), trajectory in zip(runs, batch, strict=True):
        single = rollout(AFTICPolicy(), kwargs, seed=seed, options=options)
        for name in ("t", "x", "force", "force_measured", "torque", "mode", "theta", "velocity"):
            np.testing.assert_array_equal(getattr(trajectory, name), getattr(single, name))
        assert trajectory.wall_position == single.wall_position


def test_vector_and_process_backends_give_identical_metrics():
    suite = get_suite("tiny")
    vector = evaluate(["annpftic"], suite, seeds=1, progress=False, backend="vector")
    processes = evaluate(
        ["annpftic"], suite, seeds=1, workers=1, progress=False, backend="processes"
    )
    assert json.dumps(vector) == json.dumps(processes)
    with pytest.raises(ValueError, match="backend"):
        evaluate(["annpftic"], suite, seeds=1, backend="gpu")


def test_evaluate_cli_rejects_unknown_policies(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--policy", "pid", "--suite", "tiny", "--seeds", "1", "--out", str(tmp_path)])
    assert exit_info.value.code == 2 and "unknown policy 'pid'" in capsys.readouterr().err
