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
resumes from its last checkpoint (``train.rl.train_residual``'s ``--resume``), so at most
``checkpoint_freq`` steps are redone.

**Results**: ``seeds`` gathers every seed's ``train_summary.json``, validation score and curve
into ``--out`` (default ``runs/residual_study``; ``results/residual_study`` is written only when
named); ``baseline`` writes the best constant gains to ``--out`` (default
``runs/annpftic_tuned.json``). The test set is not evaluated here (``python -m train.study``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from train.distributed import init_ray


# ------------------------------------------------------------------------------- trainables
def seed_trial(config: dict[str, Any]) -> None:
    """One PPO run (``train.rl.train_residual.train``) for ``config["seed"]``, resumed if
    interrupted."""
    from ray import tune

    from train.rl.config import EnvConfig, RunConfig
    from train.rl.train_residual import train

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
    (out / "validation.json").write_text(json.dumps(score, indent=1))
    tune.report({**summary, **{f"validation_{k}": v for k, v in score.items()}})


def baseline_trial(config: dict[str, Any]) -> None:
    """One Optuna-suggested constant gain set, scored on the tuning sample."""
    from ray import tune

    from train.study.tune_baseline import action_of, objective

    tune.report({"cost": objective(action_of(config))})


def validation_score(model: Path) -> dict[str, Any]:
    """The released agent on the validation set (plain env, ``train.metrics``), as in the tests."""
    import numpy as np

    from train.evaluate import evaluate
    from train.splits import VALIDATION, VALIDATION_SEED_BASE

    runs = evaluate([str(model)], VALIDATION, seeds=1, workers=1, progress=False,
                    seed_base=VALIDATION_SEED_BASE)  # fmt: skip
    from train.metrics import failed

    return {
        "mean_rms_force_error_N": float(np.mean([r["rms_force_error_N"] for r in runs])),
        "failures": int(sum(failed(r) for r in runs)),
        "episodes": len(runs),
    }


def _latest_checkpoint(out: Path) -> Path | None:
    from train.rl.run_folder import checkpoint_steps

    found = [
        (steps, path)
        for path in (out / "checkpoints").glob("*_steps.zip")
        if (steps := checkpoint_steps(path)) is not None
    ]
    return max(found)[1] if found else None


# ------------------------------------------------------------------------------- the sweeps
def _tuner(trainable: Any, path: Path, make: Any) -> Any:
    """Restore the experiment at ``path`` if there is one, else build it with ``make()``."""
    from ray import tune

    if tune.Tuner.can_restore(str(path)):
        print(f"resuming the experiment in {path}")
        return tune.Tuner.restore(str(path), trainable=trainable, resume_errored=True)
    return make()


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
            run_config=tune.RunConfig(name=args.name, storage_path=str(storage), verbose=1),
        )

    results = _tuner(trainable, storage / args.name, make).fit()
    rows = [
        r.metrics for r in results if r.metrics and "validation_mean_rms_force_error_N" in r.metrics
    ]
    return gather_seeds(runs_root, Path(args.out), sorted(args.seeds), len(rows))


def gather_seeds(runs_root: Path, out: Path, seeds: Sequence[int], finished: int) -> dict[str, Any]:
    """Per-seed summaries, validation scores and curves into ``out`` (small files only)."""
    out.mkdir(parents=True, exist_ok=True)
    per_seed = {}
    for seed in seeds:
        folder = runs_root / f"seed_{seed}"
        if not (folder / "validation.json").is_file():
            continue
        record = {
            "train_summary": json.loads((folder / "train_summary.json").read_text()),
            "validation": json.loads((folder / "validation.json").read_text()),
        }
        per_seed[str(seed)] = record
        target = out / f"seed_{seed}"
        target.mkdir(exist_ok=True)
        for name in ("evaluations.npz", "training_curve.png", "train_summary.json",
                     "validation.json", "config.json", "residual_config.json"):  # fmt: skip
            if (folder / name).is_file():
                shutil.copyfile(folder / name, target / name)
    payload = {"runs_root": str(runs_root), "finished": finished, "seeds": per_seed}
    from train.jobs import write_atomic

    write_atomic(out / "seeds.json", json.dumps(payload, indent=1) + "\n")
    print(f"gathered {len(per_seed)} seeds into {out}")
    return payload


def sweep_baseline(args: argparse.Namespace) -> dict[str, Any]:
    import optuna
    from ray import tune
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    from train.study.tune_baseline import (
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
            run_config=tune.RunConfig(name=args.name, storage_path=str(storage), verbose=1),
        )

    results = _tuner(trainable, storage / args.name, make).fit()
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
    from train.rl.config import parse_overrides

    return next(iter(parse_overrides([item]).items()))


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("what", choices=("seeds", "baseline"), help="which sweep")
    parser.add_argument(
        "--address", default=None, help="a running Ray cluster to join (default: a local Ray)"
    )
    parser.add_argument("--num-cpus", type=int, default=None,
                        help="CPUs of the local Ray (default: all cores)")  # fmt: skip
    parser.add_argument("--storage", default="runs/ray", help="Ray Tune storage path")
    parser.add_argument("--name", default=None, help="experiment name (default: study/baseline)")
    parser.add_argument("--out", default=None, help="where to gather the results")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--timesteps", type=int, default=1_200_000, help="per seed")
    parser.add_argument("--eval-freq", type=int, default=50_000)
    parser.add_argument("--checkpoint-freq", type=int, default=100_000)
    parser.add_argument("--hp", type=_hp, action="append", default=[], metavar="KEY=VALUE",
                        help="a PPO hyperparameter override for every seed")  # fmt: skip
    parser.add_argument("--base", choices=("tuned", "plain", "robust"), default="tuned",
                        help="seeds: a = 0 is annpftic-tuned, plain ANNPFTIC or "
                        "annpftic-robust")  # fmt: skip
    parser.add_argument("--distribution", choices=("broad", "suite"), default="broad",
                        help="seeds: the training distribution")  # fmt: skip
    parser.add_argument("--trials", type=int, default=96, help="baseline: Optuna trials")
    parser.add_argument("--seed", type=int, default=0, help="baseline: sampler seed")
    return parser


def run(args: argparse.Namespace) -> int:
    import ray

    if args.timesteps < 1 or args.trials < 1 or (args.num_cpus is not None and args.num_cpus < 1):
        print("forcetrack sweep: error: --timesteps, --trials and --num-cpus must be positive",
              file=sys.stderr)  # fmt: skip
        return 2
    args.name = args.name or ("study" if args.what == "seeds" else "baseline")
    args.out = args.out or (
        "runs/residual_study" if args.what == "seeds" else "runs/annpftic_tuned.json"
    )
    init_ray(args.address, args.num_cpus)
    try:
        (sweep_seeds if args.what == "seeds" else sweep_baseline)(args)
    finally:
        ray.shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from train.jobs import HelpFormatter

    parser = argparse.ArgumentParser(
        prog="python -m train.study.sweep", description=__doc__, formatter_class=HelpFormatter
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
