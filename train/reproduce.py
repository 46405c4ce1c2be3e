"""Reproduce the paper's §5 simulation: Case 1 and 2 × {ANNPFTIC, ANNPFTIC literal, AFTIC}.

    forcetrack reproduce [--out runs/reproduce]   # also: python -m forcetrack.train.reproduce

The output goes to ``runs/reproduce`` (ignored by git) unless ``--out`` says otherwise; the
committed reproduction is ``--out results`` (``make reproduce OUT=results``). ``--out`` is checked
before the rollouts and everything is written atomically.

Every run goes through ``gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")`` on the *true*
plant (m1 = 2, m2 = 3, l1 = l2 = 1, friction, disturbance); the controllers keep their nominal
models. Writes:

- ``case{1,2}/fig02_position.png`` … ``fig07_path_joints.png`` (Case 2: fig08 … fig13),
  the equivalents of the paper's Figures 2–13, plus ``torques.png`` and ``contact_onset.png``;
- ``metrics.json`` and ``metrics.md``: per case and controller, and the ablations
  (RBFNN off, adaptive Jacobian off, boundary-layer robust term, no nominal model (the printed
  structure), θ̂(0) = nominal lengths, and an unfiltered force error to show why the filter is
  needed).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.policies import ANNPFTICConfig, ANNPFTICPolicy, ImpedancePolicy
from forcetrack.train.jobs import (
    RUNS,
    HelpFormatter,
    check_out_dir,
    non_negative_int,
    out_path,
    run_cli,
    staged_output,
)
from forcetrack.train.metrics import FAILURE_FLAGS, compute_metrics, contact_window
from forcetrack.train.registry import build_policy
from forcetrack.train.rollout import Trajectory, rollout

CASE_FOLDERS = ("case1", "case2")


@dataclass(frozen=True)
class ReproduceConfig:
    out: Path = RUNS / "reproduce"
    seed: int = 0
    figures: bool = True


def _annpftic_variant(**changes: Any) -> Callable[[], ImpedancePolicy]:
    """A factory for ANNPFTIC with some sub-configs changed (``section=dict(field=value)``)."""

    def build() -> ImpedancePolicy:
        config = ANNPFTICConfig()
        for section, fields in changes.items():
            config = config.replace(**{section: replace(getattr(config, section), **fields)})
        return ANNPFTICPolicy(config)

    return build


def _rbf_off() -> ImpedancePolicy:
    config = ANNPFTICConfig()
    rbf = replace(config.adaptation.rbf, learning_rate=0.0)
    return ANNPFTICPolicy(config.replace(adaptation=replace(config.adaptation, rbf=rbf)))


# The paper's controllers: their labels here and their names in ``train.registry.POLICIES``.
PAPER_POLICIES = {
    "ANNPFTIC": "annpftic",
    "ANNPFTIC (literal)": "annpftic-literal",
    "AFTIC": "aftic",
}
CONTROLLERS: dict[str, Callable[[], ImpedancePolicy]] = {
    label: partial(build_policy, name) for label, name in PAPER_POLICIES.items()
}
ABLATIONS: dict[str, Callable[[], ImpedancePolicy]] = {
    "ANNPFTIC, RBFNN off (Γ_W = 0)": _rbf_off,
    "ANNPFTIC, adaptive Jacobian off (Γ_θ = 0)": _annpftic_variant(adaptation={"gamma_theta": 0.0}),
    "ANNPFTIC, boundary layer ε = 0.05": _annpftic_variant(inner={"boundary_layer": 0.05}),
    "ANNPFTIC, no nominal model (as printed)": _annpftic_variant(
        inner={"use_nominal_model": False}
    ),
    "ANNPFTIC, θ̂(0) = nominal (1.1, 0.9)": _annpftic_variant(adaptation={"theta0": (1.1, 0.9)}),
    "ANNPFTIC, force filter 1000 rad/s": _annpftic_variant(
        contact={"force_filter_frequency": 1000.0}
    ),
}
COLOURS = {"ANNPFTIC": "tab:blue", "ANNPFTIC (literal)": "tab:orange", "AFTIC": "tab:green"}
FIGURE_NUMBERS = {1: range(2, 8), 2: range(8, 14)}


def run_all(seed: int = 0) -> dict[int, dict[str, Trajectory]]:
    """Rollouts of every controller and ablation on both cases."""
    results: dict[int, dict[str, Trajectory]] = {}
    for case in (1, 2):
        results[case] = {
            name: rollout(build(), {"case": case}, seed=seed)
            for name, build in {**CONTROLLERS, **ABLATIONS}.items()
        }
    return results


# ---------------------------------------------------------------------- metrics tables
METRIC_COLUMNS = (
    ("contact_onset_s", "onset [s]", "{:.3f}"),
    ("peak_force_N", "peak F [N]", "{:.2f}"),
    ("overshoot_pct", "overshoot [%]", "{:.2f}"),
    ("settling_time_s", "settle ±1 N [s]", "{:.3f}"),
    ("rms_force_error_N", "RMS e_F [N]", "{:.3f}"),
    ("rms_y_error_contact_mm", "RMS e_y contact [mm]", "{:.2f}"),
    ("max_y_error_contact_mm", "max e_y contact [mm]", "{:.2f}"),
    ("rms_free_space_error_mm", "RMS free [mm]", "{:.2f}"),
    ("max_free_space_error_mm", "max free [mm]", "{:.2f}"),
    ("peak_torque_Nm", "peak τ [N·m]", "{:.0f}"),
    ("peak_torque_after_0.5s_Nm", "peak τ t>0.5 s [N·m]", "{:.1f}"),
    ("torque_chatter_Nm_per_step", "chatter [N·m/step]", "{:.2f}"),
)


def _format(value: Any, spec: str) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "—"
    return spec.format(value)


def markdown_table(metrics: dict[str, dict[str, Any]]) -> str:
    """One row per controller, the reproduction's columns plus final θ̂ and failure flags."""
    header = ["controller", *(title for _, title, _ in METRIC_COLUMNS), "θ̂ final", "failures"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, m in metrics.items():
        flags = [f for f in FAILURE_FLAGS if m[f]]
        cells = [name, *(_format(m[key], spec) for key, _, spec in METRIC_COLUMNS)]
        cells += ["({:.3f}, {:.3f})".format(*m["theta_final"]), ", ".join(flags) or "none"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------- figures
def _figures(case: int, runs: dict[str, Trajectory], folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    main = {name: runs[name] for name in CONTROLLERS}
    numbers = iter(FIGURE_NUMBERS[case])
    reference = main["ANNPFTIC"]
    written: list[Path] = []

    def save(fig, stem: str) -> None:
        path = folder / f"{stem}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    def two_panels(title: str):
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        fig.suptitle(f"Case {case}: {title}")
        return fig, axes

    # Position tracking (paper Fig. 2 / 8) and errors (3 / 9).
    fig, axes = two_panels("position tracking")
    for i, axis in enumerate("xy"):
        axes[i].plot(reference.t, reference.x_des[:, i], "k--", lw=1, label=f"{axis}_d")
        for name, traj in main.items():
            axes[i].plot(traj.t, traj.x[:, i], color=COLOURS[name], lw=1, label=name)
        axes[i].set_ylabel(f"{axis} [m]")
    axes[0].axhline(reference.wall_position, color="grey", lw=0.8, ls=":", label="wall")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].set_xlabel("t [s]")
    save(fig, f"fig{next(numbers):02d}_position")

    fig, axes = two_panels("position error X − X_d")
    for i, axis in enumerate("xy"):
        for name, traj in main.items():
            axes[i].plot(
                traj.t,
                1e3 * (traj.x[:, i] - traj.x_des[:, i]),
                color=COLOURS[name],
                lw=1,
                label=name,
            )
        axes[i].set_ylabel(f"e_{axis} [mm]")
    axes[1].set_ylim(-10, 10)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, f"fig{next(numbers):02d}_position_error")

    # Velocity tracking (4 / 10) and errors (5 / 11).
    fig, axes = two_panels("velocity tracking")
    for i, axis in enumerate("xy"):
        axes[i].plot(reference.t, reference.dx_des[:, i], "k--", lw=1, label=f"d{axis}_d/dt")
        for name, traj in main.items():
            axes[i].plot(traj.t, traj.velocity[:, i], color=COLOURS[name], lw=1, label=name)
        axes[i].set_ylabel(f"d{axis}/dt [m/s]")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, f"fig{next(numbers):02d}_velocity")

    fig, axes = two_panels("velocity error Ẋ − Ẋ_d (x is force-controlled in contact)")
    for i, axis in enumerate("xy"):
        for name, traj in main.items():
            axes[i].plot(
                traj.t,
                traj.velocity[:, i] - traj.dx_des[:, i],
                color=COLOURS[name],
                lw=1,
                label=name,
            )
        axes[i].set_ylabel(f"e_d{axis} [m/s]")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, f"fig{next(numbers):02d}_velocity_error")

    # Force tracking and error (6 / 12).
    fig, axes = two_panels("contact force")
    axes[0].plot(reference.t, reference.force_des, "k--", lw=1, label="F_d")
    for name, traj in main.items():
        axes[0].plot(traj.t, traj.force, color=COLOURS[name], lw=1, label=name)
        t_on, t_rel = contact_window(traj)
        inside = (traj.t >= t_on) & (traj.t < t_rel)
        error = np.where(inside, traj.force - traj.force_des, np.nan)
        axes[1].plot(traj.t, error, color=COLOURS[name], lw=1, label=name)
    axes[0].set_ylabel("F_x [N]")
    axes[1].set_ylabel("F_x − F_d [N] (contact window)")
    axes[1].set_ylim(-15, 15)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, f"fig{next(numbers):02d}_force")

    # Path and joint angles (7 / 13).
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    fig.suptitle(f"Case {case}: end-effector path and joint angles")
    axes[0].plot(reference.x_des[:, 0], reference.x_des[:, 1], "k--", lw=1, label="X_d")
    for name, traj in main.items():
        axes[0].plot(traj.x[:, 0], traj.x[:, 1], color=COLOURS[name], lw=1, label=name)
        axes[1].plot(traj.t, traj.q[:, 0], color=COLOURS[name], lw=1, label=f"q1 {name}")
        axes[1].plot(traj.t, traj.q[:, 1], color=COLOURS[name], lw=1, ls="--")
    axes[0].axvline(reference.wall_position, color="grey", lw=0.8, ls=":")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_aspect("equal")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("q1 (solid), q2 (dashed) [rad]")
    save(fig, f"fig{next(numbers):02d}_path_joints")

    # Joint torques (overall and after the initial transient).
    fig, axes = two_panels("joint torques (log-symmetric scale)")
    for i in range(2):
        for name, traj in main.items():
            axes[i].plot(traj.t, traj.torque[:, i], color=COLOURS[name], lw=0.6, label=name)
        axes[i].set_yscale("symlog", linthresh=100)
        axes[i].set_ylabel(f"τ{i + 1} [N·m]")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, "torques")

    # Zoom on contact onset.
    onset = float(reference.t[np.flatnonzero(reference.force > 0)[0]])
    fig, axes = two_panels(f"contact onset (t_on = {onset:.3f} s)")
    zoom = (reference.t > onset - 0.05) & (reference.t < onset + 0.4)
    axes[0].plot(reference.t[zoom], reference.force_des[zoom], "k--", lw=1, label="F_d")
    for name, traj in main.items():
        z = (traj.t > onset - 0.05) & (traj.t < onset + 0.4)
        axes[0].plot(traj.t[z], traj.force[z], color=COLOURS[name], lw=1.2, label=name)
        axes[0].plot(traj.t[z], traj.force_command[z], color=COLOURS[name], lw=0.8, ls=":")
        axes[1].plot(traj.t[z], traj.torque[z, 0], color=COLOURS[name], lw=1, label=name)
    axes[0].fill_between(
        reference.t[zoom],
        reference.force_des[zoom] - 1,
        reference.force_des[zoom] + 1,
        color="grey",
        alpha=0.2,
        label="±1 N",
    )
    axes[0].set_ylabel("F_x [N] (dotted: F_d* tracked)")
    axes[1].set_ylabel("τ1 [N·m]")
    axes[1].set_yscale("symlog", linthresh=100)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    save(fig, "contact_onset")
    return written


