"""Study v3: a residual with memory on ``annpftic-robust-dynamic``, on changing surfaces.

    python -m forcetrack.train.study.v3 select --runs runs/study_v3  # validation
    python -m forcetrack.train.study.v3 score                        # test_v3, once

The protocol and the pre-registered goal are in docs/study-v3.md; the splits in
``train.splits_v3``. Two steps, so that nothing about the test set can inform a choice:

1. ``select`` (needs the training runs ``VARIANT/seed_k``, ``forcetrack train --base
   robust-dynamic --distribution v3 --seed k`` with or without ``--error-window 4``, as
   ``make study-v3`` runs them): every saved candidate of every seed (each checkpoint, the
   EvalCallback's best, the final model) is scored on ``validation_v3`` with the float64 forward
   pass, and each seed keeps its best by the studies' one rule (``validation_key``: fewest failed
   episodes, then the lowest mean RMS force error). The chosen agents go to
   ``OUT/seeds/VARIANT/seed_k/``; the variant is chosen by the same rule over its seeds, and its
   best seed is released (``--release``, default ``results/residual_dynamic``).
2. ``score`` (from the committed agents; a fresh clone reproduces the tables bit for bit): every
   method on ``test_v3`` (``--episodes`` episodes per scenario, each its own variation drawn per
   (scenario, seed), seeds 7000 + k) and on study v2's static ``test_v2`` ("does no harm"). The
   headline interval is a bootstrap over *scenarios*; the bootstrap over training seeds is shown
   beside it. Writes ``test_runs.json``, ``test_v2_runs.json``, ``summary.json``, ``summary.md``
   and ``learning_curves.png``.
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.jobs import check_out_dir, staged_output
from forcetrack.train.metrics import failed
from forcetrack.train.splits import HEADLINE_V2_GROUPS, TEST_V2_GROUPS
from forcetrack.train.splits_v3 import (
    SURFACE_VARIATION,
    TEST_V2_NEAR_DYNAMIC_TUNING,
    TEST_V3,
    TEST_V3_GROUPS,
    TEST_V3_SEED_BASE,
    VALIDATION_V3,
    VALIDATION_V3_SEED_BASE,
)
from forcetrack.train.study import v2
from forcetrack.train.study.report import scenario_ratio_interval
from forcetrack.train.study.tune_baseline import validation_key

DEFAULT_OUT = Path("results") / "residual_study_v3"
DEFAULT_RELEASE = Path("results") / "residual_dynamic"
REFERENCE = "annpftic-robust-dynamic"  # test_v3's reference: the residual's base
STATIC_REFERENCE = "annpftic-robust"  # test_v2's reference: the best static-wall controller
CLASSICAL = (REFERENCE, STATIC_REFERENCE)
PRIVILEGED = "annpftic-oracle"  # reads the true wall: a reference, not a competitor
AGENT_GROUP = "residual on robust-dynamic"
# The study's two agents, trained alike but for memory; validation chooses the headline one.
VARIANTS = {
    "no-memory": "PPO, MLP; the residual's observation (errors, their rate and integral)",
    "window4": "PPO, MLP; plus the force and y errors of the last 4 agent steps (80 ms)",
}
GOAL = {"ratio_at_most": 0.8, "ci_upper_below": 1.0, "failed_episodes": 0}
STATIC_GOAL = {"ratio_at_most": 1.0, "ci_upper_below": 1.02}
EDGE = 0.99  # |a| at or beyond this counts as "at the box edge"
SEEDS_DIR = v2.SEEDS_DIR
Run = tuple[str, dict[str, Any], dict[str, Any], int]  # (scenario, env keywords, options, seed)


# ------------------------------------------------------------------------------ the episodes
def validation_v3_runs() -> list[tuple[dict[str, Any], dict[str, Any], int]]:
    """The validation episodes, as the training's EvalCallback runs them (seeds 950,000 + k)."""
    return [(s.env_kwargs, s.options, VALIDATION_V3_SEED_BASE + k)
            for k, s in enumerate(VALIDATION_V3)]  # fmt: skip


def test_v3_runs(episodes: int) -> list[Run]:
    """Every test_v3 episode: scenario, keywords, its variation of (scenario, seed), seed."""
    return [
        (s.name, s.env_kwargs, SURFACE_VARIATION.options(s, TEST_V3_SEED_BASE + k),
         TEST_V3_SEED_BASE + k)
        for s in TEST_V3 for k in range(episodes)
    ]  # fmt: skip


