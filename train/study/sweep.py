"""``forcetrack sweep``: the residual-RL study's runs as Ray Tune trials, local or on a cluster.

    forcetrack sweep seeds --seeds 0 1 2 3 4          # one PPO run per seed (train.rl)
    forcetrack sweep baseline --trials 96             # annpftic-tuned's Optuna search
    forcetrack sweep seeds --address ray://head:10001 # join an existing Ray cluster

Local mode (default) starts a Ray on this machine with ``--num-cpus`` CPUs (all cores) and one
CPU per trial; each trial's numba and torch run single-threaded, so N cores run N trials.
``--address`` connects to a running cluster instead (``ray start --head`` on the head node,
``ray start --address=...`` on the others; then every node needs this package installed and the
storage path reachable). Trials write into ``--storage``/``--name`` (default ``runs/ray/...``).

**Resumable**: running the same command again after an interruption restores the experiment
(``Tuner.restore``): finished trials are kept, unfinished ones continue — a seed's PPO run
resumes from its last checkpoint that loads (``train.rl.train_residual``'s ``--resume``), so at
most ``checkpoint_freq`` steps are redone. A restore with other options than the stored ones
(``<storage>/<name>/forcetrack_sweep.json``) is refused, naming the option: use another
``--name``.

**All or nothing**: every option is checked before Ray starts; a sweep with a failed, missing or
interrupted trial exits non-zero and leaves ``--out`` as it was; a results file is never
replaced by one with fewer results.

**Console**: one line per started and per finished trial, and one every 30 s while trials run
(the trials' own output stays in their folders); a failed trial is one ``error:`` line at the
end (its traceback stays in the trial's ``error.txt`` under ``--storage``), never Tune's own
tables.

**Results**: ``seeds`` gathers every seed's ``train_summary.json``, validation score and curve
into ``--out`` (default ``runs/residual_study``; ``results/residual_study`` is written only when
named); ``baseline`` writes the best constant gains to ``--out`` (default
``runs/annpftic_tuned.json``). The test set is not evaluated here (``python -m
forcetrack.train.study``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import re
import shutil
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from forcetrack.train.distributed import init_ray


# ------------------------------------------------------------------------------- trainables
def seed_trial(config: dict[str, Any]) -> None:
    """One PPO run (``train.rl.train_residual.train``) for ``config["seed"]``, resumed if
    interrupted."""
    from ray import tune

    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.train_residual import train

    out = Path(config["runs_root"]) / f"seed_{config['seed']}"
    resume = _latest_checkpoint(out)
    if resume is not None and (out / "train_summary.json").is_file():
        resume = None  # finished: train again from scratch only if asked (fresh experiment)
    run = RunConfig(
        algo=config.get("algo", "ppo"),
        timesteps=int(config["timesteps"]),
        seed=int(config["seed"]),
        out=str(out),
        overwrite=True,  # the trial owns its folder
        eval_freq=int(config.get("eval_freq", 50_000)),
        checkpoint_freq=int(config.get("checkpoint_freq", 100_000)),
        resume=str(resume) if resume else None,
        progress_bar=False,
        hyperparameters=dict(config.get("hyperparameters", {})),
        env=EnvConfig(**config.get("env", {})),
    )
    summary = train(run, f"forcetrack sweep seeds (seed {run.seed})")
    score = validation_score(out / "model.zip")
    from forcetrack.train.jobs import write_atomic

    write_atomic(out / "validation.json", json.dumps(score, indent=1))
    tune.report({**summary, **{f"validation_{k}": v for k, v in score.items()}})


def baseline_trial(config: dict[str, Any]) -> None:
    """One Optuna-suggested constant gain set, scored on the tuning sample."""
    from ray import tune

    from forcetrack.train.study.tune_baseline import action_of, objective

    tune.report({"cost": objective(action_of(config))})


def validation_score(model: Path) -> dict[str, Any]:
    """The released agent on the validation set (plain env, ``train.metrics``), as in the tests."""
    import numpy as np

    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.splits import VALIDATION, VALIDATION_SEED_BASE

    runs = evaluate([str(model)], VALIDATION, seeds=1, workers=1, progress=False,
                    seed_base=VALIDATION_SEED_BASE)  # fmt: skip
    from forcetrack.train.metrics import failed

    return {
        "mean_rms_force_error_N": float(np.mean([r["rms_force_error_N"] for r in runs])),
        "failures": int(sum(failed(r) for r in runs)),
        "episodes": len(runs),
    }


def _latest_checkpoint(out: Path) -> Path | None:
    """The newest checkpoint that loads; a damaged newer one (a kill mid-save) is reported and
    skipped, never blocking the seed."""
    from forcetrack.train.rl.run_folder import latest_checkpoint

    path, skipped = latest_checkpoint(out)
    for problem in skipped:
        print(f"skipping a checkpoint that does not load: {problem}", flush=True)
    return path


# ------------------------------------------------------------------------------- the sweeps
OPTIONS_FILE = "forcetrack_sweep.json"


def _tuner(trainable: Any, path: Path, make: Any, options: dict[str, Any]) -> Any:
    """Restore the experiment at ``path`` if there is one (its stored ``options`` must be
    these), else build it with ``make()`` and store the options."""
    from ray import tune

    from forcetrack.train.jobs import write_atomic

    stored_file = path / OPTIONS_FILE
    if tune.Tuner.can_restore(str(path)):
        stored = json.loads(stored_file.read_text()) if stored_file.is_file() else None
        if stored is None:
            raise ValueError(
                f"--name: {path} holds an experiment without its options ({OPTIONS_FILE}); "
                "choose another --name"
            )
        for key in sorted(set(stored) | set(options)):
            if stored.get(key) != options.get(key):
                raise ValueError(
                    f"--{key.replace('_', '-')}: the experiment in {path} was run with "
                    f"{stored.get(key)!r}, this command gives {options.get(key)!r}; rerun it "
                    "with the same options to resume, or choose another --name"
                )
        print(f"resuming the experiment in {path}")
        return tune.Tuner.restore(str(path), trainable=trainable, resume_errored=True)
    path.mkdir(parents=True, exist_ok=True)
    write_atomic(stored_file, json.dumps(options, indent=1) + "\n")
    return make()


def _options(args: argparse.Namespace, keys: Sequence[str]) -> dict[str, Any]:
    """The options that define an experiment, as JSON values."""
    return json.loads(json.dumps({key: getattr(args, key) for key in keys}, default=str))


def _check_complete(results: Any, expected: int, what: str) -> None:
    """Every trial finished and reported: else ``SweepIncompleteError`` naming the failures."""
    errors = [r for r in results if r.error is not None]
    done = [r for r in results if r.error is None and r.metrics]
    if errors or len(done) < expected:
        lines = [f"{len(done)} of {expected} {what} finished"]
        for r in errors[:5]:
            message = str(r.error).strip().splitlines()
            lines.append(f"trial {r.config.get('seed', '')}: {message[-1] if message else r.error}")
        raise SweepIncompleteError("; ".join(lines) + "; --out is unchanged (rerun to resume)")


class SweepIncompleteError(RuntimeError):
    """A sweep that did not finish every trial: nothing is gathered."""


def _run_config(name: str, storage: Path, trials: int) -> Any:
    """Tune's console output off (``verbose=0``: no tables, no error tables); our own lines
    instead (``_progress_callback``)."""
    from ray import tune

    return tune.RunConfig(
        name=name, storage_path=str(storage), verbose=0, callbacks=[_progress_callback(trials)]
    )


# Seconds between the sweep's "still running" lines while no trial finishes (a trial compiles its
# kernels for ~1-2 min in a fresh worker, then a PPO seed trains for minutes).
HEARTBEAT_S = 30.0


def _progress_callback(total: int) -> Any:
    """A Tune callback that prints a line when a trial starts and when it finishes, and every
    ``HEARTBEAT_S`` while trials run (failures are reported once, at the end, by
    ``_check_complete``): the workers' own output does not reach the console."""
    import time

    from ray.tune import Callback

    class _Progress(Callback):
        def __init__(self) -> None:
            self.started = self.done = 0
            self.start = self.last = time.monotonic()

        def _say(self, text: str) -> None:
            self.last = time.monotonic()
            elapsed = self.last - self.start
            print(f"forcetrack sweep: {text} ({elapsed:.0f} s)", flush=True)

        # Tune passes these by keyword.
        def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.started += 1
            first = " (a fresh worker compiles the kernels first)" if self.started == 1 else ""
            self._say(f"trial {self.started} of {total} started{first}")

        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.done += 1
            self._say(f"trial {self.done} of {total} finished")

        def on_step_end(self, iteration: int, trials: list, **info: Any) -> None:
            if time.monotonic() - self.last >= HEARTBEAT_S:
                running = sum(t.status == "RUNNING" for t in trials)
                self._say(f"{running} trial(s) running, {self.done} of {total} finished")

    return _Progress()


