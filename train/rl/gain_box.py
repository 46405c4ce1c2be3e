"""The stability check of the residual agent's gain box: every corner, and switching (~2 min).

    python -m forcetrack.train.rl.gain_box [--seed 0] [--switching-runs 3] [--box plain|robust]

The box (``policies.residual.action.ResidualActionConfig``, whose docstring gives the bounds and
the reasons for them) is meant to hold only stable gain sets, so that no action an agent may take
destabilizes the contact. ``check_gains`` simulates every one of its 2⁵ corners held for a whole
episode, and random switching between corners at every agent step, on the walls where plain
ANNPFTIC itself is stable; it prints one row per corner and says whether all passed (exit status
0) or which failed (1). ``forcetrack train --check-gains`` runs the same check.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np


def plain_check_conditions() -> list[tuple[str, dict[str, Any]]]:
    """The walls the first box (on plain ANNPFTIC) was checked on, as (name, reset options)."""
    from forcetrack.envs import SinusoidalTask

    return [
        *((f"K{k:g}", {"wall_stiffness": float(k)}) for k in (500, 1000, 2000, 5000, 10000, 16000)),
        ("x-2cm", {"wall_position": 0.98}),
        ("x+2cm", {"wall_position": 1.02}),
        ("case2", {"case": 2}),
        ("F80", {"task": SinusoidalTask(force_mean=80.0)}),
        ("K16000x-2cm", {"wall_stiffness": 16000.0, "wall_position": 0.98}),
    ]


# The walls the robust box (``policies.residual.action.ROBUST_ACTION``) was checked on: rows of
# the ``wide`` group (train.scenarios), so the check adds no fixed wall the test set must avoid.
ROBUST_CHECK = (
    "wide_k300_-2cm_case2", "wide_k300_+2cm_case2", "wide_k3000_-2cm_case2",
    "wide_k3000_+2cm_case2", "wide_k30000_-2cm_case2", "wide_k30000_+2cm_case2",
    "wide_k300_+0cm_fd20", "wide_k30000_+0cm_fd80", "wide_k30000_+0cm_case1_noise0.5",
)  # fmt: skip


def oscillation(traj: Any) -> float:
    """RMS of F about its 100 ms moving average, from 1 s after contact to the release (N)."""
    from forcetrack.train.metrics import contact_window

    t_on, t_rel = contact_window(traj)
    inside = (traj.t >= t_on + 1.0) & (traj.t < t_rel)
    force = traj.force[inside]
    if force.size < 200:
        return math.nan
    average = np.convolve(force, np.ones(100) / 100, mode="valid")
    return float(np.sqrt(np.mean((force[50 : 50 + average.size] - average) ** 2)))


def check_robust_box(seed: int = 1000, switching_runs: int = 3) -> bool:
    """The robust box's check (``ROBUST_ACTION``): every corner held for a whole episode, and
    random switching between corners at every agent step, on ``ROBUST_CHECK``'s walls, all rows
    in one vector run (``ResidualBatchPolicy``, ~30 s). The same pass rules as ``check_gains``."""
    import itertools

    from forcetrack.policies.residual.action import ROBUST_ACTION
    from forcetrack.policies.residual.batch_policy import ResidualBatchPolicy
    from forcetrack.policies.residual.controller import base_controller_config
    from forcetrack.train.metrics import compute_metrics, failed
    from forcetrack.train.rollout import rollout_batch
    from forcetrack.train.scenarios import WIDE_SUITE

    by_name = {s.name: s for s in WIDE_SUITE}
    walls = [by_name[name] for name in ROBUST_CHECK]
    corners = [np.array(c) for c in itertools.product((-1.0, 1.0), repeat=5)]
    rows = [(c, w, True) for c in corners for w in walls]
    rng = np.random.default_rng(seed)
    rows += [(None, w, False) for _ in range(switching_runs) for w in walls]

    def agent(features: np.ndarray, indices: np.ndarray) -> np.ndarray:
        return np.array([
            rows[i][0] if rows[i][0] is not None else rng.choice([-1.0, 1.0], size=5)
            for i in indices
        ])  # fmt: skip

    policy = ResidualBatchPolicy(
        agent, 20, "contact", ROBUST_ACTION, base_controller_config("annpftic-robust")
    )
    runs = [(w.env_kwargs, w.options, seed) for _, w, _ in rows]
    all_ok = True
    print("conditions:", " ".join(ROBUST_CHECK))
    cells: dict[str, list[str]] = {}
    for (corner, _, strict), traj in zip(rows, rollout_batch(policy, runs), strict=True):
        m = compute_metrics(traj)
        ok = not failed(m) and m["peak_force_N"] <= 2.0 * float(np.max(traj.force_des))
        if strict:
            ok = ok and oscillation(traj) < 1.0
        all_ok &= ok
        key = str(tuple(int(v) for v in corner)) if corner is not None else "switching"
        cells.setdefault(key, []).append(f"{'' if ok else 'x'}{m['rms_force_error_N']:.3f}")
    for key, values in cells.items():
        print(key, " ".join(values), flush=True)
    print("all passed" if all_ok else "FAILURES (marked x)")
    return all_ok


def check_gains(seed: int = 0, switching_runs: int = 3) -> bool:
    """Simulate every corner of the gain box, and random corner switching every agent step.

    Walls: K_e ∈ {500, 1000, 2000, 5000, 10000, 16000} N/m, ±2 cm offsets, Case 2, an 80 N task,
    16000 N/m with −2 cm (the range where plain ANNPFTIC is stable). A run fails on any
    ``train.metrics`` failure flag, a force above 2·F_d, or a sustained oscillation (RMS of F
    minus its 100 ms moving average > 1 N after the first second of contact; for the random
    switching only boundedness is required, since switching gains at 50 Hz itself causes ripple).
    Prints one row per corner; returns True if everything passed.
    """
    import itertools

    from forcetrack.policies.residual.action import DEFAULT_ACTION, GAIN_NAMES
    from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
    from forcetrack.train.metrics import compute_metrics, failed
    from forcetrack.train.rollout import rollout

    conditions = plain_check_conditions()

    def run(agent: Any, options: dict[str, Any], strict: bool) -> tuple[bool, float]:
        policy = ResidualANNPFTICPolicy(agent, action_config=DEFAULT_ACTION)
        traj = rollout(policy, seed=seed, options=options)
        m = compute_metrics(traj)
        ok = not failed(m) and m["peak_force_N"] <= 2.0 * float(np.max(traj.force_des))
        if strict:
            ok = ok and oscillation(traj) < 1.0
        return ok, m["rms_force_error_N"]

    low, high = DEFAULT_ACTION.factor_bounds()
    print("factor bounds:", {n: (round(a, 4), b) for n, a, b in zip(
        GAIN_NAMES, low, high, strict=True)})  # fmt: skip
    print("corner (sign of a per gain B K Kp Ki Kd) | RMS force error (N) per wall; x = fail")
    print("conditions:", " ".join(name for name, _ in conditions))
    all_ok = True
    for signs in itertools.product((-1.0, 1.0), repeat=5):
        action = np.array(signs)
        cells = []
        for _, options in conditions:
            ok, rms = run(lambda obs, det, a=action: a, options, strict=True)
            all_ok &= ok
            cells.append(f"{'' if ok else 'x'}{rms:.2f}")
        print(tuple(int(s) for s in signs), " ".join(cells), flush=True)
    rng = np.random.default_rng(seed)
    for i in range(switching_runs):
        cells = []
        for _, options in conditions:
            ok, rms = run(lambda obs, det: rng.choice([-1.0, 1.0], size=5), options, strict=False)
            all_ok &= ok
            cells.append(f"{'' if ok else 'x'}{rms:.2f}")
        print(f"switching #{i}", " ".join(cells), flush=True)
    print("all passed" if all_ok else "FAILURES (marked x)")
    return all_ok


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m forcetrack.train.rl.gain_box [--seed S]``: 0 if every run passed, else 1."""
    parser = argparse.ArgumentParser(
        prog="python -m forcetrack.train.rl.gain_box", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--seed", type=int, default=0, help="rollout seed")
    parser.add_argument(
        "--switching-runs", type=int, default=3, help="runs of random corner switching"
    )
    parser.add_argument(
        "--box", choices=("plain", "robust"), default="plain",
        help="the box on plain ANNPFTIC or the one on annpftic-robust (ROBUST_ACTION)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.box == "robust":
        return 0 if check_robust_box(1000 + args.seed, args.switching_runs) else 1
    return 0 if check_gains(args.seed, args.switching_runs) else 1


if __name__ == "__main__":
    sys.exit(main())
