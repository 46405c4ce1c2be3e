"""The RL methods a residual agent is trained with: one table, read by every consumer.

``ALGORITHMS`` maps a name (``--algo``) to an ``RLAlgorithm``: its SB3 or sb3-contrib class, its
hyperparameter dataclass (the defaults, each field's valid range in its metadata, cross-field
checks in ``check``), how that dataclass becomes the class's keyword arguments, where the actor's
mean layer is (zeroed so that training starts at a = 0) and whether it learns on or off policy.
Training (``train.rl.config``, ``train.rl.model``, ``train.rl.train_residual``) and loading
(``policies.residual.agent``, ``policies.residual.saved``) read nothing else, so adding a method
(TD3, sb3-contrib's RecurrentPPO, …) is one ``register(RLAlgorithm(...))`` here.

This module sits in ``policies`` (not ``train``) because loading a released agent needs the class
of its algorithm, and ``policies`` never imports ``train`` (``tests/test_layers.py``).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


# ------------------------------------------------------------------------------ value ranges
@dataclass(frozen=True)
class Interval:
    """A closed or open interval of valid values (``None``: unbounded on that side)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return not (
            self.high is not None and (value > self.high or (self.high_open and value == self.high))
        )

    def __str__(self) -> str:
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.low_open or self.low is None else "["
        right = ")" if self.high_open or self.high is None else "]"
        return f"{left}{low}, {high}{right}"


def hp(default: Any, valid: Interval | None = None, also: tuple[str, ...] = ()) -> Any:
    """A hyperparameter field: its default, the ``Interval`` of valid numbers and the strings
    it may also take (e.g. SAC's ``ent_coef="auto"``)."""
    return field(default=default, metadata={"valid": valid, "also": also})


POSITIVE = Interval(0, None, low_open=True)
NON_NEGATIVE = Interval(0, None)
UNIT_OPEN_LOW = Interval(0, 1, low_open=True)  # (0, 1]: a discount, a soft-update rate
UNIT = Interval(0, 1)
COUNT = Interval(1, None)


def check_fields(config: Any) -> None:
    """Every field of a hyperparameter dataclass has its default's type and lies in its range.

    Raises ``ValueError`` naming the hyperparameter, what it must be and what it got.
    """
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        checked = _checked(f.name, value, f.default, f.metadata)
        object.__setattr__(config, f.name, checked)


def _checked(name: str, value: Any, default: Any, metadata: Any) -> Any:
    valid: Interval | None = metadata.get("valid")
    also: tuple[str, ...] = metadata.get("also", ())

    def fail(expected: str) -> ValueError:
        return ValueError(f"hyperparameter {name} must be {expected}, got {value!r}")

    if isinstance(value, str) and value in also:
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail("True or False")
        return value
    if isinstance(default, tuple):
        if (
            not isinstance(value, (tuple, list))
            or not value
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
        ):
            raise fail("a tuple of positive ints, e.g. (64, 64)")
        return tuple(value)
    alternatives = "".join(f" or {s!r}" for s in also)
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"an integer{alternatives}")
    else:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise fail(f"a finite number{alternatives}")
        value = float(value)
    if valid is not None and value not in valid:
        raise fail(f"in {valid}{alternatives}")
    return value


# ------------------------------------------------------------------------- hyperparameters
@dataclass
class PPOConfig:
    """PPO, from rl-baselines3-zoo's continuous-control entries (e.g. the PyBullet tasks: GAE 0.9
    –0.95, 10–20 epochs, small initial log-std, no entropy bonus), with zoo's many-env layout
    (the Isaac/Brax-style entries: many envs × short rollouts, large minibatches) so that one
    native vector env call and one torch call each cover 64 sub-envs."""

    n_envs: int = hp(64, COUNT)
    n_steps: int = hp(64, COUNT)  # per env: 4096 agent steps ≈ 26 episodes per update
    batch_size: int = hp(512, Interval(2, None))  # SB3 normalizes advantages per minibatch
    n_epochs: int = hp(10, COUNT)
    learning_rate: float = hp(3e-4, POSITIVE)
    linear_lr: bool = hp(True)  # decay to 0 (zoo's "lin_3e-4"): the last policy moves little
    gamma: float = hp(0.98, UNIT_OPEN_LOW)  # horizon ≈ 50 agent steps = 1 s, the force transients
    gae_lambda: float = hp(0.95, UNIT)
    clip_range: float = hp(0.2, POSITIVE)
    ent_coef: float = hp(0.0, NON_NEGATIVE)
    vf_coef: float = hp(0.5, NON_NEGATIVE)
    max_grad_norm: float = hp(0.5, POSITIVE)
    log_std_init: float = hp(-1.0)  # σ ≈ 0.37 in a: explores around ANNPFTIC, not across the box
    net_arch: tuple[int, ...] = hp((64, 64))
    norm_reward: bool = hp(True)

    def __post_init__(self) -> None:
        check_fields(self)
        rollout = self.n_envs * self.n_steps
        if self.batch_size > rollout:
            raise ValueError(
                f"hyperparameter batch_size={self.batch_size} is larger than one rollout, "
                f"n_envs × n_steps = {self.n_envs} × {self.n_steps} = {rollout}"
            )


