"""Train a residual agent on ``TwoLinkWallResidual-v0`` (stable-baselines3), CleanRL-style.

    python -m train.rl.train_residual --algo ppo --timesteps 1200000 --out runs/ppo_s0  # ≈ 4 min
    python -m train.rl.train_residual --algo ppo --timesteps 1500000 --out runs/ppo_s0 \
        --resume runs/ppo_s0/checkpoints/ppo_1200000_steps.zip

The training loop and its command. The pieces, one module each: the options
(``train.rl.config``: a dataclass per algorithm, started from rl-baselines3-zoo's
continuous-control settings), the environments (``train.rl.venvs``), the model
(``train.rl.model``: the actor's mean layer zero-initialized, so training starts exactly at
a = 0), the callbacks (``train.rl.callbacks``), the run folder (``train.rl.run_folder``) and the
learning curve (``train.rl.training_curve``); the gain box's stability check is
``train.rl.gain_box``.
``--out`` receives:

- ``model.zip`` and ``vecnormalize.pkl`` (the observation statistics, needed to run the agent):
  the EvalCallback's best model on the validation set (``train.splits.VALIDATION``), with the
  statistics of that moment; ``final_model.zip``/``final_vecnormalize.pkl`` are the last ones;
- ``residual_config.json`` (agent period, scope, gain bounds, observation layout, algorithm) read
  by ``policies.residual.agent.ResidualANNPFTICPolicy``;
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
import json
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from policies.residual.agent import CONFIG_FILE
from train.dataclass_cli import add_dataclass_arguments, from_namespace
from train.jobs import write_atomic
from train.rl.config import RunConfig, algo_config, parse_overrides
from train.rl.model import build_model, load_for_resume
from train.rl.run_folder import (
    check_output,
    provenance,
    release,
    save_interrupted,
    schedule_record,
)
from train.rl.training_curve import plot_training_curve
from train.rl.venvs import make_envs
from train.splits import VALIDATION, VALIDATION_SEED_BASE


# ------------------------------------------------------------------------------------- command
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The training options (of ``python -m train.rl.train_residual`` and ``forcetrack train``)."""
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


def run_config(args: argparse.Namespace) -> RunConfig:
    """A validated ``RunConfig`` from parsed arguments."""
    return from_namespace(RunConfig, args, hyperparameters=parse_overrides(args.hp))


# ------------------------------------------------------------------------------- training loop
def _make_callbacks(
    run: RunConfig, n_envs: int, venv: Any, eval_env: Any, start_steps: int = 0
) -> list:
    """Validation (with the best model's VecNormalize), checkpoints, failure rates."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    from train.rl.callbacks import FailureRateLogger, SaveVecNormalizeOnBest, ValidationEvalCallback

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


def train(run: RunConfig, command: str) -> dict[str, Any]:
    """Train (or resume) one agent and write every artefact into ``run.out``."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    hp = algo_config(run.algo, run.hyperparameters)
    out = Path(run.out)
    schedule = schedule_record(run)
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
        model, venv = load_for_resume(run, checkpoint, venv)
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
        saved = save_interrupted(model, venv, out)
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
        **release(out),
    }
    write_atomic(out / "train_summary.json", json.dumps(summary, indent=1))
    plot_training_curve(out)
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
        from train.rl.gain_box import check_gains

        return 0 if check_gains(args.seed) else 1
    try:
        run = run_config(args)
        check_output(run, schedule_record(run))
    except ValueError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2
    if command is None:
        command = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    train(run, command)
    return 0


def build_parser(prog: str = "python -m train.rl.train_residual") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    return add_arguments(parser)


def main(argv: Sequence[str] | None = None, prog: str = "python -m train.rl.train_residual") -> int:
    """``python -m train.rl.train_residual [options]``; ``prog`` is the command name recorded."""
    args = build_parser(prog).parse_args(argv)
    argv_list = list(sys.argv[1:] if argv is None else argv)
    return run_from_args(args, shlex.join([*shlex.split(prog), *argv_list]), prog)


if __name__ == "__main__":
    sys.exit(main())
