"""Agent scoring, per-rollout (torch) vs one batched run (float64).

    python bench/bench_agent_scoring.py [--model results/residual/model.zip] [--sample 12]

Scores one agent on the whole test_v2 (36 scenarios × 5 varied episodes, 180 episodes) in one
batched run, and on a ``--sample`` of those episodes per rollout (a per-rollout cost is linear in
the episodes), in one process; prints the wall time per episode of each and the ratios:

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

from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.train.agent_scoring import score_runs
from forcetrack.train.metrics import compute_metrics
from forcetrack.train.rollout import rollout
from forcetrack.train.splits import EPISODE_VARIATION, TEST_V2, TEST_V2_SEED_BASE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", default="results/residual/model.zip")
    parser.add_argument("--episodes", type=int, default=5, help="per test_v2 scenario (batched)")
    parser.add_argument("--sample", type=int, default=12, help="episodes run per rollout")
    args = parser.parse_args()
    runs = [
        (s.env_kwargs, EPISODE_VARIATION.options(s, TEST_V2_SEED_BASE + k), TEST_V2_SEED_BASE + k)
        for k in range(args.episodes) for s in TEST_V2
    ]  # fmt: skip
    sample = runs[:: max(1, len(runs) // args.sample)][: args.sample]
    score_runs(args.model, runs[:1])  # compile the kernels first (not timed)
    timings = {}
    counts = {}
    results = {}
    for name, forward in (("before (per rollout, torch)", "torch"),
                          ("per rollout, float64", "float64")):  # fmt: skip
        policy = ResidualANNPFTICPolicy(args.model, forward=forward)
        start = time.perf_counter()
        results[name] = [
            compute_metrics(rollout(policy, kw, seed=seed, options=options))["rms_force_error_N"]
            for kw, options, seed in sample
        ]
        timings[name], counts[name] = time.perf_counter() - start, len(sample)
    start = time.perf_counter()
    metrics = score_runs(args.model, runs)
    name = "after (batched, float64)"
    timings[name], counts[name] = time.perf_counter() - start, len(runs)
    batched = {id(r): m["rms_force_error_N"] for r, m in zip(runs, metrics, strict=True)}
    assert [batched[id(r)] for r in sample] == results["per rollout, float64"], (
        "batched rows differ from single rollouts"
    )
    per_episode = {name: timings[name] / counts[name] for name in timings}
    before = per_episode["before (per rollout, torch)"]
    print(f"{args.model}: {len(runs)} test_v2 episodes batched, {len(sample)} per rollout")
    for name, seconds in per_episode.items():
        print(f"  {name:30s} {timings[name]:7.1f} s for {counts[name]:3d} episodes = "
              f"{seconds:6.3f} s/episode   {before / seconds:5.1f}× of before")  # fmt: skip
    torch_rms = np.array(results["before (per rollout, torch)"])
    print(
        f"  sample mean RMS, torch vs float64: {torch_rms.mean():.5f} vs "
        f"{np.mean(results['per rollout, float64']):.5f} N"
    )


if __name__ == "__main__":
    main()