@contextlib.contextmanager
def quiet_tune() -> Iterator[None]:
    """Tune's console output off while inside: its loggers (a failed trial logs its whole
    traceback, ``Trial task failed …``, then ``Trials did not complete``) and its new output
    engine, which prints the experiment's header and each error even at ``verbose=0`` (Ray
    2.61); the legacy engine at ``verbose=0`` prints nothing. The sweep's own ``error:`` line
    says it once."""
    tune_logger = logging.getLogger("ray.tune")
    previous = tune_logger.level, os.environ.get(NEW_OUTPUT)
    tune_logger.setLevel(logging.CRITICAL + 1)
    os.environ[NEW_OUTPUT] = "0"
    try:
        yield
    finally:
        tune_logger.setLevel(previous[0])
        if previous[1] is None:
            os.environ.pop(NEW_OUTPUT, None)
        else:
            os.environ[NEW_OUTPUT] = previous[1]


NEW_OUTPUT = "RAY_AIR_NEW_OUTPUT"  # read by Tune at each run (ray.tune.experimental.output)


def sweep_seeds(args: argparse.Namespace) -> dict[str, Any]:
    from ray import tune

    storage = Path(args.storage).resolve()
    runs_root = storage / args.name / "runs"
    trainable = tune.with_resources(seed_trial, {"cpu": 1})
    param_space = {
        "seed": tune.grid_search(list(args.seeds)),
        "timesteps": args.timesteps,
        "runs_root": str(runs_root),
        "eval_freq": args.eval_freq,
        "checkpoint_freq": args.checkpoint_freq,
        "hyperparameters": dict(args.hp),
        "env": {"base": args.base, "distribution": args.distribution},
    }

    def make() -> Any:
        return tune.Tuner(
            trainable,
            param_space=param_space,
            run_config=_run_config(args.name, storage, len(args.seeds)),
        )

    options = _options(args, ("seeds", "timesteps", "eval_freq", "checkpoint_freq", "hp", "base",
                              "distribution"))  # fmt: skip
    results = _tuner(trainable, storage / args.name, make, options).fit()
    _check_complete(results, len(args.seeds), "seeds")
    rows = [
        r.metrics for r in results if r.metrics and "validation_mean_rms_force_error_N" in r.metrics
    ]
    return gather_seeds(runs_root, Path(args.out), sorted(args.seeds), len(rows))


