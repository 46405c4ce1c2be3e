"""``forcetrack report``: the README's result tables, generated from the committed result files.

Each table sits in the README between two markers::

    <!-- report:NAME -->
    | ... generated ... |
    <!-- /report:NAME -->

``forcetrack report`` rewrites every marked table from its sources (atomically);
``forcetrack report --check`` changes nothing and exits 1 naming the first table that differs
(``make test`` runs it). A new table is one ``ReportTable`` entry in ``TABLES``: a name, the
result files it reads (relative to the repository root) and a function of the root that returns
the table's Markdown; then put the two markers where it belongs in the README.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.jobs import run_cli, write_atomic

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class ReportTable:
    """One generated README table: ``render(root)`` builds it from ``sources`` under ``root``."""

    name: str
    sources: tuple[str, ...]
    render: Callable[[Path], str]


# ---------------------------------------------------------------------- formatting
def sig3(value: float) -> str:
    """Three significant digits without an exponent: 0.0377, 0.113, 14.0, 394, 3610, 10500."""
    if not math.isfinite(value):
        return "—"
    if value == 0.0:
        return "0"
    digits = 3 - 1 - math.floor(math.log10(abs(value)))
    rounded = round(value, digits)
    # Rounding may carry into the next decade (0.0999 -> 0.100): recount the digits after it.
    digits = 3 - 1 - math.floor(math.log10(abs(rounded))) if rounded else digits
    return f"{rounded:.{max(digits, 0)}f}"


def num(value: float) -> str:
    """The tables' numbers: three decimals below 1 (0.045, 0.100), else three significant digits
    (1.89, 46.6, 160, 3610)."""
    if math.isfinite(value) and abs(value) < 1.0:
        return f"{value:.3f}"
    return sig3(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def bold(cells: Sequence[str]) -> list[str]:
    return [f"**{c}**" for c in cells]


def _load(root: Path, name: str) -> Any:
    from forcetrack.policies.residual.saved import read_json

    if not (root / name).exists():
        raise ValueError(f"cannot read the result file {name}: it does not exist")
    return read_json(root / name, "the result file")


# What a crafted or damaged result file makes a table's code raise: reported as one line naming
# the table's files, never as a traceback.
_MALFORMED = (KeyError, IndexError, TypeError, AttributeError, StopIteration, RecursionError,
              ValueError, ZeroDivisionError, OverflowError)  # fmt: skip


def _render(table: ReportTable, root: Path) -> str:
    try:
        return table.render(root)
    except _MALFORMED as error:
        if isinstance(error, ValueError) and "result file" in str(error):
            raise
        detail = "nested too deeply" if isinstance(error, RecursionError) else repr(error)
        raise ValueError(
            f"table {table.name}: its result files ({', '.join(table.sources)}) do not hold what "
            f"it reads: {detail}"
        ) from None


# ---------------------------------------------------------------------- the tables
REPRODUCE_CONTROLLERS = ("ANNPFTIC", "ANNPFTIC (literal)", "AFTIC")


def reproduce_table(root: Path) -> str:
    """§5 Case 1 and 2, the three controllers (``results/metrics.json``)."""
    metrics = _load(root, "results/metrics.json")
    header = (
        "Case", "controller", "peak F [N]", "overshoot", "settle ±1 N", "RMS e_F [N]",
        "RMS e_y contact [mm]", "max free-space error [mm]", "peak τ, t > 0.5 s [N·m]",
        "chatter [N·m/step]",
    )  # fmt: skip
    rows = []
    for case in (1, 2):
        for name in REPRODUCE_CONTROLLERS:
            m = metrics[f"case{case}"][name]
            overshoot = m["overshoot_pct"]
            rows.append([
                str(case), name, f"{m['peak_force_N']:.2f}",
                f"{overshoot:.1f} %" if overshoot >= 1.0 else f"{overshoot:.2f} %",
                f"{m['settling_time_s']:.3f} s", f"{m['rms_force_error_N']:.3f}",
                f"{m['rms_y_error_contact_mm']:.2f}", f"{m['max_free_space_error_mm']:.2f}",
                f"{m['peak_torque_after_0.5s_Nm']:.0f}", f"{m['torque_chatter_Nm_per_step']:.1f}",
            ])  # fmt: skip
    return markdown_table(header, rows)


def _suite(name: str):
    from forcetrack.train.scenarios import get_suite

    return get_suite(name)


def eval_table(root: Path) -> str:
    """The default suite's overview (``results/eval/runs.json``, recomputed as evaluate does)."""
    from forcetrack.train.evaluate import summarize, sweep_overview

    runs = _load(root, "results/eval/runs.json")
    table = sweep_overview(summarize(runs), _suite("default"))
    return table.replace("| residual/model |", "| residual/model (RL) |")


