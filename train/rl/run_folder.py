"""A training run's folder: what it holds, what may be written into it, what is released.

A run's ``--out`` holds ``model.zip`` and ``vecnormalize.pkl`` (the released agent: the best
model on the validation set with the observation statistics of that moment, else the final
one), ``final_model.zip``/``final_vecnormalize.pkl``, ``residual_config.json`` (the agent's
schedule, read by ``policies.residual.agent.ResidualANNPFTICPolicy``), ``command.txt`` (the exact
command, the git commit and versions), ``config.json``, ``checkpoints/`` and the training
curve's sources.

- ``check_output``: refuse, before any file is written, what would lose or mix up data (another
  run's folder without ``--overwrite``, a checkpoint of another schedule, nothing to train);
- ``schedule_record``, ``provenance``: what ``residual_config.json`` and ``command.txt`` hold;
- ``vecnormalize_for``, ``checkpoint_steps``, ``save_interrupted``: checkpoints and their
  statistics, by ``CheckpointCallback``'s names;
- ``release``: copy the model to release into ``model.zip`` + ``vecnormalize.pkl``.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from policies.residual.agent import CONFIG_FILE, VECNORMALIZE_FILE
from train.rl.config import RunConfig

RUN_MARKERS = ("config.json", "model.zip", CONFIG_FILE)
_REPO = Path(__file__).resolve().parents[2]  # git runs here: Ray trials run in their own cwd


def provenance(command: str) -> str:
    """``command.txt``: ``command``, then the git commit (and whether the tree was dirty), the
    versions of Python, Gymnasium, stable-baselines3 and torch, and the CPU torch ran on."""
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
    # torch picks its float32 kernels by CPU, so an agent is bit-reproducible only on the same
    # kernel family (an AVX2 and an AVX-512 machine train and score different last bits).
    lines.append(f"# torch cpu capability {torch.backends.cpu.get_cpu_capability()}, {_cpu_name()}")
    return "\n".join(lines) + "\n"


def _cpu_name() -> str:
    """The CPU's model name (Linux), else the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "cpu unknown"


def schedule_record(run: RunConfig) -> dict[str, Any]:
    """``residual_config.json``: what ``ResidualANNPFTICPolicy`` needs to run the agent."""
    from policies.residual.controller import ResidualController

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


def check_output(run: RunConfig, schedule: dict[str, Any]) -> Path | None:
    """Refuse what would lose or mix up data; return the checkpoint to resume, if any.

    - ``out`` must not be a file, and a folder holding another run (``RUN_MARKERS``) is only
      written into with ``--resume`` (the same run) or ``--overwrite``;
    - a resumed checkpoint must exist, belong to the same algorithm, agent period, scope and
      action layout as the run's saved ``residual_config.json``, and be behind ``timesteps``.
    """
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
    steps = checkpoint_steps(checkpoint)
    if steps is not None and steps >= run.timesteps:
        raise ValueError(
            f"--timesteps {run.timesteps} is not beyond the checkpoint's {steps} steps: nothing "
            "to train (and the run's newer model.zip would be replaced by an older one)"
        )
    vecnormalize_for(checkpoint)  # its statistics must be there too
    return checkpoint


def checkpoint_steps(checkpoint: Path) -> int | None:
    """The step count in a CheckpointCallback name (``ppo_1200000_steps.zip``), else None."""
    parts = checkpoint.stem.split("_")
    if len(parts) >= 3 and parts[-1] == "steps" and parts[-2].isdigit():
        return int(parts[-2])
    return None


def save_interrupted(model: Any, venv: Any, out: Path) -> Path:
    folder = out / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{type(model).__name__.lower()}_{model.num_timesteps}_steps"
    model.save(str(folder / f"{name}.zip"))
    venv.save(
        str(folder / f"{type(model).__name__.lower()}_vecnormalize_{model.num_timesteps}_steps.pkl")
    )
    return folder / f"{name}.zip"


def release(out: Path) -> dict[str, Any]:
    """Copy the model to release into ``model.zip`` + ``vecnormalize.pkl``; say which it is.

    The best EvalCallback checkpoint on the validation walls (with the VecNormalize statistics
    saved at that moment) if there is one, else the final model: PPO's policy is not monotone in
    training, and a late update can lose the stiffest walls (seen in a pilot at 300k steps).
    """
    import shutil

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


def vecnormalize_for(checkpoint: Path) -> Path:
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
