"""The residual-RL training run's options: one dataclass per concern, each validated on creation.

- ``RunConfig``: one training run (``forcetrack train``; its command-line options are generated
  from it by ``train.dataclass_cli``), with ``EnvConfig`` (how the residual env is built) and
  ``hyperparameters`` (overrides of the algorithm's dataclass, ``--hp key=value``);
- ``PPOConfig``, ``SACConfig``: the algorithms' hyperparameters, started from rl-baselines3-zoo's
  continuous-control settings; ``algo_config`` applies and checks the overrides.
"""

from __future__ import annotations

import ast
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from train.splits import TRAINING

ALGOS = ("ppo", "sac")
VEC_ENVS = ("native", "dummy", "subproc")
# Training distributions: "broad" is the study's (``train.splits.TRAINING``); "suite" is the first
# agent's (Case 1 on the suite's randomized walls, 500–20000 N/m, ±2 cm), kept to reproduce it.
DISTRIBUTIONS = ("broad", "suite")
# What a = 0 is: plain ANNPFTIC (the first agent's) or annpftic-tuned, the best constant gains of
# the same box — then the agent is a residual on the strongest fixed controller and starts there.
BASES = ("tuned", "plain", "robust")
# "robust": a = 0 is annpftic-robust (policies.robust), the agent's factors multiply its
# scheduled gains inside ``ROBUST_ACTION``'s box (study v2).


# ------------------------------------------------------------------------------ hyperparameters
@dataclass
class PPOConfig:
    """PPO, from rl-baselines3-zoo's continuous-control entries (e.g. the PyBullet tasks: GAE 0.9
    –0.95, 10–20 epochs, small initial log-std, no entropy bonus), with zoo's many-env layout
    (the Isaac/Brax-style entries: many envs × short rollouts, large minibatches) so that one
    native vector env call and one torch call each cover 64 sub-envs."""

    n_envs: int = 64
    n_steps: int = 64  # per env: 4096 agent steps ≈ 26 episodes per update
    batch_size: int = 512
    n_epochs: int = 10
    learning_rate: float = 3e-4
    linear_lr: bool = True  # decay to 0 (zoo's "lin_3e-4"): the last policy moves little
    gamma: float = 0.98  # horizon ≈ 50 agent steps = 1 s, the scale of the force transients
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0  # σ ≈ 0.37 in a: explores around ANNPFTIC, not across the box
    net_arch: tuple[int, ...] = (64, 64)
    norm_reward: bool = True


@dataclass
class SACConfig:
    """SAC, from rl-baselines3-zoo's continuous-control entries (τ = 0.02, γ = 0.98), with several
    envs per step (the native vector env) and 2 gradient steps per 8 transitions (SAC's cost is
    its updates, ~1 ms each here, not the env)."""

    n_envs: int = 8
    learning_rate: float = 7.3e-4
    buffer_size: int = 300_000
    batch_size: int = 256
    learning_starts: int = 2_000
    gamma: float = 0.98
    tau: float = 0.02
    train_freq: int = 1  # vector-env steps (of n_envs transitions each) between updates
    gradient_steps: int = 2
    ent_coef: str = "auto"
    log_std_init: float = -2.0  # initial bias of the actor's log-σ layer
    net_arch: tuple[int, ...] = (256, 256)
    norm_reward: bool = False


@dataclass
class EnvConfig:
    """How the residual env is built for training (see ``policies.residual.env``)."""

    agent_period: int = field(default=20, metadata={"help": "1 ms steps per agent step"})
    scope: str = field(
        default="contact",
        metadata={"choices": ("always", "contact"), "help": "when the agent acts"},
    )
    end_on_release: bool = field(
        default=True, metadata={"help": "end the episode at contact release"}
    )
    force_offset_limit: float = field(
        default=0.0, metadata={"help": "N; > 0 adds a force-setpoint offset action"}
    )
    distribution: str = field(
        default="broad",
        metadata={"choices": DISTRIBUTIONS, "help": "training distribution (train.splits)"},
    )
    base: str = field(
        default="tuned",
        metadata={
            "choices": BASES,
            "help": "a = 0 is plain ANNPFTIC, annpftic-tuned (results/annpftic_tuned.json) or "
            "annpftic-robust",
        },
    )

    def __post_init__(self) -> None:
        from policies.residual.env import ResidualEnvSettings

        if self.base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {self.base!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}"
            )
        ResidualEnvSettings.split(**self.env_kwargs())  # validates the env's own options

    def env_kwargs(self) -> dict[str, Any]:
        from policies.residual.action import DEFAULT_ACTION, ROBUST_ACTION

        box, center = DEFAULT_ACTION, DEFAULT_ACTION.center
        if self.base == "tuned":
            from train.study.tune_baseline import load_tuned_factors

            center = load_tuned_factors()
        elif self.base == "robust":
            box, center = ROBUST_ACTION, ROBUST_ACTION.center
        action = dataclasses.replace(box, force_offset_limit=self.force_offset_limit, center=center)
        kwargs: dict[str, Any] = {
            "agent_period": self.agent_period,
            "scope": self.scope,
            "end_on_release": self.end_on_release,
            "action_config": action,
        }
        if self.base == "robust":
            from policies.residual.controller import base_controller_config

            kwargs["controller_config"] = base_controller_config("annpftic-robust")
        if self.distribution == "broad":
            kwargs.update(TRAINING.residual_env_kwargs())
        return kwargs


