"""The residual-RL study, once the methods are frozen: test-set scores, statistics, the release.

    python -m forcetrack.train.study \
        --runs tuned=runs/ray/study_tuned/runs plain=runs/ray/study/runs \
        --out results/residual_study --release tuned:results/residual

Reads one or more groups of seeds' runs (``forcetrack sweep seeds``; a group is one method, e.g.
the residual on annpftic-tuned and the residual on plain ANNPFTIC), then

1. picks per group the seed with the best validation score (fewest failures, then the lowest
   mean RMS force error on ``train.splits.VALIDATION``) and, with ``--release NAME:FOLDER``,
   copies that agent into FOLDER; the test set plays no part in that choice;
2. scores every classical method (``CLASSICAL``) and every seed's agent on the held-out test set
   (``train.splits.TEST_GROUPS``, ``--episodes`` episode seeds from 1000);
3. writes ``test_runs.json`` (every run), ``summary.json`` and ``summary.md``: per method and test
   group the mean RMS force error; per agent group the mean over seeds, their standard deviation
   and a bootstrap 95 % interval over seeds (10,000 resamples), failures per seed, and the
   headline ratio to ``annpftic-tuned``; ``learning_curves_<group>.png`` (validation return,
   mean and range over seeds).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.train.evaluate import evaluate
from forcetrack.train.jobs import check_out_dir, check_writable, staged_output
from forcetrack.train.metrics import failed
from forcetrack.train.splits import HEADLINE_GROUPS, TEST_GROUPS, TEST_SET, group_of

# The classical methods the study scores: names in ``train.registry.POLICIES`` (the literal and
# admittance baselines are not part of it).
CLASSICAL = (
    "annpftic", "aftic", "annpftic-ee", "annpftic-retuned", "annpftic-robust", "annpftic-tuned",
)  # fmt: skip
# A release is these files of one seed's run, all of them required (a release never mixes runs).
RELEASE_FILES = (
    "model.zip", "vecnormalize.npz", "residual_config.json", "train_summary.json",
    "training_curve.png", "evaluations.npz", "config.json", "command.txt", "validation.json",
)  # fmt: skip
BOOTSTRAP_RESAMPLES = 10_000


def seed_folders(runs_root: Path) -> dict[int, Path]:
    """The finished seeds (a ``validation.json`` next to the model) under ``runs_root``."""
    found = {}
    for folder in sorted(runs_root.glob("seed_*")):
        if (folder / "validation.json").is_file() and (folder / "model.zip").is_file():
            found[int(folder.name.split("_")[1])] = folder
    if not found:
        raise ValueError(f"no finished seed (seed_*/validation.json) under {runs_root}")
    return found


def choose_release(folders: dict[int, Path]) -> int:
    """The seed with the fewest validation failures, then the lowest validation RMS error."""

    def key(seed: int) -> tuple[int, float]:
        score = json.loads((folders[seed] / "validation.json").read_text())
        return score["failures"], score["mean_rms_force_error_N"]

    return min(folders, key=key)


# Without these the agent does not run as trained; the other release files are its record.
RELEASE_REQUIRED = RELEASE_FILES[:3]


def check_release(folder: Path) -> None:
    """A seed's run folder holds the files an agent needs (``ValueError`` naming the missing)."""
    missing = [name for name in RELEASE_REQUIRED if not (folder / name).is_file()]
    if missing:
        raise ValueError(f"--release: {folder} lacks {missing}; a release needs all of them")


def release(folder: Path, target: Path) -> None:
    """Replace the release in ``target`` by ``folder``'s files, all together (``staged_output``):
    the target then holds this run's release only, never a file of an earlier one."""
    check_release(folder)
    with staged_output(target, "release") as stage:
        for name in RELEASE_FILES:
            if (folder / name).is_file():  # a missing record file is not left from an old release
                shutil.copyfile(folder / name, stage / name)


