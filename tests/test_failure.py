"""The failure monitor (``envs.failure``): one definition for the evaluation and the residual env.

- On synthetic trajectories the monitor's window and lost-contact time equal an independent,
  vectorized statement of the definition (the one ``train.metrics`` had before the monitor).
- On a real failure (plain ANNPFTIC on a 20,000 N/m wall) the residual env, with a = 0, stops at
  the step where the evaluation's monitor, run over the same trajectory, first reports a failure,
  and names the same failure.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from forcetrack import envs  # noqa: F401  (registers the envs)
from forcetrack.envs.failure import (
    FAILURE_NAMES,
    LOST_CONTACT,
    LOST_CONTACT_TOLERANCE,
    NO_FORCE_LIMIT,
    OK,
    ONSET_GRACE,
    TASK_WALL,
    TORQUE_SATURATED,
    allocate_windows,
    failure,
    watch_contact,
    watch_trajectory,
)
from forcetrack.policies import ANNPFTICPolicy
from forcetrack.train.metrics import compute_metrics
from forcetrack.train.rollout import rollout

DT = 0.001


def window_by_masks(t, force, x_des):
    """The contact window and the lost time stated with masks over the whole trajectory."""
    touching = np.flatnonzero(force > 0.0)
    if touching.size == 0:
        return math.nan, math.nan, 0.0
    k_on = touching[0]
    inside = np.flatnonzero(x_des[k_on:] >= TASK_WALL)
    if inside.size == 0:  # the path never entered: the window stays open to the end
        t_rel = t[-1] + DT
    else:
        k_in = k_on + inside[0]
        out = np.flatnonzero(x_des[k_in:] < TASK_WALL)
        t_rel = t[k_in + out[0]] if out.size else t[-1] + DT
    t_on = t[k_on]
    late = (t >= t_on) & (t < t_rel) & (t >= t_on + ONSET_GRACE)
    return float(t_on), float(t_rel), float(np.sum(late & (force == 0.0)) * DT)


def synthetic(rng: np.random.Generator, n: int = 3000):
    """A path through the wall, a force with an early touch and random contact gaps."""
    t = DT * np.arange(1, n + 1)
    x_des = TASK_WALL + 0.02 * np.sin(np.pi * t / t[-1] * rng.uniform(0.5, 2.0)) - 0.005
    force = np.where(t > rng.uniform(0.1, 1.0), 40.0, 0.0)
    force[rng.random(n) < rng.uniform(0.0, 0.05)] = 0.0  # gaps
    force[rng.integers(0, n // 10)] = 5.0  # an early touch
    return t, force, x_des


@pytest.mark.parametrize("seed", range(20))
def test_the_monitor_states_the_contact_window_definition(seed):
    t, force, x_des = synthetic(np.random.default_rng(seed))
    window = watch_trajectory(t, force, x_des, np.zeros(t.size, np.bool_))
    t_on, t_rel, lost = window_by_masks(t, force, x_des)
    assert (window.t_on, window.t_release) == (t_on, t_rel)
    assert window.lost_contact_s == lost
    assert window.lost_contact == (lost > LOST_CONTACT_TOLERANCE)


def test_no_touch_no_window_and_saturation_is_reported():
    t = DT * np.arange(1, 101)
    saturated = np.zeros(100, np.bool_)
    saturated[50] = True
    window = watch_trajectory(t, np.zeros(100), np.full(100, 1.1), saturated)
    assert math.isnan(window.t_on) and math.isnan(window.t_release)
    assert window.lost_contact_s == 0.0 and window.saturated


def test_failures_are_reported_in_order_and_the_evaluation_has_no_force_limit():
    w = allocate_windows(1)
    watch_contact(w, 0, 0.5, 10.0, TASK_WALL + 0.01, False)
    assert failure(w, 0, DT, False, 10.0, 50.0, NO_FORCE_LIMIT) == OK
    assert FAILURE_NAMES[failure(w, 0, DT, False, 101.0, 50.0, 50.0)] == "force_limit"
    assert failure(w, 0, DT, False, 1e9, 50.0, NO_FORCE_LIMIT) == OK
    assert FAILURE_NAMES[failure(w, 0, DT, True, 101.0, 50.0, 50.0)] == "diverged"
    for k in range(11):  # 11 ms without force after the grace: lost
        watch_contact(w, 0, 0.7 + k * DT, 0.0, TASK_WALL + 0.01, False)
    assert failure(w, 0, DT, False, 0.0, 50.0, 50.0) == LOST_CONTACT
    w2 = allocate_windows(1)
    watch_contact(w2, 0, 0.1, 0.0, 0.9, True)
    assert failure(w2, 0, DT, False, 0.0, 50.0, 50.0) == TORQUE_SATURATED


def first_failure(traj, force_margin: float) -> tuple[int, int]:
    """The step at which, and the code with which, the monitor first reports a failure."""
    w = allocate_windows(1)
    for k in range(traj.t.size):
        watch_contact(w, 0, traj.t[k], traj.force[k], traj.x_des[k, 0], traj.saturated[k])
        diverged = traj.terminated and k == traj.t.size - 1
        code = failure(w, 0, DT, diverged, traj.force[k], traj.force_des[k], force_margin)
        if code != OK:
            return k, code
    return -1, OK


def test_the_residual_env_ends_where_the_evaluation_sees_the_failure():
    options = {"wall_stiffness": 20000.0}
    traj = rollout(ANNPFTICPolicy(), seed=0, options=options)
    metrics = compute_metrics(traj)
    assert metrics["lost_contact"] or metrics["torque_saturated"] or metrics["diverged"]
    env = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", randomization=None
    )
    env.reset(seed=0, options=options)
    margin = env.unwrapped.settings.force_margin
    step, code = first_failure(traj, margin)
    assert code != OK
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        done = terminated or truncated
    assert terminated and info["inner_steps"] == step + 1
    assert info["failure_reason"].split(":")[0] == FAILURE_NAMES[code]
