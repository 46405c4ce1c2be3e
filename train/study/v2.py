"""Study v2: can a learned residual improve the best classical controller (``annpftic-robust``)?

    python -m forcetrack.train.study.v2 select --runs runs/study_v2/robust  # validation (≈ 5 min)
    python -m forcetrack.train.study.v2 score                               # test_v2, once

Two steps, so that nothing about the test set can inform a choice:

1. ``select`` (needs the training runs, ``forcetrack train --base robust --seed k``): for every
   seed, every saved candidate — each checkpoint, the EvalCallback's best and the final model —
   is scored on the validation set (``train.splits.VALIDATION``) with the float64 forward pass,
   and the seed keeps its best candidate by the study's one rule (``validation_key``: fewest
   failed episodes, then the lowest mean RMS force error; the same rule picks
   ``annpftic-tuned``'s trial, ``train.study.tune_baseline``). The chosen agents, their schedule,
   statistics, training curves and validation scores go to ``OUT/seeds/seed_k/``; the seed with the
   best validation score is released (``--release``, default ``results/residual_robust``).
2. ``score`` (from the committed agents: a fresh clone reproduces the tables bit for bit, the
   agents being scored by the deterministic float64 pass): every method on ``test_v2``
   (``train.splits.TEST_V2``, ``--episodes`` varied episodes per scenario, seeds 5000 + k) and on
   the development set (the first study's test set, its protocol: seeds 1000 + k), each agent's
   episodes in batch (``train.agent_scoring``). Writes ``test_runs.json``,
   ``development_runs.json``,
   ``summary.json``, ``summary.md`` and ``learning_curves.png``: per group and headline the mean RMS
   force error; agents: mean ± std over seeds and a bootstrap 95 % interval over seeds; failures as
   distinct failed episodes; the headline ratio to ``annpftic-robust`` with its interval, against
   the goal pre-registered in docs/study-v2.md (≤ 0.8, the interval's upper end < 1.0, no failed
   episode).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.jobs import check_out_dir, staged_output
from forcetrack.train.locations import RESIDUAL_AGENT
from forcetrack.train.metrics import failed
from forcetrack.train.splits import (
    DEVELOPMENT_GROUPS,
    EPISODE_VARIATION,
    HEADLINE_GROUPS,
    HEADLINE_V2_GROUPS,
    TEST_SEED_BASE,
    TEST_V2_GROUPS,
    TEST_V2_SEED_BASE,
    VALIDATION,
    VALIDATION_SEED_BASE,
)
from forcetrack.train.study.report import bootstrap_interval
from forcetrack.train.study.tune_baseline import validation_key

# The study's own folders, relative to where it runs (a checkout's root: the committed study).
DEFAULT_OUT = Path("results") / "residual_study_v2"
DEFAULT_RELEASE = Path("results") / "residual_robust"
V1_AGENT = RESIDUAL_AGENT  # the first study's residual on tuned (released package data)
# The classical methods of the question: the residuals' bases (the first study's table has
# the others, ``results/residual_study``).
CLASSICAL = ("annpftic-tuned", "annpftic-robust")
REFERENCE = "annpftic-robust"
ROBUST_GROUP = "residual on robust"
V1_GROUP = "residual on tuned (v1)"
GOAL_RATIO, GOAL_UPPER = 0.8, 1.0
SEEDS_DIR = "seeds"  # OUT/seeds/seed_k: each seed's chosen agent ("runs/" is ignored by git)
WORKERS = 3  # processes scoring methods (or validating seeds) side by side
AGENT_FILES = (
    "model.zip", "vecnormalize.npz", "residual_config.json", "evaluations.npz",
    "train_summary.json", "config.json", "command.txt", "training_curve.png",
    "episode_sampler.json",
)  # fmt: skip


# ------------------------------------------------------------------------------ the episodes
def test_v2_runs(episodes: int) -> list[tuple[str, dict[str, Any], dict[str, Any], int]]:
    """(scenario, env keywords, varied reset options, seed) of every test_v2 episode."""
    return [
        (s.name, s.env_kwargs, EPISODE_VARIATION.options(s, TEST_V2_SEED_BASE + k),
         TEST_V2_SEED_BASE + k)
        for group in TEST_V2_GROUPS.values() for s in group for k in range(episodes)
    ]  # fmt: skip


def development_runs(episodes: int) -> list[tuple[str, dict[str, Any], dict[str, Any], int]]:
    """The first study's test set, with its protocol (seeds 1000 + k, no variation)."""
    return [
        (s.name, s.env_kwargs, s.options, TEST_SEED_BASE + k)
        for group in DEVELOPMENT_GROUPS.values() for s in group for k in range(episodes)
    ]  # fmt: skip


