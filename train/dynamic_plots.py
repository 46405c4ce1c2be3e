"""Force against time on the ``dynamic`` group (issue 20): across a stiffness change and under a
moving wall, the policies overlaid and the PRIVILEGED oracle dashed.

    # after evaluate --suite dynamic:
    python -m forcetrack.train.dynamic_plots --out results/eval_dynamic

Writes ``force_stiffness_change.png`` and ``force_wall_motion.png`` into ``--out`` (an existing
folder; each file is written atomically). Each panel is one scenario of ``train.scenarios``'
dynamic group at its first evaluation seed, so the curves are rows of ``runs.json``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from forcetrack.train.eval_summary import policy_label, table_label
from forcetrack.train.evaluate import EVAL_SEED_BASE
from forcetrack.train.registry import ORACLE, build_policy, is_privileged
from forcetrack.train.rollout import Trajectory, rollout
from forcetrack.train.scenarios import DYNAMIC_SUITE, Scenario

DEFAULT_POLICIES = (
    "annpftic", "aftic", "annpftic-robust", "annpftic-robust-dynamic",
    "results/residual/model.zip", ORACLE,
)  # fmt: skip
# Each figure: its scenarios and its force axis (N).
FIGURES = {
    "force_stiffness_change.png": (
        "dynamic_k1500to15000_w1cm_+1.5cm_case1",
        "dynamic_k15000to1500_w1cm_+1.5cm_case1",
    ),
    "force_wall_motion.png": (
        "dynamic_k5000_motion5mm_0.2hz_+1.5cm_case1",
        "dynamic_k5000_motion5mm_2hz_+1.5cm_case1",
    ),
}
LIMITS = {"force_stiffness_change.png": (0.0, 120.0), "force_wall_motion.png": (44.0, 56.0)}
WINDOW = (3.0, 6.6)  # s: the contact phase of the paper's path


def _scenario(name: str) -> Scenario:
    return next(s for s in DYNAMIC_SUITE if s.name == name)


def _panel(ax, scenario: Scenario, runs: dict[str, Trajectory], limits: tuple) -> None:
    for label, traj in runs.items():
        keep = (traj.t >= WINDOW[0]) & (traj.t <= WINDOW[1])
        style = {"ls": "--", "color": "k", "lw": 1.2} if is_privileged(label) else {"lw": 1.0}
        name = table_label(label)
        ax.plot(traj.t[keep], traj.force[keep], label=name, **style)
    any_run = next(iter(runs.values()))
    keep = (any_run.t >= WINDOW[0]) & (any_run.t <= WINDOW[1])
    ax.plot(any_run.t[keep], any_run.force_des[keep], color="0.6", lw=0.8, label="F_d")
    ax.set_ylim(*limits)
    ax.set_title(scenario.description, fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F_x [N]")


def write_figures(out: Path, policies: Sequence[str] = DEFAULT_POLICIES) -> list[Path]:
    """Roll every policy out on each figure's scenarios and write the figures into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for filename, names in FIGURES.items():
        fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4), squeeze=False)
        for ax, name in zip(axes[0], names, strict=True):
            scenario = _scenario(name)
            runs = {
                policy_label(spec): rollout(
                    build_policy(spec), scenario.env_kwargs, EVAL_SEED_BASE, scenario.options
                )
                for spec in policies
            }
            _panel(ax, scenario, runs, LIMITS[filename])
        axes[0, 0].legend(fontsize=7, loc="upper left")
        fig.tight_layout()
        target = out / filename
        temporary = target.with_name(f".{filename}.tmp.png")
        fig.savefig(temporary, dpi=110)
        plt.close(fig)
        os.replace(temporary, target)
        written.append(target)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="an existing folder (the evaluation's)")
    parser.add_argument("--policy", nargs="+", default=list(DEFAULT_POLICIES))
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not out.is_dir():
        print(f"error: {out} is not a folder")
        return 2
    for path in write_figures(out, args.policy):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
