"""Env-steps per second of batched simulation (+ the ANNPFTIC controller), side by side.

    python bench/bench_vector.py [--window 300] [--repeats 5] [--numpy]

Rows, all in one process on the same machine:

- ``gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=N)`` (the native
  ``TwoLinkWallVectorEnv``) with
  ``ANNPFTICPolicy.predict`` on the (N, 19) batch, for N ∈ {1, 64, 1024, 16384}, and sim alone;
- ``SyncVectorEnv`` over N single envs (``gym.make``) with the same batched controller, and sim
  alone, for N ∈ {1, 64, 1024};
- ``gym.make_vec("Reacher-v5", num_envs=8)`` (MuJoCo, sync), sim alone with random actions;
- ``--numpy``: the sim-step experiment, numba ``prange`` kernel vs the same RK4 written as
  vectorized numpy over the batch (a lower bound for numpy: no contact-event location, no
  measurement or reward), in µs per batch step.

Each row times ``--window`` consecutive steps from a fresh ``reset`` (the free-space start of an
episode; resets are outside the timer) and keeps the best of ``--repeats`` (the usual estimator of
cost without interference; one window for the slow SyncVectorEnv at N = 1024), except the
"whole episode" row: one full 10 s episode of N = 1024 arms, whose contact phase (3.2–6.3 s)
costs about 10 % more per step. "sim alone" steps a fixed torque. Env-steps/s = N × vector steps
per second.

Parallel kernels need every core: run this on an otherwise idle machine. With numba's OpenMP
layer (GNU libgomp, spin-waiting by default) one busy core elsewhere can stall each parallel step
by a scheduler time slice: measured here, N = 1024 with ANNPFTIC fell from 2.7 M to 0.08 M
env-steps/s while another process ran. ``OMP_WAIT_POLICY=passive`` held 1.5 M under that load but
gives only 1.5 M when idle too; ``NUMBA_THREADING_LAYER=workqueue`` 1.1–1.25 M either way.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numba
import numpy as np

from forcetrack import envs  # registers forcetrack/TwoLinkWall-v0
from forcetrack.envs.config import (
    P_BE,
    P_DISTURBANCE,
    P_FRICTION,
    P_G,
    P_KE,
    P_L1,
    P_L2,
    P_M1,
    P_M2,
    P_XE,
)
from forcetrack.policies import ANNPFTICPolicy

HOLD = np.array([60.0, 20.0])  # a torque that keeps the arm up for 10 s without terminating


def best_window(
    reset: Callable[[], np.ndarray], step: Callable[[np.ndarray], np.ndarray], window: int,
    repeats: int,
) -> float:  # fmt: skip
    """Best seconds per step over ``repeats`` windows of ``window`` steps from a fresh reset."""
    best = math.inf
    for _ in range(repeats):
        obs = reset()
        start = time.perf_counter()
        for _ in range(window):
            obs = step(obs)
        best = min(best, (time.perf_counter() - start) / window)
    return best


def closed_loop(env: gym.vector.VectorEnv, n: int, controller: bool):
    """reset/step closures: ANNPFTIC's batched predict feeding the vector env, or a fixed torque."""
    policy = ANNPFTICPolicy()
    hold = np.tile(HOLD, (n, 1))

    def reset() -> np.ndarray:
        policy.reset(n)
        return env.reset(seed=0)[0]

    def step(obs: np.ndarray) -> np.ndarray:
        action = policy.predict(obs)[0] if controller else hold
        return env.step(action)[0]

    return reset, step


def warm(reset, step, steps: int = 20) -> None:
    obs = reset()
    for _ in range(steps):
        obs = step(obs)


def repeats_for(n: int, repeats: int, slow: bool = False) -> int:
    # Small batches are fast: more windows for a stable best-of, at no real cost. A slow baseline
    # (SyncVectorEnv over 1024 envs, ~20 ms a step) gets one window: it is not close to the rest.
    if slow:
        return 1
    return repeats * (10 if n <= 64 else 1)


def bench_native(n: int, window: int, repeats: int, controller: bool) -> float:
    env = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n)
    reset, step = closed_loop(env, n, controller)
    warm(reset, step)
    seconds = best_window(reset, step, window, repeats_for(n, repeats))
    env.close()
    return seconds