GATHERED = ("evaluations.npz", "training_curve.png", "train_summary.json", "validation.json",
            "config.json", "residual_config.json")  # fmt: skip


def gather_seeds(runs_root: Path, out: Path, seeds: Sequence[int], finished: int) -> dict[str, Any]:
    """Per-seed summaries, validation scores and curves into ``out`` (small files only), all
    together (``train.jobs.staged_output``); refused if a seed is unfinished or if ``out``'s
    ``seeds.json`` held a seed this one lacks."""
    from forcetrack.train.jobs import staged_output

    missing = [s for s in seeds if not (runs_root / f"seed_{s}" / "validation.json").is_file()]
    if missing:
        raise SweepIncompleteError(f"seeds {missing} have no validation.json; --out is unchanged")
    previous = out / "seeds.json"
    if previous.is_file():
        held = set(json.loads(previous.read_text()).get("seeds", {}))
        lost = sorted(held - {str(s) for s in seeds})
        if lost:
            raise ValueError(
                f"--out: {previous} holds seeds {lost} this sweep does not have; gather into "
                "another --out (a results file is never replaced by fewer results)"
            )
    per_seed = {}
    with staged_output(out, "sweep seeds") as stage:
        for seed in seeds:
            folder = runs_root / f"seed_{seed}"
            per_seed[str(seed)] = {
                "train_summary": json.loads((folder / "train_summary.json").read_text()),
                "validation": json.loads((folder / "validation.json").read_text()),
            }
            target = stage / f"seed_{seed}"
            target.mkdir()
            for name in GATHERED:
                if (folder / name).is_file():
                    shutil.copyfile(folder / name, target / name)
        payload = {"runs_root": str(runs_root), "finished": finished, "seeds": per_seed}
        (stage / "seeds.json").write_text(json.dumps(payload, indent=1) + "\n")
    print(f"gathered {len(per_seed)} seeds into {out}")
    return payload


