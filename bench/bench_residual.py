"""Residual-RL throughput: single env, native vector env, end-to-end PPO (agent steps/s).

    python bench/bench_residual.py            # all three parts, ~2 minutes
    python bench/bench_residual.py --no-train

(a) one Python ``TwoLinkWallResidualEnv``; (b) the native ``TwoLinkWallResidualVectorEnv`` at
N = 1, 16, 64, 256, with a = 0 and with random actions; (c) ``forcetrack train``'s default
configuration for a short run (its own ``agent_steps_per_s``). All with the training scope
(``scope="contact"``, ``end_on_release=True``), so one agent step is 20 ms of simulation plus,
at the start of an episode, the approach to the wall. Figures depend on the machine's load:
compare ratios from one run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import gymnasium as gym
import numpy as np

from forcetrack import envs  # noqa: F401

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
SCOPE = {"scope": "contact", "end_on_release": True}


def single_rate(seconds: float, random: bool) -> float:
    env = gym.make(ENV_ID, **SCOPE)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a = rng.uniform(-1, 1, 5).astype(np.float32) if random else np.zeros(5, np.float32)
        _, _, term, trunc, _ = env.step(a)
        steps += 1
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_rate(n: int, seconds: float, random: bool) -> float:
    vec = gym.make_vec(ENV_ID, num_envs=n, **SCOPE)
    rng = np.random.default_rng(0)
    vec.reset(seed=0)
    zeros = np.zeros((n, 5), np.float32)
    vec.step(zeros)  # compile
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a = rng.uniform(-1, 1, (n, 5)).astype(np.float32) if random else zeros
        vec.step(a)
        steps += n
    return steps / (time.perf_counter() - start)


def training_rate(timesteps: int) -> float:
    from forcetrack.train.rl.config import RunConfig
    from forcetrack.train.rl.train_residual import train

    with tempfile.TemporaryDirectory() as out:
        run = RunConfig(timesteps=timesteps, out=out, progress_bar=False)
        summary = train(run, "bench/bench_residual.py")
    return float(summary["agent_steps_per_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    parser.add_argument("--no-train", action="store_true")
    parser.add_argument("--train-steps", type=int, default=200_000)
    args = parser.parse_args()
    print(f"agent steps/s ({os.cpu_count()} cores; scope=contact, end_on_release)")
    print("| env | a = 0 | random a |")
    print("|---|---|---|")
    base = single_rate(args.seconds, False)
    print(f"| single TwoLinkWallResidualEnv | {base:,.0f} | "
          f"{single_rate(args.seconds, True):,.0f} |")  # fmt: skip
    for n in (1, 16, 64, 256):
        zero, rand = vector_rate(n, args.seconds, False), vector_rate(n, args.seconds, True)
        print(f"| native vector, N = {n} | {zero:,.0f} ({zero / base:.1f}×) | {rand:,.0f} |")
    if not args.no_train:
        rate = training_rate(args.train_steps)
        print(f"\nend-to-end PPO (default config, {args.train_steps:,} steps): {rate:,.0f} /s")


if __name__ == "__main__":
    main()
