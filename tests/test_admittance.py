"""``annpftic-admittance``: the PI force-feedback outer loop holds contact on the nominal wall."""

from __future__ import annotations

import numpy as np
import pytest

from forcetrack.policies import AdmittanceGains, ControllerConfig, ImpedancePolicy
from forcetrack.train.metrics import compute_metrics
from forcetrack.train.registry import build_policy
from forcetrack.train.rollout import rollout

# Bound on the RMS force error (N, §5's window: 1 s after onset to release) on the nominal wall.
# The tuned gains give 0.06–0.07 N in both cases (ANNPFTIC 0.02 N); 0.15 N is 0.3 % of
# F_d = 50 N and 15× below the ±1 N settling band, so it fails on a real regression (a loop that
# oscillates or keeps a steady offset) and not on round-off.
RMS_BOUND_N = 0.15


@pytest.mark.parametrize("case", [1, 2])
def test_admittance_holds_contact_on_the_nominal_wall(case):
    trajectory = rollout(build_policy("annpftic-admittance"), {"case": case}, seed=0)
    metrics = compute_metrics(trajectory)
    assert not trajectory.terminated
    assert not (metrics["lost_contact"] or metrics["no_contact"] or metrics["diverged"])
    assert metrics["rms_force_error_N"] < RMS_BOUND_N
    assert metrics["overshoot_pct"] < 5.0
    assert metrics["settling_time_s"] < 0.5
    contact = trajectory.mode == 1.0
    assert contact.any() and np.all(trajectory.force[contact][200:] > 0.0)


def test_admittance_gains_are_validated():
    with pytest.raises(ValueError, match=r"admittance\.Kp"):
        AdmittanceGains(Kp=-1.0)
    with pytest.raises(ValueError, match=r"admittance\.Ki"):
        AdmittanceGains(Ki=float("nan"))
    with pytest.raises(ValueError, match="estimation needs"):
        from forcetrack.policies import EnvironmentEstimation

        ImpedancePolicy(
            ControllerConfig(outer=AdmittanceGains(), estimation=EnvironmentEstimation())
        )


def test_admittance_appears_in_evaluate():
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.scenarios import get_suite

    runs = evaluate(["annpftic-admittance"], get_suite("tiny")[:1], seeds=1, progress=False)
    assert [run["policy"] for run in runs] == ["annpftic-admittance"]
    assert runs[0]["rms_force_error_N"] < RMS_BOUND_N