def validation_runs() -> list[tuple[dict[str, Any], dict[str, Any], int]]:
    """The validation episodes every selection scores (the seeds' release, annpftic-tuned)."""
    return [(s.env_kwargs, s.options, VALIDATION_SEED_BASE) for s in VALIDATION]


def score_set(
    specs: dict[str, str], runs: Sequence[tuple[str, dict[str, Any], dict[str, Any], int]]
) -> list[dict[str, Any]]:
    """Every (label → spec) method on every run, each method's runs in batch."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from forcetrack.train.agent_scoring import score_runs

    episodes = [(kw, options, seed) for _, kw, options, seed in runs]
    print(f"scoring {list(specs)} on {len(runs)} episodes each", flush=True)
    # One method per worker process ("spawn": no forked OpenMP state); rows are independent of
    # where they run, so the numbers do not depend on ``WORKERS``.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=WORKERS, mp_context=context) as pool:
        results = list(pool.map(score_runs, specs.values(), [episodes] * len(specs)))
    rows = []
    for label, metrics in zip(specs, results, strict=True):
        for (name, _, _, seed), m in zip(runs, metrics, strict=True):
            rows.append({"policy": label, "scenario": name, "seed": seed, **m})
    return rows


# ------------------------------------------------------------------------------ selection
def convert_own_pickles(folder: Path) -> None:
    """This study's seeds were trained before statistics were saved as ``.npz``: rewrite each
    ``*.pkl`` of *our own* run folder as the ``.npz`` beside it (it unpickles: only for files
    this project's training wrote; ``policies.residual.saved.convert_pickled_vecnormalize``)."""
    from forcetrack.policies.residual.saved import convert_pickled_vecnormalize

    for pickled in folder.rglob("*vecnormalize*.pkl"):
        target = pickled.with_suffix(".npz")
        if not target.is_file():
            convert_pickled_vecnormalize(pickled, target)


def _candidates(folder: Path) -> list[tuple[str, Path, Path]]:
    """(name, model, statistics) of every saved model of one seed's run."""
    from forcetrack.train.rl.run_folder import checkpoint_steps, vecnormalize_for

    found = []
    for path in sorted((folder / "checkpoints").glob("*_steps.zip"), key=checkpoint_steps):
        found.append((f"checkpoint_{checkpoint_steps(path)}", path, vecnormalize_for(path)))
    for name, model in (("best", folder / "best" / "best_model.zip"),
                        ("final", folder / "final_model.zip")):  # fmt: skip
        if model.is_file():
            found.append((name, model, vecnormalize_for(model)))
    if not found:
        raise ValueError(f"{folder} holds no saved model (checkpoints/, best/, final_model.zip)")
    return found


def candidate_policy(folder: Path, candidates: Sequence[tuple[str, Path, Path]], rows: np.ndarray):
    """One ``ResidualBatchPolicy`` running candidate ``rows[i]`` on row i (each row's bits are the
    candidate's alone: the forward pass has no cross-row terms)."""
    from forcetrack.policies.residual.action import ResidualActionConfig
    from forcetrack.policies.residual.agent import load_vecnormalize
    from forcetrack.policies.residual.batch_policy import ResidualBatchPolicy
    from forcetrack.policies.residual.controller import base_controller_config
    from forcetrack.policies.residual.forward import load_network

    saved = json.loads((folder / "residual_config.json").read_text())
    networks = [load_network(m, saved.get("algo", "ppo"), load_vecnormalize(s))
                for _, m, s in candidates]  # fmt: skip

    def agent(features: np.ndarray, indices: np.ndarray) -> np.ndarray:
        out = np.empty((indices.size, networks[0].action_dim))
        owners = rows[indices]
        for k in np.unique(owners):
            mask = owners == k
            out[mask] = networks[k](features[mask])
        return out

    return ResidualBatchPolicy(
        agent, saved["agent_period"], saved["scope"],
        ResidualActionConfig.from_dict(saved["action"]),
        base_controller_config(saved.get("controller", "annpftic")),
        saved.get("error_window", 0),
    )  # fmt: skip


def select_seed(folder: Path, episodes: Sequence[Any] | None = None) -> dict[str, Any]:
    """Every candidate of one seed on the validation set (``episodes``: (env keywords, reset
    options, seed) runs, by default study v2's); the chosen one by ``validation_key``."""
    from forcetrack.train.agent_scoring import BATCH_ROWS
    from forcetrack.train.metrics import compute_metrics
    from forcetrack.train.rollout import rollout_batch

    candidates = _candidates(folder)
    episodes = validation_runs() if episodes is None else list(episodes)
    rows = [(k, run) for k in range(len(candidates)) for run in episodes]
    owner = np.array([k for k, _ in rows])
    metrics: list[dict[str, Any]] = []
    for start in range(0, len(rows), BATCH_ROWS):
        chunk = rows[start : start + BATCH_ROWS]
        policy = candidate_policy(folder, candidates, owner[start : start + len(chunk)])
        metrics += [compute_metrics(t) for t in rollout_batch(policy, [r for _, r in chunk])]
    scores = {}
    n = len(episodes)
    for k, (name, _, _) in enumerate(candidates):
        mine = metrics[k * n : (k + 1) * n]
        scores[name] = {
            "mean_rms_force_error_N": float(np.mean([m["rms_force_error_N"] for m in mine])),
            "failures": int(sum(failed(m) for m in mine)),
            "episodes": n,
        }
    chosen = min(scores, key=lambda name: validation_key(scores[name]))
    index = [c[0] for c in candidates].index(chosen)
    return {"chosen": chosen, "model": str(candidates[index][1]),
            "vecnormalize": str(candidates[index][2]), "validation": scores[chosen],
            "candidates": scores}  # fmt: skip


def classical_validation() -> dict[str, dict[str, Any]]:
    """The classical methods' validation scores (the same episodes as the agents')."""
    from forcetrack.train.agent_scoring import score_runs

    scores = {}
    for method in CLASSICAL:
        metrics = score_runs(method, validation_runs())
        scores[method] = {
            "mean_rms_force_error_N": float(np.mean([m["rms_force_error_N"] for m in metrics])),
            "failures": int(sum(failed(m) for m in metrics)),
            "episodes": len(metrics),
        }
    return scores


def _stage_seed(folder: Path, record: dict[str, Any], target: Path) -> None:
    """A seed's chosen agent and its record into ``target`` (paths in the record made relative
    to the run folder)."""
    target.mkdir(parents=True)
    shutil.copyfile(record["model"], target / "model.zip")
    shutil.copyfile(record["vecnormalize"], target / "vecnormalize.npz")
    for name in AGENT_FILES[2:]:
        if (folder / name).is_file():
            shutil.copyfile(folder / name, target / name)
    record["model"] = f"{folder.name}/{Path(record['model']).relative_to(folder)}"
    record["vecnormalize"] = f"{folder.name}/{Path(record['vecnormalize']).relative_to(folder)}"
    (target / "validation.json").write_text(json.dumps(record, indent=1) + "\n")


def _check_release_target(runs_root: Path, out: Path, release_to: Path | None) -> None:
    """The release is a folder of its own: not inside the training runs (a seed's run would
    lose its files), not ``--out`` nor inside or around it."""
    if release_to is None:
        return
    release, runs, chosen = (Path(os.path.realpath(p)) for p in (release_to, runs_root, out))
    if release.is_relative_to(runs):
        raise ValueError(f"--release {release_to} is inside --runs {runs_root}: choose another")
    if release.is_relative_to(chosen) or chosen.is_relative_to(release):
        raise ValueError(f"--release {release_to} and --out {out} must be separate folders")


def select(
    runs_root: Path, out: Path, release_to: Path | None, seeds: Sequence[int] | None = None
) -> dict[str, Any]:
    """``select``: each finished seed's validation-chosen candidate into ``out/seeds`` (only
    ``seeds``, if given); then release the best of all seeds chosen so far."""
    _check_release_target(runs_root, out, release_to)
    folders = sorted(runs_root.glob("seed_*"), key=lambda p: int(p.name.split("_")[1]))
    if seeds is not None:
        folders = [f for f in folders if int(f.name.split("_")[1]) in set(seeds)]
    unfinished = [f for f in folders if not (f / "train_summary.json").is_file()]
    if unfinished:
        raise ValueError(f"unfinished runs (no train_summary.json): {[str(f) for f in unfinished]}")
    if not folders:
        raise ValueError(f"no seed_* run under {runs_root}")
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    for folder in folders:
        convert_own_pickles(folder)
    print(f"validating the candidates of {[f.name for f in folders]}", flush=True)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=WORKERS, mp_context=context) as pool:
        records = list(pool.map(select_seed, folders))
    earlier = sorted(p.parent for p in (out / SEEDS_DIR).glob("seed_*/validation.json"))
    # All or nothing, and only over this job's own files (docs/output-folders.md): the seeds
    # chosen now, the seeds chosen by an earlier select carried forward, the selection.
    with staged_output(out, job="study_v2_select") as stage:
        for folder, record in zip(folders, records, strict=True):
            _stage_seed(folder, record, stage / SEEDS_DIR / folder.name)
            print(f"{folder.name}: {record['chosen']} {record['validation']}", flush=True)
        for previous in earlier:
            if not (stage / SEEDS_DIR / previous.name).exists():
                shutil.copytree(previous, stage / SEEDS_DIR / previous.name)
        chosen = {
            f.parent.name: json.loads(f.read_text())
            for f in sorted((stage / SEEDS_DIR).glob("seed_*/validation.json"))
        }
        released = min(chosen, key=lambda name: validation_key(chosen[name]["validation"]))
        rule = "fewest validation failures, then lowest validation mean RMS force error"
        payload = {"rule": rule,
                   "seeds": {k: {"chosen": v["chosen"], "validation": v["validation"]}
                             for k, v in chosen.items()}, "released": released,
                   "classical_validation": classical_validation()}  # fmt: skip
        (stage / "selection.json").write_text(json.dumps(payload, indent=1) + "\n")
    if release_to is not None:
        with staged_output(release_to, job="release") as stage:
            for name in (*AGENT_FILES, "validation.json"):
                source = out / SEEDS_DIR / released / name
                if source.is_file():
                    shutil.copyfile(source, stage / name)
        print(f"released {released} into {release_to}")
    return payload


