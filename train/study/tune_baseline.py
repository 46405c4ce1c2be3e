"""``annpftic-tuned``: the best *constant* gain factors in the residual gain box, by Optuna.

    forcetrack sweep baseline --trials 96            # Optuna TPE trials as Ray Tune trials
    python -m forcetrack.train.study.tune_baseline --trials 96  # the same search, plain Optuna

The baseline a residual agent must beat. The agent may set the factors (B, K, K_p, K_i, K_d) of
ANNPFTIC's outer loop anew every 20 ms from what it observes; this baseline holds one set for
every wall. Both search the same box (``policies.residual.action.ResidualActionConfig``:
a ∈ [−1, 1]^5, g_i = r_i^{a_i}) and both are tuned on the training distribution only
(``train.splits``):

- **objective**: the mean, over ``EPISODES_PER_TRIAL`` = 48 fixed draws of the training
  distribution (seeds ``TUNING_SEED_BASE + k``), of the episode's RMS force error, a failed
  episode (``train.metrics.failed``) counting ``FAILURE_COST`` = 10 N — the study's headline
  metric, so the baseline is as strong as possible on what it is scored on;
- **search**: Optuna's multivariate TPE sampler, ``TRIALS`` = 96 trials seeded 0 (the first
  trial is a = 0, plain ANNPFTIC). Budget: 96 × 48 episodes × 10 s ≈ 46,000 s of simulated time,
  the same order as one RL run (1.2 M agent steps ≈ 7,700 episodes of ≈ 6.3 s);
- **validation**: the best factors on the validation set (``train.splits.VALIDATION``), next to
  plain ANNPFTIC; the test set is never looked at.

The result is data, ``results/annpftic_tuned.json`` (``forcetrack evaluate --policy
annpftic-tuned`` and ``train.registry.build_policy`` read it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.policies import ANNPFTICConfig, ANNPFTICPolicy, PIDImpedanceGains
from forcetrack.policies.residual.action import DEFAULT_ACTION, GAIN_NAMES, parse_residual_action
from forcetrack.train.jobs import check_out_file, write_atomic
from forcetrack.train.locations import TUNED_GAINS_FILE
from forcetrack.train.metrics import compute_metrics, failed
from forcetrack.train.rollout import rollout_batch
from forcetrack.train.scenarios import Scenario
from forcetrack.train.splits import TRAINING, TUNING_SEED_BASE, VALIDATION, VALIDATION_SEED_BASE

EPISODES_PER_TRIAL = 48
TRIALS = 96
FAILURE_COST = 10.0  # N: a failed episode costs more than any RMS error of a held contact
_BASE = PIDImpedanceGains()


def tuned_gains(action: Sequence[float]) -> PIDImpedanceGains:
    """§5's outer-loop gains times the factors of a residual action (the box's map)."""
    factors, _ = parse_residual_action(np.asarray(action, dtype=np.float64), DEFAULT_ACTION)
    values = {name: getattr(_BASE, name) * float(f) for name, f in zip(
        GAIN_NAMES, factors, strict=True)}  # fmt: skip
    return PIDImpedanceGains(M=_BASE.M, **values)


def constant_gain_policy(action: Sequence[float]) -> ANNPFTICPolicy:
    return ANNPFTICPolicy(ANNPFTICConfig(outer=tuned_gains(action)))


def tuning_sample(n: int = EPISODES_PER_TRIAL) -> list[tuple[dict[str, Any], dict[str, Any], int]]:
    """``n`` fixed training-distribution episodes as ``rollout_batch`` runs."""
    rng = np.random.default_rng(TUNING_SEED_BASE)
    return [({}, TRAINING.sample(rng), TUNING_SEED_BASE + k) for k in range(n)]


def episode_costs(
    policy: ANNPFTICPolicy, runs: Sequence[tuple[dict[str, Any], dict[str, Any], int]]
) -> list[dict[str, Any]]:
    """Metrics of each run (one batch), with ``cost`` = RMS force error or ``FAILURE_COST``."""
    scored = []
    for traj in rollout_batch(policy, runs):
        m = compute_metrics(traj)
        rms = m["rms_force_error_N"]
        bad = failed(m) or not math.isfinite(rms)
        scored.append({**m, "cost": FAILURE_COST if bad else min(rms, FAILURE_COST)})
    return scored


def objective(action: Sequence[float], runs: Sequence[Any] | None = None) -> float:
    """The tuning objective: mean episode cost of constant factors ``action`` (lower is better)."""
    costs = episode_costs(constant_gain_policy(action), runs or tuning_sample())
    return float(np.mean([c["cost"] for c in costs]))


def validation_report(action: Sequence[float], scenarios: Sequence[Scenario] = VALIDATION):
    runs = [(s.env_kwargs, s.options, VALIDATION_SEED_BASE) for s in scenarios]
    scored = episode_costs(constant_gain_policy(action), runs)
    return {
        "mean_rms_force_error_N": float(np.mean([c["rms_force_error_N"] for c in scored])),
        "mean_cost_N": float(np.mean([c["cost"] for c in scored])),
        "failures": int(sum(failed(c) for c in scored)),
        "episodes": len(scored),
    }


def validation_key(score: dict[str, Any]) -> tuple[int, float]:
    """The one selection rule of the study (RL seeds, checkpoints, this baseline's trials): fewest
    failed validation episodes, then the lowest mean RMS force error on them."""
    return int(score["failures"]), float(score["mean_rms_force_error_N"])


def validation_scores(
    actions: Sequence[Sequence[float]], scenarios: Sequence[Scenario] = VALIDATION
) -> list[dict[str, Any]]:
    """``validation_report`` of many constant factor sets, in batches of rows (one row per
    (factor set, scenario)): each row runs ANNPFTIC with its factors from the first step, the
    same bits as ``constant_gain_policy`` (the factor multiplies §5's gain as ``tuned_gains``
    does; ``tests/test_study.py``)."""
    from forcetrack.policies.residual.batch_policy import ResidualBatchPolicy

    rows = [(k, s) for k in range(len(actions)) for s in scenarios]
    table = np.array([actions[k] for k, _ in rows], dtype=np.float64)
    scored: list[dict[str, Any]] = []
    for start in range(0, len(rows), VALIDATION_BATCH):
        chunk = rows[start : start + VALIDATION_BATCH]
        block = table[start : start + len(chunk)]
        policy = ResidualBatchPolicy(lambda f, r, b=block: b[r], 20, "always", DEFAULT_ACTION)
        runs = [(s.env_kwargs, s.options, VALIDATION_SEED_BASE) for _, s in chunk]
        for traj in rollout_batch(policy, runs):
            scored.append(compute_metrics(traj))
    reports = []
    n = len(scenarios)
    for k in range(len(actions)):
        mine = scored[k * n : (k + 1) * n]
        rms = [m["rms_force_error_N"] for m in mine]
        reports.append({
            "mean_rms_force_error_N": float(np.mean(rms)),
            "failures": int(sum(failed(m) for m in mine)),
            "episodes": n,
        })  # fmt: skip
    return reports


VALIDATION_BATCH = 128  # rows per vector run (memory: 10,000 steps × 22 floats a row)


@dataclass(frozen=True)
class TuningResult:
    action: tuple[float, ...]
    training_cost: float
    trials: int
    history: tuple[float, ...]  # objective of each trial, in order
    wall_time_s: float
    # Every trial's action, in order, and their validation scores (study v2: the final candidate
    # is the trial with the best ``validation_key``, not the best training cost).
    trial_actions: tuple[tuple[float, ...], ...] = ()
    trial_validation: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        factors, _ = parse_residual_action(np.asarray(self.action), DEFAULT_ACTION)
        gains = tuned_gains(self.action)
        selection: dict[str, Any] = {}
        if self.trial_actions:
            best = int(np.argmin(self.history))
            chosen = self.trial_actions.index(tuple(self.action))
            selection = {
                "selection": (
                    "the trial with the fewest validation failures, then the lowest mean RMS force "
                    "error on train.splits.VALIDATION (the study's one rule for every method)"
                ),
                "chosen_trial": chosen,
                "chosen_training_cost_N": self.history[chosen],
                "training_best_trial": best,
                "training_best_action": list(self.trial_actions[best]),
                "trial_actions": [list(a) for a in self.trial_actions],
                "trial_validation": list(self.trial_validation),
            }
        return {
            "method": "Optuna TPESampler(multivariate=True, seed=0) over a in [-1, 1]^5",
            "objective": (
                f"mean over {EPISODES_PER_TRIAL} training-distribution episodes of the RMS force "
                f"error, a failure counting {FAILURE_COST} N"
            ),
            **selection,
            "action": list(self.action),
            "factors": dict(zip(GAIN_NAMES, map(float, factors), strict=True)),
            "gains": {k: getattr(gains, k) for k in ("M", "B", "K", "Kp", "Ki", "Kd")},
            "training_cost_N": self.training_cost,
            "plain_annpftic_training_cost_N": objective([0.0] * len(GAIN_NAMES)),
            "trials": self.trials,
            "episodes_per_trial": EPISODES_PER_TRIAL,
            "wall_time_s": round(self.wall_time_s, 1),
            "validation": validation_report(self.action),
            "plain_annpftic_validation": validation_report([0.0] * 5),
        }


def search_space() -> dict[str, Any]:
    """One uniform dimension per gain factor's action entry (for Optuna and Ray Tune alike)."""
    return {f"a_{name}": (-1.0, 1.0) for name in GAIN_NAMES}


def action_of(params: dict[str, float]) -> tuple[float, ...]:
    return tuple(float(params[f"a_{name}"]) for name in GAIN_NAMES)


def tune_with_optuna(trials: int = TRIALS, seed: int = 0) -> TuningResult:
    """The search with plain Optuna in this process (Ray Tune runs the same trials: ``sweep``)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    runs = tuning_sample()
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial({f"a_{name}": 0.0 for name in GAIN_NAMES})  # plain ANNPFTIC first
    start = time.perf_counter()

    def run_trial(trial: Any) -> float:
        params = {k: trial.suggest_float(k, *bounds) for k, bounds in search_space().items()}
        return objective(action_of(params), runs)

    study.optimize(run_trial, n_trials=trials)
    actions = tuple(action_of(t.params) for t in study.trials)
    scores = tuple(validation_scores(actions))
    chosen = min(range(len(actions)), key=lambda k: validation_key(scores[k]))
    return TuningResult(
        actions[chosen],
        float(study.trials[chosen].value),
        trials,
        tuple(float(t.value) for t in study.trials),
        time.perf_counter() - start,
        actions,
        scores,
    )


def load_tuned_gains(path: str | Path = TUNED_GAINS_FILE) -> PIDImpedanceGains:
    """The committed gains of ``annpftic-tuned``; a clear error if the file is missing or bad."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        gains = data["gains"]
        return PIDImpedanceGains(**{k: float(gains[k]) for k in ("M", "B", "K", "Kp", "Ki", "Kd")})
    except FileNotFoundError:
        raise ValueError(
            f"{path} not found: run `forcetrack sweep baseline` (or python -m "
            "forcetrack.train.study.tune_baseline) to tune annpftic-tuned"
        ) from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} is not a tuned-gains file: {error}") from None


