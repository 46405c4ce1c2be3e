"""The Panda's per-step arithmetic around MuJoCo, compiled: torque saturation, the runaway
check, the observation and the reward (one function each, shared by ``envs.panda.env`` and each
row of ``envs.panda.vector``)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from forcetrack.envs.config import W_EFFORT, W_FORCE, W_POSITION
from forcetrack.envs.panda.observation import (
    DQ,
    DX,
    FORCE,
    FORCE_DES,
    N_JOINTS,
    OBS_DIM,
    REFERENCE_START,
    TIME,
    X_DES,
    Q,
    X,
)
from forcetrack.envs.panda.surface import (
    C_IN_CONTACT,
    C_NORMAL,
    S_TIP,
    S_TIP_VEL,
    apply_contact,
)
from forcetrack.envs.panda.task import write_panda_reference
from forcetrack.envs.simulation import bounded_reward

TORQUE_NOT_FINITE = -1
STATUS_OK, STATUS_NON_FINITE, STATUS_JOINT_SPEED = 0, 1, 2
TERMINATION_REASONS = {
    STATUS_NON_FINITE: "non_finite_state",
    STATUS_JOINT_SPEED: "joint_speed_limit",
}
# ``terms`` layout: the reward's terms, signed as −c's, and the bounded reward.
R_FORCE, R_NORMAL, R_TANGENT, R_EFFORT, R_TOTAL = 0, 1, 2, 3, 4
N_TERMS = 5


@njit(cache=True, error_model="numpy")
def saturate(action: np.ndarray, limit: np.ndarray, out: np.ndarray) -> int:
    """Clip ``action`` to ±``limit`` into ``out``: 1 if any entry was clipped, 0 if none,
    ``TORQUE_NOT_FINITE`` (``out`` untouched) if any is not finite."""
    for i in range(N_JOINTS):
        if not math.isfinite(action[i]):
            return TORQUE_NOT_FINITE
    clipped = 0
    for i in range(N_JOINTS):
        value = action[i]
        if value > limit[i]:
            value, clipped = limit[i], 1
        elif value < -limit[i]:
            value, clipped = -limit[i], 1
        out[i] = value
    return clipped


@njit(cache=True, error_model="numpy")
def state_status(qpos: np.ndarray, qvel: np.ndarray, max_joint_speed: float) -> int:
    """``STATUS_NON_FINITE`` for a non-finite state, ``STATUS_JOINT_SPEED`` for a joint faster
    than ``max_joint_speed``, else ``STATUS_OK``."""
    fastest = 0.0
    for i in range(N_JOINTS):
        if not (math.isfinite(qpos[i]) and math.isfinite(qvel[i])):
            return STATUS_NON_FINITE
        fastest = max(fastest, abs(qvel[i]))
    return STATUS_JOINT_SPEED if fastest > max_joint_speed else STATUS_OK


@njit(cache=True, error_model="numpy")
def measure(
    t: float,
    qpos: np.ndarray,
    qvel: np.ndarray,
    sensordata: np.ndarray,
    contact: np.ndarray,
    noise: np.ndarray,
    task: np.ndarray,
    obs: np.ndarray,
) -> None:
    """Write the observation at time ``t`` (``envs.panda.observation`` layout): the state, the
    tip's sensors, the contact force plus ``noise`` (3), the task's reference."""
    for i in range(N_JOINTS):
        obs[Q.start + i] = qpos[i]
        obs[DQ.start + i] = qvel[i]
    for i in range(3):
        obs[X.start + i] = sensordata[S_TIP + i]
        obs[DX.start + i] = sensordata[S_TIP_VEL + i]
        obs[FORCE.start + i] = contact[i] + noise[i]
    write_panda_reference(task, t, obs, REFERENCE_START)
    obs[TIME] = t


@njit(cache=True, error_model="numpy")
def panda_reward(
    obs: np.ndarray, contact: np.ndarray, torque: np.ndarray, weights: np.ndarray, terms: np.ndarray
) -> float:
    """The bounded reward (``envs.simulation.bounded_reward``) of the cost
    c = w_F·(F_n − F_d)² [in contact] + w_X·(z − z_d)² [not in contact]
        + w_X·((x − x_d)² + (y − y_d)²) + w_τ·‖τ‖²
    (``RewardWeights.to_array``'s pre-divided weights, the true normal force F_n); the terms,
    signed as −c's, go to ``terms``."""
    in_contact = contact[C_IN_CONTACT] > 0.5
    ex = obs[X.start] - obs[X_DES.start]
    ey = obs[X.start + 1] - obs[X_DES.start + 1]
    ez = obs[X.start + 2] - obs[X_DES.start + 2]
    force_error = contact[C_NORMAL] - obs[FORCE_DES.start + 2]
    effort = 0.0
    for i in range(N_JOINTS):
        effort += torque[i] * torque[i]
    terms[R_FORCE] = -weights[W_FORCE] * force_error * force_error if in_contact else 0.0
    terms[R_NORMAL] = 0.0 if in_contact else -weights[W_POSITION] * ez * ez
    terms[R_TANGENT] = -weights[W_POSITION] * (ex * ex + ey * ey)
    terms[R_EFFORT] = -weights[W_EFFORT] * effort
    total = terms[R_FORCE] + terms[R_NORMAL] + terms[R_TANGENT] + terms[R_EFFORT]
    terms[R_TOTAL] = bounded_reward(total)
    return terms[R_TOTAL]


@njit(cache=True, error_model="numpy")
def command(action: np.ndarray, limit: np.ndarray, torque: np.ndarray, ctrl: np.ndarray) -> int:
    """``saturate`` into ``torque``, copied into MuJoCo's ``ctrl``; ``saturate``'s code."""
    code = saturate(action, limit, torque)
    if code != TORQUE_NOT_FINITE:
        for i in range(N_JOINTS):
            ctrl[i] = torque[i]
    return code


class StepBuffers(NamedTuple):
    """One arm's buffers ``finish`` reads and writes (views into an env's and MuJoCo's)."""

    qpos: np.ndarray
    qvel: np.ndarray
    sensordata: np.ndarray  # tip position, velocity
    wall: np.ndarray  # the wall row
    contact: np.ndarray  # C_* of the new state
    xfrc: np.ndarray  # the payload body's xfrc_applied row
    task: np.ndarray  # the task row
    obs: np.ndarray
    torque: np.ndarray  # the applied torque
    weights: np.ndarray  # RewardWeights.to_array
    terms: np.ndarray  # R_* reward terms and total


@njit(cache=True, error_model="numpy")
def finish(b: StepBuffers, t: float, noise: np.ndarray, max_joint_speed: float) -> int:
    """After the physics of a step ending at ``t``: the contact at the new state (applied for
    the next physics step), the runaway check, then the observation and the reward into
    ``terms``; the ``STATUS_*`` code (on a failure the observation and terms are untouched)."""
    apply_contact(t, b.sensordata, b.wall, b.contact, b.xfrc)
    status = state_status(b.qpos, b.qvel, max_joint_speed)
    if status != STATUS_OK:
        return status
    measure(t, b.qpos, b.qvel, b.sensordata, b.contact, noise, b.task, b.obs)
    panda_reward(b.obs, b.contact, b.torque, b.weights, b.terms)
    return STATUS_OK


assert OBS_DIM == TIME + 1
