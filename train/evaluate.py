"""Score policies on the scenario suite: where does each controller hold, and where does it break?

    forcetrack evaluate --policy annpftic aftic annpftic-ee [mypkg.ctrl:MyPolicy] [model.zip] \\
        --suite default --seeds 5 --out runs/eval   # also: python -m forcetrack.train.evaluate

The output goes to ``runs/eval`` (ignored by git) unless ``--out`` says otherwise; the committed
evaluation is ``--out results/eval``. ``--out`` is checked before any rollout, the files are
written atomically, and a run that would not fit in memory is refused before it starts.

Every (policy, scenario, seed) is one episode scored by ``train.metrics`` — the same definitions
as ``forcetrack reproduce``. A classical policy's whole suite runs as one batch: one native vector
env (``gym.make_vec``, every row its own scenario and seed) and one batched controller
(``train.rollout.rollout_batch``, bit-identical to single rollouts); so does a residual agent's
(``train.agent_scoring``: its float64 forward pass on the whole batch); ``--backend processes``
runs single-env rollouts in worker processes (all cores by default). A progress bar counts the
rollouts.
Evaluation seeds are 1000, 1001, … so they never coincide with training seeds
(``train.rl.train_residual`` trains on seeds below 1000).

A model ``.zip`` runs with the files of its folder (``vecnormalize.npz``,
``residual_config.json``); nothing in them is unpickled, but a model folder decides what the arm
does: trust one from elsewhere as you would its author's code.

Writes into ``--out``: ``summary.md`` / ``summary.csv`` (mean ± std over seeds per policy and
scenario, plus failure counts), ``runs.json`` (every run's metrics), and ``vs_stiffness.png`` /
``vs_wall_offset.png`` (each metric against the sweep, one line per policy).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from forcetrack.envs.checks import check_positive_int
from forcetrack.train.agent_scoring import batch_policy, batchable
from forcetrack.train.jobs import (
    RUNS,
    HelpFormatter,
    available_memory,
    check_out_dir,
    out_path,
    positive_int,
    run_cli,
    staged_output,
)
from forcetrack.train.metrics import (
    FAILURE_FLAGS,
    compute_metrics,
    failed,
    peak_force_error_after_change,
)
from forcetrack.train.registry import build_policy, is_import_spec, is_model, is_privileged
from forcetrack.train.rollout import N_COLUMNS, BadActionError, Trajectory, rollout, rollout_batch
from forcetrack.train.scenarios import DEFAULT_SUITE, NOMINAL_SCENARIOS, SUITES, Scenario, get_suite
from forcetrack.train.splits import TEST_SEED_BASE

EVAL_SEED_BASE = TEST_SEED_BASE  # 1000: never a training, tuning or validation seed
DEFAULT_POLICIES = ("annpftic", "aftic")
# A classical policy's suite runs as vector batches of at most this many rollouts, so memory stays
# bounded (each rollout records 10,000 steps × N_COLUMNS floats, 1.8 MB) however many seeds.
BATCH_ROLLOUTS = 128
# Memory kept per run until the end (its metrics dict, its runs.json text, the summary), with a
# margin: what the estimate in ``check_memory`` counts.
RUN_RESULT_BYTES = 16 * 1024

# Metrics reported in the summary: (key, column title, format).
SUMMARY_METRICS = (
    ("overshoot_pct", "overshoot %", "{:.1f}"),
    ("settling_time_s", "settle [s]", "{:.3f}"),
    ("rms_force_error_N", "RMS e_F [N]", "{:.3f}"),
    ("rms_y_error_contact_mm", "RMS e_y [mm]", "{:.2f}"),
    ("peak_torque_after_0.5s_Nm", "peak τ [N·m]", "{:.0f}"),
)


PARTIAL = "runs.partial.json"  # the finished rollouts of an evaluation a policy broke off


def policy_label(spec: str) -> str:
    return Path(spec).parent.name + "/" + Path(spec).stem if is_model(spec) else spec


def table_label(spec: str) -> str:
    """The name a results table shows: ``policy_label``'s, marked "(privileged)" where the policy
    reads the true wall (a bound, not a controller)."""
    return policy_label(spec) + (" (privileged)" if is_privileged(spec) else "")


def check_policy_specs(policies: Sequence[str]) -> None:
    """Each policy once, and no two with the same label in the summaries (``ValueError``)."""
    seen: dict[str, str] = {}
    for spec in policies:
        if spec in seen.values():
            raise ValueError(f"--policy: {spec} is given twice (each seed would count twice)")
        label = policy_label(spec)
        if label in seen:
            raise ValueError(
                f"--policy: {seen[label]} and {spec} would both be labelled {label!r} in the "
                "summaries: give their folders distinct names"
            )
        seen[label] = spec


@dataclass(frozen=True)
class Job:
    policy: str
    scenario: Scenario
    seed: int


def _scored(job: Job, trajectory: Trajectory) -> dict[str, Any]:
    metrics = compute_metrics(trajectory)
    metrics["true_wall_position"] = trajectory.wall_position
    if job.scenario.change_y is not None:  # a stiffness change along the surface (issue 20)
        change = peak_force_error_after_change(trajectory, job.scenario.change_y)
        metrics["peak_force_error_after_change_N"] = change
    return {"policy": job.policy, "scenario": job.scenario.name, "seed": job.seed, **metrics}


def run_job(job: Job) -> dict[str, Any]:
    """One rollout through ``gym.make``, scored (runs in a worker process)."""
    scenario = job.scenario
    policy = build_policy(job.policy)
    try:
        trajectory = rollout(policy, scenario.env_kwargs, seed=job.seed, options=scenario.options)
    except BadActionError as error:
        raise ValueError(f"{_where(job)}: {error}") from None
    return _scored(job, trajectory)


def _where(job: Job) -> str:
    return f"policy {job.policy!r}, scenario {job.scenario.name}, seed {job.seed}"


def run_batch(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """Jobs of one classical policy as native vector envs and batched controllers, in chunks of
    ``BATCH_ROLLOUTS`` (rows are independent: chunking changes no result)."""
    scored: list[dict[str, Any]] = []
    for start in range(0, len(jobs), BATCH_ROLLOUTS):
        chunk = jobs[start : start + BATCH_ROLLOUTS]
        runs = [(j.scenario.env_kwargs, j.scenario.options, j.seed) for j in chunk]
        try:
            # A model runs batched too (train.agent_scoring: the float64 pass, the same rows).
            trajectories = rollout_batch(batch_policy(chunk[0].policy), runs)
        except BadActionError as error:
            where = _where(chunk[error.row]) if error.row is not None else repr(chunk[0].policy)
            raise ValueError(f"{where}: {error}") from None
        scored += [_scored(job, traj) for job, traj in zip(chunk, trajectories, strict=True)]
    return scored


def _check_batchable(spec: str) -> None:
    """The vector backend calls ``reset(n_envs)``: a policy whose ``reset`` takes no argument
    cannot hold a batch, and is refused here rather than failing mid-run."""
    import inspect

    if is_model(spec):
        if not batchable(spec):
            raise ValueError(f"model {spec!r} has no float64 forward pass to run batched; use "
                             "--backend processes")  # fmt: skip
        return
    try:
        inspect.signature(build_policy(spec).reset).bind(1)
    except TypeError:
        raise ValueError(
            f"policy {spec!r}: its reset() takes no n_envs, so it cannot run batched; use "
            "--backend processes (or give reset an n_envs=None parameter, see policies.protocol)"
        ) from None


def check_memory(n_runs: int, workers: int = 1) -> None:
    """Refuse (``ValueError``) a run whose results and buffers would not fit in memory."""
    trajectory = 10_000 * N_COLUMNS * 8 * 2  # one recorded episode and the env/policy around it
    needed = n_runs * RUN_RESULT_BYTES + trajectory * max(BATCH_ROLLOUTS, workers)
    available = available_memory()
    if available is not None and needed > 0.8 * available:
        raise ValueError(
            f"{n_runs:,} rollouts need about {needed / 2**30:.1f} GiB of memory, "
            f"{available / 2**30:.1f} GiB is available: use fewer --seeds or policies"
        )


BACKENDS = ("auto", "vector", "processes", "ray")


def evaluate(
    policies: Sequence[str],
    suite: Sequence[Scenario] = DEFAULT_SUITE,
    seeds: int = 5,
    workers: int | None = None,
    progress: bool = True,
    backend: str = "auto",
    seed_base: int = EVAL_SEED_BASE,
) -> list[dict[str, Any]]:
    """Every policy on every scenario and seed; returns one metrics dict per run.

    ``policies``: specs for ``train.registry.build_policy`` (names, ``package.module:Class``,
    model ``.zip`` paths). ``backend``: ``vector`` runs each policy's whole suite as one batch
    (``rollout_batch``: one vector env, the policy predicting on all rows; a model through
    ``train.agent_scoring``); ``processes`` runs single-env rollouts in ``workers`` processes;
    ``auto`` picks ``vector`` for registered names and models and ``processes`` for imported
    policies (they need not predict on batches). Both give identical metrics.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    seeds = check_positive_int("seeds", seeds)
    check_policy_specs(policies)
    if workers is not None:
        workers = check_positive_int("workers", workers)
    check_memory(len(policies) * len(suite) * seeds, workers or 1)
    for spec in policies:  # fail fast, before spawning workers
        build_policy(spec)
    if backend == "vector":
        for spec in policies:
            _check_batchable(spec)
    jobs = [Job(p, s, seed_base + k) for p in policies for s in suite for k in range(seeds)]
    if backend == "ray":
        return run_with_ray(jobs, workers, progress)
    batched = {
        spec
        for spec in policies
        if backend == "vector"
        or (
            backend == "auto"
            and not is_import_spec(spec)
            and (not is_model(spec) or batchable(spec))
        )
    }
    results: dict[int, dict[str, Any]] = {}
    bar = tqdm(total=len(jobs), disable=not progress, desc="rollouts")
    try:
        _run_jobs(jobs, batched, policies, workers, results, bar)
    except ValueError as error:  # a policy's bad action: keep what finished
        raise EvaluationError(str(error), [results[i] for i in sorted(results)]) from None
    finally:
        bar.close()
    return [results[i] for i in range(len(jobs))]