# ------------------------------------------------------------------------------ statistics
def _in_group(row: dict[str, Any], group: str, groups: dict[str, Any], headline: Sequence[str]):
    names = groups[group] if group != "headline" else [s for g in headline for s in groups[g]]
    return row["scenario"] in {s.name for s in names}


def distinct_failures(rows: Sequence[dict[str, Any]]) -> int:
    """Failed episodes, each counted once: runs of one scenario with identical metrics are one
    episode (the development set's noise-free seeds are inert; test_v2's never coincide)."""
    seen = set()
    for r in rows:
        if failed(r):
            seen.add((r["scenario"], r["rms_force_error_N"], r.get("peak_force_N")))
    return len(seen)


def method_table(
    rows: list[dict[str, Any]], label: str, groups: dict[str, Any], headline: Sequence[str]
) -> dict[str, Any]:
    mine = [r for r in rows if r["policy"] == label]
    table = {}
    for group in (*groups, "headline"):
        members = [r for r in mine if _in_group(r, group, groups, headline)]
        rms = [r["rms_force_error_N"] for r in members]
        table[group] = {
            "mean_rms_force_error_N": float(np.mean(rms)) if rms else math.nan,
            "failed_episodes": distinct_failures(members),
            "runs": len(members),
        }
    return table


def agent_table(
    rows: list[dict[str, Any]], labels: Sequence[str], groups: dict[str, Any],
    headline: Sequence[str],
) -> dict[str, Any]:  # fmt: skip
    per_seed = {label: method_table(rows, label, groups, headline) for label in labels}
    table: dict[str, Any] = {"seeds": list(labels)}
    for group in (*groups, "headline"):
        values = [per_seed[s][group]["mean_rms_force_error_N"] for s in labels]
        table[group] = {
            "mean_over_seeds": float(np.mean(values)),
            "std_over_seeds": float(np.std(values, ddof=1)) if len(values) > 1 else math.nan,
            "ci95": list(bootstrap_interval(values)),
            "per_seed": values,
            "failed_episodes_per_seed": [per_seed[s][group]["failed_episodes"] for s in labels],
        }
    return table


