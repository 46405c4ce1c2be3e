"""annpftic-robust-dynamic's reaction to a softer wall (``RobustConfig.change_softer``).

The detector restarts the estimator when its model's a-priori error stays above the threshold;
a change detected with the force *below* the model (a softer wall) is then followed at once:
K = F/(x − x̂_e), when lower than the K̂_e in use, is handed to the controller bumplessly (R3)
until the new estimate is ready. See ``policies.wall_update`` and docs/surfaces.md.
"""

from __future__ import annotations

import pytest
from conftest import contact_row

from forcetrack.policies import ANNPFTICRobustConfig, RobustConfig
from forcetrack.policies.components import RESTART_IN_USE, RESTART_SOFTER
from forcetrack.policies.outer_pid import pid_gains
from forcetrack.policies.reading import Reading
from forcetrack.policies.robust import wall_target
from forcetrack.policies.wall_estimator import WallEstimatorConfig
from forcetrack.policies.wall_update import detect_wall_change, local_stiffness_at_surface
from forcetrack.train.registry import build_policy

FORCE, DFORCE = 50.0, 0.0


def _row(softer: bool, surge: bool = False):
    """robust-dynamic's record and one state row in contact on a ready 6000 N/m estimate."""
    estimator = WallEstimatorConfig(min_force_spread=10.0, stiffness_bounds=(300.0, 30000.0))
    robust = RobustConfig(
        estimator=estimator, change_threshold=20.0, change_softer=softer, change_surge=surge
    )
    cfg, state = contact_row(
        ANNPFTICRobustConfig(robust=robust), wall=(6000.0, 5.0, 1.0), pid=(0.001, 0.1)
    )
    state[0]["estimator"]["ready"] = 1.0
    return cfg, state


def _reading(x: float, fx: float) -> Reading:
    return Reading(0.0, 0.0, 0.0, 0.0, x, 0.2, fx, 0.0, x, 0.2, 0, 0, 0, 0, FORCE, DFORCE, 4.0)


def _command(cfg, state) -> tuple[float, float]:
    """X_c = X_f + ξ and ξ's equilibrium X_f + K_i·η/K (u_f = 0)."""
    st = state[0]
    xf, _ = wall_target(FORCE, DFORCE, st["wall_k"], st["wall_b"], st["wall_x"])
    pid = st["outer"]["pid"]
    _, _, k, _, ki, _ = pid_gains(cfg, st)
    return xf + pid["xi"], xf + ki * pid["eta"] / k


def _detect(cfg, state, r: Reading, error: float, steps: int) -> None:
    for _ in range(steps):
        state[0]["estimator"]["error"] = error
        detect_wall_change(cfg, state[0], r, FORCE, DFORCE)


def test_local_stiffness_at_the_surface_in_use():
    assert local_stiffness_at_surface(40.0, 1.02, 1.0, 300.0, 30000.0) == pytest.approx(2000.0)
    assert local_stiffness_at_surface(1.0, 1.02, 1.0, 300.0, 30000.0) == 300.0  # clipped
    assert local_stiffness_at_surface(40.0, 1.00005, 1.0, 300.0, 30000.0) == 30000.0
    assert local_stiffness_at_surface(40.0, 0.99, 1.0, 300.0, 30000.0) == 30000.0  # not inside


def test_a_softer_wall_enters_at_once_and_bumplessly():
    cfg, state = _row(softer=True)
    assert cfg["change_restart"] == RESTART_SOFTER
    r = _reading(1.0125, 25.0)  # 25 N at 12.5 mm: 2000 N/m, not the 6000 in use
    before = _command(cfg, state)
    _detect(cfg, state, r, -21.0, 4)  # below the change time (5 ms): nothing yet
    assert state[0]["wall_k"] == 6000.0 and not state[0]["change_following"]
    _detect(cfg, state, r, -21.0, 1)
    assert state[0]["wall_k"] == pytest.approx(2000.0)
    assert state[0]["change_following"] and state[0]["estimator"]["ready"] == 0.0
    assert _command(cfg, state) == pytest.approx(before, abs=1e-12)  # X_c and its equilibrium
    # followed further down until the new estimate is ready, never up
    _detect(cfg, state, _reading(1.0125, 20.0), 0.0, 1)
    assert state[0]["wall_k"] == pytest.approx(1600.0)
    _detect(cfg, state, _reading(1.0125, 40.0), 0.0, 1)
    assert state[0]["wall_k"] == pytest.approx(1600.0)
    state[0]["estimator"]["ready"] = 1.0
    _detect(cfg, state, _reading(1.0125, 10.0), 0.0, 1)
    assert not state[0]["change_following"] and state[0]["wall_k"] == pytest.approx(1600.0)


