"""Where ``forcetrack train``'s time goes: the run under cProfile, grouped by part.

    python bench/profile_train.py --timesteps 102400                       # the default (tuned)
    python bench/profile_train.py --timesteps 102400 -- --base robust-dynamic \\
        --distribution v3 --error-window 4
    python bench/profile_train.py --stats run.prof                          # an earlier profile

Everything after ``--`` goes to ``forcetrack train`` (its ``--out`` is a temporary folder). The
table splits the learning loop (SB3's ``learn``) into the env step (with the residual kernel's
agent blocks, the approach blocks a reset runs and the Python around them), the policy's forward
pass, the rollout buffer, the callbacks (the validation evaluations) and the learner
(``PPO.train``), plus what comes before and after ``learn`` (imports, building the envs and the
model, saving). cProfile slows Python code more than compiled code: the shares are a map, the
speeds in ``bench/bench_train_speed.py`` are the measurement.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
from typing import Any

# (label, file suffix, function name[, caller file suffix, caller function name]): the time of
# the function (called from that caller), summed over all its entries.
PARTS: tuple[tuple[str, ...], ...] = (
    ("learn (SB3)", "on_policy_algorithm.py", "learn"),
    ("  collect_rollouts", "on_policy_algorithm.py", "collect_rollouts"),
    ("    env step (VecNormalize → VecMonitor → adapter → env)", "base_vec_env.py", "step",
     "on_policy_algorithm.py", "collect_rollouts"),
    ("      residual env step (training and validation)", "residual/vector_env.py", "step"),
    ("        agent blocks (the kernel)", "residual/vector_env.py", "_run",
     "residual/vector_env.py", "step"),
    ("        autoreset (plant reset + approach)", "residual/vector_env.py", "_autoreset_rows"),
    ("          plant reset (envs.vector)", "envs/vector.py", "reset",
     "residual/vector_env.py", "_autoreset_rows"),
    ("          plant reset (reset_rows)", "envs/vector_views.py", "reset_rows",
     "residual/vector_env.py", "_autoreset_rows"),
    ("          approach blocks (a = 0 to contact)", "residual/vector_env.py", "_start_episodes",
     "residual/vector_env.py", "_autoreset_rows"),
    ("        info dicts", "residual/vector_env.py", "_info", "residual/vector_env.py", "step"),
    ("    policy forward", "common/policies.py", "forward"),
    ("    rollout buffer add", "common/buffers.py", "add", "on_policy_algorithm.py",
     "collect_rollouts"),
    ("    returns and advantages", "common/buffers.py", "compute_returns_and_advantage"),
    ("    callbacks (validation evaluations)", "common/callbacks.py", "on_step",
     "on_policy_algorithm.py", "collect_rollouts"),
    ("      evaluate_policy", "common/evaluation.py", "evaluate_policy"),
    ("  all kernel calls (advance_rows)", "residual/kernel.py", "advance_rows"),
    ("  learner (PPO.train)", "ppo/ppo.py", "train"),
    ("    backward", "torch/_tensor.py", "backward"),
    ("    optimizer step", "torch/optim/optimizer.py", "wrapper"),
    ("    evaluate_actions (forward)", "common/policies.py", "evaluate_actions"),
)  # fmt: skip


def _matches(key: tuple[str, int, str], suffix: str, name: str) -> bool:
    return key[2] == name and key[0].endswith(suffix)


def part_time(stats: dict[Any, Any], part: tuple[str, ...]) -> float:
    """Cumulative seconds of ``part``'s function (from its caller, if one is named)."""
    _, suffix, name, *caller = part
    total = 0.0
    for key, (_, _, _, cumulative, callers) in stats.items():
        if not _matches(key, suffix, name):
            continue
        if not caller:
            total += cumulative
            continue
        total += sum(v[3] for c, v in callers.items() if _matches(c, caller[0], caller[1]))
    return total


def breakdown(profile: pstats.Stats, steps: int | None) -> str:
    stats = profile.stats  # type: ignore[attr-defined]
    learn = part_time(stats, PARTS[0])
    lines = [f"total under the profiler {profile.total_tt:.1f} s"]  # type: ignore[attr-defined]
    if steps:
        lines[0] += f"; learn {learn:.1f} s for {steps:,} agent steps"
    lines += ["", "| part | s | % of learn |", "|---|---:|---:|"]
    for part in PARTS:
        seconds = part_time(stats, part)
        if seconds == 0.0:
            continue
        label = part[0].strip()
        indent = "&nbsp;" * (len(part[0]) - len(part[0].lstrip()))
        lines.append(f"| {indent}{label} | {seconds:.1f} | {100 * seconds / learn:.0f} % |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=102_400)
    parser.add_argument("--stats", help="read this profile instead of running one")
    parser.add_argument("--save", help="also write the profile here")
    parser.add_argument("train_args", nargs="*", help="after --: options of forcetrack train")
    args = parser.parse_args()
    if args.stats:
        print(breakdown(pstats.Stats(args.stats), None))
        return
    from forcetrack.train.cli import main as cli

    with tempfile.TemporaryDirectory() as out:
        argv = ["train", "--timesteps", str(args.timesteps), "--no-progress-bar", "--out", out]
        profiler = cProfile.Profile()
        profiler.enable()
        try:
            cli([*argv, *args.train_args])
        finally:
            profiler.disable()
    if args.save:
        profiler.dump_stats(args.save)
    print(breakdown(pstats.Stats(profiler), args.timesteps))


if __name__ == "__main__":
    main()