def summarize(
    rows: list[dict[str, Any]], groups: dict[str, Any], headline: Sequence[str],
    agent_groups: dict[str, list[str]],
) -> dict[str, Any]:  # fmt: skip
    classical = {m: method_table(rows, m, groups, headline) for m in CLASSICAL}
    agents = {g: agent_table(rows, labels, groups, headline) for g, labels in agent_groups.items()}
    reference = classical[REFERENCE]["headline"]["mean_rms_force_error_N"]
    ratios = {}
    for name, table in agents.items():
        low, high = table["headline"]["ci95"]
        ratios[name] = {
            "ratio": table["headline"]["mean_over_seeds"] / reference,
            "ci95": [low / reference, high / reference],
            "per_seed": [v / reference for v in table["headline"]["per_seed"]],
            "failed_episodes": int(sum(table["headline"]["failed_episodes_per_seed"])),
        }
    return {"classical": classical, "agents": agents, "headline_ratio_over_robust": ratios}


def goal_verdict(ratio: dict[str, Any]) -> str:
    reached = (ratio["ratio"] <= GOAL_RATIO and ratio["ci95"][1] < GOAL_UPPER
               and ratio["failed_episodes"] == 0)  # fmt: skip
    return "reached" if reached else "not reached"


def _table(summary: dict[str, Any], groups: Sequence[str]) -> list[str]:
    cols = (*groups, "headline")
    lines = [
        "| method | " + " | ".join(cols) + " | failed episodes |",
        "|" + "---|" * (len(cols) + 2),
    ]
    for name, t in summary["classical"].items():
        cells = [f"{t[g]['mean_rms_force_error_N']:.3f}" for g in cols]
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {t['headline']['failed_episodes']} |"
        )
    for name, t in summary["agents"].items():
        cells = []
        for g in cols:
            mean, std = t[g]["mean_over_seeds"], t[g]["std_over_seeds"]
            low, high = t[g]["ci95"]
            cells.append(f"{mean:.3f}" if math.isnan(std) else
                         f"{mean:.3f} ± {std:.3f} [{low:.3f}, {high:.3f}]")  # fmt: skip
        fails = t["headline"]["failed_episodes_per_seed"]
        lines.append(f"| {name} ({len(t['seeds'])} seed{'s' if len(t['seeds']) > 1 else ''}) | "
                     + " | ".join(cells) + f" | {fails} |")  # fmt: skip
    return lines


