"""The Panda groups' goal table and per-scenario medians (``results/eval_panda/runs.json``, the
held-out ``results/eval_panda_test/runs.json``), and their figures (``python -m
forcetrack.train.panda_report results/eval_panda --plots SCENARIO ...``).

The goal (issue text, README): on the ``panda`` group the best non-privileged controller fails
no episode, has a median RMS force error ≤ 2× the privileged bound's and its worst scenario
≤ 3× the bound's. A scenario's value is the median over its seeds; "best" is the
non-privileged policy with the fewest failed runs, then the lowest median."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.policies.residual.saved import read_json
from forcetrack.train.jobs import write_atomic
from forcetrack.train.metrics import failed
from forcetrack.train.registry import PANDA_ORACLE, is_privileged

BOUND = PANDA_ORACLE


def _num(value: float) -> str:
    """Three significant digits (the bound's errors reach 1e-5 N)."""
    from forcetrack.train.tables import sig3

    return sig3(value)


def _percent(force: float) -> str:
    """A force error as a percentage of F_d's mean (20 N in both of the task's cases)."""
    from forcetrack.envs.panda.task import CASE_FORCES

    mean = CASE_FORCES[1][0]  # Case 2's mean is Case 1's constant F_d
    return f"{_num(100.0 * force / mean)} %"


def scenario_medians(runs: list[dict[str, Any]], policy: str) -> dict[str, float]:
    """Per scenario, the median over seeds of the RMS force error (N); a run with no steady
    contact window (a diverged one) has none (NaN) and counts among the failed runs instead."""
    out: dict[str, list[float]] = {}
    for r in runs:
        if r["policy"] == policy:
            out.setdefault(r["scenario"], []).append(r["rms_force_error_N"])
    return {s: float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan for s, v in out.items()}


def goal_rows(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per policy: failed runs, median and worst scenario (N), and as multiples of the
    bound's."""
    bound = scenario_medians(runs, BOUND)
    bound_median = float(np.median([v for v in bound.values() if math.isfinite(v)]))
    bound_worst = max(v for v in bound.values() if math.isfinite(v))
    rows = []
    for policy in dict.fromkeys(r["policy"] for r in runs):
        medians = scenario_medians(runs, policy)
        values = [v for v in medians.values() if math.isfinite(v)]
        mine = [r for r in runs if r["policy"] == policy]
        worst = max(medians, key=lambda s: medians[s] if math.isfinite(medians[s]) else math.inf)
        rows.append({
            "policy": policy,
            "privileged": is_privileged(policy),
            "failed": sum(failed(r) for r in mine),
            "runs": len(mine),
            "median": float(np.median(values)),
            "worst": medians[worst],
            "worst_scenario": worst,
            "median_ratio": float(np.median(values)) / bound_median,
            "worst_ratio": medians[worst] / bound_worst,
        })  # fmt: skip
    return rows


def markdown(runs: list[dict[str, Any]]) -> str:
    """The goal table, then every scenario's median RMS force error per policy."""
    from forcetrack.train.eval_summary import table_label
    from forcetrack.train.tables import markdown_table

    rows = goal_rows(runs)
    header = ("policy", "failed runs", "median RMS e_F [N]", "× bound", "worst scenario [N]",
              "× bound's worst", "worst scenario")  # fmt: skip
    body = [
        [table_label(r["policy"]), f"{r['failed']}/{r['runs']}", _num(r["median"]),
         _num(r["median_ratio"]), _num(r["worst"]), _num(r["worst_ratio"]), r["worst_scenario"]]
        for r in rows
    ]  # fmt: skip
    candidates = [r for r in rows if not r["privileged"]]
    best = min(candidates, key=lambda r: (r["failed"], r["median"]))
    met = best["failed"] == 0 and best["median_ratio"] <= 2.0 and best["worst_ratio"] <= 3.0
    bound = next(r for r in rows if r["policy"] == BOUND)
    verdict = (
        f"Best non-privileged: **{best['policy']}** — fails {best['failed']} of {best['runs']} "
        f"runs, median {_num(best['median_ratio'])}× and worst {_num(best['worst_ratio'])}× the "
        f"bound's: goal {'met' if met else 'not met'}. In newtons: its median scenario "
        f"{_num(best['median'])} N ({_percent(best['median'])} of F_d's mean), the bound's "
        f"{_num(bound['median'])} N ({_percent(bound['median'])}); its worst "
        f"{_num(best['worst'])} N ({_percent(best['worst'])}), the bound's worst "
        f"{_num(bound['worst'])} N ({_percent(bound['worst'])})."
    )
    policies = [r["policy"] for r in rows]
    per = {p: scenario_medians(runs, p) for p in policies}
    scenarios = list(dict.fromkeys(r["scenario"] for r in runs))
    detail = markdown_table(
        ("scenario", *(table_label(p) for p in policies)),
        [[s, *(_num(per[p].get(s, math.nan)) for p in policies)] for s in scenarios],
    )
    return f"{markdown_table(header, body)}\n\n{verdict}\n\n{detail}\n"


def plots(out: Path, policies: Sequence[str], scenario: str) -> None:
    """Force tracking, tangential path error and joint torques of one seed of ``scenario``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from forcetrack.train.panda_rollout import rollout_panda
    from forcetrack.train.registry import PANDA, build_policy
    from forcetrack.train.scenarios import get_suite

    row = {s.name: s for group in ("panda", "panda-test") for s in get_suite(group)}[scenario]
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for spec in policies:
        traj = rollout_panda(build_policy(spec, PANDA), row.env_kwargs, 1000, row.options)
        style = {"ls": "--", "color": "k"} if is_privileged(spec) else {}
        axes[0].plot(traj.t, traj.force, label=spec, lw=1.0, **style)
        axes[1].plot(traj.t, 1e3 * (traj.x[:, 1] - traj.x_des[:, 1]), lw=1.0, **style)
        axes[2].plot(traj.t, np.abs(traj.torque).max(axis=1), lw=1.0, **style)
    axes[0].plot(traj.t, traj.force_des, color="0.6", lw=0.8, label="F_d")
    axes[0].set_ylabel("normal force [N]")
    axes[1].set_ylabel("path error y [mm]")
    axes[2].set_ylabel("max |τ_i| [N·m]")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"PandaWall-v0, {scenario}")
    fig.tight_layout()
    target = out / f"{scenario}.png"
    temporary = target.with_name(f".{target.name}.tmp.png")  # a killed run leaves no half figure
    fig.savefig(temporary, dpi=110)
    plt.close(fig)
    os.replace(temporary, target)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="the panda group's goal table and figures")
    parser.add_argument("folder", type=Path, help="an evaluation folder with runs.json")
    parser.add_argument("--plots", nargs="*", default=None, help="scenarios to plot")
    args = parser.parse_args(argv)
    runs = read_json(args.folder / "runs.json")
    write_atomic(args.folder / "goal.md", markdown(runs))
    print(markdown(runs))
    policies = list(dict.fromkeys(r["policy"] for r in runs))
    for scenario in args.plots or ():
        plots(args.folder, policies, scenario)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
