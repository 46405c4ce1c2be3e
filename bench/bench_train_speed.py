"""Residual-RL training speed, before and after, in one run (ratios hold across machines).

    python bench/bench_train_speed.py                   # all three parts, ~2 minutes
    python bench/bench_train_speed.py --part env        # or learner, update, schedule
    python bench/bench_train_speed.py --hp batch_size=1024 --hp n_epochs=5
    python bench/bench_train_speed.py --part trees --before /path/to/main --timesteps 200000 \
        --variant "" --variant "--hp batch_size=2048 --hp n_epochs=5"

``env``: the training env (``forcetrack train``'s native vector env, 64 sub-envs, the default
``--base tuned`` and study v3's ``--base robust-dynamic --distribution v3 --error-window 4``)
stepped with random actions after ``WARM_UP`` steps, agent steps/s with the autoreset's plant
reset as it was (the plant's public ``reset`` with a ``reset_mask``, which checks every row's
options, also the 63 placeholders of the rows it does not reset) and as it is (``reset_rows``:
the reset rows only).
The two paths give the same trajectories (``tests/test_vector.py``); rounds alternate, so a
change of the machine's load hits both.

``learner``: the update alone, on one collected rollout of the default configuration (4,096
agent steps), SB3's ``PPO.train`` and the split update ``forcetrack train`` runs
(``train.rl.ppo_update``: the same numbers), under the default schedule (``batch_size`` 512,
``n_epochs`` 10) and others, alternating; torch on one thread, as ``forcetrack train``'s default
``--torch-threads``.

``update``: ``forcetrack train`` end to end in this process (the default configuration and study
v3's, default hyperparameters), PPO's update as SB3's ``PPO.train`` and as the split one,
alternating: the same trained numbers, so the ratio is the split update's alone.

``schedule``: ``forcetrack train`` end to end (PPO, the default configuration, in this process)
with the default hyperparameters and with the ``--hp`` overrides given, alternating, agent
steps/s from each run's own ``train_summary.json``. Short runs hold no validation evaluation
(``--eval-freq`` 50,000 by default), which costs 4-7 % of a long run.

``trees``: ``forcetrack train`` end to end as a user runs it, in a fresh process per run, for
this tree and for ``--before DIR`` (another checkout with its own ``DIR/.venv``, e.g. the main
branch's), each ``--variant`` (extra ``forcetrack train`` options, "" for the defaults) on both
trees, alternating round by round so a change of the machine's load hits both; agent steps/s
from each run's ``train_summary.json`` (validation evaluations included) and the run's CPU
seconds, thread variables as the caller set them (unset: numba on every core, torch on
``--torch-threads``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

CONFIGS = {
    "tuned": {},
    "v3": {"base": "robust-dynamic", "distribution": "v3", "error_window": 4},
}


# Vector steps before the timing: the 64 episodes start together (one approach for all, then
# ~150 agent steps each), so only after them do the sub-envs autoreset one or two at a time.
WARM_UP = 200


def _old_reset_rows(inner: Any) -> Callable[[np.ndarray, dict[str, Any]], dict[str, Any]]:
    """The autoreset's plant reset before ``reset_rows``: ``reset`` with the mask."""

    def reset_rows(mask: np.ndarray, options: dict[str, Any]) -> dict[str, Any]:
        return inner.reset(options={"reset_mask": mask, **options})[1]

    return reset_rows


def env_rate(config: dict[str, Any], old: bool, seconds: float, seed: int) -> float:
    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.venvs import make_training_venv

    with tempfile.TemporaryDirectory() as out:
        venv = make_training_venv(RunConfig(out=out, env=EnvConfig(**config)), 64)
    inner = venv.venv.venv.inner  # VecMonitor → NativeVecEnv → residual env → plant
    if old:
        inner.reset_rows = _old_reset_rows(inner)
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    k = venv.action_space.shape[0]
    for _ in range(WARM_UP):  # past the first episodes, started together: autoresets from here
        venv.step(rng.uniform(-1, 1, (64, k)).astype(np.float32))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        venv.step(rng.uniform(-1, 1, (64, k)).astype(np.float32))
        steps += 64
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def train_rate(
    timesteps: int, overrides: dict[str, Any], env: dict[str, Any] | None = None
) -> float:
    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.train_residual import train

    with tempfile.TemporaryDirectory() as out:
        run = RunConfig(
            timesteps=timesteps, out=out, progress_bar=False, hyperparameters=overrides,
            env=EnvConfig(**(env or {})),
        )  # fmt: skip
        return float(train(run, "bench/bench_train_speed.py")["agent_steps_per_s"])


