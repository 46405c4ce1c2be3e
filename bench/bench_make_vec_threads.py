"""``gym.make_vec("forcetrack/TwoLinkWall-v0")`` native against ``vectorization_mode="sync"``, idle
and busy.

    python bench/bench_make_vec_threads.py [--sizes 16 256 1024] [--busy 2] [--before DIR]

What a user of a CleanRL-style loop meets: torch imported first and a small torch MLP evaluated
on every batch of observations (as a policy would be), then the env stepped with its actions. Each
row is measured twice, on an idle machine and beside ``--busy`` other jobs (busy-loop
subprocesses, one core each: "the other jobs" of a shared machine), and prints env-steps/s of the
env part alone (the MLP's time is excluded; the best window of 100 steps in ``--seconds``, the cost
without the interference of the moment) for the native vector env and for Gymnasium's
``SyncVectorEnv`` of single envs.

``--before DIR`` also measures another checkout of the project (e.g. ``git archive main | tar -x
-C DIR``), each tree in its own fresh interpreter with no thread-related environment variable
set, so one run gives before/after figures on the same machine under the same load.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
THREAD_VARIABLES = (
    "OMP_WAIT_POLICY",
    "NUMBA_NUM_THREADS",
    "NUMBA_THREADING_LAYER",
    "GOMP_SPINCOUNT",
)
BUSY_LOOP = "while True: pass"
WINDOW = 100  # vector steps per timed window


def measure(n: int, mode: str, seconds: float) -> float:
    """Env-steps/s of the env part of a torch-policy loop (runs in the measured interpreter)."""
    import gymnasium as gym  # neither loads an OpenMP runtime: torch is the first that does
    import numpy as np
    import torch

    torch.manual_seed(0)
    policy = torch.nn.Sequential(
        torch.nn.Linear(19, 64), torch.nn.Tanh(), torch.nn.Linear(64, 64), torch.nn.Tanh(),
        torch.nn.Linear(64, 2),
    )  # fmt: skip
    env = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", num_envs=n, vectorization_mode=mode
    )
    obs, _ = env.reset(seed=0)
    best = 0.0  # env-steps/s of the best window: the cost without interference, as bench_vector
    window_time, window_steps, steps = 0.0, 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds or steps < 100:
        with torch.no_grad():  # a small torque around the hold torque: no runaway in the window
            action = 60.0 + 5.0 * policy(torch.as_tensor(obs, dtype=torch.float32)).numpy()
        begin = time.perf_counter()
        obs, _, _, _, _ = env.step(action.astype(np.float64))
        steps += 1
        if steps <= 20:  # warm-up
            continue
        window_time += time.perf_counter() - begin
        window_steps += 1
        if window_steps == WINDOW:
            best = max(best, n * window_steps / window_time)
            window_time, window_steps = 0.0, 0
    env.close()
    if window_steps and (best == 0.0 or window_steps >= WINDOW // 2):  # a slow run's last window
        best = max(best, n * window_steps / window_time)
    return best


@contextlib.contextmanager
def busy_jobs(count: int) -> Iterator[None]:
    """``count`` busy-loop subprocesses for the duration of the block."""
    jobs = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(count)]
    try:
        time.sleep(0.5 if count else 0.0)
        yield
    finally:
        for job in jobs:
            job.kill()
            job.wait()


def run_child(tree: Path, n: int, mode: str, seconds: float) -> float:
    """``measure`` in a fresh interpreter importing ``tree``, thread variables unset."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    env["PYTHONPATH"] = str(tree)
    code = (
        f"import sys; sys.path.insert(0, {str(ROOT / 'bench')!r}); "
        "from bench_make_vec_threads import measure; "
        f"print(measure({n}, {mode!r}, {seconds}))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 256, 1024])
    parser.add_argument("--busy", type=int, default=2, help="busy-loop jobs beside the loop")
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    parser.add_argument("--before", type=Path, help="another checkout to measure too")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    trees = [("after (this tree)", ROOT)]
    if args.before is not None:
        trees.insert(0, ("before", args.before.resolve()))
    for _, tree in trees:  # compile every kernel outside the timed runs
        run_child(tree, 16, "sync", 0.2)
        run_child(tree, 16, "vector_entry_point", 0.2)
    rows = []
    print(f"{'tree':18} {'load':>8} {'N':>6} {'native':>12} {'sync':>12} {'native/sync':>12}")
    for busy in (0, args.busy):
        with busy_jobs(busy):
            for n in args.sizes:
                for label, tree in trees:
                    native = run_child(tree, n, "vector_entry_point", args.seconds)
                    sync = run_child(tree, n, "sync", args.seconds)
                    load = f"{busy} busy" if busy else "idle"
                    rows.append(dict(tree=label, busy=busy, n=n, native=native, sync=sync))
                    print(
                        f"{label:18} {load:>8} {n:>6} {native:>12,.0f} {sync:>12,.0f} "
                        f"{native / sync:>11.2f}×",
                        flush=True,
                    )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
