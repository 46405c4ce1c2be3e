"""A trained residual agent as a policy: its run folder loaded and checked, on raw observations.

``ResidualANNPFTICPolicy`` runs ANNPFTIC plus an agent trained on
``forcetrack/TwoLinkWallResidual-v0``
(``train.rl.train_residual``) on the plain ``forcetrack/TwoLinkWall-v0`` observations, with the
classical
policies' API, through the same ``ResidualController`` as the training env. A run folder holds
``model.zip`` (the SB3 model), ``vecnormalize.npz`` (the observation statistics it was trained
with) and ``residual_config.json`` (its schedule: agent period, scope, gain box, observation
layout); every one of them is required (every key of the schedule too), its
``observation_fields`` must be the layout the schedule builds, and the model must fit the
schedule's observation and action shapes: a missing or mismatched file is an error naming it,
never a silently different policy. No file is unpickled (``policies.residual.saved``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.envs.observation import OBS_DIM
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.policy import ControllerTrace
from forcetrack.policies.reading import I_T, starts_episode
from forcetrack.policies.residual.action import DEFAULT_ACTION, ResidualActionConfig
from forcetrack.policies.residual.algorithms import ALGORITHMS, algorithm
from forcetrack.policies.residual.controller import (
    DEFAULT_AGENT_PERIOD,
    DEFAULT_SCOPE,
    ResidualController,
    base_controller_config,
)
from forcetrack.policies.residual.forward import ACTOR_LAYERS, load_network
from forcetrack.policies.residual.observation import observation_fields
from forcetrack.policies.residual.saved import load_model, model_data, read_json, read_normalization

CONFIG_FILE = "residual_config.json"
VECNORMALIZE_FILE = "vecnormalize.npz"
SCHEDULE_KEYS = ("agent_period", "scope", "action")  # of residual_config.json, all required

Agent = Callable[[np.ndarray, bool], np.ndarray]


@dataclass
class _Normalizer:
    """VecNormalize's observation transform, (obs − mean)/sqrt(var + ε) clipped (SB3's)."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip: float
    enabled: bool = True

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return obs
        normalized = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(normalized, -self.clip, self.clip).astype(np.float32)


def load_vecnormalize(path: str | Path) -> _Normalizer:
    """The observation normalization saved with a model (``policies.residual.saved``; no env
    needed, nothing unpickled). Raises ``ValueError`` naming the file if it is missing or bad."""
    path = Path(path)
    if path.suffix == ".pkl":
        raise ValueError(
            f"vecnormalize file {path} is a pickle, which could run code when loaded: convert it "
            "once, if you trust it, with policies.residual.saved.convert_pickled_vecnormalize"
        )
    stats = read_normalization(path)
    return _Normalizer(
        stats["obs_mean"], stats["obs_var"], float(stats["epsilon"]), float(stats["clip_obs"]),
        bool(stats["norm_obs"]),
    )  # fmt: skip


