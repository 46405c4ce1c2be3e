"""The ``forcetrack`` command: one subcommand per job.

Jobs write into ``runs/`` (ignored by git) unless ``--out`` says otherwise. Bad input is reported
as ``forcetrack <job>: error: …`` with exit status 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence

from forcetrack.train.jobs import HelpFormatter, non_negative_int, run_cli


def _rollout(args: argparse.Namespace) -> int:
    """Roll out one episode with zero torque: a smoke check of the install."""
    import gymnasium as gym
    import numpy as np

    from forcetrack import envs  # noqa: F401  (registers the env)

    env = gym.make("forcetrack/TwoLinkWall-v0", case=args.case)
    obs, _ = env.reset(seed=args.seed)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(np.zeros(2))
        steps += 1
    print(f"{steps} steps, final q = {obs[:2].round(3).tolist()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="forcetrack", description=__doc__, formatter_class=HelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True)

    def add_job(name: str, help_text: str, description: str | None = None):
        job = commands.add_parser(
            name,
            help=help_text,
            description=description or help_text,
            formatter_class=HelpFormatter,
        )
        job.set_defaults(parser=job)  # so that run_cli reports errors with the job's usage
        return job

    rollout = add_job("rollout", "roll out the env with zero torque")
    rollout.add_argument("--case", type=int, default=1, choices=(1, 2), help="the paper's case")
    rollout.add_argument("--seed", type=non_negative_int, default=0, help="reset seed")
    rollout.set_defaults(func=_rollout)

    from forcetrack.train import reproduce

    job = add_job("reproduce", "the paper's §5 simulation (into runs/reproduce)", reproduce.__doc__)
    reproduce.add_arguments(job)
    job.set_defaults(func=reproduce.run)

    from forcetrack.train import evaluate

    job = add_job("evaluate", "score policies on the scenario suite", evaluate.__doc__)
    evaluate.add_arguments(job)
    job.set_defaults(func=evaluate.run)

    from forcetrack.train.rl import train_residual

    job = add_job(
        "train", "train the residual RL agent (stable-baselines3)", train_residual.__doc__
    )
    train_residual.add_arguments(job)
    job.set_defaults(
        func=lambda a: train_residual.run_from_args(a, "forcetrack " + shlex.join(sys.argv[1:]))
    )

    from forcetrack.train.study import sweep

    job = add_job("sweep", "the residual-RL study's runs as Ray Tune trials", sweep.__doc__)
    sweep.add_arguments(job)
    job.set_defaults(func=sweep.run)

    from forcetrack.train import report

    job = add_job("report", "the README's and docs' result tables from results/", report.__doc__)
    report.add_arguments(job)
    job.set_defaults(func=report.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