@dataclass
class RecurrentPPOConfig(PPOConfig):
    """sb3-contrib's RecurrentPPO: PPO's settings with an LSTM before the actor and the critic
    (memory of the episode so far: what a changing surface did a moment ago). A smaller LSTM
    than sb3-contrib's default 256 units: the observation is 18–50 numbers."""

    lstm_hidden_size: int = hp(64, COUNT)
    n_lstm_layers: int = hp(1, COUNT)
    shared_lstm: bool = hp(False)
    enable_critic_lstm: bool = hp(True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.shared_lstm and self.enable_critic_lstm:
            raise ValueError(
                "hyperparameters shared_lstm and enable_critic_lstm cannot both be True "
                "(sb3-contrib: a shared LSTM already feeds the critic)"
            )


@dataclass
class SACConfig:
    """SAC, from rl-baselines3-zoo's continuous-control entries (τ = 0.02, γ = 0.98), with several
    envs per step (the native vector env) and 2 gradient steps per 8 transitions (SAC's cost is
    its updates, ~1 ms each here, not the env)."""

    n_envs: int = hp(8, COUNT)
    learning_rate: float = hp(7.3e-4, POSITIVE)
    buffer_size: int = hp(300_000, COUNT)
    batch_size: int = hp(256, COUNT)
    learning_starts: int = hp(2_000, Interval(0, None))
    gamma: float = hp(0.98, UNIT_OPEN_LOW)
    tau: float = hp(0.02, UNIT_OPEN_LOW)
    train_freq: int = hp(1, COUNT)  # vector-env steps (of n_envs transitions each) between updates
    gradient_steps: int = hp(2, COUNT)
    ent_coef: str = hp("auto", POSITIVE, also=("auto",))
    log_std_init: float = hp(-2.0)  # initial bias of the actor's log-σ layer
    net_arch: tuple[int, ...] = hp((256, 256))
    norm_reward: bool = hp(False)

    def __post_init__(self) -> None:
        check_fields(self)


# ------------------------------------------------------------------------------- the table
def _linear(initial: float) -> Callable[[float], float]:
    """zoo's ``lin_<x>``: the learning rate decays linearly to 0 over the run."""

    def schedule(progress_remaining: float) -> float:
        return initial * progress_remaining

    return schedule


def ppo_kwargs(hp: PPOConfig) -> dict[str, Any]:
    return {
        "n_steps": hp.n_steps,
        "batch_size": hp.batch_size,
        "n_epochs": hp.n_epochs,
        "learning_rate": _linear(hp.learning_rate) if hp.linear_lr else hp.learning_rate,
        "gamma": hp.gamma,
        "gae_lambda": hp.gae_lambda,
        "clip_range": hp.clip_range,
        "ent_coef": hp.ent_coef,
        "vf_coef": hp.vf_coef,
        "max_grad_norm": hp.max_grad_norm,
        "policy_kwargs": {"log_std_init": hp.log_std_init, "net_arch": list(hp.net_arch)},
    }


def recurrent_ppo_kwargs(hp: RecurrentPPOConfig) -> dict[str, Any]:
    kwargs = ppo_kwargs(hp)
    kwargs["policy_kwargs"].update(
        lstm_hidden_size=hp.lstm_hidden_size, n_lstm_layers=hp.n_lstm_layers,
        shared_lstm=hp.shared_lstm, enable_critic_lstm=hp.enable_critic_lstm,
    )  # fmt: skip
    return kwargs


def sac_kwargs(hp: SACConfig) -> dict[str, Any]:
    return {
        "learning_rate": hp.learning_rate,
        "buffer_size": hp.buffer_size,
        "batch_size": hp.batch_size,
        "learning_starts": hp.learning_starts,
        "gamma": hp.gamma,
        "tau": hp.tau,
        "train_freq": hp.train_freq,
        "gradient_steps": hp.gradient_steps,
        "ent_coef": hp.ent_coef,
        "policy_kwargs": {"net_arch": list(hp.net_arch)},
    }


@dataclass(frozen=True)
class RLAlgorithm:
    """One RL method of the table.

    :param name: the ``--algo`` value (also the checkpoints' name prefix)
    :param sb3_class: ``"package.module:Class"`` of the SB3 (or sb3-contrib) algorithm
    :param config: the hyperparameter dataclass (defaults; ranges in ``hp`` metadata; its
        ``__post_init__`` validates)
    :param model_kwargs: the class's keyword arguments from a ``config`` instance (callables such as
        learning-rate schedules included: SB3 pickles those, so loading rebuilds them from here)
    :param mean_layer: the actor's mean layer, as an attribute path from the SB3 policy
        (``model.policy``) and so also the prefix of its keys in the policy's state dict: zeroed
        at the start of training (``train.rl.model``), read by the float64 forward pass
        (``policies.residual.forward``)
    :param hidden_layers: the actor's hidden ``Sequential`` in the same form (its state-dict
        keys are ``<hidden_layers>.<index>.weight``)
    :param hidden_activation: that Sequential's activation (SB3's default for the method)
    :param log_std_layer: attribute path, from the policy, of a state-dependent log-σ layer,
        started at ``config.log_std_init`` (``None``: the policy's own ``log_std_init``)
    :param on_policy: learns from rollouts (PPO) or from a replay buffer (SAC)
    :param policy: the SB3 policy alias
    :param recurrent: its ``predict`` takes and returns a hidden state (``state``,
        ``episode_start``), which whoever runs it carries from one agent step to the next
    :param run_time_state: further pickled entries of its ``model.zip`` that are run-time state
        the class rebuilds when they are None (e.g. the LSTM's last states)
    """

    name: str
    sb3_class: str
    config: type
    model_kwargs: Callable[[Any], dict[str, Any]]
    mean_layer: str
    hidden_layers: str
    hidden_activation: str
    log_std_layer: str | None = None
    on_policy: bool = True
    policy: str = "MlpPolicy"
    recurrent: bool = False
    run_time_state: tuple[str, ...] = ()

    def sb3(self) -> type:
        """The algorithm's class (imported now: SB3 is only needed by those who train or load)."""
        module, _, name = self.sb3_class.partition(":")
        return getattr(importlib.import_module(module), name)

    def policy_class(self) -> type:
        return self.sb3().policy_aliases[self.policy]

    def rollout_steps(self, hp: Any) -> int:
        """Agent steps SB3 collects before its first update: it never trains fewer."""
        if self.on_policy:
            return hp.n_envs * hp.n_steps
        return hp.n_envs * hp.train_freq

    def buffer_bytes(self, hp: Any, obs_dim: int, action_dim: int) -> int:
        """Memory of the buffer SB3 allocates at once when the model is built: off-policy, the
        replay buffer (float32 observations, next observations, actions, rewards, dones,
        timeouts); on-policy, the rollout buffer (observations, actions and six per-step
        scalars: rewards, returns, episode starts, values, log-probabilities, advantages), twice
        over, as its ``get`` copies it flattened."""
        if self.on_policy:
            return 2 * int(hp.n_steps) * int(hp.n_envs) * (obs_dim + action_dim + 6) * 4
        return int(hp.buffer_size) * (2 * obs_dim + action_dim + 3) * 4


ALGORITHMS: dict[str, RLAlgorithm] = {}


def register(algorithm: RLAlgorithm) -> RLAlgorithm:
    """Add (or replace) an entry of the table; returns it."""
    ALGORITHMS[algorithm.name] = algorithm
    return algorithm


def algorithm(name: str) -> RLAlgorithm:
    """The table's entry for ``name``; ``ValueError`` naming the known ones otherwise."""
    if not isinstance(name, str) or name not in ALGORITHMS:  # a crafted file's list: no hash
        raise ValueError(f"algo must be one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


register(
    RLAlgorithm(
        "ppo", "stable_baselines3:PPO", PPOConfig, ppo_kwargs, mean_layer="action_net",
        hidden_layers="mlp_extractor.policy_net", hidden_activation="tanh",
    )
)  # fmt: skip
register(
    RLAlgorithm(
        "recurrent-ppo", "sb3_contrib:RecurrentPPO", RecurrentPPOConfig, recurrent_ppo_kwargs,
        mean_layer="action_net", hidden_layers="mlp_extractor.policy_net",
        hidden_activation="tanh", policy="MlpLstmPolicy", recurrent=True,
        run_time_state=("_last_lstm_states",),
    )
)  # fmt: skip
register(
    RLAlgorithm(
        "sac", "stable_baselines3:SAC", SACConfig, sac_kwargs, mean_layer="actor.mu",
        hidden_layers="actor.latent_pi", hidden_activation="relu", log_std_layer="actor.log_std",
        on_policy=False,
    )
)  # fmt: skip