# ---------------------------------------------------------------------- main
def reproduce(config: ReproduceConfig) -> dict[str, Any]:
    """Run everything, write metrics (and figures), return the metrics dict."""
    start = time.perf_counter()
    check_out_dir(config.out, CASE_FOLDERS if config.figures else ())
    runs = run_all(config.seed)
    metrics = {
        f"case{case}": {name: compute_metrics(traj) for name, traj in by_name.items()}
        for case, by_name in runs.items()
    }
    with staged_output(config.out, "reproduce") as stage:
        (stage / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
        (stage / "metrics.md").write_text(metrics_markdown(metrics))
        if config.figures:
            for case, by_name in runs.items():
                _figures(case, by_name, stage / f"case{case}")
    elapsed = time.perf_counter() - start
    what = "metrics.md, metrics.json and figures" if config.figures else "metrics.md, metrics.json"
    print(f"wrote {what} into {config.out}/ in {elapsed:.1f} s")
    return metrics


def metrics_markdown(metrics: dict[str, Any]) -> str:
    """``metrics.md``: the main table and the ablations of each case."""
    sections = ["# Reproduction of §5 — metrics", "", _METRICS_PREAMBLE, ""]
    for case in (1, 2):
        table = metrics[f"case{case}"]
        main = {k: table[k] for k in CONTROLLERS}
        ablations = {k: table[k] for k in ("ANNPFTIC", *ABLATIONS)}
        sections += [
            f"## Case {case}",
            "",
            markdown_table(main),
            "",
            f"### Case {case} ablations",
            "",
        ]
        sections += [markdown_table(ablations), ""]
    return "\n".join(sections)


_METRICS_PREAMBLE = """Generated by `forcetrack reproduce` (seed 0, true plant; the controllers
keep their nominal model). Definitions (`train/metrics.py`): onset = first step with a true
contact force; the contact window ends when the path leaves the wall (x_d < 1 m); overshoot =
max(F − F_d) in the window, relative to mean F_d; settling = from onset until |F − F_d| ≤ 1 N
for good; RMS e_F from 1 s after onset to release; free space = t ≥ 2 s, path outside the wall,
no contact, excluding 0.5 s after release; chatter = mean |Δτ| per 1 ms step over both joints."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=out_path,
        default=RUNS / "reproduce",
        help="output folder (the committed reproduction is results)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="reset seed of every rollout"
    )
    parser.add_argument("--no-figures", action="store_true", help="metrics only")


def run(args: argparse.Namespace) -> int:
    """The job, from parsed arguments (``forcetrack reproduce`` calls this)."""
    reproduce(ReproduceConfig(out=args.out, seed=args.seed, figures=not args.no_figures))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.reproduce",
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    add_arguments(parser)
    return run_cli(parser, argv, run)


if __name__ == "__main__":
    raise SystemExit(main())
