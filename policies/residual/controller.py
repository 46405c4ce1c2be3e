"""ANNPFTIC with a residual agent's schedule: when the agent decides, what it may change.

``ResidualController`` is the one code path between an agent and the controller, shared by the
single training env (``policies.residual.env``) and the evaluation policy
(``policies.residual.agent.ResidualANNPFTICPolicy``): the classical controller stays in charge
of every 1 ms step; every ``agent_period`` steps (20, i.e. 50 Hz) the agent's action is parsed
(``policies.residual.action``) into gain factors for the outer loop, and the agent's observation
is kept up to date (``policies.residual.observation``). The vector env's kernel
(``policies.residual.kernel``) runs the same schedule for N rows in numba.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from forcetrack.envs.checks import check_positive_int
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.model import gain_factors, set_observer_factors
from forcetrack.policies.modes import FREE
from forcetrack.policies.policy import (
    ANNPFTICConfig,
    ANNPFTICPolicy,
    ANNPFTICRobustConfig,
    ANNPFTICRobustDynamicConfig,
    ControllerTrace,
)
from forcetrack.policies.residual.action import (
    DEFAULT_ACTION,
    ResidualActionConfig,
    parse_observer_factors,
    parse_residual_action,
)
from forcetrack.policies.residual.observation import (
    ResidualObservationBuilder,
    check_error_window,
    observation_dim,
    observation_fields,
)

# Steps between agent decisions: at most one decision per 10-s episode at the 1 kHz step.
MAX_AGENT_PERIOD = 10_000

AGENT_SCOPES = ("always", "contact")  # when the agent acts (see ``ResidualController``)
# The schedule's defaults, for this class and the residual envs (``ResidualEnvSettings``).
DEFAULT_AGENT_PERIOD = 20  # 1 ms steps per agent step: the agent acts at 50 Hz
# The schedule the released agents and ``forcetrack train`` use: the agent acts only in contact
# (the only time the outer-loop gains act) and a training episode ends at contact release.
DEFAULT_SCOPE = "contact"
DEFAULT_END_ON_RELEASE = True
# The classical controllers an agent can be a residual on, by the name its run folder records
# (``residual_config.json``'s ``controller``; a folder without it is on plain ANNPFTIC).
BASE_CONTROLLERS: dict[str, type[ControllerConfig]] = {
    "annpftic": ANNPFTICConfig,
    "annpftic-robust": ANNPFTICRobustConfig,
    "annpftic-robust-dynamic": ANNPFTICRobustDynamicConfig,
}


def base_controller_config(name: str) -> ControllerConfig:
    """The ``ControllerConfig`` of a base controller named in ``BASE_CONTROLLERS``."""
    if name not in BASE_CONTROLLERS:
        raise ValueError(f"controller must be one of {sorted(BASE_CONTROLLERS)}, got {name!r}")
    return BASE_CONTROLLERS[name]()


def base_controller_name(config: ControllerConfig) -> str | None:
    """The ``BASE_CONTROLLERS`` name of ``config`` (None for any other configuration)."""
    for name, cls in BASE_CONTROLLERS.items():
        if config == cls():
            return name
    return None


class ResidualController:
    """ANNPFTIC whose outer-loop gains an agent rescales every ``agent_period`` steps.

    The call sequence, identical in the training env and in ``ResidualANNPFTICPolicy``:

    1. ``reset(obs0)`` at an episode's first observation (it is observed);
    2. at every step k: if ``decision_due`` (k a multiple of ``agent_period``), the agent's
       action is applied with ``apply_action`` (or a = 0 if ``agent_active`` is False); then
       ``torque = control(obs_k)``; the env steps; ``observe(obs_{k+1})``.

    ``scope``: ``"always"`` lets the agent act at every decision point; ``"contact"`` only while
    the controller is in contact mode (the only time the outer-loop gains matter) — elsewhere
    a = 0 is applied, so the gains are the paper's when contact starts.
    """

    def __init__(
        self,
        agent_period: int = DEFAULT_AGENT_PERIOD,
        action_config: ResidualActionConfig = DEFAULT_ACTION,
        scope: str = DEFAULT_SCOPE,
        controller_config: ControllerConfig | None = None,
        error_window: int = 0,
    ) -> None:
        if check_positive_int("agent_period", agent_period) > MAX_AGENT_PERIOD:
            raise ValueError(
                f"agent_period must be at most {MAX_AGENT_PERIOD} steps (one decision per "
                f"episode), got {agent_period!r}"
            )
        if not isinstance(action_config, ResidualActionConfig):
            raise ValueError(f"action_config must be a ResidualActionConfig, got {action_config!r}")
        if scope not in AGENT_SCOPES:
            raise ValueError(f"scope must be one of {AGENT_SCOPES}, got {scope!r}")
        self.agent_period = int(agent_period)
        self.action_config = action_config
        self.scope = scope
        if controller_config is not None and not isinstance(controller_config, ControllerConfig):
            raise ValueError(
                f"controller_config must be a ControllerConfig, got {controller_config!r}"
            )
        self.controller = ANNPFTICPolicy(controller_config or ANNPFTICConfig())
        config = self.controller.config
        self.error_window = check_error_window(error_window)
        self.builder = ResidualObservationBuilder(
            config.dt, config.environment.position, self.agent_period, self.error_window
        )
        self.prev_action = np.zeros(action_config.dim, dtype=np.float32)
        self.steps = 0

    @property
    def action_dim(self) -> int:
        return self.action_config.dim

    @property
    def observation_dim(self) -> int:
        return observation_dim(self.action_config.dim, self.error_window)

    @property
    def factors(self) -> np.ndarray:
        """The gain factors (B, K, K_p, K_i, K_d) in effect: read from the controller's state,
        their one home (a kernel stepping the controller may set them too)."""
        return gain_factors(self.controller.data)[0]

    @property
    def force_offset(self) -> float:
        """The force-setpoint offset in effect (N), from the controller's state."""
        return float(self.controller.data.state[0]["force_offset"])

    @property
    def mode(self) -> float:
        """The controller's mode after its last step (0 free, 1 contact, 2 release)."""
        # Read in place: ``trace()`` copies four arrays, too slow for every 1 ms step.
        return float(self.controller.data.state[0]["mode"])

    @property
    def decision_due(self) -> bool:
        return self.steps % self.agent_period == 0

    @property
    def agent_active(self) -> bool:
        return self.scope == "always" or self.builder.in_contact

    def reset(self, obs: np.ndarray) -> None:
        """Start an episode at its first observation ``obs`` (factors 1, previous action 0)."""
        self.controller.reset()
        self.builder.reset()
        self.prev_action[:] = 0.0
        self.steps = 0
        # FREE, not ``self.mode``: the controller has not stepped yet, and its state row still
        # holds the previous episode's mode until its first step resets it.
        self.builder.observe(obs, FREE)

    def apply_action(self, action: np.ndarray | Sequence[float]) -> tuple[np.ndarray, float]:
        """Parse ``action`` and hand its factors and offset to the controller; returns them."""
        factors, offset = parse_residual_action(action, self.action_config)
        self.controller.set_gain_factors(factors, offset)
        a = np.asarray(action, dtype=np.float64)
        observer = parse_observer_factors(a[None, :], self.action_config)
        set_observer_factors(self.controller.data, 0, observer[0])
        self.prev_action[:] = np.clip(a, -1.0, 1.0)
        return factors, offset

    def apply_neutral(self) -> None:
        """a = 0: the paper's gains (used while the agent is not active)."""
        self.apply_action(np.zeros(self.action_dim))

    def control(self, obs: np.ndarray) -> np.ndarray:
        """The torque for ``obs`` from ANNPFTIC with the current factors; advances one step."""
        torque, _ = self.controller.predict(obs)
        self.steps += 1
        return torque

    def observe(self, obs: np.ndarray) -> None:
        """Feed the next raw observation (after the env stepped) to the observation builder."""
        self.builder.observe(obs, self.mode)

    def features(self) -> np.ndarray:
        """The agent's observation now (float32, layout ``observation_fields``)."""
        return self.builder.features(self.prev_action)

    def trace(self) -> ControllerTrace:
        return self.controller.trace()

    def to_dict(self) -> dict[str, Any]:
        """What ``ResidualANNPFTICPolicy`` needs to rebuild this schedule (saved with a model)."""
        record = {
            "agent_period": self.agent_period,
            "scope": self.scope,
            "action": self.action_config.to_dict(),
            "observation_fields": list(observation_fields(self.action_dim, self.error_window)),
        }
        if self.error_window:  # memory; the files of agents without it stay as they were
            record["error_window"] = self.error_window
        name = base_controller_name(self.controller.config)
        if name != "annpftic":  # plain ANNPFTIC is the default: the first agents' files stay as is
            if name is None:
                raise ValueError(
                    "the residual's controller is not one of BASE_CONTROLLERS: its run folder "
                    "could not rebuild it"
                )
            record["controller"] = name
        return record
