"""An evaluation's summaries: per (policy, scenario) statistics over seeds, the markdown tables
and CSV ``forcetrack evaluate`` writes, and its plots against the one-parameter sweeps.

The rollouts themselves are ``train.evaluate``'s; this module only reads their metric dicts.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.jobs import staged_output
from forcetrack.train.metrics import FAILURE_FLAGS, failed
from forcetrack.train.registry import is_model, is_privileged
from forcetrack.train.scenarios import NOMINAL_SCENARIOS, Scenario

# Metrics reported in the summary: (key, column title, format).
SUMMARY_METRICS = (
    ("overshoot_pct", "overshoot %", "{:.1f}"),
    ("settling_time_s", "settle [s]", "{:.3f}"),
    ("rms_force_error_N", "RMS e_F [N]", "{:.3f}"),
    ("rms_y_error_contact_mm", "RMS e_y [mm]", "{:.2f}"),
    ("peak_torque_after_0.5s_Nm", "peak τ [N·m]", "{:.0f}"),
)


def policy_label(spec: str) -> str:
    return Path(spec).parent.name + "/" + Path(spec).stem if is_model(spec) else spec


def privileged_mark(spec: str) -> str:
    """The mark of a policy that reads the true wall (a bound, not a controller), "" for any
    other: the one mark of every table, CSV and plot."""
    return " (privileged)" if is_privileged(spec) else ""


def table_label(spec: str) -> str:
    """The name every table and plot shows: ``policy_label``'s with ``privileged_mark``."""
    return policy_label(spec) + privileged_mark(spec)


def _stats(values: list[float]) -> tuple[float, float]:
    finite = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    if not finite:
        return math.nan, math.nan
    return float(np.mean(finite)), float(np.std(finite))


