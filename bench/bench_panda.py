"""``forcetrack/PandaWall-v0``'s speed: its ``env.step`` against Gymnasium's ``Pusher-v5`` (a
7-joint MuJoCo arm) in one run, and the native vector env's steps/s at N = 64 against the single
env's.

    python bench/bench_panda.py [--steps 5000] [--repeats 5] [--num-envs 64] [--vector-steps 1500]

Both single envs go through ``gym.make``'s wrapper stack. The Panda holds its home pose under a
constant gravity-compensating torque (computed once from the model: the bench's own use), so no
episode ends and nothing but the step is timed; Pusher-v5 gets actions drawn beforehand. The
measurements alternate between the envs, ``--repeats`` rounds, and each prints its best round
(the usual estimator of the cost without interference from the rest of the machine), and the
vector env's ratio to the single env is also given round by round (median and range: each
round's envs ran within a second of each other, under the same load). ``threads="auto"`` steps
the rows on up to all cores (``envs.panda.native.RowWorkers``): the only entry here that may use
more than one. Goals (issue's): a Panda step no slower than Pusher-v5's; the vector env ≥ 4× the
single env's steps/s at N = 64.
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


def raw_pairs(models: int) -> list[tuple[mujoco.MjModel, mujoco.MjData]]:
    """``models`` separate Panda (model, data) pairs at home, holding it: the vector env's rows
    are such pairs. Built once, outside the timed rounds (building 64 allocates ~0.9 GB of
    MuJoCo arenas, which would disturb the rounds after it)."""
    from forcetrack.envs.panda.model import load_panda_model

    pairs = []
    for _ in range(models):
        model = load_panda_model()
        data = mujoco.MjData(model)
        data.qpos[:] = Q_HOME
        mujoco.mj_forward(model, data)
        data.ctrl[:] = data.qfrc_bias
        pairs.append((model, data))
    return pairs


def time_raw_mujoco(pairs: list[tuple[mujoco.MjModel, mujoco.MjData]], steps: int) -> float:
    """Seconds per ``mj_step2`` + ``mj_step1`` cycling over ``pairs``: the floor under a row's
    step."""
    rounds = max(1, steps // len(pairs))
    start = time.perf_counter()
    for _ in range(rounds):
        for model, data in pairs:
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)
    return (time.perf_counter() - start) / (rounds * len(pairs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument(  # long rounds: an idle core's wake-up at a round's start weighs less
        "--vector-steps", type=int, default=1500, help="vector steps per round"
    )
    args = parser.parse_args()
    panda = gym.make(PANDA)
    panda.reset(seed=0)
    hold = holding_torque(panda)
    pusher = gym.make("Pusher-v5")
    pusher.action_space.seed(0)
    pusher_actions = [pusher.action_space.sample() for _ in range(1000)]
    vec = gym.make_vec(PANDA, num_envs=args.num_envs, threads="auto")
    serial = gym.make_vec(PANDA, num_envs=args.num_envs, threads=1)
    vector_steps = args.vector_steps
    rounds: dict[str, list[float]] = {
        key: [] for key in ("panda", "pusher", "vector", "serial", "raw1", "rawN")
    }
    one_pair, many_pairs = raw_pairs(1), raw_pairs(args.num_envs)
    time_single(panda, [hold], 1000)  # a first round, not kept: caches and first calls
    time_vector(vec, hold, 20)
    time_vector(serial, hold, 20)
    for _ in range(args.repeats):  # alternating, so load changes hit all alike
        rounds["panda"].append(time_single(panda, [hold], args.steps))
        rounds["pusher"].append(time_single(pusher, pusher_actions, args.steps))
        rounds["vector"].append(time_vector(vec, hold, vector_steps))
        rounds["serial"].append(time_vector(serial, hold, vector_steps))
        rounds["raw1"].append(time_raw_mujoco(one_pair, args.steps))
        rounds["rawN"].append(time_raw_mujoco(many_pairs, args.steps))
    best = {key: min(values) for key, values in rounds.items()}
    print(f"{'env':<40} {'µs/step':>9} {'steps/s':>10}")
    for name, label in (
        ("panda", f"{PANDA} (gym.make)"),
        ("pusher", "Pusher-v5 (gym.make)"),
        ("vector", f"vector, N = {args.num_envs}, threads auto ({vec.unwrapped.threads})"),
        ("serial", f"vector, N = {args.num_envs}, threads=1"),
        ("raw1", "mj_step2 + mj_step1, 1 model"),
        ("rawN", f"mj_step2 + mj_step1, {args.num_envs} models"),
    ):
        print(f"{label:<40} {best[name] * 1e6:9.2f} {1 / best[name]:10.0f}")
    print(f"Panda step / Pusher-v5 step: {best['panda'] / best['pusher']:.2f} (goal <= 1)")
    auto, one = best["panda"] / best["vector"], best["panda"] / best["serial"]
    print(f"vector / single steps/s at N = {args.num_envs}, best rounds: {auto:.2f}x (threads "
          f"auto), {one:.2f}x (threads=1); goal >= 4")  # fmt: skip
    for key, label in (("vector", "threads auto"), ("serial", "threads=1")):
        ratios = np.array(rounds["panda"]) / np.array(rounds[key])
        print(f"  round by round, {label}: median {np.median(ratios):.2f}x, "
              f"range {ratios.min():.2f}-{ratios.max():.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