class RecurrentAgent:
    """A recurrent SB3 model (``RLAlgorithm.recurrent``) as an agent: ``agent(obs,
    deterministic)`` steps it once, carrying its hidden state from one agent step to the next as
    its training did (one step per agent decision, ``episode_start`` at an episode's first);
    ``reset()`` starts a new episode."""

    def __init__(self, model: Any) -> None:
        self.model = model
        self.reset()

    def reset(self) -> None:
        self.state: Any = None
        self.episode_start = np.ones(1, dtype=bool)

    def __call__(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        action, self.state = self.model.predict(
            obs, state=self.state, episode_start=self.episode_start, deterministic=deterministic
        )
        self.episode_start = np.zeros(1, dtype=bool)
        return action


def load_sb3_model(path: str | Path, algo: str | None = None) -> Any:
    """The SB3 model of ``path`` as ``algo`` (``policies.residual.algorithms``), else as the
    method whose policy class the file names; nothing in the file is unpickled.

    Raises ``ValueError`` naming the file if it is missing, truncated or not such a model.
    """
    if algo is not None:
        return load_model(path, algorithm(algo))
    saved = model_data(path).get("policy_class", {})
    module = saved.get("__module__") if isinstance(saved, dict) else None
    for entry in ALGORITHMS.values():
        try:
            policy_module = entry.policy_class().__module__
        except ImportError:  # an optional package (sb3-contrib) that this file does not need
            continue
        if policy_module == module:
            return load_model(path, entry)
    raise ValueError(
        f"could not load an SB3 model from {path}: no algorithm has its policy {module}"
    )


@dataclass
class _RunFiles:
    model: Path
    vecnormalize: Path | None
    config: dict[str, Any] = field(default_factory=dict)


def _locate(
    model_path: str | Path, vecnormalize_path: str | Path | None, unnormalized: bool
) -> _RunFiles:
    """The run's files next to ``model_path``; every missing or unreadable one is an error.

    The agent was trained on normalized observations and with a saved schedule: running it
    without either would silently run another policy (2–3× worse in a measurement).
    """
    model = Path(model_path)
    if not model.is_file():
        raise ValueError(f"model_path {model} does not exist")
    stats: Path | None = None
    if not unnormalized:
        stats = Path(vecnormalize_path) if vecnormalize_path else model.parent / VECNORMALIZE_FILE
        if not stats.is_file():
            raise ValueError(
                f"vecnormalize file {stats} does not exist: the agent needs the observation "
                "statistics it was trained with (pass vecnormalize_path, or unnormalized=True to "
                "run it on raw observations on purpose)"
            )
    config_file = model.parent / CONFIG_FILE
    if not config_file.exists():
        raise ValueError(
            f"{config_file} does not exist: the agent's schedule (agent period, scope, gain box) "
            "is unknown; pass agent_period, scope and action_config to give it"
        )
    config = read_json(config_file)
    if not isinstance(config, dict):
        raise ValueError(f"{config_file} must hold a JSON object, got {type(config).__name__}")
    return _RunFiles(model, stats, config)


def check_observation_fields(saved: dict[str, Any], core: ResidualController, file: Path) -> None:
    """``saved["observation_fields"]`` must be the layout ``core``'s schedule builds (action
    size, memory window): a file naming other, missing or extra entries describes an agent that
    saw other observations, which this policy would silently feed the wrong numbers."""
    fields = saved.get("observation_fields")
    wanted = list(observation_fields(core.action_dim, core.error_window))
    if fields == wanted:
        return
    if not isinstance(fields, list) or not all(isinstance(name, str) for name in fields):
        raise ValueError(
            f"{file}: observation_fields must be the list of the agent's observation names, "
            f"got {_short(fields)}"
        )
    missing = [name for name in wanted if name not in fields]
    extra = [name for name in fields if name not in wanted]
    detail = f"missing {missing}" if missing else ""
    detail += ("; " if detail and extra else "") + (f"extra {_short(extra)}" if extra else "")
    raise ValueError(
        f"{file}: observation_fields is not the layout its schedule builds "
        f"({detail or 'another order'}; {len(wanted)} fields from the action's size "
        f"{core.action_dim} and error_window {core.error_window})"
    )


def _short(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (a crafted file's value in one short line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _schedule_given(agent_period: Any, scope: Any, action_config: Any) -> bool:
    return None not in (agent_period, scope, action_config)


class ResidualANNPFTICPolicy:
    """ANNPFTIC + a trained residual agent, with the classical policies' API on raw observations.

    ``predict(obs)`` takes one raw ``forcetrack/TwoLinkWall-v0`` observation (19,) and returns
    ``(torque, None)``; every ``agent_period`` steps it asks the agent for new gain factors,
    exactly as ``TwoLinkWallResidualEnv`` does during training (``ResidualController``).
    ``reset()`` and ``trace()`` behave as for ``ANNPFTICPolicy``.

    ``agent`` is either the path of a ``model.zip`` written by ``train.rl.train_residual`` (its
    ``vecnormalize.npz`` and ``residual_config.json`` are read from the same folder unless given)
    or a callable ``agent(normalized_obs, deterministic) -> action`` (tests, hand-made agents,
    the training script's evaluation), with ``normalize`` applied to the observation first.

    A loaded model runs through ``forward="float64"`` (the default ``"auto"`` for PPO and SAC):
    the deterministic float64 pass of ``policies.residual.forward`` on its saved weights and
    statistics, the same bits on every machine; ``forward="torch"`` (``"auto"`` for the other
    algorithms) runs SB3's own (float32, CPU-dependent) ``predict`` instead.
    ``batch()`` gives the same agent for a batch of rows (``ResidualBatchPolicy``).
    """

    def __init__(
        self,
        agent: str | Path | Agent,
        vecnormalize_path: str | Path | None = None,
        *,
        algo: str | None = None,
        agent_period: int | None = None,
        action_config: ResidualActionConfig | None = None,
        scope: str | None = None,
        controller_config: ControllerConfig | None = None,
        normalize: Callable[[np.ndarray], np.ndarray] | None = None,
        unnormalized: bool = False,
        forward: str = "auto",
    ) -> None:
        saved: dict[str, Any] = {}
        self.normalize: Callable[[np.ndarray], np.ndarray] = normalize or (lambda obs: obs)
        model = None
        float64 = False
        if callable(agent):
            self._agent = agent
        else:
            given = _schedule_given(agent_period, scope, action_config)
            try:
                files = _locate(agent, vecnormalize_path, unnormalized)
            except ValueError:
                if not given:
                    raise
                files = _RunFiles(Path(agent), None)  # a schedule given in full needs no file
            saved = files.config
            stats = load_vecnormalize(files.vecnormalize) if files.vecnormalize else None
            name = algo or saved.get("algo")
            if algo is None and name is not None:  # the file's: named with it when wrong
                try:
                    algorithm(name)
                except ValueError as error:
                    raise ValueError(f"{files.model.parent / CONFIG_FILE}: {error}") from None
            if forward not in ("auto", "float64", "torch"):
                raise ValueError(f"forward must be 'auto', 'float64' or 'torch', got {forward!r}")
            # SB3's model is loaded either way: the loader checks the file (no pickled code runs)
            # and its spaces; the float64 pass then replaces its predict (below).
            model = load_sb3_model(files.model, name)
            if stats is not None:
                self.normalize = stats
            self._agent = lambda obs, deterministic: model.predict(
                obs, deterministic=deterministic
            )[0]
            if name is not None and name in ALGORITHMS and algorithm(name).recurrent:
                self._agent = RecurrentAgent(model)
            if forward == "auto":  # the float64 pass where it knows the actor, else torch
                forward = "float64" if name in ACTOR_LAYERS else "torch"
            float64 = forward == "float64"
        if callable(agent):  # a hand-made agent: the released agents' schedule unless given
            agent_period = DEFAULT_AGENT_PERIOD if agent_period is None else agent_period
            scope = DEFAULT_SCOPE if scope is None else scope
            action_config = action_config or DEFAULT_ACTION
        given = {"agent_period": agent_period, "scope": scope, "action": action_config}
        missing = [key for key in SCHEDULE_KEYS if given[key] is None and key not in saved]
        if missing:  # a default would silently run another policy
            raise ValueError(
                f"{Path(agent).parent / CONFIG_FILE} lacks {missing}: the agent's schedule is "
                "unknown (pass agent_period, scope and action_config to give it)"
            )
        try:
            if action_config is None:
                action_config = ResidualActionConfig.from_dict(saved["action"])
            self.core = ResidualController(
                agent_period if agent_period is not None else saved["agent_period"],
                action_config,
                scope if scope is not None else saved["scope"],
                controller_config or base_controller_config(saved.get("controller", "annpftic")),
                saved.get("error_window", 0),
            )
        except (TypeError, KeyError, AttributeError, ValueError) as error:
            detail = str(error) if isinstance(error, ValueError) else repr(error)
            raise ValueError(f"{Path(str(agent)).parent / CONFIG_FILE}: {detail}") from None
        if saved:  # the file's layout must be the one its schedule implies
            check_observation_fields(saved, self.core, Path(str(agent)).parent / CONFIG_FILE)
        if model is not None:
            self._check_model(model, agent)
        if model is not None and float64:  # machine-independent (policies.residual.forward)
            self.network = load_network(files.model, name, stats)
            self.normalize = lambda obs: obs  # the pass normalizes, in float64
            self._agent = lambda obs, deterministic: self.network(obs)
        self._t_last = -math.inf
        self._fresh = True

    def _check_model(self, model: Any, path: str | Path) -> None:
        """The model and its statistics must fit this schedule's observation and action."""
        obs_dim, action_dim = self.core.observation_dim, self.core.action_dim
        obs_shape = getattr(model.observation_space, "shape", None)
        action_shape = getattr(model.action_space, "shape", None)
        if obs_shape != (obs_dim,) or action_shape != (action_dim,):
            raise ValueError(
                f"model {path} maps observations {obs_shape} to actions {action_shape}; this "
                f"residual schedule needs ({obs_dim},) to ({action_dim},)"
            )
        mean = getattr(self.normalize, "mean", None)
        if mean is not None and mean.shape != (obs_dim,):
            raise ValueError(
                f"the vecnormalize statistics of {path} are for observations of shape "
                f"{mean.shape}, not ({obs_dim},): a VecNormalize of another env"
            )

    def batch(self) -> Any:
        """This agent and schedule as a ``ResidualBatchPolicy`` (n rows scored at once); needs
        the float64 pass, whose rows do not depend on the batch."""
        from forcetrack.policies.residual.batch_policy import ResidualBatchPolicy

        network = getattr(self, "network", None)
        if network is None:
            raise ValueError("batch() needs a model loaded with forward='float64'")
        core = self.core
        return ResidualBatchPolicy(
            lambda features, rows: network(features),
            core.agent_period,
            core.scope,
            core.action_config,
            core.controller.config,
            core.error_window,
        )

    def reset(self, n_envs: int | None = None) -> None:
        """Forget the episode: the next ``predict`` starts a new one. One observation at a time:
        ``n_envs`` may be ``None`` or 1 (``batch()`` gives the batched policy)."""
        if n_envs is not None and n_envs != 1:
            raise ValueError(
                f"ResidualANNPFTICPolicy runs one observation at a time, got n_envs={n_envs!r}: "
                "use its batch() for a batch"
            )
        self._fresh = True

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The torque for one raw observation; returns ``(torque, None)`` like SB3."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape != (OBS_DIM,):
            raise ValueError(f"observation must have shape ({OBS_DIM},), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation must be finite")
        t = float(obs[I_T])
        core = self.core
        restart = episode_start is not None and np.any(episode_start)
        if self._fresh or starts_episode(t, self._t_last) or restart:
            core.reset(obs)
            if isinstance(self._agent, RecurrentAgent):  # a new episode: a fresh hidden state
                self._agent.reset()
            self._fresh = False
        else:
            core.observe(obs)
        self._t_last = t
        if core.decision_due:
            if core.agent_active:
                features = self.normalize(core.features()[None, :])
                action = np.asarray(self._agent(features, deterministic)).reshape(-1)
                core.apply_action(action)
            else:
                core.apply_neutral()
        return core.control(obs), None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation)[0]

    def trace(self) -> ControllerTrace:
        """Mode, command X_c, F_d* and θ̂ of the last step (as ``ANNPFTICPolicy.trace``)."""
        return self.core.trace()

    @property
    def gain_factors(self) -> np.ndarray:
        """The factors (B, K, K_p, K_i, K_d) in effect."""
        return self.core.factors.copy()
