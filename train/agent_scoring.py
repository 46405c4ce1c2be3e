"""Score residual agents in batch: a whole scenario set in one native vector run per agent.

Before: ``forcetrack evaluate`` ran each agent episode alone — one ``gym.make`` env,
one Python ``predict`` per 1 ms step and SB3's torch forward every 20 ms — while the classical
controllers ran their whole suite as one batch. Here an agent's episodes run together too:
``train.rollout.rollout_batch`` steps one native ``forcetrack/TwoLinkWall-v0`` vector env with
``policies.residual.batch_policy.ResidualBatchPolicy`` (the controller kernel on every row, the
agent's features in numba, one float64 forward pass per decision for all rows in contact). Every
row reproduces the single-episode ``ResidualANNPFTICPolicy`` bit for bit, so the metrics are the
same numbers, only sooner (``bench/bench_agent_scoring.py`` measures the before/after).

- ``batch_policy``: the batched policy of a spec (a model ``.zip``, or any classical name);
- ``score_runs``: the metrics of many (env keywords, reset options, seed) episodes of one spec.

``train.evaluate`` uses both for its batched backend, the study (``train.study.v2``) for its
validation and test scoring.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from forcetrack.train.metrics import compute_metrics
from forcetrack.train.registry import build_policy, is_model
from forcetrack.train.rollout import Trajectory, rollout_batch

# Rows per vector run: each row records 10,000 steps × 22 floats (1.8 MB), so memory stays
# bounded however many episodes are scored; rows are independent, so chunking changes nothing.
BATCH_ROWS = 128
Run = tuple[dict[str, Any], dict[str, Any], int]  # (env keywords, reset options, seed)


def batch_policy(spec: str) -> Any:
    """A policy that predicts on a whole batch: a model's ``ResidualBatchPolicy`` (float64
    forward pass), or the classical policy of ``spec`` (they are batched already)."""
    if is_model(spec):
        from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

        return ResidualANNPFTICPolicy(spec).batch()
    return build_policy(spec)


def batchable(spec: str) -> bool:
    """Whether ``batch_policy`` can run ``spec`` (a model: only with its float64 pass)."""
    if not is_model(spec):
        return True
    from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

    return getattr(ResidualANNPFTICPolicy(spec), "network", None) is not None


def trajectories(spec: str, runs: Sequence[Run]) -> list[Trajectory]:
    """The first episode of each run, in vector runs of at most ``BATCH_ROWS`` rows."""
    out: list[Trajectory] = []
    for start in range(0, len(runs), BATCH_ROWS):
        out += rollout_batch(batch_policy(spec), runs[start : start + BATCH_ROWS])
    return out


def score_runs(spec: str, runs: Sequence[Run]) -> list[dict[str, Any]]:
    """``train.metrics`` of each run's episode (with its true wall position)."""
    scored = []
    for trajectory in trajectories(spec, runs):
        metrics = compute_metrics(trajectory)
        metrics["true_wall_position"] = trajectory.wall_position
        scored.append(metrics)
    return scored
