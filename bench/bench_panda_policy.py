"""Time the n-joint ANNPFTIC's ``predict`` for one Panda observation (the goal: ≤ 50 µs), beside
the two-link ANNPFTIC's in the same run (their ratio is what carries across machines).

    python bench/bench_panda_policy.py [--steps 3000]

The observations come from a short closed loop on the nominal table (own loop: the wall law at the
simulated tip), so the controller is timed in contact, where it does the most work."""

from __future__ import annotations

import argparse
import time

import numpy as np


def _panda_observations(steps: int) -> list[np.ndarray]:
    import mujoco

    from forcetrack.envs.panda.model import TIP_SITE, load_panda_model
    from forcetrack.envs.panda.task import panda_task

    task = panda_task(1)
    model = load_panda_model()
    data = mujoco.MjData(model)
    data.qpos[:] = task.q_home
    mujoco.mj_forward(model, data)
    site = model.site(TIP_SITE).id
    x = data.site_xpos[site].copy()
    out = []
    for k in range(steps):  # the arm held at home, the references running: inputs of the right kind
        t = 2.5 + k * 0.001
        ref = task.reference(t)
        force = np.array([0.0, 0.0, 20.0])
        fields = [data.qpos, data.qvel, x, np.zeros(3), force]
        out.append(np.concatenate([*fields, ref.x, ref.dx, ref.ddx, ref.force, ref.dforce, [t]]))
    return out


def _time(policy, observations: list[np.ndarray]) -> float:
    policy.reset()
    for obs in observations[:100]:  # warm up (compilation, caches)
        policy.predict(obs)
    policy.reset()
    start = time.perf_counter()
    for obs in observations:
        policy.predict(obs)
    return (time.perf_counter() - start) / len(observations) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    import forcetrack.envs  # noqa: F401  (registers the env ids)
    from forcetrack.policies.policy import ANNPFTICPolicy
    from forcetrack.train.registry import PANDA, build_policy

    panda_obs = _panda_observations(args.steps)
    import gymnasium as gym

    env = gym.make("forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    two_link_obs = [obs + 0.0 * k for k in range(args.steps)]
    for k, o in enumerate(two_link_obs):
        o[-1] = k * 0.001
    panda = _time(build_policy("annpftic", plant=PANDA), panda_obs)
    two_link = _time(ANNPFTICPolicy(), two_link_obs)
    print(f"Panda n-joint ANNPFTIC predict: {panda:.1f} µs (goal ≤ 50 µs)")
    print(f"two-link ANNPFTIC predict:      {two_link:.1f} µs (ratio {panda / two_link:.1f}×)")


if __name__ == "__main__":
    main()