# ------------------------------------------------------------------------------ selection
def seed_folders(root: Path) -> list[Path]:
    """The ``seed_k`` folders under ``root``, by k (not the runs' ``seed_k.log`` beside them)."""
    found = [p for p in root.glob("seed_*") if p.is_dir() and p.name[5:].isdigit()]
    return sorted(found, key=lambda p: int(p.name[5:]))


def variant_key(records: Sequence[dict[str, Any]]) -> tuple[int, float]:
    """The one rule over a variant's seeds: fewest failed validation episodes in all, then the
    lowest mean over seeds of the chosen candidates' validation error."""
    failures = sum(r["validation"]["failures"] for r in records)
    return failures, float(np.mean([r["validation"]["mean_rms_force_error_N"] for r in records]))


def _validate(runs_root: Path) -> dict[str, dict[str, dict[str, Any]]]:
    """Every variant's seeds, each seed's candidates scored on validation_v3."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    folders = {v: seed_folders(runs_root / v) for v in VARIANTS}
    missing = [v for v, found in folders.items() if not found]
    if missing:
        raise ValueError(f"no seed_* run under {[str(runs_root / v) for v in missing]}")
    every = [f for found in folders.values() for f in found]
    unfinished = [str(f) for f in every if not (f / "train_summary.json").is_file()]
    if unfinished:
        raise ValueError(f"unfinished runs (no train_summary.json): {unfinished}")
    print(f"validating the candidates of {len(every)} runs", flush=True)
    scorer = functools.partial(v2.select_seed, episodes=validation_v3_runs())
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=v2.WORKERS, mp_context=context) as pool:
        records = iter(list(pool.map(scorer, every)))
    return {v: {f.name: next(records) for f in found} for v, found in folders.items()}


def select(runs_root: Path, out: Path, release_to: Path | None) -> dict[str, Any]:
    """``select``: each seed's validation-chosen candidate into ``out/seeds/VARIANT``; the
    variant chosen by ``variant_key``; its best seed released."""
    v2._check_release_target(runs_root, out, release_to)
    records = _validate(runs_root)
    scores = {v: variant_key(list(seeds.values())) for v, seeds in records.items()}
    variant = min(scores, key=lambda v: scores[v])
    seeds = records[variant]
    released = min(seeds, key=lambda name: validation_key(seeds[name]["validation"]))
    with staged_output(out, job="study_v3_select") as stage:
        for v, chosen in records.items():
            for name, record in chosen.items():
                v2._stage_seed(runs_root / v / name, record, stage / SEEDS_DIR / v / name)
                print(f"{v}/{name}: {record['chosen']} {record['validation']}", flush=True)
        payload = {
            "rule": "fewest validation failures, then lowest validation mean RMS force error",
            "variants": {v: {"failures": k[0], "mean_rms_force_error_N": k[1],
                             "seeds": {n: {"chosen": r["chosen"], "validation": r["validation"]}
                                       for n, r in records[v].items()}}
                         for v, k in scores.items()},
            "variant": variant,
            "released": f"{variant}/{released}",
            "classical_validation": classical_validation(),
        }  # fmt: skip
        (stage / "selection.json").write_text(json.dumps(payload, indent=1) + "\n")
    if release_to is not None:
        with staged_output(release_to, job="release") as stage:
            for name in (*v2.AGENT_FILES, "episode_sampler.json", "validation.json"):
                source = out / SEEDS_DIR / variant / released / name
                if source.is_file():
                    shutil.copyfile(source, stage / name)
        print(f"released {variant}/{released} into {release_to}")
    return payload


def classical_validation() -> dict[str, dict[str, Any]]:
    """The classical methods' validation scores, on the agents' validation episodes."""
    from forcetrack.train.agent_scoring import score_runs

    scores = {}
    for method in (*CLASSICAL, PRIVILEGED):
        metrics = score_runs(method, validation_v3_runs())
        scores[method] = {
            "mean_rms_force_error_N": float(np.mean([m["rms_force_error_N"] for m in metrics])),
            "failures": int(sum(failed(m) for m in metrics)),
            "episodes": len(metrics),
        }
    return scores


# ------------------------------------------------------------------------------ scoring
class ActionRecorder:
    """Wraps a batch agent and counts what it does: the sum of |a| per entry and how often an
    entry is at the box edge (|a| ≥ ``EDGE`` after the clip to [−1, 1]); the actions pass
    through unchanged, so the scores are the unwrapped agent's."""

    def __init__(self, agent: Any, dim: int) -> None:
        self.agent = agent
        self.abs_sum = np.zeros(dim)
        self.at_edge = np.zeros(dim, dtype=np.int64)
        self.decisions = 0

    def __call__(self, features: np.ndarray, rows: np.ndarray) -> np.ndarray:
        actions = self.agent(features, rows)
        clipped = np.abs(np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0))
        self.abs_sum += clipped.sum(axis=0)
        self.at_edge += (clipped >= EDGE).sum(axis=0)
        self.decisions += clipped.shape[0]
        return actions


