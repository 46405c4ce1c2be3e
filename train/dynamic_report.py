"""The ``dynamic`` group's tables from ``runs.json``: the goal's numbers per policy against
the PRIVILEGED ``annpftic-oracle``, and each surface kind's median RMS force error.

    # writes goal.md there, prints it:
    python -m forcetrack.train.dynamic_report results/eval_dynamic
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.eval_summary import table_label
from forcetrack.train.jobs import HelpFormatter, run_cli, write_atomic
from forcetrack.train.metrics import failed
from forcetrack.train.registry import ORACLE

KINDS = ("change", "motion", "friction", "combined")


def surface_kind(scenario: str) -> str:
    """Which surface a dynamic scenario has: a stiffness change, motion, friction, or several."""
    has = ("to" in scenario.split("_")[1], "motion" in scenario, "_mu" in scenario)
    if sum(has) > 1:
        return "combined"
    return KINDS[has.index(True)]


def _stat(values: list[float], reduce: Any) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(reduce(finite)) if finite else math.nan


def _scenario_means(runs: list[dict[str, Any]], policy: str, metric: str) -> dict[str, float]:
    values: dict[str, list[float]] = {}
    for r in runs:
        if r["policy"] == policy and metric in r:
            values.setdefault(r["scenario"], []).append(r[metric])
    return {name: _stat(v, np.mean) for name, v in values.items()}


def worst_scenario_ratio(runs: list[dict[str, Any]], policy: str, metric: str) -> float:
    """max over scenarios of (the policy's mean over seeds) / (the oracle's)."""
    mine, bound = _scenario_means(runs, policy, metric), _scenario_means(runs, ORACLE, metric)
    ratios = [v / bound[k] for k, v in mine.items() if k in bound and bound[k] > 0]
    return _stat(ratios, np.max)


def goal_rows(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per policy: failures, median and worst RMS e_F, worst peak error after a change, worst
    RMS y error in contact with friction, and the median RMS e_F of each surface kind."""
    policies = list(dict.fromkeys(r["policy"] for r in runs))
    rows = []
    for policy in policies:
        mine = [r for r in runs if r["policy"] == policy]
        rms = [r["rms_force_error_N"] for r in mine]
        change = [
            r["peak_force_error_after_change_N"]
            for r in mine
            if "peak_force_error_after_change_N" in r
        ]
        rough = [
            r["rms_y_error_contact_mm"] for r in mine if surface_kind(r["scenario"]) == "friction"
        ]
        row = {
            "policy": policy,
            "failed": sum(failed(r) for r in mine),
            "runs": len(mine),
            "median_rms": _stat(rms, np.median),
            "worst_rms": _stat(rms, np.max),
            "median_peak_change": _stat(change, np.median),
            "worst_peak_change": _stat(change, np.max),
            "worst_y_friction": _stat(rough, np.max),
            "ratio_rms": worst_scenario_ratio(runs, policy, "rms_force_error_N"),
            "ratio_peak": worst_scenario_ratio(runs, policy, "peak_force_error_after_change_N"),
        }
        for kind in KINDS:
            values = [r["rms_force_error_N"] for r in mine if surface_kind(r["scenario"]) == kind]
            row[f"median_rms_{kind}"] = _stat(values, np.median)
        rows.append(row)
    return rows


def _ratio(value: float, oracle: float) -> str:
    return f"{value:.3g} ({value / oracle:.2g}×)" if oracle > 0 else f"{value:.3g}"


def markdown(runs: list[dict[str, Any]]) -> str:
    """The two tables (numbers, and in brackets the ratio to the oracle's)."""
    rows = goal_rows(runs)
    oracle = next(r for r in rows if r["policy"] == ORACLE)
    lines = [
        "| policy | failed | median RMS e_F [N] | worst RMS e_F [N] | peak e_F after a change, "
        "median / worst [N] | worst RMS e_y, friction rows [mm] | worst scenario ÷ oracle: "
        "RMS e_F / peak after a change |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        name = table_label(r["policy"])
        lines.append(
            f"| {name} | {r['failed']}/{r['runs']}"
            f" | {_ratio(r['median_rms'], oracle['median_rms'])}"
            f" | {_ratio(r['worst_rms'], oracle['worst_rms'])}"
            f" | {r['median_peak_change']:.3g} / "
            f"{_ratio(r['worst_peak_change'], oracle['worst_peak_change'])}"
            f" | {r['worst_y_friction']:.2f} | {r['ratio_rms']:.2g}× / {r['ratio_peak']:.2g}× |"
        )
    lines += [
        "",
        "| policy | " + " | ".join(f"median RMS e_F, {k} [N]" for k in KINDS) + " |",
        "|---|" + "---|" * len(KINDS),
    ]
    for r in rows:
        cells = " | ".join(_ratio(r[f"median_rms_{k}"], oracle[f"median_rms_{k}"]) for k in KINDS)
        lines.append(f"| {table_label(r['policy'])} | {cells} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.dynamic_report",
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument(
        "folder", type=Path, help="an evaluation folder of the dynamic suite (its runs.json)"
    )
    return run_cli(parser, argv, _run)


def _run(args: argparse.Namespace) -> int:
    from forcetrack.policies.residual.saved import read_json
    from forcetrack.train.metrics import check_run_records

    path = args.folder / "runs.json"
    runs = check_run_records(read_json(path), str(path))
    text = markdown(runs)
    write_atomic(args.folder / "goal.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