class EvaluationError(ValueError):
    """A rollout failed (e.g. a policy returned no torque); ``finished`` holds the runs done."""

    def __init__(self, message: str, finished: list[dict[str, Any]]) -> None:
        super().__init__(message)
        self.finished = finished


def _run_jobs(
    jobs: Sequence[Job],
    batched: set[str],
    policies: Sequence[str],
    workers: int | None,
    results: dict[int, dict[str, Any]],
    bar: Any,
) -> None:
    """Run ``jobs`` (the batched policies' as vector batches, the rest one by one) into
    ``results``, by job index."""
    for spec in dict.fromkeys(p for p in policies if p in batched):
        mine = [i for i, job in enumerate(jobs) if job.policy == spec]
        results.update(zip(mine, run_batch([jobs[i] for i in mine]), strict=True))
        bar.update(len(mine))
    rest = [i for i, job in enumerate(jobs) if job.policy not in batched]
    workers = workers or os.cpu_count() or 1
    if rest and workers == 1:
        for i in rest:
            results[i] = run_job(jobs[i])
            bar.update()
    elif rest:
        # "spawn", not fork: the batched runs above may have started numba's OpenMP threads, and
        # a forked child of a process with OpenMP threads can deadlock (it did here).
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            chunk = max(1, len(rest) // (8 * workers))
            for i, result in zip(
                rest, pool.map(run_job, [jobs[i] for i in rest], chunksize=chunk), strict=True
            ):
                results[i] = result
                bar.update()


def run_with_ray(
    jobs: Sequence[Job], workers: int | None = None, progress: bool = True
) -> list[dict[str, Any]]:
    """The jobs as Ray tasks: a classical policy's jobs in ``workers`` batches (one native
    vector env each), every SB3-model job alone. Joins a running Ray if there is one (e.g.
    ``ray.init(address=...)`` before), else starts a local one on ``workers`` CPUs."""
    import ray

    from forcetrack.train.distributed import init_ray

    workers = workers or os.cpu_count() or 1
    started = not ray.is_initialized()
    if started:
        init_ray(num_cpus=workers)
    try:
        batch_task = ray.remote(num_cpus=1)(run_batch)
        job_task = ray.remote(num_cpus=1)(run_job)
        pending: dict[Any, list[int]] = {}
        for spec in dict.fromkeys(job.policy for job in jobs):
            mine = [i for i, job in enumerate(jobs) if job.policy == spec]
            if is_model(spec) or is_import_spec(spec):
                pending.update({job_task.remote(jobs[i]): [i] for i in mine})
                continue
            for chunk in np.array_split(np.array(mine), min(workers, len(mine))):
                ids = chunk.tolist()
                pending[batch_task.remote([jobs[i] for i in ids])] = ids
        results: dict[int, dict[str, Any]] = {}
        with tqdm(total=len(jobs), disable=not progress, desc="rollouts (ray)") as bar:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                ids = pending.pop(done[0])
                try:
                    value = ray.get(done[0])
                except ray.exceptions.RayTaskError as error:  # one line, not Ray's dump
                    cause = error.cause if hasattr(error, "cause") else error
                    raise ValueError(
                        f"a Ray task failed: {type(cause).__name__}: {cause}"
                    ) from None
                for i, result in zip(ids, value if isinstance(value, list) else [value],
                                     strict=True):  # fmt: skip
                    results[i] = result
                bar.update(len(ids))
    finally:
        if started:
            ray.shutdown()
    return [results[i] for i in range(len(jobs))]


# ---------------------------------------------------------------------- aggregation
def _stats(values: list[float]) -> tuple[float, float]:
    finite = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    if not finite:
        return math.nan, math.nan
    return float(np.mean(finite)), float(np.std(finite))


def summarize(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and std over seeds of the summary metrics and failure counts per policy, scenario."""
    rows: list[dict[str, Any]] = []
    keys: list[tuple[str, str]] = []
    for run in runs:
        key = (run["policy"], run["scenario"])
        if key not in keys:
            keys.append(key)
    for policy, scenario in keys:
        group = [r for r in runs if r["policy"] == policy and r["scenario"] == scenario]
        row: dict[str, Any] = {"policy": policy, "scenario": scenario, "seeds": len(group)}
        for metric, _, _ in SUMMARY_METRICS:
            row[f"{metric}_mean"], row[f"{metric}_std"] = _stats([r[metric] for r in group])
        for flag in FAILURE_FLAGS:
            row[flag] = sum(bool(r[flag]) for r in group)
        row["failures"] = sum(failed(r) for r in group)
        rows.append(row)
    return rows


def _cell(row: dict[str, Any], metric: str, spec: str) -> str:
    mean, std = row[f"{metric}_mean"], row[f"{metric}_std"]
    if math.isnan(mean):
        return "—"
    spread = spec.format(std)
    # Deterministic scenarios give the same run for every seed: show no "± 0".
    return spec.format(mean) if float(spread) == 0.0 else f"{spec.format(mean)} ± {spread}"


def _order(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Scenario-major, in suite order (the order of first appearance), then policy order."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    return sorted(rows, key=lambda r: (scenarios.index(r["scenario"]), policies.index(r["policy"])))


def sweep_overview(rows: list[dict[str, Any]], suite: Sequence[Scenario]) -> str:
    """Per policy: mean RMS force error on the nominal cases and over the stiffness and wall-offset
    sweeps (the mismatch the controllers do not know about), and failed runs."""
    nominal = set(NOMINAL_SCENARIOS)
    sweep = {s.name for s in suite if s.on_sweep} - nominal
    lines = [
        "| policy | mean RMS e_F, nominal [N] | mean RMS e_F, sweeps [N] | median RMS e_F, sweeps "
        "[N] | failed runs, sweeps | failed runs, all |",
        "|---|---|---|---|---|---|",
    ]
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]

        def rms(names: set[str], stat=np.mean, rows_: list[dict[str, Any]] = mine) -> str:
            # A controller that never touches the wall has no contact RMS: "—", not "nan".
            values = [r["rms_force_error_N_mean"] for r in rows_ if r["scenario"] in names]
            values = [v for v in values if math.isfinite(v)]
            return "—" if not values else f"{stat(values):.3f}"

        fails_sweep = sum(r["failures"] for r in mine if r["scenario"] in sweep)
        total = sum(r["seeds"] for r in mine if r["scenario"] in sweep)
        fails_all = sum(r["failures"] for r in mine)
        cells = [policy_label(policy), rms(nominal), rms(sweep), rms(sweep, np.median)]
        cells += [f"{fails_sweep}/{total}", f"{fails_all}/{sum(r['seeds'] for r in mine)}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_summary(rows: list[dict[str, Any]]) -> str:
    header = ["scenario", "policy", *(title for _, title, _ in SUMMARY_METRICS), "failures"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in _order(rows):
        flags = [f"{flag} {row[flag]}" for flag in FAILURE_FLAGS if row[flag]]
        failures = f"{row['failures']}/{row['seeds']}" + (f" ({', '.join(flags)})" if flags else "")
        cells = [row["scenario"], policy_label(row["policy"])]
        cells += [_cell(row, m, spec) for m, _, spec in SUMMARY_METRICS]
        lines.append("| " + " | ".join([*cells, failures]) + " |")
    return "\n".join(lines)


def _spread(groups: list[list[dict[str, Any]]], metric: str) -> tuple[np.ndarray, ...]:
    """Per plotted value: the mean of the scenario means and the error bars below / above it
    (± std over seeds for a single scenario, the range of the scenario means for several)."""
    mean, low, high = [], [], []
    for group in groups:
        means = np.array([r[f"{metric}_mean"] for r in group])
        centre = float(np.mean(means))
        if len(group) == 1:
            std = group[0][f"{metric}_std"]
            spread = (std, std)
        else:
            spread = (centre - float(np.min(means)), float(np.max(means)) - centre)
        mean.append(centre)
        low.append(spread[0])
        high.append(spread[1])
    return np.array(mean), np.array(low), np.array(high)


def wall_overview(runs: list[dict[str, Any]], suite: Sequence[Scenario]) -> str:
    """Per policy, over every run of the suite (issue 13's targets): median and worst RMS force
    error without noise, worst with noise, worst overshoot, y RMS and peak torque, failures."""
    noisy = {s.name for s in suite if s.noisy}
    lines = [
        "| policy | median RMS e_F, noise-free [N] | worst RMS e_F, noise-free [N] | worst RMS "
        "e_F, σ = 0.5 N [N] | worst overshoot % | worst RMS e_y [mm] | worst peak τ after 0.5 s "
        "[N·m] | failed runs |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def stat(values: list[float], reduce: Callable[..., Any]) -> str:
        finite = [v for v in values if math.isfinite(v)]
        return "—" if not finite else f"{reduce(finite):.3g}"

    for policy in dict.fromkeys(r["policy"] for r in runs):
        mine = [r for r in runs if r["policy"] == policy]
        clean = [r["rms_force_error_N"] for r in mine if r["scenario"] not in noisy]
        dirty = [r["rms_force_error_N"] for r in mine if r["scenario"] in noisy]
        # A failed run's metrics may be nan: count it as infinitely bad in the worst cases.
        cells = [
            policy_label(policy),
            stat(clean, np.median),
            stat(clean, max),
            stat(dirty, max),
            stat([r["overshoot_pct"] for r in mine], max),
            stat([r["rms_y_error_contact_mm"] for r in mine], max),
            stat([r["peak_torque_after_0.5s_Nm"] for r in mine], max),
            f"{sum(failed(r) for r in mine)}/{len(mine)}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _plots(rows: list[dict[str, Any]], suite: Sequence[Scenario], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for sweep, label, filename, log in (
        (
            "wall_stiffness",
            "true wall stiffness K_e [N/m] (assumed 2000)",
            "vs_stiffness.png",
            True,
        ),
        ("wall_offset_cm", "true wall offset [cm] (assumed 0)", "vs_wall_offset.png", False),
    ):
        points = {s.name: v for s in suite if (v := s.axis_value(sweep)) is not None}
        if sweep == "wall_offset_cm" and "nominal_case1" in {s.name for s in suite}:
            points["nominal_case1"] = 0.0
        if len(set(points.values())) < 2:
            continue
        fig, grid = plt.subplots(2, 3, figsize=(13, 7))
        axes = grid.ravel()[: len(SUMMARY_METRICS)]
        grid.ravel()[-1].axis("off")
        for policy in dict.fromkeys(r["policy"] for r in rows):
            mine = [r for r in rows if r["policy"] == policy and r["scenario"] in points]
            xs = sorted({points[r["scenario"]] for r in mine})
            at = [[r for r in mine if points[r["scenario"]] == x] for x in xs]
            for axis, (metric, title, _) in zip(axes, SUMMARY_METRICS, strict=True):
                mean, low, high = _spread(at, metric)
                axis.errorbar(
                    xs, mean, yerr=[low, high], marker="o", ms=4, capsize=2,
                    label=policy_label(policy),
                )  # fmt: skip
                fails = [
                    x for x, group in zip(xs, at, strict=True) if any(r["failures"] for r in group)
                ]
                axis.plot(fails, [axis.get_ylim()[1]] * len(fails), "x", color="red", ms=8)
                axis.set_title(title)
                axis.set_xlabel(label, fontsize=8)
                if log:
                    axis.set_xscale("log")
                if metric in ("rms_force_error_N", "overshoot_pct"):
                    axis.set_yscale(
                        "symlog", linthresh=0.01 if metric == "rms_force_error_N" else 1
                    )
        axes[0].legend(fontsize=9)
        several = any(list(points.values()).count(v) > 1 for v in points.values())
        spread = "mean and range over the scenarios at each value" if several else "mean ± std"
        fig.suptitle(f"{label}: {spread} over seeds; red × = at least one failed run")
        fig.tight_layout()
        path = out / filename
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def _seeds(n: int) -> str:
    return "1 seed" if n == 1 else f"{n} seeds"


def _has_sweeps(suite: Sequence[Scenario]) -> bool:
    """The suite has the default suite's one-parameter sweeps (else: the wall overview)."""
    return any(s.on_sweep for s in suite)


def write_outputs(
    runs: list[dict[str, Any]], suite: Sequence[Scenario], out: Path, plots: bool = True
) -> list[dict[str, Any]]:
    """Write the summaries (and plots) into ``out``, atomically: all new files or none."""
    rows = summarize(runs)
    with staged_output(out, "evaluate") as stage:
        _write_files(runs, rows, suite, stage, plots)
    return rows


def _write_files(
    runs: list[dict[str, Any]],
    rows: list[dict[str, Any]],
    suite: Sequence[Scenario],
    out: Path,
    plots: bool,
) -> None:
    (out / "runs.json").write_text(json.dumps(runs, indent=1, allow_nan=True) + "\n")
    with open(out / "summary.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    scenario_notes = "\n".join(
        f"- `{s.name}`: {s.description}" + (" (noisy)" if s.noisy else "") for s in suite
    )
    overview = sweep_overview(rows, suite) if _has_sweeps(suite) else wall_overview(runs, suite)
    (out / "summary.md").write_text(
        f"# Evaluation: mean ± std over {_seeds(rows[0]['seeds'])}\n\n"
        f"{overview}\n\n{markdown_summary(rows)}\n\n"
        f"Scenarios:\n\n{scenario_notes}\n"
    )
    if plots:
        _plots(rows, suite, out)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy",
        nargs="+",
        action="extend",
        default=None,
        help="registered names (train.registry.POLICIES: annpftic, aftic, annpftic-ee, "
        "annpftic-admittance, ...), package.module:Class specs, or SB3 model .zip paths; repeat "
        f"the option or list several (default: {' '.join(DEFAULT_POLICIES)})",
    )
    parser.add_argument(
        "--suite", default="default", choices=sorted(SUITES), help="scenario suite to run"
    )
    parser.add_argument("--seeds", type=positive_int, default=5, help="seeds per scenario")
    parser.add_argument(
        "--out",
        type=out_path,
        default=RUNS / "eval",
        help="output folder (the committed evaluation is results/eval)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes for SB3 models and imported policies (default: all cores)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="vector: a policy's suite as one batch; processes: one env per rollout",
    )
    parser.add_argument("--no-plots", action="store_true", help="summaries only")


def run(args: argparse.Namespace) -> int:
    """The job, from parsed arguments (``forcetrack evaluate`` calls this)."""
    policies = list(args.policy or DEFAULT_POLICIES)
    suite = get_suite(args.suite)
    check_policy_specs(policies)
    check_out_dir(args.out)
    start = time.perf_counter()
    try:
        runs = evaluate(policies, suite, args.seeds, args.workers, backend=args.backend)
    except EvaluationError as error:
        if not error.finished:
            raise
        # The finished rollouts are kept, apart from the (all-or-nothing) evaluation's files.
        with staged_output(args.out, "evaluate (partial)") as stage:
            text = json.dumps(error.finished, indent=1, allow_nan=True) + "\n"
            (stage / PARTIAL).write_text(text)
        raise ValueError(
            f"{error} ({len(error.finished)} finished rollouts kept in {args.out / PARTIAL})"
        ) from None
    rows = write_outputs(runs, suite, args.out, plots=not args.no_plots)
    print(markdown_summary(rows))
    print()
    print(sweep_overview(rows, suite) if _has_sweeps(suite) else wall_overview(runs, suite))
    print(f"\n{len(runs)} rollouts in {time.perf_counter() - start:.1f} s; wrote {args.out}/")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.evaluate",
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    add_arguments(parser)
    return run_cli(parser, argv, run)


if __name__ == "__main__":
    raise SystemExit(main())