WIDE_BOLD = "annpftic-robust"


def eval_wide_table(root: Path) -> str:
    """The ``wide`` group, over every run (``results/eval_wide/runs.json``)."""
    from forcetrack.train.evaluate import table_label
    from forcetrack.train.metrics import failed

    runs = _load(root, "results/eval_wide/runs.json")
    noisy = {s.name for s in _suite("wide") if s.noisy}
    header = (
        "policy", "median RMS e_F, noise-free [N]", "worst RMS e_F, noise-free [N]",
        "worst RMS e_F, σ = 0.5 N [N]", "worst overshoot", "worst RMS e_y [mm]",
        "worst peak τ, t > 0.5 s [N·m]", "failed runs",
    )  # fmt: skip

    def finite(values: list[float]) -> list[float]:
        return [v for v in values if math.isfinite(v)]

    rows = []
    for policy in dict.fromkeys(r["policy"] for r in runs):
        mine = [r for r in runs if r["policy"] == policy]
        clean = finite([r["rms_force_error_N"] for r in mine if r["scenario"] not in noisy])
        dirty = finite([r["rms_force_error_N"] for r in mine if r["scenario"] in noisy])
        cells = [
            table_label(policy), num(float(np.median(clean))), num(max(clean)), num(max(dirty)),
            num(max(finite([r["overshoot_pct"] for r in mine]))) + " %",
            num(max(finite([r["rms_y_error_contact_mm"] for r in mine]))),
            num(max(finite([r["peak_torque_after_0.5s_Nm"] for r in mine]))),
            f"{sum(failed(r) for r in mine)}/{len(mine)}",
        ]  # fmt: skip
        rows.append(bold(cells) if policy == WIDE_BOLD else cells)
    return markdown_table(header, rows)


STUDY_SEEDS = (
    ("residual on plain ANNPFTIC", "results/residual_study/seeds_plain.json"),
    ("residual on annpftic-tuned", "results/residual_study/seeds_tuned.json"),
)


def _validation_cell(validation: dict[str, Any]) -> str:
    cell = num(validation["mean_rms_force_error_N"])
    failures = validation["failures"]
    if failures:
        cell += f" ({failures} failure{'s' if failures > 1 else ''})"
    return cell


def study_validation_table(root: Path) -> str:
    """Validation score of each seed of each method (the study's seed files and the baseline)."""
    rows = []
    for label, name in STUDY_SEEDS:
        seeds = _load(root, name)["seeds"]
        rows.append(
            [label] + [_validation_cell(seeds[k]["validation"]) for k in sorted(seeds, key=int)]
        )
    width = len(rows[0]) - 1
    baseline = _load(root, "results/annpftic_tuned.json")["validation"]
    rows.append(["annpftic-tuned (constant)", _validation_cell(baseline)] + [""] * (width - 1))
    header = ["method"] + [f"seed {k}" for k in range(width)]
    return markdown_table(header, rows)


