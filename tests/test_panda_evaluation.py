"""The Panda's evaluation: the registry's plant choice, the ``panda`` group's coverage and the
goal table's arithmetic (no rollouts here; ``tests/test_panda_controllers.py`` runs loops)."""

from __future__ import annotations

import importlib.util

import pytest

from forcetrack.train.panda_report import goal_rows
from forcetrack.train.registry import (
    PANDA,
    PANDA_ORACLE,
    build_policy,
    is_privileged,
    plant_of_env,
)
from forcetrack.train.scenarios import get_suite

HAVE_PANDA = all(importlib.util.find_spec(p) for p in ("mujoco", "gymnasium_robotics"))


def test_plant_of_env() -> None:
    assert plant_of_env("forcetrack/PandaWall-v0") == PANDA
    assert plant_of_env("forcetrack/TwoLinkWall-v0") != PANDA


def test_the_bound_is_privileged_and_panda_only() -> None:
    assert is_privileged(PANDA_ORACLE)
    with pytest.raises(ValueError, match="PandaWall-v0 only"):
        build_policy(PANDA_ORACLE)


def test_a_name_without_a_panda_version_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match=r"annpftic-ee.*no Panda version") as error:
        build_policy("annpftic-ee", plant=PANDA)
    assert "\n" not in str(error.value)


@pytest.mark.skipif(not HAVE_PANDA, reason="needs the panda extra")
@pytest.mark.parametrize("name", ["annpftic", "aftic", "annpftic-robust", PANDA_ORACLE])
def test_the_panda_names_build_panda_controllers(name: str) -> None:
    policy = build_policy(name, plant=PANDA)
    assert policy.observation_dim == (51 if name == PANDA_ORACLE else 39)
    assert policy.privileged == (name == PANDA_ORACLE)


def test_the_panda_group_covers_the_issue() -> None:
    rows = get_suite("panda")
    options = [row.options for row in rows]
    stiffness = {o["wall_stiffness"] for o in options if "wall_stiffness" in o}
    assert min(stiffness) == 300.0 and max(stiffness) == 30_000.0
    heights = {round(o["wall_position"] - 0.30, 6) for o in options if "wall_position" in o}
    assert heights == {-0.02, 0.02}
    assert {o.get("case", 1) for o in options} == {1, 2}
    for key in ("force_noise_std", "payload_mass", "joint_friction", "link_mass_scale",
                "wall_stiffness_profile", "wall_motion"):  # fmt: skip
        assert any(key in o for o in options), key


def _run(policy: str, scenario: str, rms: float, diverged: bool = False) -> dict:
    return {"policy": policy, "scenario": scenario, "rms_force_error_N": rms, "diverged": diverged,
            "no_contact": False, "lost_contact": False, "torque_saturated": False}  # fmt: skip


def test_goal_rows_are_scenario_medians_against_the_bound() -> None:
    runs = [
        _run(PANDA_ORACLE, "a", 0.1), _run(PANDA_ORACLE, "a", 0.3), _run(PANDA_ORACLE, "b", 1.0),
        _run("annpftic", "a", 0.4), _run("annpftic", "a", 0.2), _run("annpftic", "b", 2.5, True),
    ]  # fmt: skip
    rows = {r["policy"]: r for r in goal_rows(runs)}
    mine = rows["annpftic"]
    assert mine["failed"] == 1 and mine["runs"] == 3
    # scenario medians: bound a 0.2, b 1.0 (median 0.6); annpftic a 0.3, b 2.5 (median 1.4)
    assert mine["median_ratio"] == pytest.approx(1.4 / 0.6)
    assert mine["worst_ratio"] == pytest.approx(2.5 / 1.0)
    assert mine["worst_scenario"] == "b"
    assert rows[PANDA_ORACLE]["privileged"]