def summarize(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and std over seeds of the summary metrics and failure counts per policy, scenario."""
    rows: list[dict[str, Any]] = []
    keys: list[tuple[str, str]] = []
    for run in runs:
        key = (run["policy"], run["scenario"])
        if key not in keys:
            keys.append(key)
    for policy, scenario in keys:
        group = [r for r in runs if r["policy"] == policy and r["scenario"] == scenario]
        row: dict[str, Any] = {"policy": policy, "scenario": scenario, "seeds": len(group)}
        for metric, _, _ in SUMMARY_METRICS:
            row[f"{metric}_mean"], row[f"{metric}_std"] = _stats([r[metric] for r in group])
        for flag in FAILURE_FLAGS:
            row[flag] = sum(bool(r[flag]) for r in group)
        row["failures"] = sum(failed(r) for r in group)
        rows.append(row)
    return rows


def _cell(row: dict[str, Any], metric: str, spec: str) -> str:
    mean, std = row[f"{metric}_mean"], row[f"{metric}_std"]
    if math.isnan(mean):
        return "—"
    spread = spec.format(std)
    # Deterministic scenarios give the same run for every seed: show no "± 0".
    return spec.format(mean) if float(spread) == 0.0 else f"{spec.format(mean)} ± {spread}"


def _order(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Scenario-major, in suite order (the order of first appearance), then policy order."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    return sorted(rows, key=lambda r: (scenarios.index(r["scenario"]), policies.index(r["policy"])))


def sweep_overview(rows: list[dict[str, Any]], suite: Sequence[Scenario]) -> str:
    """Per policy: mean RMS force error on the nominal cases and over the stiffness and wall-offset
    sweeps (the mismatch the controllers do not know about), and failed runs."""
    nominal = set(NOMINAL_SCENARIOS)
    sweep = {s.name for s in suite if s.on_sweep} - nominal
    lines = [
        "| policy | mean RMS e_F, nominal [N] | mean RMS e_F, sweeps [N] | median RMS e_F, sweeps "
        "[N] | failed runs, sweeps | failed runs, all |",
        "|---|---|---|---|---|---|",
    ]
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]

        def rms(names: set[str], stat=np.mean, rows_: list[dict[str, Any]] = mine) -> str:
            # A controller that never touches the wall has no contact RMS: "—", not "nan".
            values = [r["rms_force_error_N_mean"] for r in rows_ if r["scenario"] in names]
            values = [v for v in values if math.isfinite(v)]
            return "—" if not values else f"{stat(values):.3f}"

        fails_sweep = sum(r["failures"] for r in mine if r["scenario"] in sweep)
        total = sum(r["seeds"] for r in mine if r["scenario"] in sweep)
        fails_all = sum(r["failures"] for r in mine)
        cells = [table_label(policy), rms(nominal), rms(sweep), rms(sweep, np.median)]
        cells += [f"{fails_sweep}/{total}", f"{fails_all}/{sum(r['seeds'] for r in mine)}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_summary(rows: list[dict[str, Any]]) -> str:
    header = ["scenario", "policy", *(title for _, title, _ in SUMMARY_METRICS), "failures"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in _order(rows):
        flags = [f"{flag} {row[flag]}" for flag in FAILURE_FLAGS if row[flag]]
        failures = f"{row['failures']}/{row['seeds']}" + (f" ({', '.join(flags)})" if flags else "")
        cells = [row["scenario"], table_label(row["policy"])]
        cells += [_cell(row, m, spec) for m, _, spec in SUMMARY_METRICS]
        lines.append("| " + " | ".join([*cells, failures]) + " |")
    return "\n".join(lines)


def _spread(groups: list[list[dict[str, Any]]], metric: str) -> tuple[np.ndarray, ...]:
    """Per plotted value: the mean of the scenario means and the error bars below / above it
    (± std over seeds for a single scenario, the range of the scenario means for several)."""
    mean, low, high = [], [], []
    for group in groups:
        means = np.array([r[f"{metric}_mean"] for r in group])
        centre = float(np.mean(means))
        if len(group) == 1:
            std = group[0][f"{metric}_std"]
            spread = (std, std)
        else:
            spread = (centre - float(np.min(means)), float(np.max(means)) - centre)
        mean.append(centre)
        low.append(spread[0])
        high.append(spread[1])
    return np.array(mean), np.array(low), np.array(high)


def wall_overview(runs: list[dict[str, Any]], suite: Sequence[Scenario]) -> str:
    """Per policy, over every run of the suite (issue 13's targets): median and worst RMS force
    error without noise, worst with noise, worst overshoot, y RMS and peak torque, failures."""
    noisy = {s.name for s in suite if s.noisy}
    lines = [
        "| policy | median RMS e_F, noise-free [N] | worst RMS e_F, noise-free [N] | worst RMS "
        "e_F, σ = 0.5 N [N] | worst overshoot % | worst RMS e_y [mm] | worst peak τ after 0.5 s "
        "[N·m] | failed runs |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def stat(values: list[float], reduce: Callable[..., Any]) -> str:
        finite = [v for v in values if math.isfinite(v)]
        return "—" if not finite else f"{reduce(finite):.3g}"

    for policy in dict.fromkeys(r["policy"] for r in runs):
        mine = [r for r in runs if r["policy"] == policy]
        clean = [r["rms_force_error_N"] for r in mine if r["scenario"] not in noisy]
        dirty = [r["rms_force_error_N"] for r in mine if r["scenario"] in noisy]
        # A failed run's metrics may be nan: count it as infinitely bad in the worst cases.
        cells = [
            table_label(policy),
            stat(clean, np.median),
            stat(clean, max),
            stat(dirty, max),
            stat([r["overshoot_pct"] for r in mine], max),
            stat([r["rms_y_error_contact_mm"] for r in mine], max),
            stat([r["peak_torque_after_0.5s_Nm"] for r in mine], max),
            f"{sum(failed(r) for r in mine)}/{len(mine)}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sweep_plots(rows: list[dict[str, Any]], suite: Sequence[Scenario], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for sweep, label, filename, log in (
        (
            "wall_stiffness",
            "true wall stiffness K_e [N/m] (assumed 2000)",
            "vs_stiffness.png",
            True,
        ),
        ("wall_offset_cm", "true wall offset [cm] (assumed 0)", "vs_wall_offset.png", False),
    ):
        points = {s.name: v for s in suite if (v := s.axis_value(sweep)) is not None}
        if sweep == "wall_offset_cm" and "nominal_case1" in {s.name for s in suite}:
            points["nominal_case1"] = 0.0
        if len(set(points.values())) < 2:
            continue
        fig, grid = plt.subplots(2, 3, figsize=(13, 7))
        axes = grid.ravel()[: len(SUMMARY_METRICS)]
        grid.ravel()[-1].axis("off")
        for policy in dict.fromkeys(r["policy"] for r in rows):
            mine = [r for r in rows if r["policy"] == policy and r["scenario"] in points]
            xs = sorted({points[r["scenario"]] for r in mine})
            at = [[r for r in mine if points[r["scenario"]] == x] for x in xs]
            for axis, (metric, title, _) in zip(axes, SUMMARY_METRICS, strict=True):
                mean, low, high = _spread(at, metric)
                axis.errorbar(
                    xs, mean, yerr=[low, high], marker="o", ms=4, capsize=2,
                    label=table_label(policy),
                )  # fmt: skip
                fails = [
                    x for x, group in zip(xs, at, strict=True) if any(r["failures"] for r in group)
                ]
                axis.plot(fails, [axis.get_ylim()[1]] * len(fails), "x", color="red", ms=8)
                axis.set_title(title)
                axis.set_xlabel(label, fontsize=8)
                if log:
                    axis.set_xscale("log")
                if metric in ("rms_force_error_N", "overshoot_pct"):
                    axis.set_yscale(
                        "symlog", linthresh=0.01 if metric == "rms_force_error_N" else 1
                    )
        axes[0].legend(fontsize=9)
        several = any(list(points.values()).count(v) > 1 for v in points.values())
        spread = "mean and range over the scenarios at each value" if several else "mean ± std"
        fig.suptitle(f"{label}: {spread} over seeds; red × = at least one failed run")
        fig.tight_layout()
        path = out / filename
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def _seeds(n: int) -> str:
    return "1 seed" if n == 1 else f"{n} seeds"


def has_sweeps(suite: Sequence[Scenario]) -> bool:
    """The suite has the default suite's one-parameter sweeps (else: the wall overview)."""
    return any(s.on_sweep for s in suite)


def write_outputs(
    runs: list[dict[str, Any]], suite: Sequence[Scenario], out: Path, plots: bool = True
) -> list[dict[str, Any]]:
    """Write the summaries (and plots) into ``out``, atomically: all new files or none."""
    rows = summarize(runs)
    with staged_output(out, "evaluate") as stage:
        _write_files(runs, rows, suite, stage, plots)
    return rows


def _write_files(
    runs: list[dict[str, Any]],
    rows: list[dict[str, Any]],
    suite: Sequence[Scenario],
    out: Path,
    plots: bool,
) -> None:
    (out / "runs.json").write_text(json.dumps(runs, indent=1, allow_nan=True) + "\n")
    with open(out / "summary.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        # The spec itself (a model's path), marked as the tables mark it.
        writer.writerows(
            {**row, "policy": row["policy"] + privileged_mark(row["policy"])} for row in rows
        )
    scenario_notes = "\n".join(
        f"- `{s.name}`: {s.description}" + (" (noisy)" if s.noisy else "") for s in suite
    )
    overview = sweep_overview(rows, suite) if has_sweeps(suite) else wall_overview(runs, suite)
    (out / "summary.md").write_text(
        f"# Evaluation: mean ± std over {_seeds(rows[0]['seeds'])}\n\n"
        f"{overview}\n\n{markdown_summary(rows)}\n\n"
        f"Scenarios:\n\n{scenario_notes}\n"
    )
    if plots:
        sweep_plots(rows, suite, out)