STUDY_GROUPS = ("grid", "conditions", "extrapolation", "suite", "headline")
STUDY_CLASSICAL = (
    ("annpftic", "annpftic (§5 gains)"),
    ("aftic", "aftic"),
    ("annpftic-ee", "annpftic-ee"),
    ("annpftic-retuned", "annpftic-retuned"),
    ("annpftic-tuned", "**annpftic-tuned** (the baseline)"),
    ("annpftic-robust", "annpftic-robust"),
)
STUDY_AGENTS = (
    ("tuned", "residual on annpftic-tuned (5 seeds)"),
    ("plain", "residual on plain ANNPFTIC (5 seeds)"),
)
STUDY_BOLD = "annpftic-robust"  # the best in every group


def study_test_table(root: Path) -> str:
    """Test-set means per group (``results/residual_study/summary.json``)."""
    summary = _load(root, "results/residual_study/summary.json")
    header = (
        "method", "grid", "conditions", "extrapolation", "suite",
        "headline (grid + conditions + extrapolation)", "failed runs",
    )  # fmt: skip
    rows = []
    for key, label in STUDY_CLASSICAL:
        groups = summary["classical"][key]
        cells = [num(groups[g]["mean_rms_force_error_N"]) for g in STUDY_GROUPS]
        # every group's failures: the headline's three plus the suite's
        failures = str(sum(groups[g]["failures"] for g in STUDY_GROUPS if g != "headline"))
        cells = [*cells, failures]
        rows.append([label, *(bold(cells) if key == STUDY_BOLD else cells)])
    for key, label in STUDY_AGENTS:
        groups = summary["agents"][key]
        cells = []
        for g in STUDY_GROUPS:
            low, high = groups[g]["ci95"]
            mean, std = groups[g]["mean_over_seeds"], groups[g]["std_over_seeds"]
            cells.append(f"{num(mean)} ± {num(std)} [{num(low)}, {num(high)}]")
        per_seed = [
            sum(groups[g]["failures_per_seed"][s] for g in STUDY_GROUPS if g != "headline")
            for s in range(len(groups["seeds"]))
        ]
        failures = (
            f"{per_seed[0]} per seed" if len(set(per_seed)) == 1 else ", ".join(map(str, per_seed))
        )
        rows.append([label, *cells, failures])
    return markdown_table(header, rows)


STUDY_V2 = "results/residual_study_v2/summary.json"
STUDY_V2_LABELS = {"annpftic-tuned": "annpftic-tuned", "annpftic-robust": "**annpftic-robust**"}


def _study_v2_table(root: Path, part: str) -> str:
    """One set of study v2 (``test_v2`` or ``development``): per group and headline the mean RMS
    force error; agents: mean ± std [bootstrap 95 % interval] over seeds; failed episodes."""
    summary = _load(root, STUDY_V2)[part]
    groups = [g for g in next(iter(summary["classical"].values())) if g != "headline"]
    header = ("method", *groups, f"headline ({' + '.join(groups)})", "failed episodes")
    rows = []
    for key, table in summary["classical"].items():
        cells = [num(table[g]["mean_rms_force_error_N"]) for g in (*groups, "headline")]
        rows.append(
            [STUDY_V2_LABELS.get(key, key), *cells, str(table["headline"]["failed_episodes"])]
        )
    for key, table in summary["agents"].items():
        cells = []
        for g in (*groups, "headline"):
            mean, std = table[g]["mean_over_seeds"], table[g]["std_over_seeds"]
            low, high = table[g]["ci95"]
            one = not math.isfinite(std)
            cells.append(
                num(mean) if one else f"{num(mean)} ± {num(std)} [{num(low)}, {num(high)}]"
            )
        seeds = len(table["seeds"])
        fails = table["headline"]["failed_episodes_per_seed"]
        rows.append([f"{key} ({seeds} seed{'s' if seeds > 1 else ''})", *cells,
                     ", ".join(map(str, fails))])  # fmt: skip
    ratios = summary["headline_ratio_over_robust"]
    lines = [markdown_table(header, rows), ""]
    for key, r in ratios.items():
        low, high = r["ci95"]
        interval = f" [{low:.2f}, {high:.2f}]" if math.isfinite(low) else ""
        lines.append(f"- {key}: headline / annpftic-robust = **{r['ratio']:.2f}**{interval}")
    return "\n".join(lines)