def test_a_stiffer_wall_or_the_plain_restart_keeps_the_wall_in_use():
    cfg, state = _row(softer=True)
    _detect(cfg, state, _reading(1.0125, 150.0), +21.0, 5)  # the force above the model's
    assert state[0]["wall_k"] == 6000.0 and not state[0]["change_following"]
    assert state[0]["estimator"]["ready"] == 0.0  # restarted all the same
    cfg, state = _row(softer=False)
    assert cfg["change_restart"] == RESTART_IN_USE
    _detect(cfg, state, _reading(1.0125, 25.0), -21.0, 5)
    assert state[0]["wall_k"] == 6000.0 and not state[0]["change_following"]


def test_the_surge_reflex_takes_a_stiffer_wall_at_once_and_bumplessly():
    cfg, state = _row(softer=True, surge=True)
    assert cfg["change_surge"]
    before = _command(cfg, state)
    _detect(cfg, state, _reading(1.0125, 150.0), +21.0, 5)  # 150 N at 12.5 mm: 12,000 N/m
    assert state[0]["wall_k"] == pytest.approx(12000.0)
    assert not state[0]["change_following"]  # a stiffer wall is not followed further
    assert _command(cfg, state) == pytest.approx(before, abs=1e-12)
    _detect(cfg, state, _reading(1.0125, 20.0), 0.0, 1)  # the bounce: not read as a soft wall
    assert state[0]["wall_k"] == pytest.approx(12000.0)


def test_robust_dynamic_follows_a_softening_as_closely_as_the_oracle():
    """Own tuning scenario (not ``dynamic``'s values): 5200 → 1700 N/m over 3.5 cm at y = 0.2 m,
    Case 1, wall at 1 m. Measured: peak error after the change 9.3 N vs the oracle's 9.1 N (14.9
    N before ``change_softer``); bound 1.25× the oracle's."""
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.scenarios import Surface, dynamic_scenario

    surface = Surface(5200.0, (5200.0, 1700.0, 3.5), change_y=0.2)
    suite = [dynamic_scenario(surface, 0.0, 1, "own")]
    runs = evaluate(["annpftic-robust-dynamic", "annpftic-oracle"], suite, seeds=1, progress=False)
    peak = {r["policy"]: r["peak_force_error_after_change_N"] for r in runs}
    assert not any(r["lost_contact"] or r["torque_saturated"] for r in runs)
    assert peak["annpftic-robust-dynamic"] <= 1.25 * peak["annpftic-oracle"]
    assert build_policy("annpftic-robust-dynamic").config.robust.change_softer


def test_robust_dynamic_keeps_contact_across_an_eightfold_stiffening():
    """Own tuning scenario: 1250 → 10,000 N/m over 1.5 cm at y = 0.2 m, wall at 1 m (the tool
    must retract 3.5 cm in ~25 ms). Measured: no failure, peak error after the change 83 / 106 N
    (Case 1 / 2); a 12× step over 1.3 cm still loses contact (docs/surfaces.md)."""
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.scenarios import Surface, dynamic_scenario

    surface = Surface(1250.0, (1250.0, 10000.0, 1.5), change_y=0.2)
    suite = [dynamic_scenario(surface, 0.0, case, "own") for case in (1, 2)]
    runs = evaluate(["annpftic-robust-dynamic"], suite, seeds=1, progress=False)
    for run in runs:
        assert not (run["lost_contact"] or run["torque_saturated"] or run["diverged"])
        assert run["peak_force_error_after_change_N"] < 130.0