def sweep_baseline(args: argparse.Namespace) -> dict[str, Any]:
    import optuna
    from ray import tune
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    from forcetrack.train.study.tune_baseline import (
        TuningResult,
        action_of,
        search_space,
        validation_key,
        validation_scores,
        write_result,
    )

    storage = Path(args.storage).resolve()
    trainable = tune.with_resources(baseline_trial, {"cpu": 1})
    space = {k: tune.uniform(*bounds) for k, bounds in search_space().items()}

    def make() -> Any:
        searcher = OptunaSearch(
            metric="cost", mode="min",
            sampler=optuna.samplers.TPESampler(seed=args.seed, multivariate=True),
            points_to_evaluate=[{k: 0.0 for k in space}],  # plain ANNPFTIC first
        )  # fmt: skip
        return tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                search_alg=ConcurrencyLimiter(searcher, max_concurrent=args.num_cpus or 2),
                num_samples=args.trials,
                reuse_actors=True,  # a trial is ~1 s of simulation: skip the actor start-up
            ),
            run_config=_run_config(args.name, storage, args.trials),
        )

    options = _options(args, ("trials", "seed"))
    results = _tuner(trainable, storage / args.name, make, options).fit()
    _check_complete(results, args.trials, "trials")
    done = [r for r in results if r.metrics and "cost" in r.metrics]
    history = tuple(float(r.metrics["cost"]) for r in done)
    wall = sum(float(r.metrics.get("time_total_s", 0.0)) for r in results if r.metrics)
    # One selection rule for every method: the final candidate is chosen on the validation set.
    actions = tuple(action_of(r.config) for r in done)
    scores = tuple(validation_scores(actions))
    chosen = min(range(len(done)), key=lambda k: validation_key(scores[k]))
    result = TuningResult(actions[chosen], history[chosen], len(history), history, wall,
                          actions, scores)  # fmt: skip
    payload = write_result(result, Path(args.out))
    print(json.dumps({k: payload[k] for k in ("factors", "training_cost_N", "validation")}))
    return payload


# ---------------------------------------------------------------------------------- command
def _hp(item: str) -> tuple[str, Any]:
    from forcetrack.train.rl.config import parse_overrides

    return next(iter(parse_overrides([item]).items()))


# The options of one sweep only, with their defaults: given to the other, they are refused.
ONLY_FOR = {
    "seeds": {"seeds": [0, 1, 2, 3, 4], "timesteps": 1_200_000, "eval_freq": 50_000,
              "checkpoint_freq": 100_000, "hp": [], "base": "tuned", "distribution": "broad"},
    "baseline": {"trials": 96, "seed": 0},
}  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("what", choices=("seeds", "baseline"), help="which sweep")
    parser.add_argument(
        "--address", default=None, help="a running Ray cluster to join (default: a local Ray)"
    )
    parser.add_argument("--num-cpus", type=int, default=None,
                        help="CPUs of the local Ray (default: all cores)")  # fmt: skip
    parser.add_argument("--storage", default="runs/ray", help="Ray Tune storage path")
    parser.add_argument("--name", default=None,
                        help="experiment name (default: study, or baseline)")  # fmt: skip
    parser.add_argument("--out", default=None,
                        help="where to gather the results (default: runs/residual_study for "
                        "seeds, runs/annpftic_tuned.json for baseline)")  # fmt: skip
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="seeds: one training run per seed (distinct, >= 0)")  # fmt: skip
    parser.add_argument("--timesteps", type=int, default=None, help="seeds: agent steps per seed")
    parser.add_argument("--eval-freq", type=int, default=None,
                        help="seeds: agent steps between validation evaluations")  # fmt: skip
    parser.add_argument("--checkpoint-freq", type=int, default=None,
                        help="seeds: agent steps between checkpoints")  # fmt: skip
    parser.add_argument("--hp", type=_hp, action="append", default=None, metavar="KEY=VALUE",
                        help="seeds: a PPO hyperparameter override for every seed")  # fmt: skip
    parser.add_argument("--base", choices=("tuned", "plain", "robust"), default=None,
                        help="seeds: a = 0 is annpftic-tuned, plain ANNPFTIC or "
                        "annpftic-robust")  # fmt: skip
    parser.add_argument("--distribution", choices=("broad", "suite"), default=None,
                        help="seeds: the training distribution")  # fmt: skip
    parser.add_argument("--trials", type=int, default=None, help="baseline: Optuna trials")
    parser.add_argument("--seed", type=int, default=None, help="baseline: the sampler's seed")
    # Given to the other sweep these are refused (``apply_defaults``): their default is shown.
    defaults = {name: value for options in ONLY_FOR.values() for name, value in options.items()}
    for action in parser._actions:
        if action.dest in defaults and defaults[action.dest] != []:
            action.help = f"{action.help} (default: {defaults[action.dest]})"
    return parser


_PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
# An experiment's name is a folder name inside --storage, and Ray's trial folders add their own
# to it: 100 characters stay well under a file system's 255 per name (300 gave a raw errno).
MAX_NAME_CHARS = 100


def apply_defaults(args: argparse.Namespace) -> None:
    """Refuse an option of the other sweep (it would be ignored), then fill in the defaults."""
    for what, options in ONLY_FOR.items():
        for name, default in options.items():
            if getattr(args, name) is None:
                setattr(args, name, default)
            elif what != args.what:
                raise ValueError(
                    f"--{name.replace('_', '-')} is an option of `sweep {what}`, not of "
                    f"`sweep {args.what}`"
                )
    args.name = args.name or ("study" if args.what == "seeds" else "baseline")
    if not _PLAIN_NAME.fullmatch(args.name) or len(args.name) > MAX_NAME_CHARS:
        shown = args.name if len(args.name) <= 60 else f"{args.name[:60]}… ({len(args.name)} chars)"
        raise ValueError(
            f"--name must be a plain name (letters, digits, '.', '_', '-'; no folder; at most "
            f"{MAX_NAME_CHARS} characters), got {shown!r}: the experiment is a folder inside "
            "--storage"
        )


def check_options(args: argparse.Namespace) -> None:
    """Every option, checked before Ray starts (``ValueError`` naming it)."""
    from forcetrack.train.jobs import check_out_dir, check_out_file, check_writable

    apply_defaults(args)
    for name in ("timesteps", "eval_freq", "checkpoint_freq", "trials", "num_cpus"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be a positive integer, got {value}")
    if args.what == "seeds":
        bad = [s for s in args.seeds if s < 0]
        if bad:
            raise ValueError(f"--seeds must be non-negative, got {bad}")
        twice = sorted({s for s in args.seeds if args.seeds.count(s) > 1})
        if twice:
            raise ValueError(f"--seeds: {twice} given more than once")
        _check_run_options(args)
    check_writable(Path(args.storage), option="--storage")
    if args.what == "seeds":
        check_out_dir(Path(args.out))
    else:
        from forcetrack.train.study.tune_baseline import is_tuned_gains_file

        check_out_file(Path(args.out), ours=is_tuned_gains_file)


def _check_run_options(args: argparse.Namespace) -> None:
    """The options every seed's ``RunConfig`` will get: hyperparameters, frequencies, memory."""
    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.run_folder import check_output, schedule_record

    run = RunConfig(
        timesteps=args.timesteps, eval_freq=args.eval_freq, checkpoint_freq=args.checkpoint_freq,
        out=str(Path(args.storage) / "unused-by-the-check"), hyperparameters=dict(args.hp),
        env=EnvConfig(base=args.base, distribution=args.distribution),
    )  # fmt: skip
    check_output(run, schedule_record(run))


def run(args: argparse.Namespace) -> int:
    import ray

    args.out = args.out or (
        "runs/residual_study" if args.what == "seeds" else "runs/annpftic_tuned.json"
    )
    check_options(args)
    init_ray(args.address, args.num_cpus)
    try:
        with quiet_tune():
            (sweep_seeds if args.what == "seeds" else sweep_baseline)(args)
    except SweepIncompleteError as problem:
        print(f"forcetrack sweep: error: {problem}", file=sys.stderr)
        return 1
    finally:
        ray.shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from forcetrack.train.jobs import HelpFormatter, run_cli

    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.study.sweep",
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    add_arguments(parser)
    return run_cli(parser, argv, run)


if __name__ == "__main__":
    sys.exit(main())
