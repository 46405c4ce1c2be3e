"""Train a residual agent on ``TwoLinkWallResidual-v0`` (stable-baselines3), CleanRL-style.

    python -m train.train_residual --algo ppo --timesteps 1200000 --out runs/ppo_s0  # ≈ 4 min
    python -m train.train_residual --algo ppo --timesteps 1500000 --out runs/ppo_s0 \
        --resume runs/ppo_s0/checkpoints/ppo_1200000_steps.zip
    python -m train.train_residual --check-gains          # the stability check of the gain box

One file, top to bottom: hyperparameters (a dataclass per algorithm, started from
rl-baselines3-zoo's continuous-control settings), env construction, the model (the actor's mean
layer zero-initialized, so training starts exactly at a = 0 = plain ANNPFTIC), callbacks, the
training loop, then the artefacts. ``--out`` receives:

- ``model.zip`` and ``vecnormalize.pkl`` (the observation statistics, needed to run the agent):
  the EvalCallback's best model on the validation set (``train.splits.VALIDATION``), with the
  statistics of that moment; ``final_model.zip``/``final_vecnormalize.pkl`` are the last ones;
- ``residual_config.json`` (agent period, scope, gain bounds, observation layout, algorithm) read
  by ``policies.residual_agent.ResidualANNPFTICPolicy``;
- ``command.txt`` (the exact command, the git commit and versions), ``config.json``;
- ``evaluations.npz`` (EvalCallback on the validation set), ``training_curve.png``,
  ``monitor/part<k>/`` (episode returns, one part per run), ``checkpoints/``,
  ``best/best_model.zip`` and ``tb/`` (TensorBoard, with ``--tensorboard``).

The training episodes are draws of ``train.splits.TRAINING`` (``--distribution broad``, the
default) or of the first agent's distribution (``suite``). Seeds: the training envs use
``TRAIN_SEED_BASE + 100·seed + i``; the validation set runs as one native vector env, re-seeded
``VALIDATION_SEED_BASE + k`` before every evaluation. Nothing here looks at the test set.

A folder that holds another run is refused unless ``--overwrite`` (or ``--resume``); options are
validated before any file is written; Ctrl-C saves a checkpoint and says how to resume.

Throughput (``bench/bench_residual.py``): PPO on the native vector env (64 sub-envs, one numba
call per agent step) runs at ≈ 5,000–7,000 agent steps/s end to end on 2 cores, against ≈ 1,000
with 2 Python envs in a ``DummyVecEnv`` (``--vec-env dummy``).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import math
import shlex
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from train.dataclass_cli import add_dataclass_arguments, from_namespace
from train.scenarios import Scenario
from train.splits import TRAIN_SEED_BASE, TRAINING, VALIDATION, VALIDATION_SEED_BASE

ENV_ID = "envs:TwoLinkWallResidual-v0"
ALGOS = ("ppo", "sac")
VEC_ENVS = ("native", "dummy", "subproc")
# Training distributions: "broad" is the study's (``train.splits.TRAINING``); "suite" is the first
# agent's (Case 1 on the suite's randomized walls, 500–20000 N/m, ±2 cm), kept to reproduce it.
DISTRIBUTIONS = ("broad", "suite")
# What a = 0 is: plain ANNPFTIC (the first agent's) or annpftic-tuned, the best constant gains of
# the same box — then the agent is a residual on the strongest fixed controller and starts there.
BASES = ("tuned", "plain")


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
    """How the residual env is built for training (see ``policies.residual_env``)."""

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
            "help": "a = 0 is plain ANNPFTIC or annpftic-tuned (results/annpftic_tuned.json)",
        },
    )

    def __post_init__(self) -> None:
        from policies.residual_env import ResidualEnvSettings

        if self.base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {self.base!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}"
            )
        ResidualEnvSettings.split(**self.env_kwargs())  # validates the env's own options

    def env_kwargs(self) -> dict[str, Any]:
        from policies.residual_agent import DEFAULT_ACTION

        center = DEFAULT_ACTION.center
        if self.base == "tuned":
            from train.tune_baseline import load_tuned_factors

            center = load_tuned_factors()
        action = dataclasses.replace(
            DEFAULT_ACTION, force_offset_limit=self.force_offset_limit, center=center
        )
        kwargs: dict[str, Any] = {
            "agent_period": self.agent_period,
            "scope": self.scope,
            "end_on_release": self.end_on_release,
            "action_config": action,
        }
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


# ------------------------------------------------------------------------------------- command
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The training options (of ``python -m train.train_residual`` and ``forcetrack train``)."""
    add_dataclass_arguments(parser, RunConfig)
    parser.add_argument(
        "--hp", action="append", default=[], metavar="KEY=VALUE",
        help="override a hyperparameter of the algorithm's dataclass, e.g. --hp learning_rate=1e-4",
    )  # fmt: skip
    parser.add_argument(
        "--check-gains", action="store_true",
        help="only run the stability check of the gain box (corners and switching) and exit",
    )  # fmt: skip
    return parser