def eval_dynamic_table(root: Path) -> str:
    """The dynamic group's goal table and per-surface medians (``train.dynamic_report``)."""
    from forcetrack.train.dynamic_report import markdown

    return markdown(_load(root, "results/eval_dynamic/runs.json")).rstrip("\n")


TABLES: tuple[ReportTable, ...] = (
    ReportTable("reproduce", ("results/metrics.json",), reproduce_table),
    ReportTable("eval", ("results/eval/runs.json",), eval_table),
    ReportTable("eval_wide", ("results/eval_wide/runs.json",), eval_wide_table),
    ReportTable(
        "study_validation",
        (
            "results/residual_study/seeds_plain.json",
            "results/residual_study/seeds_tuned.json",
            "results/annpftic_tuned.json",
        ),
        study_validation_table,
    ),
    ReportTable("study_test", ("results/residual_study/summary.json",), study_test_table),
    ReportTable("study_v2_test", (STUDY_V2,), lambda root: _study_v2_table(root, "test_v2")),
    ReportTable(
        "study_v2_development", (STUDY_V2,), lambda root: _study_v2_table(root, "development")
    ),
    ReportTable("eval_dynamic", ("results/eval_dynamic/runs.json",), eval_dynamic_table),
)


# ---------------------------------------------------------------------- README markers
def _block(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- report:{re.escape(name)} [^\n]*-->\n)(.*?)(<!-- /report:{re.escape(name)} -->)",
        re.DOTALL,
    )


def marker(table: ReportTable) -> str:
    """The opening marker: says where the table comes from and not to edit it by hand."""
    return (
        f"<!-- report:{table.name} (generated by `forcetrack report` from "
        f"{', '.join(table.sources)}; do not edit) -->"
    )


def render_readme(
    text: str, root: Path, tables: Sequence[ReportTable] = TABLES
) -> tuple[str, list[str]]:
    """``text`` with every marked table regenerated, and the names of the tables that changed."""
    changed = []
    for table in tables:
        pattern = _block(table.name)
        found = pattern.search(text)
        if found is None:
            raise ValueError(f"README has no markers for table {table.name!r}")
        new = f"{marker(table)}\n{_render(table, root)}\n"
        if found.group(1) + found.group(2) != new:
            changed.append(table.name)
        text = text[: found.start()] + new + found.group(3) + text[found.end() :]
    return text, changed


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--check", action="store_true",
        help="change nothing; exit 1 naming the first table that differs from its result files",
    )  # fmt: skip
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md", help="the README")
    parser.add_argument(
        "--root", type=Path, default=ROOT, help="where the result files are (results/ under it)"
    )


def run(args: argparse.Namespace) -> int:
    try:
        text = args.readme.read_text()
    except OSError as error:
        raise ValueError(f"cannot read {args.readme}: {error}") from error
    new, changed = render_readme(text, args.root)
    if args.check:
        if changed:
            print(
                f"README table {changed[0]!r} differs from its result files "
                f"({len(changed)} table(s) stale): run `forcetrack report`",
                file=sys.stderr,
            )
            return 1
        print(f"README tables up to date ({len(TABLES)})")
        return 0
    if changed:
        write_atomic(args.readme, new)
    print(f"rewrote {len(changed)} table(s): {', '.join(changed) or 'none changed'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="forcetrack report", description=__doc__)
    add_arguments(parser)
    return run_cli(parser, argv, run)


if __name__ == "__main__":
    sys.exit(main())