def _interval(ratio: dict[str, Any]) -> str:
    low, high = ratio["ci95"]
    return f" [{low:.2f}, {high:.2f}]" if math.isfinite(low) else ""


def summary_markdown(
    test: dict[str, Any], development: dict[str, Any], meta: dict[str, Any]
) -> str:
    lines = [
        "# Residual RL study v2: a residual on annpftic-robust, on test_v2",
        "",
        "Mean RMS force error [N] per group (`train.splits`); agents: mean over training seeds "
        "± std [bootstrap 95 % interval over seeds]; failed episodes counted once each "
        "(headline groups). Agents scored with the float64 forward pass "
        "(`policies.residual.forward`), the same numbers on any x86-64 machine.",
        "",
        f"## test_v2 (held out; {meta['episodes']} varied episodes per scenario, seeds "
        f"{TEST_V2_SEED_BASE}+k)",
        "",
        *_table(test, tuple(TEST_V2_GROUPS)),
        "",
    ]
    for name, r in test["headline_ratio_over_robust"].items():
        seeds = ", ".join(f"{v:.2f}" for v in r["per_seed"])
        lines.append(
            f"- **{name}**: headline / annpftic-robust = **{r['ratio']:.2f}**{_interval(r)}, "
            f"{r['failed_episodes']} failed episodes (per seed {seeds})"
        )
    ratio = test["headline_ratio_over_robust"][ROBUST_GROUP]
    lines += [
        "",
        f"**Goal** (pre-registered: ≤ {GOAL_RATIO}×, interval's upper end < {GOAL_UPPER}, no "
        f"failed episode): **{goal_verdict(ratio)}**.",
        "",
        f"## Development set (the first study's test set; its numbers have been seen; "
        f"{meta['development_episodes']} episode seed(s) from {TEST_SEED_BASE}: the seeds are "
        "inert where noise-free)",
        "",
        *_table(development, tuple(DEVELOPMENT_GROUPS)),
        "",
    ]
    for name, r in development["headline_ratio_over_robust"].items():
        lines.append(f"- **{name}**: headline / annpftic-robust = **{r['ratio']:.2f}**"
                     f"{_interval(r)}")  # fmt: skip
    lines += [
        "",
        "## Selection (validation only)",
        "",
        "One rule for every method: fewest failed validation episodes, then the lowest mean RMS "
        "force error on `train.splits.VALIDATION` — each seed's checkpoint, the released seed "
        f"({meta['released']}), and annpftic-tuned's trial among its Optuna search's.",
        "",
    ]
    for seed, record in meta["selection"].items():
        v = record["validation"]
        lines.append(f"- {seed}: {record['chosen']}, validation {v['mean_rms_force_error_N']:.4f} "
                     f"N, {v['failures']} failures")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot_learning_curves(
    folders: Sequence[Path],
    path: Path,
    title: str = "residual on annpftic-robust: PPO on the training distribution",
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for folder in folders:
        data = np.load(folder / "evaluations.npz")
        ax.plot(data["timesteps"], data["results"].mean(axis=1), label=folder.name)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("validation return (EvalCallback, torch)")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def agent_specs(out: Path) -> tuple[dict[str, str], dict[str, list[str]]]:
    """Labels → model paths of the committed agents, and the agent groups."""
    folders = sorted((out / SEEDS_DIR).glob("seed_*"), key=lambda p: int(p.name.split("_")[1]))
    if not folders:
        raise ValueError(f"no chosen agent under {out / SEEDS_DIR}: run `select` first")
    robust = {f"robust/{f.name}": str(f / "model.zip") for f in folders}
    specs = {**robust, "tuned/v1": str(V1_AGENT)}
    return specs, {ROBUST_GROUP: list(robust), V1_GROUP: ["tuned/v1"]}


def score(out: Path, episodes: int, development_episodes: int) -> dict[str, Any]:
    """``score``: test_v2 and the development set, every method; the report files."""
    agents, agent_groups = agent_specs(out)
    specs = {**{m: m for m in CLASSICAL}, **agents}
    test_rows = score_set(specs, test_v2_runs(episodes))
    dev_rows = score_set(specs, development_runs(development_episodes))
    test = summarize(test_rows, TEST_V2_GROUPS, HEADLINE_V2_GROUPS, agent_groups)
    development = summarize(dev_rows, DEVELOPMENT_GROUPS, HEADLINE_GROUPS, agent_groups)
    selection = json.loads((out / "selection.json").read_text())
    meta = {"episodes": episodes, "development_episodes": development_episodes,
            "released": selection["released"], "selection": selection["seeds"]}  # fmt: skip
    verdict = goal_verdict(test["headline_ratio_over_robust"][ROBUST_GROUP])
    goal = {"ratio_at_most": GOAL_RATIO, "ci_upper_below": GOAL_UPPER, "failed_episodes": 0,
            "verdict": verdict}  # fmt: skip
    payload = {"test_v2": test, "development": development, **meta, "goal": goal}
    folders = sorted((out / SEEDS_DIR).glob("seed_*"), key=lambda p: int(p.name.split("_")[1]))
    with staged_output(out, job="study_v2_score") as stage:
        (stage / "test_runs.json").write_text(json.dumps(test_rows, indent=1) + "\n")
        (stage / "development_runs.json").write_text(json.dumps(dev_rows, indent=1) + "\n")
        (stage / "summary.json").write_text(json.dumps(payload, indent=1) + "\n")
        (stage / "summary.md").write_text(summary_markdown(test, development, meta))
        plot_learning_curves(folders, stage / "learning_curves.png")
    print((out / "summary.md").read_text())
    return payload


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.study.v2", description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )  # fmt: skip
    parser.add_argument("step", choices=("select", "score"))
    parser.add_argument("--runs", default="runs/study_v2/robust", help="select: seed_* runs")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the study's folder")
    parser.add_argument("--release", default=str(DEFAULT_RELEASE),
                        help="select: where the validation-chosen seed's agent goes")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=5, help="score: episodes per test_v2 "
                        "scenario")  # fmt: skip
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="select: only these seeds (default: every seed_* run)")  # fmt: skip
    parser.add_argument("--development-episodes", type=int, default=1,
                        help="score: episode seeds per development scenario (the first study's "
                        "seeds are inert in 56 of its 61 scenarios)")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        out = check_out_dir(Path(args.out))
        if args.episodes < 1 or args.development_episodes < 1:
            raise ValueError("--episodes and --development-episodes must be positive")
        if args.step == "select":
            select(Path(args.runs), out, check_out_dir(Path(args.release)), args.seeds)
        else:
            score(out, args.episodes, args.development_episodes)
    except ValueError as error:
        print(f"python -m forcetrack.train.study.v2: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
