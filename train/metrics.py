"""Metrics of one trajectory: the one definition used by ``reproduce``, ``evaluate`` and RL.

Windows (all from the trajectory itself, so any policy can be scored):

- **contact onset** t_on: the first step with a true contact force > 0.
- **release** t_rel: the first time after t_on, and after the path has entered the task's wall,
  at which the path leaves it (x_d < ``TASK_WALL``, the wall the task was designed for, 1 m in
  the paper); one step past the end if it never does (an episode that ends early, after an
  early touch, is scored to its end). The *contact window* is [t_on, t_rel).
- **free space**: t ≥ 2 s, path outside the task's wall, no contact force, and not within
  ``release_grace`` (0.5 s) after t_rel.

The contact window and the failure flags are the failure monitor's (``envs.failure``, shared
with the residual-RL envs, which end their episodes on it): ``diverged`` (the episode terminated
early), ``no_contact`` (never touched), ``lost_contact`` (no contact force for more than
``LOST_CONTACT_TOLERANCE`` (10 ms) in total inside the contact window after its first 0.1 s),
``torque_saturated`` (any step).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from forcetrack.envs.failure import TASK_WALL, watch_trajectory
from forcetrack.train.rollout import Trajectory

SETTLING_BAND = 1.0  # N
RELEASE_GRACE = 0.5  # s
FREE_SPACE_START = 2.0  # s


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _max(values: np.ndarray) -> float:
    return float(np.max(values)) if values.size else math.nan


def contact_window(traj: Trajectory) -> tuple[float, float]:
    """(t_on, t_rel) of the failure monitor's contact window; nan where undefined."""
    window = watch_trajectory(traj.t, traj.force, traj.x_des[:, 0], traj.saturated)
    return window.t_on, window.t_release


def settling_time(
    traj: Trajectory, t_on: float, t_rel: float, band: float = SETTLING_BAND
) -> float:
    """Time after t_on from which |F − F_d| ≤ band until release (nan if never)."""
    inside = (traj.t >= t_on) & (traj.t < t_rel)
    if not inside.any():
        return math.nan
    t = traj.t[inside]
    outside_band = np.flatnonzero(np.abs(traj.force[inside] - traj.force_des[inside]) > band)
    if outside_band.size == 0:
        return 0.0
    last = outside_band[-1]
    return float(t[last + 1] - t_on) if last + 1 < t.size else math.nan


def compute_metrics(traj: Trajectory) -> dict[str, Any]:
    """All metrics of the reproduction and the evaluation, as a flat dict of floats and bools."""
    t = traj.t
    monitor = watch_trajectory(t, traj.force, traj.x_des[:, 0], traj.saturated)
    t_on, t_rel = monitor.t_on, monitor.t_release
    window = (t >= t_on) & (t < t_rel)
    error_force = traj.force - traj.force_des
    steady = window & (t >= t_on + 1.0)
    error_y = np.abs(traj.x[:, 1] - traj.x_des[:, 1])
    error_position = np.linalg.norm(traj.x - traj.x_des, axis=1)
    free = (
        (t >= FREE_SPACE_START)
        & (traj.x_des[:, 0] < TASK_WALL)
        & (traj.force == 0.0)
        & ~((t >= t_rel) & (t < t_rel + RELEASE_GRACE))
    )
    torque = np.abs(traj.torque)
    mean_force_des = float(np.mean(traj.force_des[window])) if window.any() else math.nan
    overshoot = _max(error_force[window])
    lost = monitor.lost_contact_s
    theta = traj.theta[-1] if traj.theta.size else np.array([math.nan, math.nan])
    return {
        "contact_onset_s": t_on,
        "release_s": t_rel,
        "peak_force_N": _max(traj.force[window]),
        "overshoot_N": overshoot,
        "overshoot_pct": 100.0 * max(overshoot, 0.0) / mean_force_des if window.any() else math.nan,
        "settling_time_s": settling_time(traj, t_on, t_rel),
        "rms_force_error_N": _rms(error_force[steady]),
        "rms_y_error_contact_mm": 1e3 * _rms(error_y[window]),
        "max_y_error_contact_mm": 1e3 * _max(error_y[window]),
        "rms_free_space_error_mm": 1e3 * _rms(error_position[free]),
        "max_free_space_error_mm": 1e3 * _max(error_position[free]),
        "peak_torque_Nm": _max(torque.max(axis=1)),
        "peak_torque_after_0.5s_Nm": _max(torque[t > 0.5].max(axis=1))
        if (t > 0.5).any()
        else math.nan,
        "torque_chatter_Nm_per_step": float(np.mean(np.abs(np.diff(traj.torque, axis=0))))
        if t.size > 1
        else math.nan,
        "theta_final": [float(theta[0]), float(theta[1])],
        "lost_contact_s": lost,
        "diverged": bool(traj.terminated),
        "no_contact": bool(math.isnan(t_on)),
        "lost_contact": monitor.lost_contact,
        "torque_saturated": monitor.saturated,
    }