LEARNER_SCHEDULES = ((512, 10), (1024, 10), (1024, 5), (2048, 5), (2048, 10))


def bench_learner(rounds: int) -> None:
    import torch
    from stable_baselines3 import PPO

    from forcetrack.train.rl.config import RunConfig, algo_config
    from forcetrack.train.rl.model import build_model
    from forcetrack.train.rl.venvs import make_envs

    torch.set_num_threads(RunConfig.torch_threads)
    updates = {"SB3's PPO.train": lambda model: PPO.train(model), "split": lambda m: m.train()}
    with tempfile.TemporaryDirectory() as out:
        run = RunConfig(out=out, timesteps=4096, progress_bar=False)
        hp = algo_config("ppo", {})
        venv, _ = make_envs(run, hp.n_envs, hp.norm_reward, hp.gamma)
        model = build_model(run, hp, venv)
        _, callback = model._setup_learn(4096, None)
        callback.on_training_start(locals(), globals())
        model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        model._update_current_progress_remaining(model.num_timesteps, 4096)
        times = {(s, u): [] for s in LEARNER_SCHEDULES for u in updates}
        for _ in range(rounds):
            for schedule in LEARNER_SCHEDULES:
                model.batch_size, model.n_epochs = schedule
                for name, update in updates.items():
                    start = time.perf_counter()
                    update(model)
                    times[schedule, name].append(time.perf_counter() - start)
    best = {key: min(seconds) for key, seconds in times.items()}
    base = best[LEARNER_SCHEDULES[0], "SB3's PPO.train"]
    print("\n| update on 4,096 steps | gradient steps | SB3's PPO.train, s | split, s | split vs "
          "SB3 | split vs SB3's default |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|")
    for batch, epochs in LEARNER_SCHEDULES:
        sb3, split = best[(batch, epochs), "SB3's PPO.train"], best[(batch, epochs), "split"]
        print(f"| batch_size {batch}, n_epochs {epochs} | {epochs * 4096 // batch} | {sb3:.3f} | "
              f"{split:.3f} | {sb3 / split:.2f}× | {base / split:.2f}× |")  # fmt: skip


def bench_env(rounds: int, seconds: float) -> None:
    print("\n| env (64 sub-envs, random a) | round | before | after | after/before |")
    print("|---|---|---:|---:|---:|")
    for name, config in CONFIGS.items():
        env_rate(config, False, 0.5, 0)  # compiled, warm
        for r in range(rounds):
            before = env_rate(config, True, seconds, r)
            after = env_rate(config, False, seconds, r)
            print(f"| {name} | {r + 1} | {before:,.0f} | {after:,.0f} | {after / before:.2f}× |")


def bench_schedule(rounds: int, timesteps: int, overrides: dict[str, Any]) -> None:
    given = " ".join(f"{k}={v}" for k, v in overrides.items())
    print(f"\n| forcetrack train, {timesteps:,} steps | round | default | {given} | ratio |")
    print("|---|---|---:|---:|---:|")
    for r in range(rounds):
        default = train_rate(timesteps, {})
        other = train_rate(timesteps, overrides)
        ratio = other / default
        print(f"| agent steps/s | {r + 1} | {default:,.0f} | {other:,.0f} | {ratio:.2f}× |")


