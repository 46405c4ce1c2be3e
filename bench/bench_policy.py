"""Microseconds per ``predict`` of the classical policies, next to the env step cost.

    python bench/bench_policy.py [--steps 20000] [--repeats 5]

Runs a closed loop (policy → ``env.step``) of Case 1 through ``gym.make`` and times the two calls
separately, best of ``--repeats`` runs over the first ``--steps`` steps (free space and contact).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from forcetrack import envs  # noqa: F401  (registers forcetrack/TwoLinkWall-v0)
from forcetrack.policies import AFTICPolicy, ANNPFTICPolicy


def closed_loop_costs(policy, steps: int) -> tuple[float, float]:
    """(µs per predict, µs per env.step) over one closed-loop run of ``steps`` steps."""
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    policy.reset()
    predict_time = step_time = 0.0
    for _ in range(steps):
        start = time.perf_counter()
        action, _ = policy.predict(obs)
        middle = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(action)
        step_time += time.perf_counter() - middle
        predict_time += middle - start
        if terminated or truncated:
            obs, _ = env.reset()
            policy.reset()
    return 1e6 * predict_time / steps, 1e6 * step_time / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'policy':<22} {'µs/predict':>11} {'µs/env.step':>12}  (single observation)")
    for name, build in (
        ("ANNPFTIC", ANNPFTICPolicy),
        ("ANNPFTIC (literal)", lambda: ANNPFTICPolicy(literal=True)),
        ("AFTIC", AFTICPolicy),
    ):
        policy = build()
        closed_loop_costs(policy, 200)  # JIT warm-up
        costs = np.array([closed_loop_costs(policy, args.steps) for _ in range(args.repeats)])
        print(f"{name:<22} {costs[:, 0].min():11.2f} {costs[:, 1].min():12.2f}")


if __name__ == "__main__":
    main()