def bench_whole_episode(n: int) -> float:
    env = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n)
    reset, step = closed_loop(env, n, controller=True)
    warm(reset, step)
    seconds = best_window(reset, step, envs.MAX_EPISODE_STEPS, 1)
    env.close()
    return seconds


def bench_sync(n: int, window: int, repeats: int, controller: bool) -> float:
    env = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n, vectorization_mode="sync")
    reset, step = closed_loop(env, n, controller)
    warm(reset, step, 5)
    seconds = best_window(reset, step, window, repeats_for(n, repeats, slow=n >= 1024))
    env.close()
    return seconds


def bench_reacher(n: int, window: int, repeats: int) -> float:
    env = gym.make_vec("Reacher-v5", num_envs=n)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(window)]
    counter = iter(range(10**12))

    def reset() -> np.ndarray:
        return env.reset(seed=0)[0]

    def step(obs: np.ndarray) -> np.ndarray:
        return env.step(actions[next(counter) % window])[0]

    warm(reset, step)
    seconds = best_window(reset, step, window, repeats_for(n, repeats))
    env.close()
    return seconds


# ---------------------------------------------------------------------- numpy experiment
def numpy_rk4_step(state: np.ndarray, t: float, tau: np.ndarray, p: np.ndarray, h: float) -> None:
    """One RK4 step of eq. (7) over a batch in vectorized numpy (contact mode fixed per row).

    A deliberately cheaper stand-in for ``step_arm`` (no event location, measurement, reward) to
    bound from below what vectorized numpy would cost; the library does not use it.
    """
    m1, m2, l1, l2, g = p[:, P_M1], p[:, P_M2], p[:, P_L1], p[:, P_L2], p[:, P_G]
    ke, be, xe = p[:, P_KE], p[:, P_BE], p[:, P_XE]
    fr, dist = p[:, P_FRICTION], p[:, P_DISTURBANCE]

    def acc(t, q1, q2, dq1, dq2, contact):
        c2, s2 = np.cos(q2), np.sin(q2)
        c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)
        m11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2
        m12 = m2 * (l2 * l2 + l1 * l2 * c2)
        m22 = m2 * l2 * l2
        hh = m2 * l1 * l2 * s2
        g2 = m2 * l2 * g * c12
        g1 = (m1 + m2) * l1 * g * c1 + g2
        f1 = fr * (3.0 * dq1 + 0.8 * np.sign(dq1))
        f2 = fr * (dq2 + 1.1 * np.sign(dq2))
        d1, d2 = -3.0 * dist * math.cos(2.0 * t), 3.0 * dist * math.sin(t)
        rhs1 = tau[:, 0] + hh * dq2 * dq1 + hh * (dq1 + dq2) * dq2 - g1 - f1 - d1
        rhs2 = tau[:, 1] - hh * dq1 * dq1 - g2 - f2 - d2
        j11, j12 = -l1 * s1 - l2 * s12, -l2 * s12
        fx = np.where(contact, ke * (l1 * c1 + l2 * c12 - xe) + be * (j11 * dq1 + j12 * dq2), 0.0)
        rhs1 = rhs1 - j11 * fx
        rhs2 = rhs2 - j12 * fx
        det = m11 * m22 - m12 * m12
        return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det

    q1, q2, dq1, dq2 = state[:, 0], state[:, 1], state[:, 2], state[:, 3]
    contact = l1 * np.cos(q1) + l2 * np.cos(q1 + q2) >= xe
    a1, a2 = acc(t, q1, q2, dq1, dq2, contact)
    k = 0.5 * h
    b1, b2 = acc(t + k, q1 + k * dq1, q2 + k * dq2, dq1 + k * a1, dq2 + k * a2, contact)
    v1, v2 = dq1 + k * a1, dq2 + k * a2
    c1, c2 = acc(t + k, q1 + k * v1, q2 + k * v2, dq1 + k * b1, dq2 + k * b2, contact)
    w1, w2 = dq1 + k * b1, dq2 + k * b2
    u1, u2 = dq1 + h * c1, dq2 + h * c2
    e1, e2 = acc(t + h, q1 + h * w1, q2 + h * w2, u1, u2, contact)
    s = h / 6.0
    state[:, 0] = q1 + s * (dq1 + 2.0 * v1 + 2.0 * w1 + u1)
    state[:, 1] = q2 + s * (dq2 + 2.0 * v2 + 2.0 * w2 + u2)
    state[:, 2] = dq1 + s * (a1 + 2.0 * b1 + 2.0 * c1 + e1)
    state[:, 3] = dq2 + s * (a2 + 2.0 * b2 + 2.0 * c2 + e2)


