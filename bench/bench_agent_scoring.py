"""Agent scoring, before and after issue 17: per-rollout (torch) vs one batched run (float64).

    python bench/bench_agent_scoring.py [--model results/residual/model.zip] [--episodes 36]

Scores one agent on ``--episodes`` test_v2 episodes (the first scenarios, one varied episode
each) three ways, in one process, and prints the wall time of each and the ratios:

- *before*: today's per-rollout scoring — one ``gym.make`` env per episode, SB3's torch
  ``predict`` every agent period (``ResidualANNPFTICPolicy(forward="torch")``, what ``forcetrack
  evaluate`` ran for models);
- *per-rollout float64*: the same loop with the float64 forward pass (isolates the batching);
- *after*: ``train.agent_scoring.score_runs`` — all episodes in one native vector run with
  ``ResidualBatchPolicy``.

The batched and the per-rollout float64 metrics are asserted equal (the same bits). Figures depend
on the machine's load: compare ratios from one run.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np

from policies.residual.agent import ResidualANNPFTICPolicy
from train.agent_scoring import score_runs
from train.metrics import compute_metrics
from train.rollout import rollout
from train.splits import EPISODE_VARIATION, TEST_V2, TEST_V2_SEED_BASE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", default="results/residual/model.zip")
    parser.add_argument("--episodes", type=int, default=36)
    args = parser.parse_args()
    scenarios = [TEST_V2[k % len(TEST_V2)] for k in range(args.episodes)]
    runs = [
        (s.env_kwargs, EPISODE_VARIATION.options(s, TEST_V2_SEED_BASE + k // len(TEST_V2)),
         TEST_V2_SEED_BASE + k // len(TEST_V2))
        for k, s in enumerate(scenarios)
    ]  # fmt: skip
    score_runs(args.model, runs[:1])  # compile the kernels first (not timed)
    timings = {}
    results = {}
    for name, forward in (("before (per rollout, torch)", "torch"),
                          ("per rollout, float64", "float64")):  # fmt: skip
        policy = ResidualANNPFTICPolicy(args.model, forward=forward)
        start = time.perf_counter()
        results[name] = [
            compute_metrics(rollout(policy, kw, seed=seed, options=options))["rms_force_error_N"]
            for kw, options, seed in runs
        ]
        timings[name] = time.perf_counter() - start
    start = time.perf_counter()
    batched = [m["rms_force_error_N"] for m in score_runs(args.model, runs)]
    timings["after (batched, float64)"] = time.perf_counter() - start
    assert batched == results["per rollout, float64"], "batched rows differ from single rollouts"
    before = timings["before (per rollout, torch)"]
    print(f"{args.episodes} episodes of {args.model}")
    for name, seconds in timings.items():
        print(f"  {name:30s} {seconds:7.1f} s   {before / seconds:5.1f}× of before")
    torch_rms = np.array(results["before (per rollout, torch)"])
    print(f"  torch vs float64 mean RMS: {torch_rms.mean():.5f} vs {np.mean(batched):.5f} N")


if __name__ == "__main__":
    main()
