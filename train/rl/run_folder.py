"""A training run's folder: what it holds, what may be written into it, what is released.

A run's ``--out`` holds ``model.zip`` and ``vecnormalize.npz`` (the released agent: the best
model on the validation set with the observation statistics of that moment, else the final
one), ``final_model.zip``/``final_vecnormalize.npz``, ``residual_config.json`` (the agent's
schedule, read by ``policies.residual.agent.ResidualANNPFTICPolicy``), ``command.txt`` (the exact
command, the git commit and versions), ``config.json``, ``checkpoints/`` and the training
curve's sources. Every model has its own statistics file, by name (``vecnormalize_for``); none
is a pickle (``policies.residual.saved``).

- ``check_output``: refuse, before any file is written, what would lose or mix up data (another
  run's folder without ``--overwrite``, a resume with other options than the run's, a checkpoint
  of another schedule or that does not load, nothing to train);
- ``clear_run``: ``--overwrite`` removes the previous run's files first (exactly those listed in
  ``.forcetrack-outputs.json``, after every check passed), so the folder holds only the new
  run's (and its release can only pick a model of its own run); ``record_run`` lists them;
- ``schedule_record``, ``provenance``: what ``residual_config.json`` and ``command.txt`` hold;
- ``save_checkpoint``, ``latest_checkpoint``, ``vecnormalize_for``, ``checkpoint_steps``:
  checkpoints, written atomically (statistics first, the model last, each through a rename),
  and the newest one that loads;
- ``release``: copy the model to release into ``model.zip`` + ``vecnormalize.npz``.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import shutil
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.policies.residual.agent import CONFIG_FILE, VECNORMALIZE_FILE
from forcetrack.policies.residual.saved import (
    model_data,
    read_normalization,
    save_normalization,
    temporary_beside,
)
from forcetrack.train.locations import source_checkout
from forcetrack.train.out_folder import (
    MANIFEST_FILE,
    check_owned,
    inside,
    read_json_record,
    read_manifest,
    stale_files,
    write_atomic,
)
from forcetrack.train.rl.config import RunConfig, algo_config, check_resources

RUN_MARKERS = ("config.json", "model.zip", CONFIG_FILE)
SAMPLER_FILE = "episode_sampler.json"  # the training episodes' sampler, where a run has one
# The files a training run writes at the top of its folder (older runs' pickles included), and
# its folders: none may be a symbolic link or a file the run did not write. What
# ``--overwrite`` removes is the manifest's list, never these names.
RUN_FILES = (
    *RUN_MARKERS, VECNORMALIZE_FILE, "final_model.zip", "final_vecnormalize.npz", "command.txt",
    "evaluations.npz", "training_curve.png", "train_summary.json", "validation.json",
    "vecnormalize.pkl", "final_vecnormalize.pkl", SAMPLER_FILE,
)  # fmt: skip
RUN_FOLDERS = ("best", "checkpoints", "monitor", "tb")
# Options a resumed run may change: how it runs, not what it trains.
RESUMABLE_CHANGES = frozenset(
    ("timesteps", "out", "resume", "overwrite", "tensorboard", "progress_bar", "torch_threads",
     "eval_freq", "checkpoint_freq", "vec_env")
)  # fmt: skip


def provenance(command: str) -> str:
    """``command.txt``: ``command``, then the git commit (and whether the tree was dirty), the
    versions of Python, Gymnasium, stable-baselines3 and torch, and the CPU torch ran on."""
    lines = [command, _git_line()]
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


def _git_line() -> str:
    """The commit (and whether the tree was dirty) of the checkout the package runs from. git
    runs there, not in the cwd (Ray trials run in their own); a wheel install has no checkout, and
    the folder around its site-packages may be another project's repository."""
    checkout = source_checkout()
    if checkout is None:
        return f"# git: no checkout (installed forcetrack {_version()})"
    try:
        run = {"capture_output": True, "text": True, "timeout": 10, "cwd": checkout}
        commit = subprocess.run(["git", "rev-parse", "HEAD"], check=True, **run).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], **run).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "# git: unavailable"
    return f"# git {commit}{' (with uncommitted changes)' if dirty else ''}"


def _version() -> str:
    """The installed distribution's version (a checkout run from ``PYTHONPATH`` has none)."""
    try:
        return importlib.metadata.version("forcetrack")
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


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
    from forcetrack.policies.residual.controller import ResidualController

    record = ResidualController(**_schedule(run)).to_dict()
    record["algo"] = run.algo
    return record