def numpy_experiment(sizes: tuple[int, ...], window: int) -> list[tuple[int, float, float]]:
    from forcetrack.envs.vector_kernel import step_parallel

    rows = []
    for n in sizes:
        env = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n).unwrapped
        env.reset(seed=0)
        actions = np.tile(HOLD, (n, 1))
        # The kernel's persistent bundles, as env.step passes them (but no time limit).
        model = env._model._replace(max_steps=0)
        args = (numba.get_num_threads(), model, env._arm, env._outputs, actions, env._active)
        step_parallel(*args)
        start = time.perf_counter()
        for _ in range(window):
            step_parallel(*args)
        kernel_seconds = (time.perf_counter() - start) / window
        state = env._states.copy()
        plant = env._plant
        numpy_rk4_step(state, 0.0, actions, plant, env.dt)
        start = time.perf_counter()
        for k in range(window):
            numpy_rk4_step(state, k * env.dt, actions, plant, env.dt)
        vectorized = (time.perf_counter() - start) / window
        rows.append((n, kernel_seconds * 1e6, vectorized * 1e6))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=int, default=300, help="steps per timed window")
    parser.add_argument("--repeats", type=int, default=5, help="windows per row (best kept)")
    parser.add_argument("--numpy", action="store_true", help="also run the numpy experiment")
    args = parser.parse_args()
    w, r = args.window, args.repeats
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(
        f"1-min load average {load:.2f} before the run; {os.cpu_count()} CPU cores; "
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads); "
        f"numpy {np.__version__}; "
        f"gymnasium {gym.__version__}"
    )

    # (label, kind, N, seconds per vector step); kind pairs native rows with their sync row.
    # Each row is printed as soon as it is measured (the whole run takes minutes on a loaded
    # machine); the native-vs-sync ratios follow once the sync rows are in.
    rows: list[tuple[str, str, int, float]] = []
    print(f"\n{'setup':<42} {'N':>6} {'µs/step':>10} {'env-steps/s':>13}", flush=True)

    def row(label: str, kind: str, n: int, seconds: float) -> None:
        rows.append((label, kind, n, seconds))
        print(f"{label:<42} {n:>6} {seconds * 1e6:10.1f} {n / seconds:13,.0f}", flush=True)

    for n in (1, 64, 1024, 16384):
        row("native vector + ANNPFTIC", "ctrl", n, bench_native(n, w, r, controller=True))
    for n in (1, 64, 1024, 16384):
        row("native vector, sim alone", "sim", n, bench_native(n, w, r, controller=False))
    row("native vector + ANNPFTIC, whole episode", "", 1024, bench_whole_episode(1024))
    for n in (1, 64, 1024):
        row("SyncVectorEnv + ANNPFTIC", "sync ctrl", n, bench_sync(n, w, r, True))
    for n in (1, 64, 1024):
        row("SyncVectorEnv, sim alone", "sync sim", n, bench_sync(n, w, r, False))
    try:
        row("Reacher-v5 make_vec (sync), sim alone", "", 8, bench_reacher(8, w, r))
    except (gym.error.DependencyNotInstalled, ImportError) as error:
        print(f"skipping Reacher-v5: {error}")

    print(f"numba threading layer used: {numba.threading_layer()}")
    sync = {(kind, n): seconds for _, kind, n, seconds in rows if kind.startswith("sync")}
    print(f"\n{'native vs SyncVectorEnv':<42} {'N':>6} {'speed-up':>10}")
    for label, kind, n, seconds in rows:
        reference = sync.get(("sync " + kind, n)) if kind in ("ctrl", "sim") else None
        if reference:
            print(f"{label:<42} {n:>6} {reference / seconds:9.1f}×")

    if args.numpy:
        print(f"\n{'sim step, µs per batch step':<30} {'N':>6} {'numba prange':>13} {'numpy':>10}")
        for n, kernel, vectorized in numpy_experiment((1, 64, 1024, 16384), w):
            print(f"{'':<30} {n:>6} {kernel:13.1f} {vectorized:10.1f}")


if __name__ == "__main__":
    main()