def bench_update(rounds: int, timesteps: int) -> None:
    """``forcetrack train`` end to end in this process, PPO's update as SB3's ``PPO.train`` and
    as the split one (``train.rl.ppo_update``), alternating; the same trained numbers."""
    from stable_baselines3 import PPO

    import forcetrack.train.rl.ppo_update as ppo_update

    split_class = ppo_update.trainer_class
    print(f"\n| forcetrack train, {timesteps:,} steps | round | SB3's update | split | ratio |")
    print("|---|---|---:|---:|---:|")
    for name, config in CONFIGS.items():
        for r in range(rounds):
            rates = []
            for trainer_class in (lambda _: PPO, split_class):
                ppo_update.trainer_class = trainer_class
                try:
                    rates.append(train_rate(timesteps, {}, config))
                finally:
                    ppo_update.trainer_class = split_class
            sb3, split = rates
            print(f"| {name} | {r + 1} | {sb3:,.0f} | {split:,.0f} | {split / sb3:.2f}× |",
                  flush=True)  # fmt: skip


def cli_rate(python: Path, timesteps: int, options: list[str]) -> tuple[float, float]:
    """Agent steps/s of one ``forcetrack train`` by ``python`` (a tree's venv), a fresh process,
    and the CPU seconds (user + system) of that whole process: on a machine shared with other
    jobs the CPU time moves less than the wall time, and with one numba and one torch thread it
    is what the run would take alone (imports and the figure included)."""
    with tempfile.TemporaryDirectory() as out:
        command = [
            str(python), "-m", "forcetrack.train.cli", "train", "--algo", "ppo", "--timesteps",
            str(timesteps), "--out", out, "--no-progress-bar", *options,
        ]  # fmt: skip
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(command, check=True, capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        summary = json.loads((Path(out) / "train_summary.json").read_text())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return float(summary["agent_steps_per_s"]), cpu


def bench_trees(rounds: int, timesteps: int, before: Path | None, variants: list[str]) -> None:
    trees = [("after (this tree)", ROOT / ".venv" / "bin" / "python")]
    if before is not None:
        trees.insert(0, ("before", before.resolve() / ".venv" / "bin" / "python"))
    head = f"forcetrack train, {timesteps:,} steps"
    print(f"\n| {head} | tree | round | agent steps/s | CPU s | load |")
    print("|---|---|---|---:|---:|---:|")
    for r in range(rounds):
        for variant in variants:
            for label, python in trees:
                rate, cpu = cli_rate(python, timesteps, shlex.split(variant))
                load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
                shown = f"`{variant}`" if variant else "defaults"
                print(f"| {shown} | {label} | {r + 1} | {rate:,.0f} | {cpu:.1f} | {load:.2f} |",
                      flush=True)  # fmt: skip


def main() -> None:
    from forcetrack.train.rl.config import parse_overrides

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--part", choices=("env", "learner", "update", "schedule", "trees", "all"), default="all"
    )
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=5.0, help="per env measurement")
    parser.add_argument("--timesteps", type=int, default=24_576, help="per training run")
    parser.add_argument(
        "--hp", action="append", default=None, metavar="KEY=VALUE",
        help="the alternative schedule (default: batch_size=1024 n_epochs=5)",
    )  # fmt: skip
    parser.add_argument("--before", type=Path, help="trees: another checkout with a .venv")
    parser.add_argument(
        "--variant", action="append", default=None, metavar="OPTIONS",
        help='trees: forcetrack train options to measure ("" the defaults; repeatable)',
    )  # fmt: skip
    args = parser.parse_args()
    overrides = parse_overrides(args.hp or ["batch_size=1024", "n_epochs=5"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    threads = os.environ.get("NUMBA_NUM_THREADS", "default")
    print(f"{os.cpu_count()} cores, load {load:.2f} at the start, NUMBA_NUM_THREADS={threads}")
    if args.part in ("env", "all"):
        bench_env(args.rounds, args.seconds)
    if args.part in ("learner", "all"):
        bench_learner(args.rounds)
    if args.part in ("schedule", "all"):
        bench_schedule(args.rounds, args.timesteps, overrides)
    if args.part == "update":
        bench_update(args.rounds, args.timesteps)
    if args.part == "trees":
        bench_trees(args.rounds, args.timesteps, args.before, args.variant or [""])


if __name__ == "__main__":
    main()
