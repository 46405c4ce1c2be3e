"""The residual-RL training run's options: one dataclass per concern, each validated on creation.

- ``RunConfig``: one training run (``forcetrack train``; its command-line options are generated
  from it by ``train.dataclass_cli``), with ``EnvConfig`` (how the residual env is built) and
  ``hyperparameters`` (overrides of the algorithm's dataclass, ``--hp key=value``);
- the algorithms (``PPOConfig``, ``SACConfig``, …: their hyperparameters, defaults and valid
  ranges) are the table ``policies.residual.algorithms.ALGORITHMS``; ``algo_config`` applies and
  checks the overrides, ``check_resources`` what a run would need before any file is written.
"""

from __future__ import annotations

import ast
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from forcetrack.policies.residual.algorithms import ALGORITHMS, PPOConfig, SACConfig, algorithm
from forcetrack.train.jobs import available_memory
from forcetrack.train.splits import TRAINING

__all__ = ["ALGORITHMS", "EnvConfig", "PPOConfig", "RunConfig", "SACConfig", "algo_config"]
VEC_ENVS = ("native", "dummy", "subproc")
# Training distributions: "broad" is the study's (``train.splits.TRAINING``); "suite" is the first
# agent's (Case 1 on the suite's randomized walls, 500–20000 N/m, ±2 cm), kept to reproduce it;
# "v3" is study v3's changing surfaces (``train.splits_v3.TRAINING_V3``, each episode a draw of
# the residual env's episode sampler; validated on ``VALIDATION_V3``).
DISTRIBUTIONS = ("broad", "suite", "v3")
# What a = 0 is: plain ANNPFTIC (the first agent's) or annpftic-tuned, the best constant gains of
# the same box — then the agent is a residual on the strongest fixed controller and starts there.
BASES = ("tuned", "plain", "robust", "robust-dynamic")
# "robust": a = 0 is annpftic-robust (policies.robust), the agent's factors multiply its
# scheduled gains inside ``ROBUST_ACTION``'s box (study v2); "robust-dynamic": the same box on
# annpftic-robust-dynamic (study v3).
ROBUST_BASES = {"robust": "annpftic-robust", "robust-dynamic": "annpftic-robust-dynamic"}


@dataclass
class EnvConfig:
    """How the residual env is built for training (see ``policies.residual.env``)."""

    # The residual env's own defaults (policies.residual.controller: DEFAULT_AGENT_PERIOD,
    # DEFAULT_SCOPE, DEFAULT_END_ON_RELEASE), repeated so that this module stays light to import;
    # tests/test_consistency.py checks that they agree.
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
    bandwidth_ratio: float = field(
        default=1.0,
        metadata={"help": "> 1 adds an action scaling the motion observer's bandwidth by r^a"},
    )
    noise_gate_ratio: float = field(
        default=1.0,
        metadata={"help": "> 1 adds an action scaling the motion observer's noise gate by r^a"},
    )
    error_window: int = field(
        default=0,
        metadata={"help": "agent steps of force/y-error memory in the observation (0: none)"},
    )
    distribution: str = field(
        default="broad",
        metadata={"choices": DISTRIBUTIONS, "help": "training distribution (train.splits)"},
    )
    base: str = field(
        default="tuned",
        metadata={
            "choices": BASES,
            "help": "a = 0 is plain ANNPFTIC, annpftic-tuned (results/annpftic_tuned.json), "
            "annpftic-robust or annpftic-robust-dynamic",
        },
    )

    def __post_init__(self) -> None:
        from forcetrack.policies.residual.env import ResidualEnvSettings

        if self.base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {self.base!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}"
            )
        ResidualEnvSettings.split(**self.env_kwargs())  # validates the env's own options

    def env_kwargs(self) -> dict[str, Any]:
        from forcetrack.policies.residual.action import DEFAULT_ACTION, ROBUST_ACTION

        box, center = DEFAULT_ACTION, DEFAULT_ACTION.center
        if self.base == "tuned":
            from forcetrack.train.study.tune_baseline import load_tuned_factors

            center = load_tuned_factors()
        elif self.base in ROBUST_BASES:
            box, center = ROBUST_ACTION, ROBUST_ACTION.center
        action = dataclasses.replace(
            box, force_offset_limit=self.force_offset_limit, center=center,
            bandwidth_ratio=self.bandwidth_ratio, noise_gate_ratio=self.noise_gate_ratio,
        )  # fmt: skip
        kwargs: dict[str, Any] = {
            "agent_period": self.agent_period,
            "scope": self.scope,
            "end_on_release": self.end_on_release,
            "action_config": action,
        }
        if self.error_window:  # memory (left out at 0: the first agents' keywords as they were)
            kwargs["error_window"] = self.error_window
        if self.base in ROBUST_BASES:
            from forcetrack.policies.residual.controller import base_controller_config

            kwargs["controller_config"] = base_controller_config(ROBUST_BASES[self.base])
        if self.distribution == "broad":
            kwargs.update(TRAINING.residual_env_kwargs())
        elif self.distribution == "v3":
            from forcetrack.train.splits_v3 import training_sampler_v3

            kwargs.update(randomization=None, episode_sampler=training_sampler_v3())
        return kwargs