def _schedule(run: RunConfig) -> dict[str, Any]:
    kwargs = run.env.env_kwargs()
    return {
        "agent_period": kwargs["agent_period"],
        "scope": kwargs["scope"],
        "action_config": kwargs["action_config"],
        "controller_config": kwargs.get("controller_config"),
        "error_window": kwargs.get("error_window", 0),
    }


def check_output(run: RunConfig, schedule: dict[str, Any]) -> Path | None:
    """Refuse what would lose or mix up data; return the checkpoint to resume, if any.

    - ``out`` must not be a file, and a folder holding another run (``RUN_MARKERS``) is only
      written into with ``--resume`` (the same run) or ``--overwrite``;
    - a resumed checkpoint must exist and load, belong to the same algorithm, agent period,
      scope and action layout as the run's saved ``residual_config.json``, be behind
      ``timesteps``, and the run's other options (hyperparameters, seed, distribution, …: all but
      ``RESUMABLE_CHANGES``) must be the saved ``config.json``'s: the model was built with those.
    """
    out = Path(run.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {out} exists and is not a folder")
    from forcetrack.policies.residual.action import ResidualActionConfig

    action_dim = ResidualActionConfig.from_dict(schedule["action"]).dim
    check_resources(run, len(schedule["observation_fields"]), action_dim)
    manifest = _check_owned(out, bool(run.resume))
    holds_run = "train" in manifest or any((out / name).exists() for name in RUN_MARKERS)
    if holds_run and not (run.resume or run.overwrite):
        raise ValueError(
            f"out {out} holds another run; pass --overwrite to replace it or --resume CHECKPOINT "
            "to continue it"
        )
    _check_targets(out, manifest, replacing=bool(run.resume or run.overwrite))
    if not run.resume:  # a fresh run (or --overwrite) writes into its folders from scratch
        _check_run_folders(out, manifest, run.algo, legacy=bool(run.overwrite) and not manifest)
    if not run.resume:
        return None
    checkpoint = Path(run.resume)
    if not checkpoint.is_file():
        raise ValueError(f"resume checkpoint {checkpoint} does not exist")
    saved_file = out / CONFIG_FILE
    if saved_file.is_file():
        saved = _json_object(saved_file)
        wanted = json.loads(json.dumps(schedule))  # tuples as lists, as saved
        for key in ("algo", "agent_period", "scope", "action", "observation_fields"):
            if key in saved and saved[key] != wanted[key]:
                raise ValueError(
                    f"--resume: the run in {out} has {key}={saved[key]!r}, this command "
                    f"{key}={schedule[key]!r}"
                )
    _check_same_run(run, out / "config.json")
    steps = checkpoint_steps(checkpoint)
    if steps is not None and steps >= run.timesteps:
        raise ValueError(
            f"--timesteps {run.timesteps} is not beyond the checkpoint's {steps} steps: nothing "
            "to train (and the run's newer model.zip would be replaced by an older one)"
        )
    problem = checkpoint_problem(checkpoint)
    if problem:
        raise ValueError(f"--resume: {problem}")
    return checkpoint


def resumed_run(checkpoint: Path) -> tuple[Path, int] | None:
    """(the run folder, its total ``--timesteps``) of the run ``checkpoint`` belongs to: the
    folder holding ``config.json`` beside it or one up (``checkpoints/``, ``best/``); ``None``
    if there is none."""
    checkpoint = Path(checkpoint)
    for folder in (checkpoint.parent, checkpoint.parent.parent):
        config_file = folder / "config.json"
        if config_file.is_file():
            saved = _json_object(config_file)
            steps = (
                saved.get("run", {}).get("timesteps")
                if isinstance(saved.get("run"), dict)
                else None
            )
            if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
                raise ValueError(
                    f"--resume: {config_file} has no positive run.timesteps: not a run's "
                    "config, so the run cannot be continued"
                )
            return folder, steps
    return None


def _check_owned(out: Path, resuming: bool) -> dict[str, list[str]]:
    """``out``'s manifest; a folder holding files but none is refused (``check_owned``), except
    to resume a run written before manifests existed (resuming removes nothing)."""
    if resuming and out.is_dir() and read_manifest(out) is None:
        return {}
    return check_owned(out)


def _check_targets(out: Path, manifest: dict[str, list[str]], replacing: bool) -> None:
    """Every file and folder a run writes must be inside ``out`` (no symbolic link), and a file
    it would replace must be one a job listed (with ``--overwrite``/``--resume``, the run's)."""
    listed = {name for files in manifest.values() for name in files}
    for name in (*RUN_FILES, *RUN_FOLDERS):
        path = out / name
        if path.is_symlink() or (path.exists() and not inside(path, out)):
            raise ValueError(
                f"out: {path} is a symbolic link; a run writes only inside its own folder, "
                "nothing was changed"
            )
        if name in RUN_FOLDERS and path.exists() and not path.is_dir():
            raise ValueError(f"out: {path} is not a folder; nothing was changed")
        mine = name in listed or (replacing and not manifest)  # a run older than manifests
        if name in RUN_FILES and path.exists() and not mine:
            raise ValueError(
                f"out: {path} is not a file of a forcetrack run (no manifest lists it); it is not "
                "replaced: move it or choose another folder"
            )


def _check_run_folders(out: Path, manifest: dict[str, list[str]], algo: str, legacy: bool) -> None:
    """No file a job did not list sits where this run will write one (``would_write``): a
    checkpoint or best model of the same name would replace the user's file. Other files of the
    user's in the run's folders stay; a run written before manifests existed (``legacy``) is
    exempt."""
    listed = {name for files in manifest.values() for name in files}
    strays = [
        rel
        for name in RUN_FOLDERS
        if (out / name).is_dir() and not legacy
        for path in sorted((out / name).rglob("*"))
        if path.is_file()
        and (rel := path.relative_to(out).as_posix()) not in listed
        and would_write(rel, algo)
    ]
    if strays:
        shown = ", ".join(strays[:5]) + (f" and {len(strays) - 5} more" if len(strays) > 5 else "")
        raise ValueError(
            f"out: {out} holds files no forcetrack run listed where this run writes its own "
            f"({shown}); they are not replaced: move them or choose another folder"
        )


def would_write(rel: str, algo: str | None) -> bool:
    """Whether a run of ``algo`` (``None``: of any) may write the file ``rel`` of its folders:
    the best model and its statistics, a checkpoint (``<algo>_..._steps.zip|npz``), a monitor
    part (TensorBoard's event files carry a host and time in their names and never meet a
    user's)."""
    first, _, rest = rel.partition("/")
    if first == "best":
        return rest in ("best_model.zip", "vecnormalize.npz")
    if first == "checkpoints":
        prefix = f"{algo}_" if algo else ""
        ends = rest.endswith(("_steps.zip", "_steps.npz"))
        return rest.startswith(prefix) and "/" not in rest and ends
    return first == "monitor" and rest.startswith("part") and rest.endswith(".monitor.csv")


def a_run_path(rel: str) -> bool:
    """Whether a path relative to a run folder is one a run writes (what ``record_run`` may
    claim): a run file at the top, a name ``would_write`` gives in the run's folders (of any
    algorithm), or a TensorBoard event file under ``tb/``. A user's ``checkpoints/notes.txt``
    is not one: claimed, ``--overwrite`` would have removed it."""
    if rel.startswith("tb/"):
        return Path(rel).name.startswith("events.out.tfevents.")
    return rel in RUN_FILES or would_write(rel, None)


def _json_object(path: Path) -> dict[str, Any]:
    value = read_json_record(path)
    if not isinstance(value, dict):
        raise ValueError(f"{path} must hold a JSON object")
    return value


def _check_same_run(run: RunConfig, config_file: Path) -> None:
    """A resumed run's options must be those its model was built with (``config.json``): a
    folder without its ``run`` and ``hyperparameters`` blocks cannot be checked, so is refused."""
    if not config_file.is_file():
        raise ValueError(
            f"--resume: {config_file} does not exist: the run's options cannot be checked"
        )
    saved = _json_object(config_file)
    for block in ("run", "hyperparameters"):
        if not isinstance(saved.get(block), dict) or not saved[block]:
            raise ValueError(
                f"--resume: {config_file} has no {block!r} block: the run's options cannot be "
                "checked, so it cannot be continued"
            )
    now = json.loads(json.dumps(
        {"run": asdict(run), "hyperparameters": asdict(algo_config(run.algo, run.hyperparameters))},
        default=str,
    ))  # fmt: skip
    before_run = saved.get("run", {})
    for key, value in now["run"].items():
        if key in RESUMABLE_CHANGES or key == "hyperparameters" or key not in before_run:
            continue
        if before_run[key] != value:
            option = "--" + key.replace("_", "-")
            if key == "env" and isinstance(before_run[key], dict):
                changed = [k for k in value if before_run[key].get(k) != value[k]]
                option = "--" + (changed[0] if changed else key).replace("_", "-")
            raise ValueError(
                f"--resume: the run in {config_file.parent} was trained with {option} "
                f"{_shown(before_run[key], key)}, this command gives {_shown(value, key)}: "
                "resume with the run's options, or start a new run"
            )
    before_hp = saved.get("hyperparameters", {})
    for key, value in now["hyperparameters"].items():
        if key in before_hp and before_hp[key] != value:
            raise ValueError(
                f"--resume: the run in {config_file.parent} was trained with --hp {key}="
                f"{before_hp[key]!r}, this command gives {key}={value!r}: resume with the run's "
                "hyperparameters, or start a new run"
            )


def _shown(value: Any, key: str) -> str:
    return repr(value) if key != "env" else json.dumps(value)


def clear_run(out: Path) -> list[str]:
    """Remove the previous run's files from ``out``: exactly those its manifest lists (no
    folder is removed whole, no name matched); their names. Call after ``check_output``."""
    manifest = read_manifest(out) or {}
    removed = stale_files(out, manifest.pop("train", []), set())
    for rel in removed:
        (out / rel).unlink()
    for folder in sorted({(out / rel).parent for rel in removed}, key=lambda p: -len(p.parts)):
        while folder != out and folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()  # a folder the run made, now empty; one holding other files stays
            folder = folder.parent
    if removed:
        write_atomic(out / MANIFEST_FILE, json.dumps(manifest, indent=1) + "\n")
    return removed


def files_before(out: Path) -> dict[str, tuple[int, int]]:
    """Every plain file in ``out`` (relative path -> inode, modification time), our records and
    temporary files aside: what was there before a run started (``record_run``)."""
    found = {}
    for path in out.rglob("*") if out.is_dir() else ():
        rel = path.relative_to(out).as_posix()
        if path.is_file() and not path.is_symlink() and not rel.startswith(".") and "/." not in rel:
            status = path.stat()
            found[rel] = (status.st_ino, status.st_mtime_ns)
    return found


RUN_JOURNAL = ".forcetrack-train.json"  # a started run's files_before (train.rl.run_journal)


def record_run(out: Path, before: dict[str, tuple[int, int]], finished: bool = False) -> None:
    """List what this run wrote in ``out``'s manifest: the files that were not there, or not as
    they are now, when it started (``before``), with those of the run it resumed. A file it
    replaced that another job listed is now the run's. ``finished``: the run writes nothing
    more, its journal (``run_journal.start_listing``) goes."""
    manifest = read_manifest(out) or {}
    now = files_before(out)
    # Only the run's own names: a user's file edited or added meanwhile stays the user's.
    written = {rel for rel, stamp in now.items() if before.get(rel) != stamp and a_run_path(rel)}
    mine = {rel for rel in manifest.get("train", []) if rel in now} | written
    for job, files in manifest.items():
        if job != "train":
            manifest[job] = [f for f in files if f not in written]
    manifest["train"] = sorted(mine)
    write_atomic(out / MANIFEST_FILE, json.dumps(manifest, indent=1) + "\n")
    if finished:
        (out / RUN_JOURNAL).unlink(missing_ok=True)


def checkpoint_steps(checkpoint: Path) -> int | None:
    """The step count in a CheckpointCallback name (``ppo_1200000_steps.zip``), else None."""
    parts = checkpoint.stem.split("_")
    if len(parts) >= 3 and parts[-1] == "steps" and parts[-2].isdigit():
        return int(parts[-2])
    return None


def _companion(checkpoint: Path, kind: str) -> Path:
    """``<algo>_<kind>_<n>_steps.npz`` for ``<algo>_<n>_steps.zip``."""
    prefix, _, steps = checkpoint.stem.removesuffix("_steps").rpartition("_")
    return checkpoint.with_name(f"{prefix}_{kind}_{steps}_steps.npz")


def vecnormalize_for(model: Path) -> Path:
    """The statistics saved with ``model``, by name, never another model's:
    ``<algo>_<n>_steps.zip`` → ``<algo>_vecnormalize_<n>_steps.npz``; ``final_model.zip`` →
    ``final_vecnormalize.npz``; ``model.zip``/``best_model.zip`` → ``vecnormalize.npz`` beside it.
    """
    model = Path(model)
    if checkpoint_steps(model) is not None:
        candidate = _companion(model, "vecnormalize")
    elif model.name == "final_model.zip":
        candidate = model.with_name("final_vecnormalize.npz")
    else:
        candidate = model.with_name(VECNORMALIZE_FILE)
    if not candidate.is_file():
        raise ValueError(f"no VecNormalize statistics {candidate.name} next to {model}")
    return candidate


def replay_buffer_for(checkpoint: Path) -> Path | None:
    """The replay buffer saved with an off-policy checkpoint, if any."""
    if checkpoint_steps(checkpoint) is None:
        return None
    candidate = _companion(checkpoint, "replay_buffer")
    return candidate if candidate.is_file() else None


def checkpoint_problem(checkpoint: Path) -> str | None:
    """Why ``checkpoint`` (and its statistics) cannot be resumed from, or ``None`` if it can."""
    import zipfile

    try:
        model_data(checkpoint)
        with zipfile.ZipFile(checkpoint) as archive:
            broken = archive.testzip()  # every member's CRC: a truncated save fails here
        if broken is not None:
            return f"checkpoint {checkpoint} is damaged ({broken})"
        read_normalization(vecnormalize_for(checkpoint))
    except (ValueError, OSError, zipfile.BadZipFile) as error:
        return str(error)
    return None


def latest_checkpoint(out: Path) -> tuple[Path | None, list[str]]:
    """The newest checkpoint in ``out/checkpoints`` that loads, and why newer ones were skipped."""
    found = sorted(
        ((steps, path) for path in (out / "checkpoints").glob("*_steps.zip")
         if (steps := checkpoint_steps(path)) is not None),
        reverse=True,
    )  # fmt: skip
    skipped = []
    for _, path in found:
        problem = checkpoint_problem(path)
        if problem is None:
            return path, skipped
        skipped.append(problem)
    return None, skipped


def _save_model_atomic(model: Any, path: Path) -> None:
    handle, tmp = temporary_beside(path, ".zip")
    os.close(handle)
    try:
        model.save(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_checkpoint(model: Any, venv: Any, folder: Path, prefix: str) -> Path:
    """``<prefix>_<n>_steps.zip`` with its statistics (and replay buffer), each atomic; the
    model is written last, so a checkpoint that is there has its companions."""
    from forcetrack.policies.residual.saved import save_replay_buffer

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{prefix}_{model.num_timesteps}_steps.zip"
    save_normalization(venv, _companion(path, "vecnormalize"))
    if getattr(model, "replay_buffer", None) is not None:
        save_replay_buffer(model.replay_buffer, _companion(path, "replay_buffer"))
    _save_model_atomic(model, path)
    return path


def save_model(model: Any, venv: Any, path: Path) -> None:
    """A model and its statistics (``vecnormalize_for``'s name), statistics first, atomic."""
    path.parent.mkdir(parents=True, exist_ok=True)
    stats = path.with_name(
        "final_vecnormalize.npz" if path.name == "final_model.zip" else VECNORMALIZE_FILE
    )
    save_normalization(venv, stats)
    _save_model_atomic(model, path)


def save_interrupted(model: Any, venv: Any, out: Path, prefix: str) -> Path:
    return save_checkpoint(model, venv, out / "checkpoints", prefix)


def _copy_atomic(source: Path, target: Path) -> None:
    handle, tmp = temporary_beside(target)
    os.close(handle)
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def release(out: Path) -> dict[str, Any]:
    """Copy the model to release into ``model.zip`` + ``vecnormalize.npz``; say which it is.

    The best EvalCallback checkpoint on the validation walls (with the VecNormalize statistics
    saved at that moment) if there is one, else the final model: PPO's policy is not monotone in
    training, and a late update can lose the stiffest walls (seen in a pilot at 300k steps). The
    folder holds only this run's files (``clear_run``), so the best model is of this run.
    """
    best, stats = out / "best" / "best_model.zip", out / "best" / VECNORMALIZE_FILE
    if best.is_file() and stats.is_file() and (out / "evaluations.npz").is_file():
        _copy_atomic(stats, out / VECNORMALIZE_FILE)
        _copy_atomic(best, out / "model.zip")
        data = np.load(out / "evaluations.npz")
        means = data["results"].mean(axis=1)
        k = int(np.argmax(means))
        return {
            "released": "best on the validation walls",
            "released_timesteps": int(data["timesteps"][k]),
            "released_validation_return": round(float(means[k]), 2),
        }
    _copy_atomic(out / "final_vecnormalize.npz", out / VECNORMALIZE_FILE)
    _copy_atomic(out / "final_model.zip", out / "model.zip")
    return {"released": "final"}
