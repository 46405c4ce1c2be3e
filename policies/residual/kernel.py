"""The residual-RL schedule, once: arm + ANNPFTIC + the agent's observation, per row, in numba.

One call of ``advance_row`` runs, for one row, one agent step of a residual env:
``agent_period`` control periods of

    torque = controller_step(obs)   ANNPFTIC with the agent's factors (policies.controller)
    obs = step_row(torque)          the plant (envs.vector_kernel, envs.simulation)
    observe_row(obs, mode)          the agent's features (policies.residual.observation)
    costs, watch_step               the env's reward and episode end (envs.failure)

and, with ``scope="contact"``, the blocks after it with a = 0 until the controller is in contact
again. Both residual envs run on it: the native vector env
(``policies.residual.vector_env.TwoLinkWallResidualVectorEnv``, ``advance_rows`` over its rows)
and the single ``TwoLinkWallResidualEnv`` (``advance_row`` on a one-row batch of its plant's
buffers), so each row of the one reproduces the other bit for bit
(``tests/test_residual_vector.py``).

State is named (Pinocchio's model/data split): ``ResidualModel`` and ``ControllerModel``
(``policies.model``) hold the constants shared by all rows; ``ArmBatch``
(``envs.vector_kernel``), ``ControllerData``, the features' records
(``policies.residual.observation.FEATURE_DTYPE``) and ``EpisodeBatch`` hold the per-row data. A
row pauses (``EpisodeBatch.paused``) where Python must act first — its force-sensor noise block
runs out, or (single env) its task has no numba kernel — and resumes where it stopped, so the
noise stream and the reference are exactly the plain env's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange

from forcetrack.envs.config import P_NOISE
from forcetrack.envs.failure import OK, ContactWindow, allocate_windows, watch_step
from forcetrack.envs.jit import njit
from forcetrack.envs.openmp import prefer_passive_wait
from forcetrack.envs.simulation import A_FX, A_SATURATED, STATUS_OK, ArmData
from forcetrack.envs.vector_kernel import ArmBatch, arm_row, step_row
from forcetrack.policies.controller import controller_step
from forcetrack.policies.model import (
    FACTOR_B,
    FACTOR_K,
    FACTOR_KD,
    FACTOR_KI,
    FACTOR_KP,
    ControllerData,
    ControllerModel,
)
from forcetrack.policies.reading import read_observation
from forcetrack.policies.residual.observation import observe_row, write_features

# Its parallel kernels start numba's OpenMP pool: passive waiting first (envs.openmp).
prefer_passive_wait()

# Episode outcomes (``EpisodeBatch.outcome``): running, truncated, or the failure monitor's code
# (``envs.failure``: every code > RUNNING is a failure, named in ``FAILURE_NAMES``).
# A reset zeroes the row's fields, so RUNNING must be 0.
RUNNING, TRUNCATED = OK, -1
assert RUNNING == 0


class ResidualModel(NamedTuple):
    """Constants shared by every row: the schedule and the reward (the controller's constants are
    a ``ControllerModel`` beside it: numba's ``prange`` takes no NamedTuple inside a NamedTuple)."""

    agent_period: int  # 1 ms steps per agent step
    horizon: int  # 1 ms steps per episode
    contact_scope: bool  # scope="contact": a = 0 outside contact mode, run without the agent
    end_on_release: bool
    dt: float
    torque_limit: float
    force_margin: float  # N above F_d that ends the episode ("force_limit")
    force_weight: float
    force_scale: float
    y_weight: float
    y_scale: float
    cost_cap: float
    assumed_wall: float  # the controller's x_e (m), the features' reference
    lag_gain: float  # 1 − exp(−ω dt) of the features' dirty derivatives
    neutral_factors: np.ndarray  # (5,) the factors of a = 0 (``ResidualActionConfig.center``)
    no_task: np.ndarray  # empty: tells step_arm that the reference is written already
    step_by_step: bool  # every row pauses after each control period (Python draws a frame)


class EpisodeBatch(NamedTuple):
    """Per-row episode bookkeeping: schedule, costs of the current block, the failure monitor's
    window (the fields of ``envs.failure.ContactWindow``, read by name), outcome."""

    steps: np.ndarray  # int64: control periods run this episode (``ResidualController.steps``)
    touched: np.ndarray  # bool  ─┐
    t_on: np.ndarray  #           │ the failure monitor's
    entered: np.ndarray  # bool   │ ``ContactWindow``
    left: np.ndarray  # bool      │
    lost_steps: np.ndarray  # int64
    saturated: np.ndarray  # bool ─┘
    engaged: np.ndarray  # bool: contact mode was entered this episode
    released: np.ndarray  # bool: ... and left again
    block_step: np.ndarray  # int64: steps done of the current agent block (resumable)
    force_cost: np.ndarray  # the current block's summed costs
    y_cost: np.ndarray
    reward_force: np.ndarray  # this agent step's reward terms so far
    reward_y: np.ndarray
    outcome: np.ndarray  # int64: RUNNING, TRUNCATED or a failure code
    inner_status: np.ndarray  # int64: envs.simulation STATUS_* of a diverged row
    paused: np.ndarray  # bool: stopped for a fresh noise block
    prev_action: np.ndarray  # (n, k) float32: the agent's last (clipped) action


# EpisodeBatch holds the failure monitor's window (``watch_step`` reads its fields by name).
assert set(ContactWindow._fields) <= set(EpisodeBatch._fields)


def allocate_episodes(n: int, action_dim: int) -> EpisodeBatch:
    """``n`` fresh rows (all zero: RUNNING, nothing seen) for an agent of ``action_dim``."""
    return EpisodeBatch(
        steps=np.zeros(n, np.int64), **allocate_windows(n)._asdict(),
        engaged=np.zeros(n, np.bool_), released=np.zeros(n, np.bool_),
        block_step=np.zeros(n, np.int64), force_cost=np.zeros(n), y_cost=np.zeros(n),
        reward_force=np.zeros(n), reward_y=np.zeros(n), outcome=np.zeros(n, np.int64),
        inner_status=np.zeros(n, np.int64), paused=np.zeros(n, np.bool_),
        prev_action=np.zeros((n, action_dim), np.float32),
    )  # fmt: skip


# ------------------------------------------------------------------------------- the features
@njit(cache=True, error_model="numpy")
def write_features_rows(
    f: np.ndarray, arm: ArmBatch, ep: EpisodeBatch, m: ResidualModel, out: np.ndarray
) -> None:
    """``write_features`` for every row."""
    for i in range(out.shape[0]):
        write_features(f, i, arm.obs[i], ep.prev_action[i], m.assumed_wall, out[i])


# ------------------------------------------------------------------------------- the schedule
class RowViews(NamedTuple):
    """Row ``i``'s views and the batch arrays one control period touches, read out of their
    bundles once per ``advance_row`` call: each read of an array from a NamedTuple (and each
    row view) takes an atomic reference count, which, read per 1 ms period, cost ~15 % of the
    training env's step (``envs.vector_kernel.step_rows`` reads its bundle once per call too)."""

    row: ArmData  # the plant's row (``arm_row``)
    step_index: np.ndarray  # ArmBatch's, noise, noise_index: ``step_row``'s bookkeeping
    noise: np.ndarray
    noise_index: np.ndarray
    state: np.void  # the controller's record of row i (``ControllerData.state[i]``), a view
    steps: np.ndarray  # EpisodeBatch's fields that the period writes
    force_cost: np.ndarray
    y_cost: np.ndarray
    engaged: np.ndarray
    released: np.ndarray
    outcome: np.ndarray
    inner_status: np.ndarray


@njit(cache=True, error_model="numpy", inline="always")
def row_views(
    i: int, m: ResidualModel, arm: ArmBatch, c: ControllerData, ep: EpisodeBatch
) -> RowViews:
    """``RowViews`` of row ``i`` (valid for one kernel call: no buffer is replaced inside it)."""
    return RowViews(
        arm_row(arm, i, m.no_task), arm.step_index, arm.noise, arm.noise_index, c.state[i],
        ep.steps, ep.force_cost, ep.y_cost, ep.engaged, ep.released, ep.outcome,
        ep.inner_status,
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _control_period(
    i: int, m: ResidualModel, cm: ControllerModel, v: RowViews, c: ControllerData,
    f: np.ndarray, ep: EpisodeBatch,
) -> bool:  # fmt: skip
    """One 1 ms step of row ``i``: ``TwoLinkWallResidualEnv._run_block``'s loop body; returns
    whether the controller is in contact mode after it (the features' ``in_contact``)."""
    obs, aux = v.row.obs, v.row.aux
    tau1, tau2 = controller_step(obs, cm, c, i)
    v.steps[i] += 1
    code = step_row(
        v.row, i, v.step_index, v.noise, v.noise_index, tau1, tau2, m.dt, m.torque_limit
    )
    in_contact = observe_row(f, i, obs, v.state.mode, m.dt, m.lag_gain, m.agent_period)
    force = aux[A_FX]
    r = read_observation(obs)
    fd = r.fd
    if in_contact:
        v.force_cost[i] += min(math.log1p(abs(force - fd) / m.force_scale), m.cost_cap)
        v.y_cost[i] += min(math.log1p(abs(r.y - r.yd) / m.y_scale), m.cost_cap)
    elif v.engaged[i]:  # contact mode has ended: the release
        v.released[i] = True
    v.engaged[i] = v.engaged[i] or in_contact
    saturated = aux[A_SATURATED] != 0.0
    outcome = watch_step(
        ep, i, r.t, force, r.xd, saturated, code != STATUS_OK, fd, m.dt, m.force_margin
    )
    if outcome != OK:
        v.outcome[i] = outcome
        v.inner_status[i] = code  # the plant's STATUS_*, read for a DIVERGED row only
    elif v.steps[i] >= m.horizon or (m.end_on_release and v.released[i]):
        v.outcome[i] = TRUNCATED
    return in_contact


@njit(cache=True, error_model="numpy")
def apply_neutral(i: int, m: ResidualModel, c: ControllerData, ep: EpisodeBatch) -> None:
    """a = 0 for row ``i``: the center factors, no offset (``ResidualController.apply_neutral``)."""
    st = c.state[i]
    f = m.neutral_factors
    st.factor_b, st.factor_k, st.factor_kp = f[FACTOR_B], f[FACTOR_K], f[FACTOR_KP]
    st.factor_ki, st.factor_kd = f[FACTOR_KI], f[FACTOR_KD]
    st.force_offset = 0.0
    st.factor_bandwidth = st.factor_gate = 1.0
    for k in range(ep.prev_action.shape[1]):
        ep.prev_action[i, k] = 0.0


@njit(cache=True, error_model="numpy")
def advance_row(
    i: int, m: ResidualModel, cm: ControllerModel, arm: ArmBatch, c: ControllerData,
    f: np.ndarray, ep: EpisodeBatch,
) -> None:  # fmt: skip
    """Row ``i``'s agent block, then (scope "contact") a = 0 blocks until contact; resumable.

    The row pauses (``ep.paused``) before a control period that Python must prepare: when its
    noise block is used up (the vector env's ``envs.noise.block_rows``, the single env's 4096-row
    chunk: the buffer's length), and, for a task without a numba kernel (the single env's
    ``CallableTask``: Python writes its reference) or with ``m.step_by_step`` (Python draws a
    frame), before every period but the call's first.
    """
    noisy = arm.plant[i, P_NOISE] != 0.0
    one_step = m.step_by_step or not arm.has_task[i]  # not: a Python task
    v = row_views(i, m, arm, c, ep)  # once per call, not per period
    block_step, block = ep.block_step, arm.noise.shape[1]
    ran = False
    while True:
        while block_step[i] < m.agent_period:
            if (noisy and v.noise_index[i] >= block) or (one_step and ran):
                ep.paused[i] = True
                return
            _control_period(i, m, cm, v, c, f, ep)
            ran = True
            block_step[i] += 1
            if v.outcome[i] != RUNNING:
                break
        ep.reward_force[i] -= m.force_weight * ep.force_cost[i] / m.agent_period
        ep.reward_y[i] -= m.y_weight * ep.y_cost[i] / m.agent_period
        ep.force_cost[i] = 0.0
        ep.y_cost[i] = 0.0
        ep.block_step[i] = 0
        if ep.outcome[i] != RUNNING or not m.contact_scope or f.in_contact[i]:
            ep.paused[i] = False
            return
        apply_neutral(i, m, c, ep)


# One kernel for every batch size: unlike the plant's 1 µs step, a row's agent block is ~20
# control periods (tens of µs), so even one row pays nothing measurable for the thread pool.
@njit(parallel=True, cache=True, error_model="numpy")
def advance_rows(
    rows: np.ndarray, m: ResidualModel, cm: ControllerModel, arm: ArmBatch, c: ControllerData,
    f: np.ndarray, ep: EpisodeBatch,
) -> None:  # fmt: skip
    """``advance_row`` for each of ``rows``, spread over the cores (rows share nothing)."""
    for r in prange(rows.shape[0]):
        advance_row(rows[r], m, cm, arm, c, f, ep)