CHANGE_AFTERMATH = 0.5  # s: how long after leaving a stiffness change its transient is counted


def peak_force_error_after_change(traj: Trajectory, change_y: tuple[float, float]) -> float:
    """max |F − F_d| from the contact point's entry into the y range ``change_y`` (where a
    stiffness change lies) until ``CHANGE_AFTERMATH`` after it left it, inside the
    contact window (the tool slides towards −y there); nan if it never got there in contact."""
    t_on, t_rel = contact_window(traj)
    y = traj.x[:, 1]
    window = (traj.t >= t_on) & (traj.t < t_rel)
    entered = np.flatnonzero(window & (y <= change_y[1]))
    if entered.size == 0:
        return math.nan
    start = traj.t[entered[0]]
    left = np.flatnonzero(window & (y < change_y[0]))
    end = traj.t[left[0]] + CHANGE_AFTERMATH if left.size else t_rel
    after = window & (traj.t >= start) & (traj.t <= end)
    return _max(np.abs(traj.force - traj.force_des)[after])


FAILURE_FLAGS = ("diverged", "no_contact", "lost_contact", "torque_saturated")


def failed(metrics: dict[str, Any]) -> bool:
    """Any failure flag set."""
    return any(metrics[flag] for flag in FAILURE_FLAGS)


# The real-valued metrics every run record holds (``compute_metrics``' keys other than the flags
# and ``theta_final``); NaN where a metric does not apply (no contact, no free space).
RUN_METRICS = (
    "contact_onset_s", "release_s", "peak_force_N", "overshoot_N", "overshoot_pct",
    "settling_time_s", "rms_force_error_N", "rms_y_error_contact_mm", "max_y_error_contact_mm",
    "rms_free_space_error_mm", "max_free_space_error_mm", "peak_torque_Nm",
    "peak_torque_after_0.5s_Nm", "torque_chatter_Nm_per_step", "lost_contact_s",
)  # fmt: skip
RUN_LABELS = ("policy", "scenario")  # strings; ``seed`` an integer


def _real(value: Any) -> bool:
    """A JSON number a float holds (NaN and ±inf allowed; 10**400 is not one)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    return not isinstance(value, int) or abs(value) <= 2**1023


def check_run_records(runs: Any, source: str) -> list[dict[str, Any]]:
    """``runs`` (a ``runs.json``'s list of run records) if each is an object with string
    ``policy`` and ``scenario``, an integer ``seed``, boolean ``FAILURE_FLAGS``, a real number
    (NaN allowed) for each of ``RUN_METRICS`` and any other metric, and two for
    ``theta_final``; else one ``ValueError`` naming ``source``, the record's index and the key
    (a summary must not silently drop a value it cannot read)."""
    if not isinstance(runs, list) or not runs:
        raise ValueError(f"{source} must hold a non-empty list of run records")
    for i, run in enumerate(runs):
        if not isinstance(run, dict):
            raise ValueError(f"{source}: [{i}] must be a run record (an object)")

        def bad(key: str, wanted: str, run: dict = run, i: int = i) -> ValueError:
            shown = repr(run[key])[:60] if key in run else "nothing"
            return ValueError(f"{source}: [{i}][{key!r}] must be {wanted}, got {shown}")

        for key in RUN_LABELS:
            if not isinstance(run.get(key), str):
                raise bad(key, "a string")
        if not isinstance(run.get("seed"), int) or isinstance(run.get("seed"), bool):
            raise bad("seed", "an integer")
        for key in FAILURE_FLAGS:
            if not isinstance(run.get(key), bool):
                raise bad(key, "true or false")
        for key in RUN_METRICS:
            if not _real(run.get(key)):
                raise bad(key, "a number")
        for key, value in run.items():
            if key == "theta_final":
                if not (isinstance(value, list) and len(value) == 2 and all(map(_real, value))):
                    raise bad(key, "a list of two numbers")
            elif key not in (*RUN_LABELS, "seed", *FAILURE_FLAGS) and not _real(value):
                raise bad(key, "a number")
    return runs
