"""A residual agent on a batch of plain ``forcetrack/TwoLinkWall-v0`` rows: one controller batch,
one
forward pass per decision, for scoring a whole test set in one vector run.

``ResidualBatchPolicy.predict`` takes an (n, 19) batch of raw observations — one independent
episode per row, as ``train.rollout.rollout_batch`` runs them on the native vector env — and does
for every row what ``ResidualANNPFTICPolicy`` (``policies.residual.agent``) does for one, in the
same order and with the same functions: the agent's features (``observe_row``,
``write_features``), the action map (``parse_residual_actions``), the controller kernel
(``ImpedancePolicy``'s batch) and an agent that maps a batch of features to actions (the float64
``policies.residual.forward.AgentNetwork``, whose rows do not depend on the batch). So each row
reproduces the single-row policy bit for bit (``tests/test_residual_study_v2.py``), and the
scoring costs one Python step per 1 ms for the whole batch instead of one per row.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.envs.observation import OBS_DIM, TIME
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.model import N_FACTORS, forget_rows, set_gain_factors, set_observer_factors
from forcetrack.policies.modes import FREE
from forcetrack.policies.policy import ANNPFTICConfig, ANNPFTICPolicy, ControllerTrace
from forcetrack.policies.reading import starts_episode
from forcetrack.policies.residual.action import (
    ResidualActionConfig,
    parse_observer_factors,
    parse_residual_actions,
)
from forcetrack.policies.residual.controller import AGENT_SCOPES
from forcetrack.policies.residual.observation import (
    allocate_features,
    check_error_window,
    derivative_lag_gain,
    observation_dim,
    observe_row,
    write_features,
)

# agent(features (m, d) float32, rows (m,) the rows they belong to) -> actions (m, k)
BatchAgent = Callable[[np.ndarray, np.ndarray], np.ndarray]


@njit(cache=True)
def _observe_rows(
    f: np.ndarray, obs: np.ndarray, modes: np.ndarray, dt: float, lag: float, stride: int
) -> None:
    """Each row's features one observation on (``observe_row``)."""
    for i in range(obs.shape[0]):
        observe_row(f, i, obs[i], modes[i], dt, lag, stride)


@njit(cache=True)
def _write_rows(
    f: np.ndarray, rows: np.ndarray, obs: np.ndarray, prev: np.ndarray, wall: float,
    out: np.ndarray,
) -> None:  # fmt: skip
    for k in range(rows.shape[0]):
        i = rows[k]
        write_features(f, i, obs[i], prev[i], wall, out[k])


class ResidualBatchPolicy:
    """``ResidualANNPFTICPolicy`` for a batch: n independent residual controllers, one agent.

    ``agent(features, rows)`` maps (m, 13 + 2W + k) float32 features of the batch's rows ``rows`` to
    (m, k) actions (a trained network ignores ``rows``; a check of fixed gain sets uses them);
    ``reset(n)`` holds n
    rows; ``predict(obs, episode_start=...)`` restarts the flagged rows (and every row whose
    clock did not advance) and returns ``(torques (n, 2), None)``.
    """

    def __init__(
        self,
        agent: BatchAgent,
        agent_period: int,
        scope: str,
        action_config: ResidualActionConfig,
        controller_config: ControllerConfig | None = None,
        error_window: int = 0,
    ) -> None:
        if scope not in AGENT_SCOPES:
            raise ValueError(f"scope must be one of {AGENT_SCOPES}, got {scope!r}")
        self.agent = agent
        self.agent_period = int(agent_period)
        self.error_window = check_error_window(error_window)
        self.contact_only = scope == "contact"
        self.action_config = action_config
        self.controller = ANNPFTICPolicy(controller_config or ANNPFTICConfig())
        config = self.controller.config
        self.dt = config.dt
        self.assumed_wall = float(config.environment.position)
        self.lag_gain = derivative_lag_gain(self.dt)
        self.reset(1)

    @property
    def n_envs(self) -> int:
        return self._n

    def reset(self, n_envs: int | None = None) -> None:
        """Forget every row (``n_envs`` rows from now on, if given)."""
        n = self._n if n_envs is None else int(n_envs)
        self._n = n
        self.controller.reset(n)
        self.features = allocate_features(n)
        k = self.action_config.dim
        self.prev_action = np.zeros((n, k), dtype=np.float32)
        self.steps = np.zeros(n, dtype=np.int64)
        self._t_last = np.full(n, -np.inf)
        self._fresh = np.ones(n, dtype=np.bool_)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        obs = np.ascontiguousarray(observation, dtype=np.float64)
        if obs.shape != (self._n, OBS_DIM):
            raise ValueError(f"observation must have shape ({self._n}, {OBS_DIM}), got {obs.shape}")
        t = obs[:, TIME]
        fresh = self._fresh | starts_episode(t, self._t_last)
        if episode_start is not None:
            fresh |= np.asarray(episode_start, dtype=bool).reshape(-1)
        if fresh.any():
            rows = np.flatnonzero(fresh)
            forget_rows(self.controller.data, rows)  # as ImpedancePolicy._forget
            self.controller._last_time[rows] = np.nan
            self.prev_action[rows] = 0.0
            self.steps[rows] = 0
            self.features[rows] = 0  # as the builder's reset
        modes = self.controller.data.state["mode"].astype(np.float64)
        # A fresh row's first observation is observed in FREE mode (``ResidualController.reset``).
        modes[fresh] = FREE
        _observe_rows(self.features, obs, modes, self.dt, self.lag_gain, self.agent_period)
        self._fresh[:] = False
        self._t_last = t.copy()
        due = np.flatnonzero(self.steps % self.agent_period == 0)
        if due.size:
            self._decide(obs, due)
        torque, _ = self.controller.predict(obs)
        self.steps += 1
        return torque, None

    def _decide(self, obs: np.ndarray, due: np.ndarray) -> None:
        """New factors for the rows at a decision point: the agent's action where it is active,
        a = 0 elsewhere (``ResidualController.apply_action``/``apply_neutral``)."""
        k = self.action_config.dim
        actions = np.zeros((due.size, k))
        active = due
        if self.contact_only:
            active = due[self.features["in_contact"][due]]
        if active.size:
            dim = observation_dim(k, self.error_window)
            feats = np.empty((active.size, dim), dtype=np.float32)
            _write_rows(self.features, active, obs, self.prev_action, self.assumed_wall, feats)
            chosen = np.asarray(self.agent(feats, active), dtype=np.float64).reshape(active.size, k)
            actions[np.searchsorted(due, active)] = chosen
        factors, offsets = parse_residual_actions(actions, self.action_config)
        set_gain_factors(self.controller.data, due, factors.reshape(-1, N_FACTORS), offsets)
        observer = parse_observer_factors(actions, self.action_config)
        set_observer_factors(self.controller.data, due, observer)
        self.prev_action[due] = np.clip(actions, -1.0, 1.0)

    def trace(self) -> ControllerTrace:
        return self.controller.trace()
