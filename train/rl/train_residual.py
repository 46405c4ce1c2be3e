"""Train a residual agent on ``forcetrack/TwoLinkWallResidual-v0`` (stable-baselines3).

    forcetrack train --algo ppo --timesteps 1200000 --out runs/ppo_s0  # about 4 min
    forcetrack train --algo ppo --timesteps 1500000 --out runs/ppo_s0
        --resume runs/ppo_s0/checkpoints/ppo_1200000_steps.zip

The training loop and its command. The pieces, one module each: the RL methods
(policies.residual.algorithms: one table, a hyperparameter dataclass per method, started from
rl-baselines3-zoo's continuous-control settings), the options (train.rl.config), the
environments (train.rl.venvs), the model (train.rl.model: the actor's mean layer
zero-initialized, so training starts exactly at a = 0), the callbacks (train.rl.callbacks), the
run folder (train.rl.run_folder) and the learning curve (train.rl.training_curve); the gain
box's stability check is train.rl.gain_box.
--out receives:

- model.zip and vecnormalize.npz (the observation statistics, needed to run the agent):
  the EvalCallback's best model on the validation set (train.splits.VALIDATION, or
  train.splits_v3.VALIDATION_V3 for --distribution v3), with the
  statistics of that moment; final_model.zip/final_vecnormalize.npz are the last ones;
- episode_sampler.json (--distribution v3): the training episodes' sampler as data
  (policies.residual.surfaces.SurfaceSampler.from_dict rebuilds it);
- residual_config.json (agent period, scope, gain bounds, observation layout, algorithm) read
  by policies.residual.agent.ResidualANNPFTICPolicy;
- command.txt (the exact command, the git commit and versions), config.json;
- evaluations.npz (EvalCallback on the validation set), training_curve.png,
  monitor/part<k>/ (episode returns, one part per run), checkpoints/ (written atomically),
  best/best_model.zip and tb/ (TensorBoard, with --tensorboard).

The training episodes are draws of train.splits.TRAINING (--distribution broad, the default), of
the first agent's distribution (suite) or of study v3's changing surfaces
(train.splits_v3.TRAINING_V3, v3: the residual env's episode sampler draws every episode). Seeds:
the training envs use TRAIN_SEED_BASE + 100*seed + i; the validation set runs as one native
vector env, re-seeded VALIDATION_SEED_BASE + k (v3: VALIDATION_V3_SEED_BASE + k) before every
evaluation. Nothing here looks at the test set.

A run writes only into a new or empty folder or over its own previous run (docs/output-folders.md):
a folder that holds another run is refused unless --overwrite (which first removes exactly the
files that run listed in .forcetrack-outputs.json) or --resume CHECKPOINT (that checkpoint's
run, in its folder, to its --timesteps unless given; its options must be the saved ones); a
folder holding files no job listed is refused. Options, hyperparameter ranges and the buffers'
memory are checked before any file is written; Ctrl-C or SIGTERM saves a checkpoint and prints
the command that continues the run.

Trust: no file of a run folder is unpickled (policies.residual.saved), but a model folder
decides what the arm does: treat one from elsewhere as you would its author's code.

Throughput (bench/bench_residual.py): PPO on the native vector env (64 sub-envs, one numba call
per agent step) runs at about 5,000-7,000 agent steps/s end to end on 2 cores, against about
1,000 with 2 Python envs in a DummyVecEnv (--vec-env dummy).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from forcetrack.policies.residual.agent import CONFIG_FILE
from forcetrack.policies.residual.algorithms import algorithm
from forcetrack.train.dataclass_cli import add_dataclass_arguments, from_namespace
from forcetrack.train.jobs import HelpFormatter, interruptible, lock_out_dir, write_atomic
from forcetrack.train.out_folder import recover
from forcetrack.train.rl.config import RunConfig, algo_config, parse_overrides
from forcetrack.train.rl.model import build_model, load_for_resume
from forcetrack.train.rl.run_folder import (
    SAMPLER_FILE,
    check_output,
    clear_run,
    provenance,
    record_run,
    release,
    resumed_run,
    save_interrupted,
    save_model,
    schedule_record,
)
from forcetrack.train.rl.run_journal import recover_run, start_listing
from forcetrack.train.rl.training_curve import plot_training_curve
from forcetrack.train.rl.venvs import make_envs, validation_set


# ------------------------------------------------------------------------------------- command
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The training options (of ``python -m forcetrack.train.rl.train_residual`` and
    ``forcetrack train``)."""
    add_dataclass_arguments(parser, RunConfig)
    # --resume continues the checkpoint's own run, so these two default to that run's values.
    for action in parser._actions:
        if action.dest in _RESUMED:
            action.help = f"{action.help} (default: {action.default}; with --resume, the run's)"
            action.default = None
    parser.add_argument(
        "--hp", action="append", default=[], metavar="KEY=VALUE",
        help="override a hyperparameter of the algorithm's dataclass, e.g. --hp learning_rate=1e-4",
    )  # fmt: skip
    parser.add_argument(
        "--check-gains", action="store_true",
        help="only run the stability check of the gain box (corners and switching) and exit",
    )  # fmt: skip
    return parser