def is_tuned_gains_file(path: Path) -> bool:
    """Whether ``path`` holds a tuned-gains result (what ``write_result`` writes, never a
    symbolic link): the one kind of existing file the tuning may replace."""
    if Path(path).is_symlink():
        return False
    try:
        load_tuned_gains(path)
    except ValueError:
        return False
    return True


def load_tuned_factors(path: str | Path = TUNED_GAINS_FILE) -> tuple[float, ...]:
    """The tuned gains as factors of §5's (B, K, K_p, K_i, K_d): the residual box's center."""
    gains = load_tuned_gains(path)
    return tuple(getattr(gains, k) / getattr(_BASE, k) for k in GAIN_NAMES)


def write_result(result: TuningResult, out: Path) -> dict[str, Any]:
    payload = result.to_dict()
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(payload, indent=1) + "\n")
    return payload


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.study.tune_baseline",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--trials", type=int, default=TRIALS, help="Optuna trials")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed")
    parser.add_argument("--out", default="runs/annpftic_tuned.json", help="result file")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error(f"--trials must be positive, got {args.trials}")
    try:
        out = check_out_file(Path(args.out), ours=is_tuned_gains_file)
    except ValueError as error:
        parser.error(str(error))
    result = tune_with_optuna(args.trials, args.seed)
    payload = write_result(result, out)
    print(json.dumps({k: payload[k] for k in ("factors", "training_cost_N", "validation")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