def _positive(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


@dataclass
class RunConfig:
    """One training run (``forcetrack train``): every option, defined once."""

    algo: str = field(default="ppo", metadata={"choices": ALGOS, "help": "the SB3 algorithm"})
    timesteps: int = field(default=1_200_000, metadata={"help": "total agent steps"})
    seed: int = field(default=0, metadata={"help": "run seed (envs, torch, SB3)"})
    out: str = field(default="runs/residual", metadata={"help": "output folder"})
    overwrite: bool = field(
        default=False, metadata={"help": "allow writing into a folder holding another run"}
    )
    vec_env: str = field(
        default="native",
        metadata={"choices": VEC_ENVS, "help": "native: one numba vector env; else SB3's"},
    )
    eval_freq: int = field(
        default=50_000, metadata={"help": "agent steps between validation evaluations"}
    )
    checkpoint_freq: int = field(default=100_000, metadata={"help": "agent steps"})
    resume: str | None = field(
        default=None, metadata={"help": "a checkpoint (or model.zip) of this run to continue"}
    )
    tensorboard: bool = field(default=False, metadata={"help": "log to OUT/tb"})
    progress_bar: bool = field(default=True, metadata={"help": "show SB3's progress bar"})
    torch_threads: int = field(default=1, metadata={"help": "torch intra-op threads"})
    hyperparameters: dict[str, Any] = field(default_factory=dict, metadata={"cli": False})
    env: EnvConfig = field(default_factory=EnvConfig)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {self.vec_env!r}")
        for name in ("timesteps", "eval_freq", "checkpoint_freq", "torch_threads"):
            _positive(name, getattr(self, name))
        if not isinstance(self.out, str) or not self.out.strip():
            raise ValueError(f"out must be a folder path, got {self.out!r}")
        algo_config(self.algo, self.hyperparameters)  # fail early on a bad override


def algo_config(algo: str, overrides: dict[str, Any]) -> PPOConfig | SACConfig:
    """The algorithm's dataclass with ``overrides`` (``--hp key=value``) applied and checked.

    Each override must have its field's type (an int where the default is an int, a number
    where it is a float, a tuple of positive ints for ``net_arch``); counts, sizes and rates must
    be positive. Raises ``ValueError`` naming the hyperparameter.
    """
    cls = {"ppo": PPOConfig, "sac": SACConfig}[algo]
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    unknown = set(overrides) - set(defaults)
    if unknown:
        raise ValueError(
            f"unknown {algo} hyperparameter(s) {sorted(unknown)}; known: {sorted(defaults)}"
        )
    values = {
        name: _checked_hyperparameter(name, v, defaults[name]) for name, v in overrides.items()
    }
    return cls(**values)


def _checked_hyperparameter(name: str, value: Any, default: Any) -> Any:
    def fail(expected: str) -> ValueError:
        return ValueError(f"hyperparameter {name} must be {expected}, got {value!r}")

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
    if name == "ent_coef" and value == "auto":
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail("an integer")
    elif isinstance(default, (float, str)):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise fail("a finite number")
        value = float(value)
    signed = name in ("log_std_init",)
    if (not signed and value < 0) or (value == 0 and name in _STRICTLY_POSITIVE):
        raise fail("positive" if name in _STRICTLY_POSITIVE else "non-negative")
    return value


_STRICTLY_POSITIVE = frozenset(
    ("n_envs", "n_steps", "batch_size", "n_epochs", "learning_rate", "buffer_size", "train_freq",
     "gradient_steps", "clip_range", "gamma", "gae_lambda", "tau")
)  # fmt: skip


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``--hp KEY=VALUE`` items as a dict, each value a Python literal if it parses as one."""
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--hp must be KEY=VALUE, got {item!r}")
        try:
            overrides[key] = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            overrides[key] = raw
    return overrides
