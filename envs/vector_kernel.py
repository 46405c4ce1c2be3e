"""The native vector env's numba side: the per-row data, the step and reset kernels.

``ArmBatch`` is the rows' plant data (views of ``TwoLinkWallVectorEnv``'s buffers),
``VectorModel`` the constants shared by every row and ``StepOutputs`` a step's per-row results;
``step_rows`` is ``TwoLinkWallEnv.step`` (and its ``TimeLimit``) for a range of rows, on
``envs.simulation.step_arm``. Composing kernels (``policies.residual.kernel``) step the same rows
through ``arm_row`` and ``next_noise``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from forcetrack.envs.config import P_NOISE
from forcetrack.envs.jit import njit
from forcetrack.envs.openmp import prefer_passive_wait
from forcetrack.envs.simulation import (
    A_REWARD,
    A_SATURATED,
    A_TAU1,
    A_TAU2,
    STATUS_OK,
    ArmData,
    measure,
    reward,
    step_arm,
)
from forcetrack.envs.task import write_sinusoidal_reference

# Its parallel kernels start numba's OpenMP pool: passive waiting first (envs.openmp).
prefer_passive_wait()

# Below this many sub-envs the step runs on the calling thread: waking the thread pool costs ~2 µs
# on an idle machine but up to a scheduler time slice (~7 ms) on a busy one, where N = 16 fell
# to 1k env-steps/s against the sync vector env's 10k (passive waiting too, load ~10 on 2 cores);
# one arm's step is ~0.5 µs, so 256 rows on one thread take ~0.15 ms (still ~20x sync's cost per
# row) and only larger batches gain enough to risk the wait (bench/bench_make_vec_threads.py).
# The results are the same either way.
PARALLEL_MIN_ENVS = 256


class ArmBatch(NamedTuple):
    """The per-row plant data of a ``TwoLinkWallVectorEnv`` (views, for kernels built on it).

    The vector env's *data* (with ``VectorModel`` its constants and ``StepOutputs`` a step's
    results), and what a composing env (``policies.residual.vector_env``) hands its own numba
    kernels so they can call ``envs.simulation.step_arm`` on ``arm_row(batch, i, no_task)`` as
    ``step_rows`` does. Valid until the next ``reset`` (the noise buffer is allocated when a
    first noisy row appears; ``TwoLinkWallVectorEnv.arm_batch`` gives the current one).
    """

    state: np.ndarray  # (n, 4) q1, q2, q̇1, q̇2
    step_index: np.ndarray  # (n,) int64: steps since reset (time = step_index·dt)
    plant: np.ndarray  # (n, N_PLANT_PARAMS) envs.config.P_* rows
    max_speed: np.ndarray  # (n,)
    task: np.ndarray  # (n, N_TASK_PARAMS) SinusoidalTask rows
    has_task: np.ndarray  # (n,) bool: the task row is valid (else Python writes ``ref``)
    noise: np.ndarray  # (n, block, 2) (envs.noise.block_rows), or a (1, 1, 2) dummy: none noisy
    noise_index: np.ndarray  # (n,) int64: next unread row of the noise block
    weights: np.ndarray  # (n, 3) reward weights
    ref: np.ndarray  # (n, 10) the reference at the current time
    obs: np.ndarray  # (n, OBS_DIM)
    aux: np.ndarray  # (n, N_AUX) ground truth and reward terms (envs.simulation.A_*)
    substeps: np.ndarray  # (n,) int64: RK4 substeps per control step of each row's episode


class VectorModel(NamedTuple):
    """The constants of a vector step, shared by every row (Pinocchio's *model*)."""

    dt: float  # control period (s)
    torque_limit: float  # N·m
    max_steps: int  # TimeLimit's max_episode_steps; 0: no limit
    termination_reward: float  # a terminating step's reward (envs.episode.termination_reward)
    no_task: np.ndarray  # (0,): tells step_arm that Python wrote the row's reference


class StepOutputs(NamedTuple):
    """Per-row results of a vector step, and the TimeLimit counter they are derived with."""

    elapsed: np.ndarray  # (n,) int64: steps since reset, terminating steps included
    rewards: np.ndarray  # (n,)
    terminated: np.ndarray  # (n,) bool
    truncated: np.ndarray  # (n,) bool
    status: np.ndarray  # (n,) int64: envs.simulation STATUS_* of the step


@njit(cache=True, error_model="numpy", inline="always")
def arm_row(arm: ArmBatch, i: int, no_task: np.ndarray) -> ArmData:
    """Row ``i`` of the batch as ``step_arm``'s data (views), for kernels built on the batch.

    ``step_rows`` builds the same rows from fields it reads once per call (a loop over rows
    calling this pays one reference count per field and row).
    """
    # An empty task row tells step_arm that Python already wrote the reference.
    task = arm.task[i] if arm.has_task[i] else no_task
    return ArmData(
        arm.state[i], arm.plant[i], task, arm.weights[i], arm.ref[i], arm.obs[i], arm.aux[i],
        arm.substeps[i], arm.max_speed[i],
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def read_noise(
    std: float, noise: np.ndarray, noise_index: np.ndarray, i: int
) -> tuple[float, float]:
    """Row ``i``'s next force-sensor noise (x, y) from its block, its cursor advanced; (0, 0)
    for a perfect sensor (``std`` = 0). The one place a kernel consumes noise."""
    if std == 0.0:
        return 0.0, 0.0
    k = noise_index[i]
    noise_index[i] = k + 1
    return noise[i, k, 0], noise[i, k, 1]


@njit(cache=True, error_model="numpy", inline="always")
def next_noise(arm: ArmBatch, i: int) -> tuple[float, float]:
    """``read_noise`` of row ``i`` of the batch."""
    return read_noise(arm.plant[i, P_NOISE], arm.noise, arm.noise_index, i)


@njit(cache=True, error_model="numpy", inline="always")
def step_row(
    row: ArmData, i: int, step_index: np.ndarray, noise: np.ndarray, noise_index: np.ndarray,
    tau1: float, tau2: float, dt: float, torque_limit: float,
) -> int:  # fmt: skip
    """One control period of row ``i`` (``TwoLinkWallEnv.step``'s physics): its next noise,
    ``step_arm`` at the row's clock, the clock advanced unless the step failed; the status.

    The per-row step of both batched kernels, the plain one (``step_rows``) and the residual one
    (``policies.residual.kernel``): noise and step-index bookkeeping written once.
    """
    noise_x, noise_y = read_noise(row.plant[P_NOISE], noise, noise_index, i)
    code = step_arm(row, step_index[i] * dt, tau1, tau2, dt, torque_limit, noise_x, noise_y)
    if code == STATUS_OK:
        step_index[i] += 1
    return code


@njit(cache=True, error_model="numpy")
def step_rows(
    start: int,
    stop: int,
    model: VectorModel,
    arm: ArmBatch,
    out: StepOutputs,
    actions: np.ndarray,
    active: np.ndarray,
) -> None:
    """``TwoLinkWallEnv.step`` (and its ``TimeLimit``) for rows ``start`` to ``stop`` − 1."""
    # Every field is read out of its bundle once per call, not once per row: each read of an
    # array from a tuple takes a reference (an atomic count), which per row cost ~35 % of a step.
    state, plant, task, has_task = arm.state, arm.plant, arm.task, arm.has_task
    weights, ref, obs, aux = arm.weights, arm.ref, arm.obs, arm.aux
    step_index, substeps, max_speed = arm.step_index, arm.substeps, arm.max_speed
    noise, noise_index = arm.noise, arm.noise_index
    elapsed, rewards, status = out.elapsed, out.rewards, out.status
    terminated, truncated = out.terminated, out.truncated
    dt, max_steps = model.dt, model.max_steps
    for i in range(start, stop):
        if not active[i]:  # autoresetting this step: the reset writes the row
            rewards[i] = 0.0
            terminated[i] = False
            truncated[i] = False
            status[i] = STATUS_OK
            continue
        # An empty task row tells step_arm that Python already wrote the reference.
        row = ArmData(
            state[i], plant[i], task[i] if has_task[i] else model.no_task, weights[i], ref[i],
            obs[i], aux[i], substeps[i], max_speed[i],
        )  # fmt: skip
        code = step_row(
            row, i, step_index, noise, noise_index, actions[i, 0], actions[i, 1], dt,
            model.torque_limit,
        )  # fmt: skip
        status[i] = code
        # TimeLimit counts every step, the terminating one included, and may truncate with it.
        elapsed[i] += 1
        rewards[i] = aux[i, A_REWARD] if code == STATUS_OK else model.termination_reward
        terminated[i] = code != STATUS_OK
        truncated[i] = max_steps > 0 and elapsed[i] >= max_steps


# One block of rows per thread (prange's own static split of the rows), each block one call of
# ``step_rows``: a parfor body that writes through a NamedTuple's arrays itself loses the writes
# (numba 0.68), and a call per row would take the bundles' references once per row.
@njit(parallel=True, cache=True, error_model="numpy")
def step_parallel(
    blocks: int,
    model: VectorModel,
    arm: ArmBatch,
    out: StepOutputs,
    actions: np.ndarray,
    active: np.ndarray,
) -> None:
    """``step_rows`` for every row, in ``blocks`` blocks spread over the threads."""
    n = arm.state.shape[0]
    for b in prange(blocks):
        step_rows(b * n // blocks, (b + 1) * n // blocks, model, arm, out, actions, active)


@njit(cache=True, error_model="numpy")
def reset_kernel(rows: np.ndarray, arm: ArmBatch) -> None:
    """The observation, ground truth and reward at t = 0 of the freshly reset ``rows``."""
    for r in range(rows.shape[0]):
        i = rows[r]
        if arm.has_task[i]:
            write_sinusoidal_reference(arm.task[i], 0.0, arm.ref[i], 0)
        noise_x, noise_y = next_noise(arm, i)
        measure(
            arm.state[i], 0.0, arm.plant[i], noise_x, noise_y, arm.ref[i], arm.obs[i], arm.aux[i]
        )
        arm.aux[i, A_TAU1] = 0.0
        arm.aux[i, A_TAU2] = 0.0
        arm.aux[i, A_SATURATED] = 0.0
        reward(arm.obs[i], arm.aux[i], arm.weights[i])
