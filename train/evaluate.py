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
(``train.agent_scoring``: its float64 forward pass on the whole batch); so do the Panda's
n-joint controllers on ``--env forcetrack/PandaWall-v0`` (``train.panda_rollout``: its native
vector env, bit-identical to single rollouts), whose privileged bound ``panda-osc-oracle`` runs one
episode at a time; ``--backend processes`` runs single-env rollouts in worker processes (all
cores by default). A progress bar counts the rollouts.
Evaluation seeds are 1000, 1001, … (``train.splits.TEST_SEED_BASE``), so they never coincide
with the training, tuning and validation seeds (``train.splits``: 100,000 and above).

A model ``.zip`` runs with the files of its folder (``vecnormalize.npz``,
``residual_config.json``); nothing in them is unpickled, but a model folder decides what the arm
does: trust one from elsewhere as you would its author's code.

Writes into ``--out``: ``summary.md`` / ``summary.csv`` (mean ± std over seeds per policy and
scenario, plus failure counts), ``runs.json`` (every run's metrics), and ``vs_stiffness.png`` /
``vs_wall_offset.png`` (each metric against the sweep, one line per policy).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from forcetrack.envs.checks import check_positive_int
from forcetrack.train.agent_scoring import batch_policy, batchable
from forcetrack.train.eval_summary import (
    has_sweeps,
    markdown_summary,
    policy_label,
    summarize,
    sweep_overview,
    table_label,
    wall_overview,
    write_outputs,
)
from forcetrack.train.jobs import (
    RUNS,
    HelpFormatter,
    available_memory,
    check_out_dir,
    out_path,
    positive_int,
    run_cli,
    staged_output,
    watch_interrupts,
)
from forcetrack.train.metrics import (
    compute_metrics,
    peak_force_error_after_change,
)
from forcetrack.train.panda_rollout import PANDA_ENV, rollout_panda, rollout_panda_batch
from forcetrack.train.registry import (
    PANDA,
    PANDA_ORACLE,
    build_policy,
    is_import_spec,
    is_model,
    plant_of_env,
)
from forcetrack.train.rollout import N_COLUMNS, BadActionError, Trajectory, rollout, rollout_batch
from forcetrack.train.scenarios import (
    DEFAULT_SUITE,
    SUITE_SEED_BASES,
    SUITES,
    Scenario,
    get_suite,
)
from forcetrack.train.splits import TEST_SEED_BASE

# The summaries live in train.eval_summary; these names are importable from here too.
__all__ = [
    "BACKENDS",
    "DEFAULT_POLICIES",
    "EVAL_SEED_BASE",
    "EvaluationError",
    "Job",
    "build_policy",
    "check_policy_specs",
    "evaluate",
    "main",
    "markdown_summary",
    "policy_label",
    "run",
    "run_batch",
    "run_job",
    "run_with_ray",
    "summarize",
    "sweep_overview",
    "table_label",
    "wall_overview",
    "write_outputs",
]

EVAL_SEED_BASE = TEST_SEED_BASE  # 1000: never a training, tuning or validation seed
TWO_LINK_ENV = "forcetrack/TwoLinkWall-v0"
DEFAULT_POLICIES = ("annpftic", "aftic")
# A classical policy's suite runs as vector batches of at most this many rollouts, so memory stays
# bounded (each rollout records 10,000 steps × N_COLUMNS floats, 1.8 MB) however many seeds.
BATCH_ROLLOUTS = 128
# Memory kept per run until the end (its metrics dict, its runs.json text, the summary), with a
# margin: what the estimate in ``check_memory`` counts.
RUN_RESULT_BYTES = 16 * 1024


PARTIAL = "runs.partial.json"  # the finished rollouts of an evaluation a policy broke off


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
    env_id: str = TWO_LINK_ENV  # forcetrack/PandaWall-v0: the Panda's controllers and rollout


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
    plant = plant_of_env(job.env_id)
    policy = build_policy(job.policy, plant)
    run = rollout_panda if plant == PANDA else rollout
    try:
        trajectory = run(policy, scenario.env_kwargs, seed=job.seed, options=scenario.options)
    except BadActionError as error:
        raise ValueError(f"{_where(job)}: {error}") from None
    return _scored(job, trajectory)


def _where(job: Job) -> str:
    return f"policy {job.policy!r}, scenario {job.scenario.name}, seed {job.seed}"


def one_at_a_time(spec: str, env_id: str) -> bool:
    """Whether ``spec`` runs its episodes one by one whatever the backend: the Panda's bound
    (it builds its own MuJoCo model of one episode's plant: ``n_envs`` 1 only)."""
    return plant_of_env(env_id) == PANDA and spec == PANDA_ORACLE


def _batch_trajectories(spec: str, env_id: str, runs: list[Any]) -> list[Trajectory]:
    """The runs' first episodes as one vector batch of ``spec`` on ``env_id``'s plant."""
    if plant_of_env(env_id) == PANDA:
        return rollout_panda_batch(build_policy(spec, PANDA), runs)
    # A model runs batched too (train.agent_scoring: the float64 pass, the same rows).
    return rollout_batch(batch_policy(spec), runs)


def run_batch(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """Jobs of one classical policy (on one plant) as native vector envs and batched
    controllers, in chunks of ``BATCH_ROLLOUTS`` (rows are independent: chunking changes no
    result)."""
    scored: list[dict[str, Any]] = []
    for start in range(0, len(jobs), BATCH_ROLLOUTS):
        chunk = jobs[start : start + BATCH_ROLLOUTS]
        runs = [(j.scenario.env_kwargs, j.scenario.options, j.seed) for j in chunk]
        try:
            trajectories = _batch_trajectories(chunk[0].policy, chunk[0].env_id, runs)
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
    env_id: str = TWO_LINK_ENV,
) -> list[dict[str, Any]]:
    """Every policy on every scenario and seed; returns one metrics dict per run.

    ``policies``: specs for ``train.registry.build_policy`` (names, ``package.module:Class``,
    model ``.zip`` paths). ``backend``: ``vector`` runs each policy's whole suite as one batch
    (``rollout_batch``: one vector env, the policy predicting on all rows; a model through
    ``train.agent_scoring``); ``processes`` runs single-env rollouts in ``workers`` processes;
    ``auto`` picks ``vector`` for registered names and models and ``processes`` for imported
    policies (they need not predict on batches). Both give identical metrics.
    ``env_id``: ``forcetrack/PandaWall-v0`` runs the Panda's controllers (``train.registry``:
    the same names; batched by ``train.panda_rollout.rollout_panda_batch``), its bound
    ``panda-osc-oracle`` one episode at a time under every backend (``one_at_a_time``).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    seeds = check_positive_int("seeds", seeds)
    check_policy_specs(policies)
    if workers is not None:
        workers = check_positive_int("workers", workers)
    check_memory(len(policies) * len(suite) * seeds, workers or 1)
    plant = plant_of_env(env_id)
    for spec in policies:  # fail fast, before spawning workers
        build_policy(spec, plant)
    if backend == "vector" and plant != PANDA:  # the Panda's names all batch (but the bound)
        for spec in policies:
            _check_batchable(spec)
    jobs = [Job(p, s, seed_base + k, env_id) for p in policies for s in suite for k in range(seeds)]
    if backend == "ray":
        return run_with_ray(jobs, workers, progress)
    batched = {
        spec
        for spec in policies
        if not one_at_a_time(spec, env_id)
        and (
            backend == "vector"
            or (
                backend == "auto"
                and not is_import_spec(spec)
                and (not is_model(spec) or batchable(spec))
            )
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
        _run_in_workers(jobs, rest, workers, results, bar)


# In a worker process: where it reports each job it starts, (its pid, the job's index). A worker
# that dies inside a policy's code (``os._exit``, SIGKILL, a crash in an extension) returns
# nothing; this is how the parent still names the policy it was running.
_STARTED: Any = None


def _worker_start(started: Any) -> None:
    global _STARTED
    _STARTED = started
    # A KeyboardInterrupt the plug-in raises is its failure, a real Ctrl-C is not
    # (train.rollout.policy_call); SIGTERM stays the default, so the pool can end its workers.
    watch_interrupts(sigterm=False)


def _run_started(item: tuple[int, Job]) -> dict[str, Any]:
    index, job = item
    _STARTED.put((os.getpid(), index))
    return run_job(job)


def _run_in_workers(
    jobs: Sequence[Job], rest: Sequence[int], workers: int, results: dict[int, Any], bar: Any
) -> None:
    """``jobs[rest]`` in a pool of ``workers`` processes, into ``results``; a worker that dies
    is one ``ValueError`` naming the policy (and scenario, seed) it was running."""
    # "spawn", not fork: the batched runs before may have started numba's OpenMP threads, and a
    # forked child of a process with OpenMP threads can deadlock (it did here).
    context = multiprocessing.get_context("spawn")
    started = context.SimpleQueue()  # its put writes at once: a worker killed after it is seen
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_worker_start, initargs=(started,)
    ) as pool:
        futures = {pool.submit(_run_started, (i, jobs[i])): i for i in rest}
        try:
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
        except BrokenProcessPool:
            raise ValueError(_died(jobs, [i for i in rest if i not in results], started)) from None


def _died(jobs: Sequence[Job], unfinished: Sequence[int], started: Any) -> str:
    """The message for a worker that died: the unfinished jobs a worker had started last (the
    pool then ends the others, so which one died first is not known when several ran)."""
    last: dict[int, int] = {}
    while not started.empty():
        pid, index = started.get()
        last[pid] = index
    running = [i for i in last.values() if i in unfinished] or list(unfinished)
    policies = dict.fromkeys(f"policy {jobs[i].policy!r}" for i in running)
    what = _where(jobs[running[0]]) if len(running) == 1 else " or ".join(policies)
    return (
        f"{what}: the worker process running it died (the policy's code exited or was killed: "
        "os._exit, a signal, a crash in compiled code)"
    )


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
            if is_model(spec) or is_import_spec(spec) or one_at_a_time(spec, jobs[mine[0]].env_id):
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
        help="processes for SB3 models, imported policies and the Panda's bound (default: all "
        "cores)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="vector: a policy's suite as one batch; processes: one env per rollout",
    )
    parser.add_argument("--no-plots", action="store_true", help="summaries only")
    parser.add_argument(
        "--env",
        default=TWO_LINK_ENV,
        choices=(TWO_LINK_ENV, PANDA_ENV),
        help="the plant: the two-link arm or the Panda (its suite: --suite panda)",
    )


def run(args: argparse.Namespace) -> int:
    """The job, from parsed arguments (``forcetrack evaluate`` calls this)."""
    policies = list(args.policy or DEFAULT_POLICIES)
    suite = get_suite(args.suite)
    check_policy_specs(policies)
    check_out_dir(args.out)
    start = time.perf_counter()
    try:
        runs = evaluate(
            policies, suite, args.seeds, args.workers, backend=args.backend, env_id=args.env,
            seed_base=SUITE_SEED_BASES.get(args.suite, EVAL_SEED_BASE),
        )  # fmt: skip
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
    print(sweep_overview(rows, suite) if has_sweeps(suite) else wall_overview(runs, suite))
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
