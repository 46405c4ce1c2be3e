"""The policy registry and the plug-in point: a user's policy module runs through ``evaluate``."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from forcetrack.policies import ImpedancePolicy, Policy
from forcetrack.train.evaluate import evaluate, main
from forcetrack.train.registry import POLICIES, build_policy
from forcetrack.train.reproduce import PAPER_POLICIES
from forcetrack.train.scenarios import get_suite
from forcetrack.train.study.report import CLASSICAL

# A controller outside the project: a constant torque that holds the arm up (bench_vector's
# HOLD), for one observation or a batch. It has predict and reset, and no trace.
USER_POLICY = """
import numpy as np


class HoldPolicy:
    def reset(self, n_envs=None):
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        torque = np.array([60.0, 20.0])
        return (np.tile(torque, (obs.shape[0], 1)) if obs.ndim == 2 else torque), None


class NotAPolicy:
    pass
"""


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_forcetrack_ctrl.py").write_text(textwrap.dedent(USER_POLICY))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "my_forcetrack_ctrl"
    sys.modules.pop("my_forcetrack_ctrl", None)


def test_every_job_names_registered_policies():
    assert set(CLASSICAL) <= set(POLICIES)
    assert set(PAPER_POLICIES.values()) <= set(POLICIES)
    for name in ("annpftic", "aftic", "annpftic-admittance"):
        assert isinstance(build_policy(name), Policy)


def test_a_user_policy_runs_through_evaluate_on_both_backends(user_module, tmp_path):
    spec = f"{user_module}:HoldPolicy"
    suite = get_suite("tiny")[:1]
    vector = evaluate([spec], suite, seeds=2, progress=False, backend="vector")
    processes = evaluate([spec], suite, seeds=2, workers=2, progress=False, backend="processes")
    assert json.dumps(vector) == json.dumps(processes)
    assert [run["policy"] for run in vector] == [spec, spec]
    out = tmp_path / "eval"
    args = ["--policy", spec, "--suite", "tiny", "--seeds", "1", "--out", str(out), "--no-plots"]
    assert main(args) == 0
    assert spec in (out / "summary.md").read_text()


def test_bad_import_specs_raise_value_error(user_module):
    with pytest.raises(ValueError, match="cannot import"):
        build_policy("no_such_module_xyz:Policy")
    with pytest.raises(ValueError, match="no callable"):
        build_policy(f"{user_module}:Missing")
    with pytest.raises(ValueError, match="predict/reset"):
        build_policy(f"{user_module}:NotAPolicy")


def test_the_admittance_baseline_is_a_registered_impedance_policy():
    policy = build_policy("annpftic-admittance")
    assert isinstance(policy, ImpedancePolicy)
    assert type(policy.config.outer).__name__ == "AdmittanceGains"