def score_method(spec: str, runs: Sequence[tuple[Any, Any, int]]) -> tuple[list[dict], Any]:
    """The metrics of ``spec`` on every run; for an agent also its action statistics (per entry
    name: mean |a| and the fraction of decisions at the box edge, over its contact decisions)."""
    from forcetrack.train.agent_scoring import BATCH_ROWS, batch_policy, score_runs
    from forcetrack.train.metrics import compute_metrics
    from forcetrack.train.registry import is_model
    from forcetrack.train.rollout import rollout_batch

    if not is_model(spec):
        return score_runs(spec, runs), None
    metrics: list[dict[str, Any]] = []
    policy = batch_policy(spec)
    names = policy.action_config.names
    recorder = ActionRecorder(policy.agent, len(names))
    policy.agent = recorder
    for start in range(0, len(runs), BATCH_ROWS):
        metrics += [
            compute_metrics(t) for t in rollout_batch(policy, runs[start : start + BATCH_ROWS])
        ]
    n = max(recorder.decisions, 1)
    actions = {
        name: {
            "mean_abs": float(recorder.abs_sum[i] / n),
            "at_edge": float(recorder.at_edge[i] / n),
        }
        for i, name in enumerate(names)
    }
    return metrics, {"decisions": recorder.decisions, "entries": actions}


def score_set(specs: dict[str, str], runs: Sequence[Run]) -> tuple[list[dict], dict[str, Any]]:
    """Every (label → spec) method on every run, one method per worker process."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    episodes = [(kw, options, seed) for _, kw, options, seed in runs]
    print(f"scoring {list(specs)} on {len(runs)} episodes each", flush=True)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=v2.WORKERS, mp_context=context) as pool:
        results = list(pool.map(score_method, specs.values(), [episodes] * len(specs)))
    rows, actions = [], {}
    for label, (metrics, stats) in zip(specs, results, strict=True):
        for (name, _, _, seed), m in zip(runs, metrics, strict=True):
            rows.append({"policy": label, "scenario": name, "seed": seed, **m})
        if stats is not None:
            actions[label] = stats
    return rows, actions


# ------------------------------------------------------------------------------ statistics
def scenario_means(rows: Sequence[dict[str, Any]], labels: Sequence[str]) -> dict[str, float]:
    """Each scenario's mean RMS force error over the rows of ``labels`` (an agent: all its
    training seeds' episodes), in the order the scenarios first appear."""
    chosen = set(labels)
    values: dict[str, list[float]] = {}
    for r in rows:
        if r["policy"] in chosen:
            values.setdefault(r["scenario"], []).append(r["rms_force_error_N"])
    return {name: float(np.mean(v)) for name, v in values.items()}


def compare(agent: dict[str, float], reference: dict[str, float], names: Sequence[str]):
    """The agent against the reference over ``names``: the ratio with its scenario-bootstrap
    interval, in how many scenarios the agent is better, and the share of the total gain the
    single best scenario carries (NaN where there is no gain)."""
    a = np.array([agent[n] for n in names])
    b = np.array([reference[n] for n in names])
    ratio, low, high = scenario_ratio_interval(a, b)
    gains = b - a
    total = float(gains.sum())
    best = int(np.argmax(gains))
    return {
        "ratio": ratio,
        "scenario_ci95": [low, high],
        "scenarios": len(names),
        "better_in": int((a < b).sum()),
        "best_scenario": names[best],
        "best_scenario_share_of_gain": float(gains[best] / total) if total > 0 else float("nan"),
    }


