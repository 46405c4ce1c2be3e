"""The house's claims about itself (``docs/architecture.md``): where a concern lives, how many
files a newcomer touches to add one."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcetrack.policies import ANNPFTICConfig, EnvironmentEstimation, EnvironmentModel, OuterGains
from forcetrack.policies.components import (
    APPROACH_GOVERNOR,
    INVERSE_ALGEBRAIC,
    SCHEDULE_INVERSE,
    SCHEDULE_POWER,
    UPDATE_BLEND,
    UPDATE_BUMPLESS,
    UPDATE_PRIVILEGED,
)
from forcetrack.policies.model import CONFIG_DTYPE, pack_config
from forcetrack.policies.outer_loop import OUTER_LOOPS
from forcetrack.policies.policy import ANNPFTICRobustConfig
from forcetrack.train.evaluate import evaluate
from forcetrack.train.scenarios import Scenario

ROOT = Path(__file__).resolve().parents[1]
COMPONENTS = ("wall_update", "wall_inverse", "gain_schedule", "approach", "feedthrough")


def test_a_new_scenario_is_one_scenario_object():
    # The file a newcomer edits is train/scenarios.py; the scenario itself is all it takes.
    probe = Scenario("probe_soft_wall", options={"wall_stiffness": 900.0}, description="probe")
    rows = evaluate(["annpftic"], suite=[probe], seeds=1, workers=1, progress=False)
    assert [(r["policy"], r["scenario"]) for r in rows] == [("annpftic", "probe_soft_wall")]
    assert not rows[0]["diverged"] and not rows[0]["lost_contact"]
    assert rows[0]["rms_force_error_N"] < 5.0  # tracks F_d = 50 N on a soft wall to within 10 %


def test_the_shared_kernel_has_no_variant_flags():
    for name in ("controller.py", "outer_pid.py", "outer_aftic.py", "outer_admittance.py"):
        source = (ROOT / "policies" / name).read_text()
        assert "cfg.robust" not in source and "cfg.schedule_gains" not in source, name
        assert "cfg.privileged" not in source, name  # the wall_update component's variant
    for flag in ("robust", "schedule_gains", "privileged"):
        assert flag not in CONFIG_DTYPE.names, flag


def test_each_outer_loop_owns_its_gains_in_its_module():
    # Gains, equations, state record and phases of a loop in one module.
    for loop in OUTER_LOOPS:
        assert loop.gains.__module__ == loop.module.__name__, loop.module.NAME
        assert issubclass(loop.gains, OuterGains)
    assert OuterGains.__module__ == "forcetrack.policies.outer_gains"


def test_components_are_chosen_from_the_configuration_at_one_place():
    plain = pack_config(ANNPFTICConfig())[0]
    assert all(not plain[name] for name in (*COMPONENTS, "theta_freeze"))
    ee = pack_config(ANNPFTICConfig().replace(estimation=EnvironmentEstimation()))[0]
    assert (ee["wall_update"], ee["gain_schedule"]) == (UPDATE_BLEND, SCHEDULE_INVERSE)
    assert not ee["approach"] and not ee["wall_inverse"] and not ee["feedthrough"]
    robust = pack_config(ANNPFTICRobustConfig())[0]
    kinds = [robust[name] for name in COMPONENTS]
    assert kinds == [UPDATE_BUMPLESS, INVERSE_ALGEBRAIC, SCHEDULE_POWER, APPROACH_GOVERNOR, True]
    assert bool(robust["theta_freeze"]) and np.isfinite(robust["r_schedule_exp"])
    # annpftic-oracle: the robust components, but the true wall read each step replaces R3.
    oracle = pack_config(
        ANNPFTICRobustConfig().replace(environment=EnvironmentModel(privileged=True))
    )[0]
    kinds = [oracle[name] for name in COMPONENTS]
    assert kinds == [UPDATE_PRIVILEGED, INVERSE_ALGEBRAIC, SCHEDULE_POWER, APPROACH_GOVERNOR, True]


def test_the_docs_layout_names_every_module_and_only_existing_ones():
    import re

    page = (ROOT / "docs" / "contributing.md").read_text()
    layout = page[page.index("## Where things live\n") :].split("\n## ")[0]
    for bullet in re.split(r"\n- ", layout)[1:]:
        folder = re.match(r"`([a-z/]+)/`", bullet)
        if folder is None or not (ROOT / folder.group(1)).is_dir():
            continue
        package = ROOT / folder.group(1)
        named = set(re.findall(r"`([a-z_0-9]+\.py)`", bullet))
        assert named <= {p.name for p in package.glob("*.py")}, (folder.group(1), named)
        modules = {p.name for p in package.glob("*.py")} - {"__init__.py", "__main__.py"}
        if folder.group(1) in ("envs", "policies", "policies/residual"):
            assert modules <= named, (folder.group(1), sorted(modules - named))