def _parse_overrides(items: Sequence[str]) -> dict[str, Any]:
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


def run_config(args: argparse.Namespace) -> RunConfig:
    """A validated ``RunConfig`` from parsed arguments."""
    return from_namespace(RunConfig, args, hyperparameters=_parse_overrides(args.hp))


_REPO = Path(__file__).resolve().parents[1]  # git runs here: Ray trials run in their own cwd


def _provenance(command: str) -> str:
    lines = [command]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
            cwd=_REPO,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], capture_output=True, text=True, timeout=10, cwd=_REPO
        ).stdout.strip()
        lines.append(f"# git {commit}{' (with uncommitted changes)' if dirty else ''}")
    except (OSError, subprocess.SubprocessError):
        lines.append("# git: unavailable")
    import gymnasium
    import stable_baselines3
    import torch

    lines.append(
        f"# python {sys.version.split()[0]}, gymnasium {gymnasium.__version__}, "
        f"stable-baselines3 {stable_baselines3.__version__}, torch {torch.__version__}"
    )
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------------------- environments
def make_envs(run: RunConfig, n_envs: int, norm_reward: bool, gamma: float):
    """Training VecEnv (→ VecMonitor/Monitor → VecNormalize) and the validation VecEnv."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = make_training_venv(run, n_envs)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, clip_obs=10.0, gamma=gamma)
    # The same wrapper chain as training (VecNormalize → VecMonitor → envs): SB3 syncs the
    # normalization by walking both chains in step.
    eval_env = VecMonitor(make_validation_venv(run))
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)
    return venv, eval_env


def make_validation_venv(run: RunConfig, scenarios: Sequence[Scenario] = VALIDATION) -> Any:
    """The validation set as one native vector env: sub-env k runs scenario k, seed base + k.

    EvalCallback runs one episode per sub-env (``n_eval_episodes = len(scenarios)``) and the
    callback re-seeds it before each evaluation, so every evaluation sees the same episodes.
    """
    from gymnasium.vector import AutoresetMode

    from train.rollout import per_env_keywords
    from train.sb3_vec_env import NativeVecEnv

    runs = [(s.env_kwargs, s.options, VALIDATION_SEED_BASE + k) for k, s in enumerate(scenarios)]
    kwargs = {
        **run.env.env_kwargs(),
        "randomization": None,
        "force_mean_range": None,
        "force_amplitude_range": None,
    }
    vector = gym.make_vec(
        ENV_ID, num_envs=len(scenarios), autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs, **per_env_keywords(runs),
    )  # fmt: skip
    venv = NativeVecEnv(vector, info_keys=("failure_reason",))
    venv.seed(VALIDATION_SEED_BASE)
    return venv


def make_training_venv(run: RunConfig, n_envs: int) -> Any:
    """The training envs as an SB3 VecEnv with episode monitoring, seeded from ``run.seed``.

    ``native`` (default): one ``TwoLinkWallResidualVectorEnv`` (all sub-envs in one numba call)
    behind ``train.sb3_vec_env.NativeVecEnv``; ``dummy``/``subproc``: SB3's
    ``DummyVecEnv``/``SubprocVecEnv`` of single Python envs (the same episodes: sub-env ``i`` is
    seeded ``TRAIN_SEED_BASE + 100·seed + i`` either way). Then one ``VecMonitor``
    (``monitor/part<k>/train.monitor.csv``).
    """
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from train.sb3_vec_env import NativeVecEnv

    monitor = _new_monitor_folder(Path(run.out) / "monitor")
    seed = TRAIN_SEED_BASE + 100 * run.seed
    kwargs = run.env.env_kwargs()
    if run.vec_env == "native":
        vector = gym.make_vec(
            ENV_ID, num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs
        )
        venv = NativeVecEnv(vector, info_keys=("failure_reason",))
        venv.seed(seed)
    else:
        cls = SubprocVecEnv if run.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
        venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs=kwargs, vec_env_cls=cls)
    monitor.mkdir(parents=True, exist_ok=True)
    return VecMonitor(venv, filename=str(monitor / "train"), info_keywords=("failure_reason",))


class CycleResetOptions(gym.Wrapper):
    """Reset with the next of a fixed list of options; a seeded reset restarts the list.

    Gives the EvalCallback the same validation walls, in the same order, at every evaluation.
    """

    def __init__(self, env: gym.Env, options: Sequence[dict[str, Any]]) -> None:
        super().__init__(env)
        if not options:
            raise ValueError("options must not be empty")
        self.options_cycle = list(options)
        self._next = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._next = 0
        chosen = {**self.options_cycle[self._next % len(self.options_cycle)], **(options or {})}
        self._next += 1
        return self.env.reset(seed=seed, options=chosen)


def _new_monitor_folder(root: Path) -> Path:
    """``root/part<k>``, a fresh folder per (resumed) run: Monitor would overwrite its files."""
    k = len(list(root.glob("part*"))) if root.is_dir() else 0
    return root / f"part{k}"


def _vecnormalize_for(checkpoint: Path) -> Path:
    """The VecNormalize file saved with ``checkpoint`` (CheckpointCallback's or ours)."""
    name = checkpoint.stem
    if name.endswith("_steps") and "_" in name:
        prefix = name.rpartition("_")[0]
        prefix, _, steps = prefix.rpartition("_")
        candidate = checkpoint.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl")
        if candidate.is_file():
            return candidate
    candidate = checkpoint.with_name("vecnormalize.pkl")
    if candidate.is_file():
        return candidate
    raise ValueError(f"no VecNormalize statistics found next to {checkpoint}")


# ------------------------------------------------------------------------------------- model
def zero_init_actor_mean(model: Any, algo: str, log_std_init: float) -> None:
    """Make the initial policy's mean action exactly 0 (= plain ANNPFTIC) for every observation.

    Zero weights and bias in the last (mean) layer; the hidden layers keep their random init so
    gradients still flow into them (∂μ/∂W_last = hidden activations ≠ 0).
    """
    import torch

    with torch.no_grad():
        if algo == "ppo":
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
        else:
            model.actor.mu.weight.zero_()
            model.actor.mu.bias.zero_()
            log_std = model.actor.log_std
            if isinstance(log_std, torch.nn.Linear):  # state-dependent log σ: start at σ_0
                log_std.weight.zero_()
                log_std.bias.fill_(log_std_init)


def _linear(initial: float) -> Any:
    def schedule(progress_remaining: float) -> float:
        return initial * progress_remaining

    return schedule


def build_model(run: RunConfig, hp: PPOConfig | SACConfig, venv: Any) -> Any:
    from stable_baselines3 import PPO, SAC

    tb = str(Path(run.out) / "tb") if run.tensorboard else None
    if isinstance(hp, PPOConfig):
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=hp.n_steps,
            batch_size=hp.batch_size,
            n_epochs=hp.n_epochs,
            learning_rate=_linear(hp.learning_rate) if hp.linear_lr else hp.learning_rate,
            gamma=hp.gamma,
            gae_lambda=hp.gae_lambda,
            clip_range=hp.clip_range,
            ent_coef=hp.ent_coef,
            vf_coef=hp.vf_coef,
            max_grad_norm=hp.max_grad_norm,
            policy_kwargs={"log_std_init": hp.log_std_init, "net_arch": list(hp.net_arch)},
            tensorboard_log=tb,
            seed=run.seed,
            device="cpu",
            verbose=0,
        )
    else:
        model = SAC(
            "MlpPolicy",
            venv,
            learning_rate=hp.learning_rate,
            buffer_size=hp.buffer_size,
            batch_size=hp.batch_size,
            learning_starts=hp.learning_starts,
            gamma=hp.gamma,
            tau=hp.tau,
            train_freq=hp.train_freq,
            gradient_steps=hp.gradient_steps,
            ent_coef=hp.ent_coef,
            policy_kwargs={"net_arch": list(hp.net_arch)},
            tensorboard_log=tb,
            seed=run.seed,
            device="cpu",
            verbose=0,
        )
    zero_init_actor_mean(model, run.algo, hp.log_std_init)
    return model


