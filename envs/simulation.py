"""The per-step kernel of ``forcetrack/TwoLinkWall-v0``: saturate, integrate, check, measure,
reward.

One call of ``step_arm`` is one 1 ms control period of one arm. It does all the per-step numerics
in compiled code with no allocation, so that ``env.step`` costs a few microseconds and the batched
vector env can run the same kernel per row.

One arm's data is an ``ArmData`` (named per-row buffers, float64 unless said):

- ``state``: ``[q1, q2, q̇1, q̇2]``, advanced in place;
- ``plant``: plant parameters (``envs.config.P_*``);
- ``task``: a ``SinusoidalTask`` row (``envs.task.T_*``), or empty when Python writes ``ref``
  (a ``CallableTask``);
- ``weights``: the reward weights (``RewardWeights.to_array``);
- ``ref``: the task reference at the *new* time, 10 floats ``[x_d, ẋ_d, ẍ_d, F_d, Ḟ_d]``;
  written here for a ``SinusoidalTask``, or beforehand by Python for a ``CallableTask``;
- ``obs``: the observation (``envs.observation`` layout), written only if the step succeeded, so
  a failed step leaves the last finite observation in place;
- ``aux``: ground truth and reward terms (``A_*`` layout) for ``info``;
- ``substeps``, ``max_joint_speed``: the episode's RK4 substeps and runaway threshold.

The constants of a step (``dt``, ``torque_limit``) and its inputs (time, torque, sensor noise) are
plain arguments.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from forcetrack.envs.arm import forward_kinematics, jacobian
from forcetrack.envs.config import P_L1, P_L2, W_EFFORT, W_FORCE, W_POSITION
from forcetrack.envs.integrator import contact_force, integrate
from forcetrack.envs.observation import (
    I_DQ1,
    I_DQ2,
    I_FD,
    I_FX,
    I_FY,
    I_Q1,
    I_Q2,
    I_X,
    I_XD,
    I_Y,
    I_YD,
    OBS_DIM,
    REFERENCE_START,
    TIME,
)
from forcetrack.envs.task import write_sinusoidal_reference
from forcetrack.envs.wall import wall_motion

A_TAU1, A_TAU2, A_SATURATED = 0, 1, 2
A_VX, A_VY, A_FX, A_FY, A_IN_CONTACT = 3, 4, 5, 6, 7
A_R_FORCE, A_R_X, A_R_Y, A_R_EFFORT, A_REWARD = 8, 9, 10, 11, 12
A_EVENTS = 13
A_OBS_BACKUP = 14  # the last finite observation, restored if a step's outputs are not finite
N_INFO_AUX = A_OBS_BACKUP  # the entries ``info`` is built from
N_AUX = A_OBS_BACKUP + OBS_DIM


class ArmData(NamedTuple):
    """The per-arm data ``step_arm`` reads and writes (views into an env's buffers)."""

    state: np.ndarray  # (4,) q1, q2, q̇1, q̇2
    plant: np.ndarray  # (N_PLANT_PARAMS,) envs.config.P_*
    task: np.ndarray  # (N_TASK_PARAMS,) SinusoidalTask row, or (0,): Python wrote ``ref``
    weights: np.ndarray  # (3,) pre-divided reward weights
    ref: np.ndarray  # (10,) the reference at the current time
    obs: np.ndarray  # (OBS_DIM,)
    aux: np.ndarray  # (N_AUX,) A_* ground truth and reward terms
    substeps: int  # RK4 substeps per control period
    max_joint_speed: float  # rad/s: above it the episode terminates


STATUS_OK = 0
STATUS_NON_FINITE = 1
STATUS_JOINT_SPEED = 2
STATUS_NON_FINITE_OUTPUT = 3
TERMINATION_REASONS = {
    STATUS_NON_FINITE: "non_finite_state",
    STATUS_JOINT_SPEED: "joint_speed_limit",
    STATUS_NON_FINITE_OUTPUT: "non_finite_output",
}


@njit(cache=True, error_model="numpy")
def measure(
    state: np.ndarray,
    t: float,
    p: np.ndarray,
    noise_x: float,
    noise_y: float,
    ref: np.ndarray,
    obs: np.ndarray,
    aux: np.ndarray,
) -> None:
    """Write the observation of ``state`` at time ``t`` and the ground truth into ``aux``."""
    q1, q2, dq1, dq2 = state[0], state[1], state[2], state[3]
    l1 = p[P_L1]
    l2 = p[P_L2]
    x, y = forward_kinematics(q1, q2, l1, l2)
    j11, j12, j21, j22 = jacobian(q1, q2, l1, l2)
    fx, fy = contact_force(t, q1, q2, dq1, dq2, p)
    obs[I_Q1], obs[I_Q2], obs[I_DQ1], obs[I_DQ2] = q1, q2, dq1, dq2
    obs[I_X], obs[I_Y] = x, y
    obs[I_FX], obs[I_FY] = fx + noise_x, fy + noise_y
    for i in range(10):
        obs[REFERENCE_START + i] = ref[i]
    obs[TIME] = t
    aux[A_VX] = j11 * dq1 + j12 * dq2
    aux[A_VY] = j21 * dq1 + j22 * dq2
    aux[A_FX] = fx
    aux[A_FY] = fy
    aux[A_IN_CONTACT] = 1.0 if x >= wall_motion(t, p)[0] else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def bounded_reward(total: float) -> float:
    """r = −c/(1 + c) ∈ (−1, 0] of a step's summed reward terms ``total`` = −c ≤ 0: the bounded
    form of both arms' rewards (``reward`` below, ``envs.panda.env``)."""
    return total / (1.0 - total)


@njit(cache=True, error_model="numpy")
def reward(obs: np.ndarray, aux: np.ndarray, weights: np.ndarray) -> float:
    """The step's reward r = −c/(1 + c) ∈ (−1, 0] of the cost c = −(sum of the ``RewardWeights``
    terms of ``obs`` and the applied torque), written into ``aux`` with the (unbounded) terms.

    Bounded so that an episode cannot gain by ending early: with every step above −1, a full
    10 s episode returns more than −H, H its steps, and a termination costs −H
    (``envs.episode.termination_reward``). r ≈ −c while the tracking is good (c ≪ 1).
    """
    in_contact = aux[A_IN_CONTACT] > 0.5
    force_error = aux[A_FX] - obs[I_FD]
    x_error = obs[I_X] - obs[I_XD]
    y_error = obs[I_Y] - obs[I_YD]
    r_force = -weights[W_FORCE] * force_error * force_error if in_contact else 0.0
    r_x = 0.0 if in_contact else -weights[W_POSITION] * x_error * x_error
    r_y = -weights[W_POSITION] * y_error * y_error
    r_effort = -weights[W_EFFORT] * (aux[A_TAU1] * aux[A_TAU1] + aux[A_TAU2] * aux[A_TAU2])
    aux[A_R_FORCE], aux[A_R_X], aux[A_R_Y], aux[A_R_EFFORT] = r_force, r_x, r_y, r_effort
    total = r_force + r_x + r_y + r_effort  # −c (an overflow to −inf gives nan: non-finite)
    bounded = bounded_reward(total)
    aux[A_REWARD] = bounded
    return bounded


@njit(cache=True, error_model="numpy")
def step_arm(
    arm: ArmData,
    t: float,
    tau1: float,
    tau2: float,
    dt: float,
    torque_limit: float,
    noise_x: float,
    noise_y: float,
) -> int:
    """Advance one arm by one control period from time ``t``; return a ``STATUS_*`` code.

    ``noise_x``, ``noise_y``: the force-sensor noise of the new observation.
    """
    state, p, task_p, weights = arm.state, arm.plant, arm.task, arm.weights
    ref, obs, aux = arm.ref, arm.obs, arm.aux
    substeps, max_joint_speed = arm.substeps, arm.max_joint_speed
    saturated = abs(tau1) > torque_limit or abs(tau2) > torque_limit
    tau1 = min(max(tau1, -torque_limit), torque_limit)
    tau2 = min(max(tau2, -torque_limit), torque_limit)
    aux[A_TAU1], aux[A_TAU2] = tau1, tau2
    aux[A_SATURATED] = 1.0 if saturated else 0.0
    saved0, saved1, saved2, saved3 = state[0], state[1], state[2], state[3]
    aux[A_EVENTS] = integrate(state, t, tau1, tau2, p, dt, substeps)
    status = STATUS_OK
    for i in range(4):
        if not math.isfinite(state[i]):
            status = STATUS_NON_FINITE
    if status == STATUS_OK and max(abs(state[2]), abs(state[3])) > max_joint_speed:
        status = STATUS_JOINT_SPEED
    if status != STATUS_OK:
        # Keep the last finite state and observation: nothing non-finite may reach the agent.
        state[0], state[1], state[2], state[3] = saved0, saved1, saved2, saved3
        reward(obs, aux, weights)
        return status
    if task_p.size > 0:
        write_sinusoidal_reference(task_p, t + dt, ref, 0)
    for i in range(OBS_DIM):
        aux[A_OBS_BACKUP + i] = obs[i]
    measure(state, t + dt, p, noise_x, noise_y, ref, obs, aux)
    if not outputs_finite(obs, reward(obs, aux, weights)):
        # A finite state whose observation or reward overflows (extreme but finite plant or task
        # values, e.g. l1 = 1e300): end the episode as for a non-finite state, with its reason.
        for i in range(OBS_DIM):
            obs[i] = aux[A_OBS_BACKUP + i]
        state[0], state[1], state[2], state[3] = saved0, saved1, saved2, saved3
        reward(obs, aux, weights)
        return STATUS_NON_FINITE_OUTPUT
    return status


@njit(cache=True, error_model="numpy", inline="always")
def outputs_finite(obs: np.ndarray, total_reward: float) -> bool:
    """Whether an observation and its reward are all finite."""
    if not math.isfinite(total_reward):
        return False
    for i in range(OBS_DIM):  # noqa: SIM110  (numba compiles no generator inside all())
        if not math.isfinite(obs[i]):
            return False
    return True


assert OBS_DIM == TIME + 1