def summarize(
    rows: list[dict[str, Any]], groups: dict[str, Sequence[Any]], headline: Sequence[str],
    methods: Sequence[str], agent_labels: Sequence[str], reference: str,
) -> dict[str, Any]:  # fmt: skip
    """Per group and headline: every method's mean and failures; the agent's over seeds (seed
    bootstrap); the agent / reference ratio with the scenario bootstrap and the seed bootstrap."""
    classical = {m: v2.method_table(rows, m, groups, headline) for m in methods}
    agent = v2.agent_table(rows, agent_labels, groups, headline)
    ours = scenario_means(rows, agent_labels)
    theirs = scenario_means(rows, [reference])
    ratios = {}
    for group in (*groups, "headline"):
        members = [s.name for g in (headline if group == "headline" else [group])
                   for s in groups[g]]  # fmt: skip
        entry = compare(ours, theirs, members)
        ref = classical[reference][group]["mean_rms_force_error_N"]
        entry["seed_ci95"] = [v / ref for v in agent[group]["ci95"]]
        entry["per_seed"] = [v / ref for v in agent[group]["per_seed"]]
        entry["failed_episodes"] = int(sum(agent[group]["failed_episodes_per_seed"]))
        ratios[group] = entry
    return {"classical": classical, "agent": agent, "reference": reference, "ratios": ratios}


def verdict(ratio: dict[str, Any], goal: dict[str, float]) -> str:
    reached = (
        ratio["ratio"] <= goal["ratio_at_most"]
        and ratio["scenario_ci95"][1] < goal["ci_upper_below"]
        and ratio["failed_episodes"] <= goal.get("failed_episodes", ratio["failed_episodes"])
    )
    return "reached" if reached else "not reached"


def test_v2_away_from_tuning(rows: list[dict[str, Any]], labels: Sequence[str]) -> dict[str, Any]:
    """test_v2's headline without the scenarios near ``dynamic-tuning`` (robust-dynamic was
    tuned there), agent against annpftic-robust."""
    names = [s.name for g in HEADLINE_V2_GROUPS for s in TEST_V2_GROUPS[g]
             if s.name not in TEST_V2_NEAR_DYNAMIC_TUNING]  # fmt: skip
    return compare(scenario_means(rows, labels), scenario_means(rows, [STATIC_REFERENCE]), names)


# ------------------------------------------------------------------------------ the report
def _cell(value: float) -> str:
    return f"{value:.3f}"


def _interval(pair: Sequence[float]) -> str:
    return f"[{pair[0]:.2f}, {pair[1]:.2f}]" if np.isfinite(pair[0]) else "–"


def group_table(summary: dict[str, Any]) -> list[str]:
    """Markdown: mean RMS force error per group and headline, and the agent's ratio."""
    groups = [g for g in summary["ratios"] if g != "headline"]
    cols = (*groups, "headline")
    lines = ["| method | " + " | ".join(cols) + " | failed episodes |",
             "|" + "---|" * (len(cols) + 2)]  # fmt: skip
    for name, t in summary["classical"].items():
        lines.append(f"| {name} | " + " | ".join(_cell(t[g]["mean_rms_force_error_N"])
                     for g in cols) + f" | {t['headline']['failed_episodes']} |")  # fmt: skip
    agent = summary["agent"]
    cells = [f"{_cell(agent[g]['mean_over_seeds'])} ± {_cell(agent[g]['std_over_seeds'])}"
             for g in cols]  # fmt: skip
    fails = ", ".join(map(str, agent["headline"]["failed_episodes_per_seed"]))
    lines.append(f"| {AGENT_GROUP} ({len(agent['seeds'])} seeds) | " + " | ".join(cells)
                 + f" | {fails} |")  # fmt: skip
    r = summary["ratios"]
    lines.append(f"| ratio to {summary['reference']} | "
                 + " | ".join(f"**{r[g]['ratio']:.2f}**" for g in cols) + " | |")  # fmt: skip
    lines.append("| scenario 95 % interval | " + " | ".join(_interval(r[g]["scenario_ci95"])
                 for g in cols) + " | |")  # fmt: skip
    lines.append("| seed 95 % interval | " + " | ".join(_interval(r[g]["seed_ci95"])
                 for g in cols) + " | |")  # fmt: skip
    return lines


