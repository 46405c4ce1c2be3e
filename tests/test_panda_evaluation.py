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


_K, _HEIGHT, _SLIDE = 2000.0, 0.30, 0.15  # the assumed table; the slide (m)
# Values a row may set besides the table's stiffness and height (compared as "other").
_OTHER_KEYS = ("force_noise_std", "payload_mass", "joint_friction", "wall_friction")


def _conditions(row) -> dict[str, list[float]]:
    """A scenario's values on each axis (the defaults where it sets none, for the table)."""
    o = row.options
    profile = o.get("wall_stiffness_profile")
    out = {
        "stiffness": [k for _, k in profile] if profile else [o.get("wall_stiffness", _K)],
        "offset": [o.get("wall_position", _HEIGHT) - _HEIGHT],
        # where along the slide a stiffness change lies (the middle of its ramp), / slide length
        "change_at": [sum(y for y, _ in profile) / len(profile) / _SLIDE] if profile else [],
        "motion_amplitude": [o["wall_motion"][0]] if o.get("wall_motion") else [],
        "motion_frequency": [o["wall_motion"][1]] if o.get("wall_motion") else [],
    }
    for i, factor in enumerate(o.get("link_mass_scale") or ()):  # link by link
        out[f"link_mass_scale_{i + 1}"] = [factor]
    for key in _OTHER_KEYS:
        out[key] = [o[key]] if o.get(key) else []
    return out


def test_the_panda_test_group_is_held_out_from_the_panda_group() -> None:
    """Every value a ``panda-test`` row uses is tolerance-disjoint from every ``panda`` row's
    (stiffness ≥ 10 % relative, table height ≥ 3 mm, anything else ≥ 15 % (link masses link by
    link), where a stiffness
    change lies along the slide ≥ 15 % of its length), the assumed table included; its seeds
    and names are its own, and it covers the same axes."""
    from forcetrack.train.evaluate import EVAL_SEED_BASE
    from forcetrack.train.scenarios import PANDA_TEST_TOLERANCES, SUITE_SEED_BASES
    from forcetrack.train.splits import TEST_V2_SEED_BASE
    from forcetrack.train.splits_v3 import TEST_V3_SEED_BASE

    dev, test = get_suite("panda"), get_suite("panda-test")
    assert 12 <= len(test) <= 20
    tol = PANDA_TEST_TOLERANCES
    used: dict[str, list[float]] = {}
    for row in dev:
        for axis, values in _conditions(row).items():
            used.setdefault(axis, []).extend(values)
    for row in test:
        for axis, values in _conditions(row).items():
            for value in values:
                for other in used.get(axis, []):
                    if axis == "offset":
                        assert abs(value - other) >= tol["offset"] - 1e-12, (row.name, axis)
                    elif axis == "change_at":
                        assert abs(value - other) >= tol["other"], (row.name, axis)
                    else:
                        limit = tol["stiffness"] if axis == "stiffness" else tol["other"]
                        assert abs(value - other) >= limit * abs(other), (row.name, axis, value)
    assert not {r.name for r in test} & {r.name for r in dev}
    assert len({r.name for r in test}) == len(test)
    # Seeds: 1000 apart from every other group's bases (no group runs 1000 seeds).
    base = SUITE_SEED_BASES["panda-test"]
    for other in (EVAL_SEED_BASE, TEST_V2_SEED_BASE, TEST_V3_SEED_BASE):
        assert abs(base - other) >= 1000
    # The same axes as the panda group: K_e across 300–30 000, both sides of the table up to
    # ±2 cm, Case 1 and 2, noise, payload, friction, link masses, a change, a moving table.
    stiffness = [k for row in test for k in _conditions(row)["stiffness"]]
    assert min(stiffness) < 400.0 and max(stiffness) > 25_000.0
    offsets = [_conditions(row)["offset"][0] for row in test]
    assert min(offsets) < -0.015 and max(offsets) > 0.015 and max(map(abs, offsets)) <= 0.02
    assert {row.options.get("case", 1) for row in test} == {1, 2}
    for key in (*_OTHER_KEYS, "link_mass_scale", "wall_stiffness_profile", "wall_motion"):
        assert any(key in row.options for row in test), key


@pytest.mark.skipif(not HAVE_PANDA, reason="needs the panda extra")
def test_the_panda_test_rows_are_valid_plants() -> None:
    from forcetrack.envs.panda.plant import PLANT_DEFAULTS, PLANT_KEYS, PandaPlant

    for row in get_suite("panda-test"):
        values = {**PLANT_DEFAULTS, **{k: v for k, v in row.options.items() if k in PLANT_KEYS}}
        PandaPlant.from_keywords(values)
        assert set(row.options) <= {*PLANT_KEYS, "case"}, row.name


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
