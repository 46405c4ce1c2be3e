"""``forcetrack/PandaWall-v0``'s speed: its ``env.step`` against Gymnasium's ``Pusher-v5`` (a
7-joint MuJoCo arm) in one run, and the native vector env's steps/s at N = 64 against the single
env's.

    python bench/bench_panda.py [--steps 5000] [--repeats 5] [--num-envs 64] [--vector-steps 300]

Both single envs go through ``gym.make``'s wrapper stack. The Panda holds its home pose under a
constant gravity-compensating torque (computed once from the model: the bench's own use), so no
episode ends and nothing but the step is timed; Pusher-v5 gets actions drawn beforehand. The
measurements alternate between the envs, ``--repeats`` rounds, and each prints its best round
(the usual estimator of the cost without interference from the rest of the machine). Goals
(issue's): a Panda step no slower than Pusher-v5's; the vector env ≥ 4× the single env's
steps/s at N = 64.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np

import forcetrack.envs  # noqa: F401  (registers forcetrack/PandaWall-v0)
from forcetrack.envs.panda.task import Q_HOME

PANDA = "forcetrack/PandaWall-v0"


def holding_torque(env: gym.Env) -> np.ndarray:
    """Gravity compensation at home: the arm stays put (no termination, no reset timed)."""
    model = env.unwrapped.physics.model
    data = mujoco.MjData(model)
    data.qpos[:] = Q_HOME
    mujoco.mj_forward(model, data)
    return data.qfrc_bias.copy()


def time_single(env: gym.Env, actions: list[np.ndarray], steps: int) -> float:
    """Seconds per step over ``steps`` steps (resets outside the timer)."""
    env.reset(seed=0)
    elapsed, done = 0.0, 0
    while done < steps:
        start = time.perf_counter()
        for i in range(min(1000, steps - done)):
            _, _, terminated, truncated, _ = env.step(actions[i % len(actions)])
            if terminated or truncated:
                break
        elapsed += time.perf_counter() - start
        done += i + 1
        if terminated or truncated:
            env.reset()
    return elapsed / done


def time_vector(vec: gym.vector.VectorEnv, action: np.ndarray, steps: int) -> float:
    """Seconds per sub-env step (``steps`` vector steps of ``num_envs`` each)."""
    vec.reset(seed=0)
    actions = np.tile(action, (vec.num_envs, 1))
    start = time.perf_counter()
    for _ in range(steps):
        vec.step(actions)
    return (time.perf_counter() - start) / (steps * vec.num_envs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--vector-steps", type=int, default=300, help="vector steps per round")
    args = parser.parse_args()
    panda = gym.make(PANDA)
    panda.reset(seed=0)
    hold = holding_torque(panda)
    pusher = gym.make("Pusher-v5")
    pusher.action_space.seed(0)
    pusher_actions = [pusher.action_space.sample() for _ in range(1000)]
    vec = gym.make_vec(PANDA, num_envs=args.num_envs)
    vector_steps = args.vector_steps
    best = {"panda": np.inf, "pusher": np.inf, "vector": np.inf}
    for _ in range(args.repeats):  # alternating, so load changes hit all three alike
        best["panda"] = min(best["panda"], time_single(panda, [hold], args.steps))
        best["pusher"] = min(best["pusher"], time_single(pusher, pusher_actions, args.steps))
        best["vector"] = min(best["vector"], time_vector(vec, hold, vector_steps))
    print(f"{'env':<34} {'µs/step':>9} {'steps/s':>10}")
    for name, label in (
        ("panda", f"{PANDA} (gym.make)"),
        ("pusher", "Pusher-v5 (gym.make)"),
        ("vector", f"{PANDA} vector, N = {args.num_envs}"),
    ):
        print(f"{label:<34} {best[name] * 1e6:9.2f} {1 / best[name]:10.0f}")
    print(f"Panda step / Pusher-v5 step: {best['panda'] / best['pusher']:.2f} (goal <= 1)")
    print(f"vector / single steps/s at N = {args.num_envs}: "
          f"{best['panda'] / best['vector']:.2f}x (goal >= 4)")  # fmt: skip


if __name__ == "__main__":
    main()