def _schedule_record(run: RunConfig) -> dict[str, Any]:
    """``residual_config.json``: what ``ResidualANNPFTICPolicy`` needs to run the agent."""
    from policies.residual_agent import ResidualController

    record = ResidualController(**_schedule(run)).to_dict()
    record["algo"] = run.algo
    return record


def _schedule(run: RunConfig) -> dict[str, Any]:
    kwargs = run.env.env_kwargs()
    return {
        "agent_period": kwargs["agent_period"],
        "scope": kwargs["scope"],
        "action_config": kwargs["action_config"],
    }


def _make_callbacks(
    run: RunConfig, n_envs: int, venv: Any, eval_env: Any, start_steps: int = 0
) -> list:
    """Validation (with the best model's VecNormalize), checkpoints, failure rates."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    from train.callbacks import FailureRateLogger, SaveVecNormalizeOnBest, ValidationEvalCallback

    out = Path(run.out)
    per_env = max(1, run.eval_freq // n_envs)  # callbacks count calls = steps per env
    return [
        ValidationEvalCallback(
            eval_env,
            seed=VALIDATION_SEED_BASE,
            resume_from=out / "evaluations.npz" if run.resume else None,
            start_steps=start_steps,
            callback_on_new_best=SaveVecNormalizeOnBest(venv, out / "best" / "vecnormalize.pkl"),
            n_eval_episodes=len(VALIDATION),
            eval_freq=per_env,
            log_path=str(out),
            best_model_save_path=str(out / "best"),
            deterministic=True,
            verbose=1,
        ),
        CheckpointCallback(
            max(1, run.checkpoint_freq // n_envs),
            str(out / "checkpoints"),
            name_prefix=f"{run.algo}",
            save_vecnormalize=True,
            save_replay_buffer=run.algo == "sac",
        ),
        FailureRateLogger(),
    ]


# ------------------------------------------------------------------------------------ plotting
def _monitor_episodes(folder: Path) -> np.ndarray:
    """(return, length) of every training episode in ``folder/**/*.monitor.csv``, in time order.

    Each Monitor file starts with ``#{"t_start": …}`` and its ``t`` column counts from there, so
    absolute times interleave the workers and the resumed parts correctly.
    """
    rows = []
    for path in sorted(folder.glob("**/*.monitor.csv")):
        lines = path.read_text().splitlines()
        if len(lines) < 3:
            continue
        t_start = float(json.loads(lines[0].lstrip("#")).get("t_start", 0.0))
        for line in lines[2:]:
            fields = line.split(",")
            rows.append((t_start + float(fields[2]), float(fields[0]), float(fields[1])))
    if not rows:
        return np.zeros((0, 2))
    rows.sort()
    return np.array(rows)[:, 1:]


def plot_training_curve(out: str | Path) -> Path | None:
    """``training_curve.png``: training episodes (``monitor/``), validation (``evaluations.npz``).

    Two panels, each drawn from what exists (a short run may have no evaluation yet: that panel
    says so instead of staying empty).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    episodes = _monitor_episodes(out / "monitor")
    evaluations = out / "evaluations.npz"
    if not episodes.size and not evaluations.is_file():
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    if episodes.size:
        r, x = episodes[:, 0], np.cumsum(episodes[:, 1])
        window = max(1, min(50, r.size // 10))
        smooth = np.convolve(r, np.ones(window) / window, mode="valid")
        ax.plot(x, r, ".", ms=1, alpha=0.3, color="gray", label="training episodes")
        ax.plot(x[window - 1 :], smooth, color="C0", label=f"mean of {window}")
        ax.legend(fontsize=8)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("episode return")
    ax.set_title("training (the training distribution)")
    ax = axes[1]
    if evaluations.is_file():
        data = np.load(evaluations)
        mean, std = data["results"].mean(axis=1), data["results"].std(axis=1)
        ax.errorbar(data["timesteps"], mean, yerr=std, color="C3", marker="o", ms=3,
                    label=f"validation set ({data['results'].shape[1]} episodes)")  # fmt: skip
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no validation evaluation yet", ha="center", transform=ax.transAxes)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("mean episode return ± std")
    ax.set_title("validation (train.splits.VALIDATION)")
    fig.tight_layout()
    path = out / "training_curve.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------ stability check
def check_gains(seed: int = 0, switching_runs: int = 3) -> bool:
    """Simulate every corner of the gain box, and random corner switching every agent step.

    Walls: K_e ∈ {500, 1000, 2000, 5000, 10000, 16000} N/m, ±2 cm offsets, Case 2, an 80 N task,
    16000 N/m with −2 cm (the range where plain ANNPFTIC is stable). A run fails on any
    ``train.metrics`` failure flag, a force above 2·F_d, or a sustained oscillation (RMS of F
    minus its 100 ms moving average > 1 N after the first second of contact; for the random
    switching only boundedness is required, since switching gains at 50 Hz itself causes ripple).
    Prints one row per corner; returns True if everything passed.
    """
    import itertools

    from envs import SinusoidalTask
    from policies.residual_agent import DEFAULT_ACTION, ResidualANNPFTICPolicy
    from train.metrics import compute_metrics, contact_window, failed
    from train.rollout import rollout

    conditions: list[tuple[str, dict[str, Any]]] = [
        *((f"K{k:g}", {"wall_stiffness": float(k)}) for k in (500, 1000, 2000, 5000, 10000, 16000)),
        ("x-2cm", {"wall_position": 0.98}),
        ("x+2cm", {"wall_position": 1.02}),
        ("case2", {"case": 2}),
        ("F80", {"task": SinusoidalTask(force_mean=80.0)}),
        ("K16000x-2cm", {"wall_stiffness": 16000.0, "wall_position": 0.98}),
    ]

    def oscillation(traj: Any) -> float:
        t_on, t_rel = contact_window(traj)
        inside = (traj.t >= t_on + 1.0) & (traj.t < t_rel)
        force = traj.force[inside]
        if force.size < 200:
            return math.nan
        average = np.convolve(force, np.ones(100) / 100, mode="valid")
        return float(np.sqrt(np.mean((force[50 : 50 + average.size] - average) ** 2)))

    def run(agent: Any, options: dict[str, Any], strict: bool) -> tuple[bool, float]:
        policy = ResidualANNPFTICPolicy(agent, action_config=DEFAULT_ACTION)
        traj = rollout(policy, seed=seed, options=options)
        m = compute_metrics(traj)
        ok = not failed(m) and m["peak_force_N"] <= 2.0 * float(np.max(traj.force_des))
        if strict:
            ok = ok and oscillation(traj) < 1.0
        return ok, m["rms_force_error_N"]

    low, high = DEFAULT_ACTION.factor_bounds()
    print("factor bounds:", {n: (round(a, 4), b) for n, a, b in zip(
        ("B", "K", "Kp", "Ki", "Kd"), low, high, strict=True)})  # fmt: skip
    print("corner (sign of a per gain B K Kp Ki Kd) | RMS force error (N) per wall; x = fail")
    print("conditions:", " ".join(name for name, _ in conditions))
    all_ok = True
    for signs in itertools.product((-1.0, 1.0), repeat=5):
        action = np.array(signs)
        cells = []
        for _, options in conditions:
            ok, rms = run(lambda obs, det, a=action: a, options, strict=True)
            all_ok &= ok
            cells.append(f"{'' if ok else 'x'}{rms:.2f}")
        print(tuple(int(s) for s in signs), " ".join(cells), flush=True)
    rng = np.random.default_rng(seed)
    for i in range(switching_runs):
        cells = []
        for _, options in conditions:
            ok, rms = run(lambda obs, det: rng.choice([-1.0, 1.0], size=5), options, strict=False)
            all_ok &= ok
            cells.append(f"{'' if ok else 'x'}{rms:.2f}")
        print(f"switching #{i}", " ".join(cells), flush=True)
    print("all passed" if all_ok else "FAILURES (marked x)")
    return all_ok


# ---------------------------------------------------------------------------------------- main
def train(run: RunConfig, command: str) -> dict[str, Any]:
    """Train (or resume) one agent and write every artefact into ``run.out``."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    from policies.residual_agent import CONFIG_FILE

    hp = algo_config(run.algo, run.hyperparameters)
    out = Path(run.out)
    schedule = _schedule_record(run)
    checkpoint = check_output(run, schedule)  # everything is validated before a file is touched
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(run.torch_threads)
    set_random_seed(run.seed)
    # A resumed run appends its command: the artefacts came from both.
    previous = (
        (out / "command.txt").read_text() if run.resume and (out / "command.txt").is_file() else ""
    )
    venv, eval_env = make_envs(run, hp.n_envs, hp.norm_reward, hp.gamma)
    if checkpoint is not None:
        stats = VecNormalize.load(str(_vecnormalize_for(checkpoint)), venv.venv)
        stats.training = True
        venv = stats
        cls = PPO if run.algo == "ppo" else SAC
        model = cls.load(str(checkpoint), env=venv, device="cpu")
        if run.tensorboard:
            model.tensorboard_log = str(out / "tb")
        if run.algo == "sac":
            # CheckpointCallback's names: sac_<n>_steps.zip and sac_replay_buffer_<n>_steps.pkl.
            name = checkpoint.stem.replace("sac_", "sac_replay_buffer_", 1)
            buffer = checkpoint.with_name(f"{name}.pkl")
            if buffer.is_file():
                model.load_replay_buffer(str(buffer))
        remaining = run.timesteps - model.num_timesteps
        print(f"resuming from {checkpoint} at {model.num_timesteps} steps; {remaining} to go")
    else:
        model = build_model(run, hp, venv)
        remaining = run.timesteps
    write_atomic(out / "command.txt", previous + _provenance(command))
    write_atomic(
        out / "config.json",
        json.dumps({"run": asdict(run), "hyperparameters": asdict(hp)}, indent=1, default=str),
    )
    write_atomic(out / CONFIG_FILE, json.dumps(schedule, indent=1))

    callbacks = _make_callbacks(run, hp.n_envs, venv, eval_env, model.num_timesteps)
    start = time.perf_counter()
    steps_before = model.num_timesteps
    try:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            progress_bar=run.progress_bar,
            reset_num_timesteps=not run.resume,
            tb_log_name=run.algo,
        )
    except KeyboardInterrupt:
        saved = _save_interrupted(model, venv, out)
        print(f"\ninterrupted at {model.num_timesteps} steps; saved {saved} and its "
              f"VecNormalize next to it: continue with --resume {saved}", flush=True)  # fmt: skip
        raise
    elapsed = time.perf_counter() - start
    model.save(str(out / "final_model.zip"))
    venv.save(str(out / "final_vecnormalize.pkl"))
    summary = {
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(elapsed, 1),
        "agent_steps_per_s": round((model.num_timesteps - steps_before) / max(elapsed, 1e-9), 1),
        **_release(out),
    }
    write_atomic(out / "train_summary.json", json.dumps(summary, indent=1))
    plot_training_curve(out)
    venv.close()
    eval_env.close()
    print(f"saved {out / 'model.zip'}: {summary}")
    return summary


RUN_MARKERS = ("config.json", "model.zip", "residual_config.json")


def check_output(run: RunConfig, schedule: dict[str, Any]) -> Path | None:
    """Refuse what would lose or mix up data; return the checkpoint to resume, if any.

    - ``out`` must not be a file, and a folder holding another run (``RUN_MARKERS``) is only
      written into with ``--resume`` (the same run) or ``--overwrite``;
    - a resumed checkpoint must exist, belong to the same algorithm, agent period, scope and
      action layout as the run's saved ``residual_config.json``, and be behind ``timesteps``.
    """
    from policies.residual_agent import CONFIG_FILE

    out = Path(run.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {out} exists and is not a folder")
    holds_run = out.is_dir() and any((out / name).exists() for name in RUN_MARKERS)
    if holds_run and not (run.resume or run.overwrite):
        raise ValueError(
            f"out {out} holds another run; pass --overwrite to replace it or --resume CHECKPOINT "
            "to continue it"
        )
    if not run.resume:
        return None
    checkpoint = Path(run.resume)
    if not checkpoint.is_file():
        raise ValueError(f"resume checkpoint {checkpoint} does not exist")
    saved_file = out / CONFIG_FILE
    if saved_file.is_file():
        saved = json.loads(saved_file.read_text())
        wanted = json.loads(json.dumps(schedule))  # tuples as lists, as saved
        for key in ("algo", "agent_period", "scope", "action"):
            if key in saved and saved[key] != wanted[key]:
                raise ValueError(
                    f"--resume: the run in {out} has {key}={saved[key]!r}, this command "
                    f"{key}={schedule[key]!r}"
                )
    steps = _checkpoint_steps(checkpoint)
    if steps is not None and steps >= run.timesteps:
        raise ValueError(
            f"--timesteps {run.timesteps} is not beyond the checkpoint's {steps} steps: nothing "
            "to train (and the run's newer model.zip would be replaced by an older one)"
        )
    _vecnormalize_for(checkpoint)  # its statistics must be there too
    return checkpoint


def _checkpoint_steps(checkpoint: Path) -> int | None:
    """The step count in a CheckpointCallback name (``ppo_1200000_steps.zip``), else None."""
    parts = checkpoint.stem.split("_")
    if len(parts) >= 3 and parts[-1] == "steps" and parts[-2].isdigit():
        return int(parts[-2])
    return None


def _save_interrupted(model: Any, venv: Any, out: Path) -> Path:
    folder = out / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{type(model).__name__.lower()}_{model.num_timesteps}_steps"
    model.save(str(folder / f"{name}.zip"))
    venv.save(
        str(folder / f"{type(model).__name__.lower()}_vecnormalize_{model.num_timesteps}_steps.pkl")
    )
    return folder / f"{name}.zip"


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half written)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _release(out: Path) -> dict[str, Any]:
    """Copy the model to release into ``model.zip`` + ``vecnormalize.pkl``; say which it is.

    The best EvalCallback checkpoint on the validation walls (with the VecNormalize statistics
    saved at that moment) if there is one, else the final model: PPO's policy is not monotone in
    training, and a late update can lose the stiffest walls (seen in a pilot at 300k steps).
    """
    import shutil

    from policies.residual_agent import VECNORMALIZE_FILE

    best, stats = out / "best" / "best_model.zip", out / "best" / "vecnormalize.pkl"
    if best.is_file() and stats.is_file():
        shutil.copyfile(best, out / "model.zip")
        shutil.copyfile(stats, out / VECNORMALIZE_FILE)
        data = np.load(out / "evaluations.npz")
        means = data["results"].mean(axis=1)
        k = int(np.argmax(means))
        return {
            "released": "best on the validation walls",
            "released_timesteps": int(data["timesteps"][k]),
            "released_validation_return": round(float(means[k]), 2),
        }
    shutil.copyfile(out / "final_model.zip", out / "model.zip")
    shutil.copyfile(out / "final_vecnormalize.pkl", out / VECNORMALIZE_FILE)
    return {"released": "final"}


def run_from_args(
    args: argparse.Namespace, command: str | None = None, prog: str = "forcetrack train"
) -> int:
    """Run what parsed ``add_arguments`` options ask for (for ``forcetrack train``).

    ``command`` is recorded in ``command.txt``; by default the process's own command line. A bad
    option or output folder is reported as ``prog: error: ...`` with exit status 2, before any
    file is written.
    """
    if args.check_gains:
        return 0 if check_gains(args.seed) else 1
    try:
        run = run_config(args)
        check_output(run, _schedule_record(run))
    except ValueError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2
    if command is None:
        command = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    train(run, command)
    return 0


def build_parser(prog: str = "python -m train.train_residual") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    return add_arguments(parser)


def main(argv: Sequence[str] | None = None, prog: str = "python -m train.train_residual") -> int:
    """``python -m train.train_residual [options]``; ``prog`` is the command name recorded."""
    args = build_parser(prog).parse_args(argv)
    argv_list = list(sys.argv[1:] if argv is None else argv)
    return run_from_args(args, shlex.join([*shlex.split(prog), *argv_list]), prog)


if __name__ == "__main__":
    sys.exit(main())
