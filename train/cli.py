"""The ``forcetrack`` command: one subcommand per job."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence


def _rollout(args: argparse.Namespace) -> int:
    """Roll out one episode with zero torque: a smoke check of the install."""
    import gymnasium as gym
    import numpy as np

    import envs  # noqa: F401  (registers the env)

    env = gym.make("TwoLinkWall-v0", case=args.case)
    obs, _ = env.reset(seed=args.seed)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(np.zeros(2))
        steps += 1
    print(f"{steps} steps, final q = {obs[:2].round(3).tolist()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="forcetrack", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    rollout = commands.add_parser("rollout", help="roll out the env with zero torque")
    rollout.add_argument("--case", type=int, default=1, choices=(1, 2))
    rollout.add_argument("--seed", type=int, default=0)
    rollout.set_defaults(func=_rollout)

    from train import reproduce

    job = commands.add_parser("reproduce", help="the paper's §5 simulation into results/")
    reproduce.add_arguments(job)
    job.set_defaults(func=reproduce.run)

    from train import evaluate

    job = commands.add_parser("evaluate", help="score policies on the scenario suite")
    evaluate.add_arguments(job)
    job.set_defaults(func=evaluate.run)

    from train import residual

    job = commands.add_parser(
        "train",
        help="train the residual RL agent (stable-baselines3)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    residual.add_arguments(job)
    job.set_defaults(
        func=lambda a: residual.run_from_args(a, "forcetrack " + shlex.join(sys.argv[1:]))
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