def bootstrap_interval(values: Sequence[float], seed: int = 0) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean of ``values`` (resampling them)."""
    data = np.asarray(values, dtype=float)
    if data.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = rng.choice(data, size=(BOOTSTRAP_RESAMPLES, data.size), replace=True).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def scenario_ratio_interval(
    method: Sequence[float], reference: Sequence[float], seed: int = 0
) -> tuple[float, float, float]:
    """The ratio of two methods' mean errors over scenarios and its 95 % percentile-bootstrap
    interval over *scenarios*: ``method[i]`` and ``reference[i]`` are scenario i's errors (each
    averaged over its episodes and, for an agent, its training seeds); a resample draws scenarios
    with replacement and keeps each one's pair together. This is the interval a claim about other
    surfaces rests on (study v3's headline); an interval over training seeds only shows how much
    the training seed moves the ratio on these exact scenarios."""
    a, b = np.asarray(method, dtype=float), np.asarray(reference, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"need one value per scenario for both methods, got {a.shape}, {b.shape}")
    ratio = float(a.sum() / b.sum())
    if a.size < 2:
        return ratio, math.nan, math.nan
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, a.size, size=(BOOTSTRAP_RESAMPLES, a.size))
    ratios = a[picks].sum(axis=1) / b[picks].sum(axis=1)
    low, high = np.percentile(ratios, [2.5, 97.5])
    return ratio, float(low), float(high)


def group_means(runs: list[dict[str, Any]], policy: str) -> dict[str, dict[str, float]]:
    """Mean RMS force error and failures of ``policy`` per test group and over the headline."""
    mine = [r for r in runs if r["policy"] == policy]
    result = {}
    for group in (*TEST_GROUPS, "headline"):
        members = [
            r for r in mine
            if (group_of(r["scenario"]) in HEADLINE_GROUPS if group == "headline"
                else group_of(r["scenario"]) == group)
        ]  # fmt: skip
        rms = [r["rms_force_error_N"] for r in members]
        result[group] = {
            "mean_rms_force_error_N": float(np.mean(rms)) if rms else math.nan,
            "median_rms_force_error_N": float(np.median(rms)) if rms else math.nan,
            "failures": int(sum(failed(r) for r in members)),
            "runs": len(members),
        }
    return result


def agent_statistics(runs: list[dict[str, Any]], agents: dict[int, str]) -> dict[str, Any]:
    """Per test group: the seeds' group means, their mean, std and bootstrap CI, failures."""
    per_seed = {seed: group_means(runs, spec) for seed, spec in agents.items()}
    stats: dict[str, Any] = {"seeds": sorted(agents)}
    for group in (*TEST_GROUPS, "headline"):
        values = [per_seed[s][group]["mean_rms_force_error_N"] for s in sorted(per_seed)]
        stats[group] = {
            "mean_over_seeds": float(np.mean(values)),
            "std_over_seeds": float(np.std(values, ddof=1)) if len(values) > 1 else math.nan,
            "ci95": bootstrap_interval(values),
            "per_seed": values,
            "failures_per_seed": [per_seed[s][group]["failures"] for s in sorted(per_seed)],
        }
    return stats


def summarize_study(
    runs: list[dict[str, Any]], agent_groups: dict[str, dict[int, str]]
) -> dict[str, Any]:
    classical = {p: group_means(runs, p) for p in CLASSICAL if any(r["policy"] == p for r in runs)}
    agents = {name: agent_statistics(runs, specs) for name, specs in agent_groups.items()}
    tuned = classical.get("annpftic-tuned", {}).get("headline", {}).get("mean_rms_force_error_N")
    ratios = {
        name: (a["headline"]["mean_over_seeds"] / tuned if tuned else math.nan)
        for name, a in agents.items()
    }
    return {"classical": classical, "agents": agents, "headline_ratio_over_tuned": ratios}


def summary_markdown(summary: dict[str, Any], released: dict[str, int]) -> str:
    groups = (*TEST_GROUPS, "headline")
    lines = [
        "# Residual RL study: held-out test set",
        "",
        "Mean RMS force error [N] per test group (`train.splits`); agents: mean over training "
        "seeds ± std [bootstrap 95 % CI over seeds].",
        "",
        "| method | " + " | ".join(groups) + " | failed runs (all groups) |",
        "|" + "---|" * (len(groups) + 2),
    ]
    for name, means in summary["classical"].items():
        cells = [f"{means[g]['mean_rms_force_error_N']:.3f}" for g in groups]
        failures = sum(means[g]["failures"] for g in TEST_GROUPS)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {failures} |")
    for name, a in summary["agents"].items():
        cells = []
        for g in groups:
            low, high = a[g]["ci95"]
            mean, std = a[g]["mean_over_seeds"], a[g]["std_over_seeds"]
            cells.append(f"{mean:.3f} ± {std:.3f} [{low:.3f}, {high:.3f}]")
        fails = [sum(a[g]["failures_per_seed"][k] for g in TEST_GROUPS)
                 for k in range(len(a["seeds"]))]  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {fails} per seed |")
    lines.append("")
    for name, ratio in summary["headline_ratio_over_tuned"].items():
        per_seed = ", ".join(
            f"seed {s}: {v:.3f}"
            for s, v in zip(summary["agents"][name]["seeds"],
                            summary["agents"][name]["headline"]["per_seed"], strict=True)
        )  # fmt: skip
        lines.append(f"- **{name}**: headline / annpftic-tuned = **{ratio:.2f}** (goal ≤ 0.8); "
                     f"per seed {per_seed}; released: seed {released.get(name)}")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot_learning_curves(folders: dict[int, Path], path: Path, name: str = "residual") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = []
    for folder in folders.values():
        data = np.load(folder / "evaluations.npz")
        curves.append((data["timesteps"], data["results"].mean(axis=1)))
    length = min(len(t) for t, _ in curves)
    steps = curves[0][0][:length]
    values = np.array([v[:length] for _, v in curves])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.fill_between(steps, values.min(axis=0), values.max(axis=0), alpha=0.25, color="C0",
                    label=f"range over {len(curves)} seeds")  # fmt: skip
    ax.plot(steps, values.mean(axis=0), color="C0", label="mean over seeds")
    ax.set_xlabel("agent steps")
    ax.set_ylabel("validation return (mean over the validation set)")
    ax.set_title(f"{name}: PPO on the training distribution")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _agent_groups(items: Sequence[str]) -> dict[str, Path]:
    groups = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--runs must be NAME=FOLDER, got {item!r}")
        groups[name] = Path(path)
    return groups


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.study", description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )  # fmt: skip
    parser.add_argument(
        "--runs", nargs="+", default=["residual=runs/ray/study/runs"], metavar="NAME=FOLDER",
        help="agent groups: the seeds' run folders",
    )  # fmt: skip
    parser.add_argument("--out", default="runs/residual_study", help="study output folder")
    parser.add_argument("--episodes", type=int, default=5, help="episode seeds per scenario")
    parser.add_argument("--release", default=None, metavar="NAME:FOLDER",
                        help="copy group NAME's validation-chosen agent to FOLDER")  # fmt: skip
    parser.add_argument("--backend", default="processes", choices=("processes", "ray"))
    args = parser.parse_args(argv)
    try:  # everything checked before the (long) evaluation starts
        folders = {name: seed_folders(path) for name, path in _agent_groups(args.runs).items()}
        if args.episodes < 1:
            raise ValueError(f"--episodes must be positive, got {args.episodes}")
        release_to = _release_target(args.release, folders)
        out = check_out_dir(Path(args.out))  # last: it takes the folder's lock (and makes it)
    except ValueError as error:
        parser.error(str(error))
    released = {name: choose_release(group) for name, group in folders.items()}
    if release_to is not None:  # before the (long) evaluation
        try:
            check_release(folders[release_to[0]][released[release_to[0]]])
        except ValueError as error:
            parser.error(str(error))
    agents = {name: {seed: str(f / "model.zip") for seed, f in group.items()}
              for name, group in folders.items()}  # fmt: skip
    classical = evaluate(list(CLASSICAL), TEST_SET, seeds=args.episodes, backend="vector")
    specs = [spec for group in agents.values() for spec in group.values()]
    learned = evaluate(specs, TEST_SET, seeds=args.episodes, backend=args.backend)
    runs = classical + learned
    summary = summarize_study(runs, agents)
    payload = {**summary, "released_seed": released}
    with staged_output(out, "study") as stage:  # all files replaced together, or none
        (stage / "test_runs.json").write_text(json.dumps(runs, indent=1, allow_nan=True) + "\n")
        (stage / "summary.json").write_text(json.dumps(payload, indent=1, allow_nan=True) + "\n")
        (stage / "summary.md").write_text(summary_markdown(summary, released))
        for name, group in folders.items():
            plot_learning_curves(group, stage / f"learning_curves_{name}.png", name)
    if release_to is not None:
        name, target = release_to
        release(folders[name][released[name]], target)
    print((out / "summary.md").read_text())
    return 0


def _release_target(spec: str | None, folders: dict[str, Any]) -> tuple[str, Path] | None:
    """``NAME:FOLDER`` of ``--release``, checked: a known group and a writable folder."""
    if spec is None:
        return None
    name, sep, target = spec.partition(":")
    if not sep or name not in folders or not target:
        raise ValueError(
            f"--release must be NAME:FOLDER with NAME in {sorted(folders)}, got {spec!r}"
        )
    return name, check_writable(Path(target), option="--release")


if __name__ == "__main__":
    sys.exit(main())