_RESUMED = ("out", "timesteps")


def run_config(args: argparse.Namespace) -> RunConfig:
    """A validated ``RunConfig`` from parsed arguments. ``--resume CHECKPOINT`` continues *that*
    run: its folder and its total ``--timesteps``, unless given (a given ``--out`` must be the
    run's folder; a given ``--timesteps`` extends or shortens the run)."""
    given = {name: getattr(args, name, None) for name in _RESUMED}
    values = {name: value for name, value in given.items() if value is not None}
    found = resumed_run(Path(args.resume)) if args.resume else None
    if args.resume and found is None and given["out"] is None:
        raise ValueError(
            f"--resume: no config.json beside {args.resume} or one folder up; give --out, the "
            "run's folder"
        )
    if found is not None:
        folder, steps = found
        if given["out"] is not None and not _same_folder(Path(given["out"]), folder):
            raise ValueError(
                f"--resume: {args.resume} is a checkpoint of the run in {folder}, not of --out "
                f"{given['out']}; drop --out to continue that run"
            )
        values = {"out": str(folder), "timesteps": steps, **values}
    defaults = {f.name: f.default for f in fields(RunConfig) if f.name in _RESUMED}
    values = {**defaults, **values}
    return from_namespace(
        RunConfig, argparse.Namespace(**{**vars(args), **values}),
        hyperparameters=parse_overrides(args.hp),
        **{name: value for name, value in values.items() if name in _RESUMED},
    )  # fmt: skip


def _same_folder(a: Path, b: Path) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def resume_command(command: str, run: RunConfig, checkpoint: Path) -> str:
    """``command`` with ``--out``, ``--timesteps`` and ``--resume checkpoint`` in place of the
    options of the same name (and without ``--overwrite``): what continues this run."""
    words = shlex.split(command)
    kept: list[str] = []
    skip = False
    for word in words:
        if skip:
            skip = False
            continue
        name = word.split("=", 1)[0]
        if name in ("--out", "--timesteps", "--resume"):
            skip = "=" not in word
            continue
        if name not in ("--overwrite", "--no-overwrite"):
            kept.append(word)
    tail = ["--out", str(run.out), "--timesteps", str(run.timesteps), "--resume", str(checkpoint)]
    return shlex.join([*kept, *tail])


