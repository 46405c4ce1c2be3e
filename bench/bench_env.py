"""Microseconds per ``env.step()`` through ``gym.make``'s wrapper stack, side by side.

    python bench/bench_env.py [--steps 20000] [--repeats 5]

Compares ``forcetrack/TwoLinkWall-v0`` with Gymnasium's MuJoCo ``Reacher-v5`` (the two-link arm
users know)
and ``Pendulum-v1``, in the same process, with actions drawn beforehand (no sampling in the loop).
Prints the best of ``--repeats`` runs of ``--steps`` steps each (best-of is the usual estimator of
the cost without interference from the rest of the machine). Episodes are reset outside the timer.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

from forcetrack import envs  # noqa: F401  (registers forcetrack/TwoLinkWall-v0)


def microseconds_per_step(env_id: str, steps: int, repeats: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]
    if env_id.startswith("TwoLinkWall"):
        actions = [0.05 * a for a in actions]  # keep the arm from running away in the benchmark
    env.reset(seed=0)
    for a in actions[:200]:  # warm-up: JIT, caches
        env.step(a)
    best = float("inf")
    for _ in range(repeats):
        env.reset(seed=0)
        elapsed = 0.0
        done_steps = 0
        while done_steps < steps:
            start = time.perf_counter()
            for i in range(min(1000, steps - done_steps)):
                _, _, terminated, truncated, _ = env.step(actions[i])
                if terminated or truncated:
                    break
            elapsed += time.perf_counter() - start
            done_steps += i + 1
            if terminated or truncated:
                env.reset()
        best = min(best, elapsed / done_steps)
    env.close()
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = [
        (
            "forcetrack/TwoLinkWall-v0",
            microseconds_per_step("forcetrack/TwoLinkWall-v0", args.steps, args.repeats),
        )
    ]
    for env_id in ("Reacher-v5", "Pendulum-v1"):
        try:
            rows.append((env_id, microseconds_per_step(env_id, args.steps, args.repeats)))
        except (gym.error.DependencyNotInstalled, ImportError) as error:
            print(f"skipping {env_id}: {error}")
    ours = rows[0][1]
    print(f"{'env (via gym.make)':<22} {'µs/step':>9} {'steps/s':>10} {'vs TwoLinkWall':>15}")
    for env_id, us in rows:
        print(f"{env_id:<22} {us:9.2f} {1e6 / us:10.0f} {us / ours:14.1f}×")


if __name__ == "__main__":
    main()