def _positive(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


@dataclass
class RunConfig:
    """One training run (``forcetrack train``): every option, defined once."""

    algo: str = field(
        default="ppo",
        metadata={"choices": ALGORITHMS, "help": "the RL method (policies.residual.algorithms)"},
    )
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
        algorithm(self.algo)  # a known method
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {self.vec_env!r}")
        for name in ("timesteps", "eval_freq", "checkpoint_freq", "torch_threads"):
            _positive(name, getattr(self, name))
        if not isinstance(self.out, str) or not self.out.strip():
            raise ValueError(f"out must be a folder path, got {self.out!r}")
        if self.overwrite and self.resume:
            raise ValueError(
                "--overwrite and --resume exclude each other: a resumed run keeps its files"
            )
        algo_config(self.algo, self.hyperparameters)  # fail early on a bad override


def algo_config(algo: str, overrides: dict[str, Any]) -> Any:
    """The algorithm's dataclass with ``overrides`` (``--hp key=value``) applied and checked.

    Each override must have its field's type and lie in its range (``policies.residual.
    algorithms``: e.g. ``gamma`` in (0, 1], ``gae_lambda`` in [0, 1], ``max_grad_norm`` > 0;
    ``ent_coef="auto"`` only where the method has it); the method's cross-field checks run too
    (PPO's ``batch_size`` ≤ ``n_envs × n_steps``). Raises ``ValueError`` naming the hyperparameter.
    """
    entry = algorithm(algo)
    known = {f.name for f in dataclasses.fields(entry.config)}
    unknown = set(overrides) - known
    if unknown:
        raise ValueError(
            f"unknown {algo} hyperparameter(s) {sorted(unknown)}; known: {sorted(known)}"
        )
    return entry.config(**overrides)


def check_resources(run: RunConfig, observation_dim: int, action_dim: int) -> None:
    """Refuse a run that could not train as asked, before any file is written.

    - ``timesteps`` below one rollout (SB3 would train a whole one anyway: not what was asked);
    - a replay or rollout buffer larger than the memory available (SB3 allocates it at once).
    """
    entry = algorithm(run.algo)
    hp = algo_config(run.algo, run.hyperparameters)
    rollout = entry.rollout_steps(hp)
    if run.timesteps < rollout:
        what = "n_envs × n_steps" if entry.on_policy else "n_envs × train_freq"
        raise ValueError(
            f"timesteps {run.timesteps} is less than one {run.algo} rollout ({what} = {rollout} "
            f"agent steps), which SB3 would train anyway: pass --timesteps ≥ {rollout} or smaller "
            "--hp n_envs/n_steps"
        )
    needed = entry.buffer_bytes(hp, observation_dim, action_dim)
    available = available_memory()
    if needed and available is not None and needed > 0.8 * available:
        given = (
            f"n_steps={hp.n_steps} × n_envs={hp.n_envs}"
            if entry.on_policy
            else f"buffer_size={hp.buffer_size}"
        )
        kind = "rollout" if entry.on_policy else "replay"
        raise ValueError(
            f"hyperparameters {given} need {needed / 2**30:.1f} GiB for the {kind} buffer, "
            f"{available / 2**30:.1f} GiB is available"
        )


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