# ------------------------------------------------------------------------------- training loop
def _make_callbacks(
    run: RunConfig, n_envs: int, venv: Any, eval_env: Any, start_steps: int = 0
) -> list:
    """Validation (with the best model's VecNormalize), checkpoints, failure rates."""
    from forcetrack.train.rl.callbacks import (
        AtomicCheckpointCallback,
        FailureRateLogger,
        SaveBestWithStatistics,
        ValidationEvalCallback,
    )

    out = Path(run.out)
    per_env = max(1, run.eval_freq // n_envs)  # callbacks count calls = steps per env
    scenarios, seed_base = validation_set(run)
    return [
        ValidationEvalCallback(
            eval_env,
            seed=seed_base,
            resume_from=out / "evaluations.npz" if run.resume else None,
            start_steps=start_steps,
            callback_on_new_best=SaveBestWithStatistics(venv, out / "best" / "best_model.zip"),
            n_eval_episodes=len(scenarios),
            eval_freq=per_env,
            log_path=str(out),
            best_model_save_path=None,  # saved with its statistics by the callback above
            deterministic=True,
            verbose=1,
        ),
        AtomicCheckpointCallback(
            max(1, run.checkpoint_freq // n_envs), out / "checkpoints", prefix=run.algo
        ),
        FailureRateLogger(),
    ]


def train(run: RunConfig, command: str) -> dict[str, Any]:
    """Train (or resume) one agent and write every artefact into ``run.out``."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    hp = algo_config(run.algo, run.hyperparameters)
    out = Path(run.out)
    schedule = schedule_record(run)
    lock_out_dir(out)  # one job on a folder at a time
    recover(out)  # an interrupted commit of another job on this folder: completed, and said
    recover_run(out)  # a run killed before it listed its files: they are listed, and said
    checkpoint = check_output(run, schedule)  # everything is validated before a file is touched
    if checkpoint is None:
        removed = clear_run(out)  # --overwrite: the folder holds this run's files only
        if removed:
            print(f"--overwrite: removed the previous run's {len(removed)} files from {out}")
    before = start_listing(out)  # journal-first: a SIGKILL leaves what the next run lists
    rollout = algorithm(run.algo).rollout_steps(hp)
    if run.timesteps % rollout:
        total = -(-run.timesteps // rollout) * rollout
        print(f"note: SB3 trains whole rollouts of {rollout} agent steps: {total} steps for "
              f"--timesteps {run.timesteps}")  # fmt: skip
    torch.set_num_threads(run.torch_threads)
    set_random_seed(run.seed)
    # A resumed run appends its command: the artefacts came from both.
    previous = (
        (out / "command.txt").read_text() if run.resume and (out / "command.txt").is_file() else ""
    )
    venv, eval_env = make_envs(run, hp.n_envs, hp.norm_reward, hp.gamma)
    if checkpoint is not None:
        model, venv = load_for_resume(run, hp, checkpoint, venv)
        remaining = run.timesteps - model.num_timesteps
        print(f"resuming from {checkpoint} at {model.num_timesteps} steps; {remaining} to go")
    else:
        model = build_model(run, hp, venv)
        remaining = run.timesteps
    write_atomic(out / "command.txt", previous + provenance(command))
    write_atomic(
        out / "config.json",
        json.dumps({"run": asdict(run), "hyperparameters": asdict(hp)}, indent=1, default=str),
    )
    write_atomic(out / CONFIG_FILE, json.dumps(schedule, indent=1))
    sampler = run.env.env_kwargs().get("episode_sampler")
    if sampler is not None:  # the episodes' distribution as data (--distribution v3)
        write_atomic(out / SAMPLER_FILE, json.dumps(sampler.to_dict(), indent=1))
    record_run(out, before)  # listed at once: a killed run's next --overwrite removes these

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
        saved = save_interrupted(model, venv, out, run.algo)
        print(f"\ninterrupted at {model.num_timesteps} steps; saved {saved} and its "
              f"statistics next to it; continue with:\n  {resume_command(command, run, saved)}",
              flush=True)  # fmt: skip
        raise
    finally:
        record_run(out, before)
    elapsed = time.perf_counter() - start
    save_model(model, venv, out / "final_model.zip")
    summary = {
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(elapsed, 1),
        "agent_steps_per_s": round((model.num_timesteps - steps_before) / max(elapsed, 1e-9), 1),
        **release(out),
    }
    write_atomic(out / "train_summary.json", json.dumps(summary, indent=1))
    plot_training_curve(out)
    record_run(out, before, finished=True)
    venv.close()
    eval_env.close()
    print(f"saved {out / 'model.zip'}: {summary}")
    return summary


def run_from_args(
    args: argparse.Namespace, command: str | None = None, prog: str = "forcetrack train"
) -> int:
    """Run what parsed ``add_arguments`` options ask for (for ``forcetrack train``).

    ``command`` is recorded in ``command.txt``; by default the process's own command line. A bad
    option or output folder is reported as ``prog: error: ...`` with exit status 2, before any
    file is written.
    """
    if args.check_gains:
        from forcetrack.train.rl.gain_box import check_gains

        return 0 if check_gains(args.seed) else 1
    if command is None:
        command = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    try:
        run = run_config(args)
        recover_run(Path(run.out))  # a killed run's files listed first: checked as the run's
        check_output(run, schedule_record(run))
        with interruptible():
            train(run, command)
    except (ValueError, OSError) as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the checkpoint and how to resume were printed
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return 0


def build_parser(
    prog: str = "python -m forcetrack.train.rl.train_residual",
) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    return add_arguments(parser)


def main(
    argv: Sequence[str] | None = None, prog: str = "python -m forcetrack.train.rl.train_residual"
) -> int:
    """``python -m forcetrack.train.rl.train_residual [options]``; ``prog`` is the command name
    recorded."""
    args = build_parser(prog).parse_args(argv)
    argv_list = list(sys.argv[1:] if argv is None else argv)
    return run_from_args(args, shlex.join([*shlex.split(prog), *argv_list]), prog)


if __name__ == "__main__":
    sys.exit(main())