def action_table(actions: dict[str, Any]) -> list[str]:
    """Markdown: per agent seed, mean |a| and the fraction at the box edge per action entry."""
    names = list(next(iter(actions.values()))["entries"])
    lines = ["| seed | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
    for label, stats in actions.items():
        cells = [f"{e['mean_abs']:.2f} ({100 * e['at_edge']:.0f} %)"
                 for e in stats["entries"].values()]  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _best_share(ratio: dict[str, Any]) -> str:
    share, best = ratio["best_scenario_share_of_gain"], ratio["best_scenario"]
    if not np.isfinite(share):
        return "no net gain over all scenarios"
    if share > 1.0:  # the other scenarios lose, together, more than the best one gains
        return f"the best scenario ({best}) alone gains {share:.0f}× the net gain"
    return f"the best scenario ({best}) carries {100 * share:.0f} % of the gain"


def headline_lines(summary: dict[str, Any], goal: dict[str, float], name: str) -> list[str]:
    r = summary["ratios"]["headline"]
    return [
        f"- **{name}**: headline / {summary['reference']} = **{r['ratio']:.3f}**, scenario "
        f"bootstrap 95 % {_interval(r['scenario_ci95'])} (seed bootstrap "
        f"{_interval(r['seed_ci95'])}); per seed "
        + ", ".join(f"{v:.3f}" for v in r["per_seed"])
        + f"; better in {r['better_in']} of {r['scenarios']} scenarios; "
        + _best_share(r)
        + f"; {r['failed_episodes']} failed agent episodes. Goal (≤ {goal['ratio_at_most']}×, "
        f"upper end < {goal['ci_upper_below']}"
        + (", no failed episode" if "failed_episodes" in goal else "")
        + f"): **{verdict(r, goal)}**."
    ]


def variant_section(name: str, variant: dict[str, Any], chosen: bool) -> list[str]:
    test, static = variant["test_v3"], variant["test_v2"]
    away = variant["test_v2_away_from_dynamic_tuning"]
    label = f"{AGENT_GROUP}, {name}" + (" (chosen on validation: the headline)" if chosen else "")
    return [
        f"### {label}",
        "",
        f"{VARIANTS[name]}.",
        "",
        "test_v3:",
        "",
        *group_table(test),
        "",
        *headline_lines(test, GOAL, label),
        "",
        "test_v2 (does no harm on static walls):",
        "",
        *group_table(static),
        "",
        *headline_lines(static, STATIC_GOAL, label),
        f"- Without the {len(TEST_V2_NEAR_DYNAMIC_TUNING)} scenarios near `dynamic-tuning`: "
        f"**{away['ratio']:.3f}** {_interval(away['scenario_ci95'])} over {away['scenarios']} "
        "scenarios.",
        "",
    ]


def summary_markdown(payload: dict[str, Any]) -> str:
    lines = [
        "# Residual RL study v3: a residual on annpftic-robust-dynamic, on test_v3",
        "",
        "Mean RMS force error [N] per group (`train.splits_v3`); an agent: mean ± std over its "
        "training seeds. Ratios: the agent's mean (over seeds and episodes) over the reference's; "
        "the **scenario** interval resamples scenarios (the headline's, pre-registered), the seed "
        f"interval training seeds. `{PRIVILEGED}` reads the true wall (PRIVILEGED: a reference). "
        f"Agents scored with the float64 forward pass. test_v3 scored once, "
        f"{payload['episodes']} episodes per scenario (each its own variation, seeds "
        f"{TEST_V3_SEED_BASE}+k); test_v2 with study v2's protocol.",
        "",
        f"**Goal** on test_v3: **{payload['goal']['verdict']}**; on test_v2: "
        f"**{payload['static_goal']['verdict']}** (the variant chosen on validation: "
        f"{payload['variant']}).",
        "",
    ]
    for name, variant in payload["variants"].items():
        lines += variant_section(name, variant, name == payload["variant"])
    lines += [
        "## What the agents do (test_v3, contact decisions)",
        "",
        "Mean |a| per action entry and, in brackets, how often it is at the box edge "
        f"(|a| ≥ {EDGE}).",
        "",
        *action_table(payload["actions"]),
        "",
        "## Selection (validation_v3 only)",
        "",
        "One rule: fewest failed validation episodes, then the lowest mean RMS force error — each "
        "seed's checkpoint, the variant (its seeds' mean) and the released seed "
        f"({payload['released']}).",
        "",
    ]
    for name, record in payload["selection"].items():
        lines.append(f"- **{name}**: {record['failures']} failures, mean "
                     f"{record['mean_rms_force_error_N']:.4f} N over seeds")  # fmt: skip
        for seed, r in record["seeds"].items():
            v = r["validation"]
            lines.append(f"  - {seed}: {r['chosen']}, {v['mean_rms_force_error_N']:.4f} N, "
                         f"{v['failures']} failures")  # fmt: skip
    for method, v in payload["classical_validation"].items():
        lines.append(f"- {method}: {v['mean_rms_force_error_N']:.4f} N, {v['failures']} failures")
    return "\n".join(lines) + "\n"


def agent_specs(out: Path) -> dict[str, dict[str, str]]:
    """Per variant: labels → model paths of the committed chosen agents."""
    specs = {}
    for variant in VARIANTS:
        folders = seed_folders(out / SEEDS_DIR / variant)
        if not folders:
            raise ValueError(f"no chosen agent under {out / SEEDS_DIR / variant}: run `select`")
        specs[variant] = {f"{variant}/{f.name}": str(f / "model.zip") for f in folders}
    return specs


def summarize_variants(
    test_rows: list[dict[str, Any]], static_rows: list[dict[str, Any]],
    agents: dict[str, dict[str, str]],
) -> dict[str, Any]:  # fmt: skip
    """Per variant: its test_v3 and test_v2 summaries, and test_v2 away from dynamic-tuning."""
    out = {}
    for variant, specs in agents.items():
        labels = list(specs)
        out[variant] = {
            "test_v3": summarize(test_rows, TEST_V3_GROUPS, tuple(TEST_V3_GROUPS),
                                 (*CLASSICAL, PRIVILEGED), labels, REFERENCE),
            "test_v2": summarize(static_rows, TEST_V2_GROUPS, HEADLINE_V2_GROUPS, CLASSICAL,
                                 labels, STATIC_REFERENCE),
            "test_v2_away_from_dynamic_tuning": test_v2_away_from_tuning(static_rows, labels),
        }  # fmt: skip
    return out


def score(out: Path, episodes: int) -> dict[str, Any]:
    """``score``: test_v3 and test_v2, every method; the report files."""
    agents = agent_specs(out)
    every = {label: path for specs in agents.values() for label, path in specs.items()}
    selection = json.loads((out / "selection.json").read_text())
    methods = {m: m for m in (*CLASSICAL, PRIVILEGED)}
    test_rows, actions = score_set({**methods, **every}, test_v3_runs(episodes))
    static_rows, _ = score_set({**{m: m for m in CLASSICAL}, **every}, v2.test_v2_runs(episodes))
    variants = summarize_variants(test_rows, static_rows, agents)
    chosen = variants[selection["variant"]]
    payload = {
        "variant": selection["variant"], "variants": variants, "actions": actions,
        "episodes": episodes, "released": selection["released"],
        "selection": selection["variants"],
        "classical_validation": selection["classical_validation"],
        "goal": {**GOAL, "verdict": verdict(chosen["test_v3"]["ratios"]["headline"], GOAL)},
        "static_goal": {**STATIC_GOAL, "verdict": verdict(
            chosen["test_v2"]["ratios"]["headline"], STATIC_GOAL)},
    }  # fmt: skip
    folders = [f for v in VARIANTS for f in seed_folders(out / SEEDS_DIR / v)]
    with staged_output(out, job="study_v3_score") as stage:
        (stage / "test_runs.json").write_text(json.dumps(test_rows, indent=1) + "\n")
        (stage / "test_v2_runs.json").write_text(json.dumps(static_rows, indent=1) + "\n")
        (stage / "summary.json").write_text(json.dumps(payload, indent=1) + "\n")
        (stage / "summary.md").write_text(summary_markdown(payload))
        title = "residual on annpftic-robust-dynamic: PPO on TRAINING_V3"
        v2.plot_learning_curves(folders, stage / "learning_curves.png", title)
    print((out / "summary.md").read_text())
    return payload


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.study.v3", description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )  # fmt: skip
    parser.add_argument("step", choices=("select", "score"))
    parser.add_argument("--runs", default="runs/study_v3",
                        help="select: the variants' folders of seed_* runs")  # fmt: skip
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the study's folder")
    parser.add_argument("--release", default=str(DEFAULT_RELEASE),
                        help="select: where the validation-chosen seed's agent goes")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=5,
                        help="score: episodes per scenario (test_v3 and test_v2)")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        out = check_out_dir(Path(args.out))
        if args.episodes < 1:
            raise ValueError(f"--episodes must be positive, got {args.episodes}")
        if args.step == "select":
            select(Path(args.runs), out, check_out_dir(Path(args.release)))
        else:
            score(out, args.episodes)
    except ValueError as error:
        print(f"python -m forcetrack.train.study.v3: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
