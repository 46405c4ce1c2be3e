"""The plant-parameter table and the named kernel data derived from it (envs side)."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import os
import pickle
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest

from forcetrack.envs import RandomizationConfig, TwoLinkWallEnv
from forcetrack.envs.config import (
    N_PLANT_PARAMS,
    PLANT_KEYS,
    PLANT_PARAMETERS,
    SLOT,
    ArmParams,
    PlantParams,
    WallParams,
    check_table,
)
from forcetrack.envs.episode import RESET_KEYS
from forcetrack.envs.vector import TwoLinkWallVectorEnv

ENVS = Path(__file__).resolve().parent.parent / "envs"
MAX_KERNEL_PARAMETERS = 10


def njit_functions() -> list[tuple[str, ast.FunctionDef]]:
    found = []
    for path in sorted(ENVS.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and any(
                "njit" in ast.unparse(d) for d in node.decorator_list
            ):
                found.append((f"{path.name}:{node.name}", node))
    return found


def test_no_kernel_in_envs_takes_more_than_ten_parameters():
    too_many = {name: len(f.args.args) for name, f in njit_functions()}
    too_many = {name: n for name, n in too_many.items() if n > MAX_KERNEL_PARAMETERS}
    assert not too_many, f"bundle these kernels' parameters (model/data tuples): {too_many}"


def test_no_long_kernel_signature_is_written_twice():
    # Short signatures (a row index and a few bundles) may repeat; long ones must have one home.
    signatures: dict[tuple[str, ...], list[str]] = {}
    for name, f in njit_functions():
        if len(f.args.args) > 5:
            signatures.setdefault(tuple(a.arg for a in f.args.args), []).append(name)
    assert not [names for names in signatures.values() if len(names) > 1]


def test_every_plant_keyword_is_a_documented_keyword_of_both_envs():
    for env in (TwoLinkWallEnv, TwoLinkWallVectorEnv):
        parameters = inspect.signature(env).parameters
        for p in PLANT_PARAMETERS:
            assert parameters[p.name].default == p.default
            assert parameters[p.name].kind is inspect.Parameter.KEYWORD_ONLY
            assert f"``{p.name}``" in (env.__doc__ or "")
    assert set(PLANT_KEYS) <= RESET_KEYS


@pytest.mark.parametrize("env", [TwoLinkWallEnv, TwoLinkWallVectorEnv])
def test_unknown_keyword_is_a_type_error_naming_it(env):
    with pytest.raises(TypeError, match="unexpected keyword argument 'wall_stifness'"):
        env(wall_stifness=1.0)


def test_plant_row_round_trips_through_the_table():
    plant = PlantParams(
        arm=ArmParams(m1=1.5, l2=0.8),
        wall=WallParams(stiffness=1e4, position=0.9),
        friction=False,
        friction_scale=0.5,
        disturbance_scale=2.0,
        force_noise_std=0.3,
    )
    row = plant.to_array()
    assert row.shape == (N_PLANT_PARAMS,)
    assert row[SLOT["friction_scale"]] == 0.0  # switched off: the kernels see no friction
    assert row[SLOT["wall_stiffness"]] == 1e4
    back = PlantParams.from_array(row)
    np.testing.assert_array_equal(back.to_array(), row)
    assert PlantParams.from_keywords(plant.keywords()) == plant


def test_randomization_fields_are_the_tables_randomizable_parameters():
    randomizable = {p.name for p in PLANT_PARAMETERS if p.randomize}
    assert set(inspect.signature(RandomizationConfig).parameters) == randomizable
    with pytest.raises(ValueError, match=r"friction_scale\[0\]"):
        RandomizationConfig(friction_scale=(-1.0, 1.0))


def test_the_derived_dataclasses_behave_as_if_written_out():
    arm = ArmParams(m1=1.5)
    assert [f.name for f in dataclasses.fields(ArmParams)] == ["m1", "m2", "l1", "l2", "g"]
    assert [f.name for f in dataclasses.fields(PlantParams)][:2] == ["arm", "wall"]
    assert ArmParams(1.5) == arm and hash(ArmParams(1.5)) == hash(arm)  # positional, hashable
    assert repr(arm) == "ArmParams(m1=1.5, m2=3.0, l1=1.0, l2=1.0, g=9.8)"
    assert dataclasses.replace(arm, m2=4.0).m2 == 4.0
    with pytest.raises(ValueError, match="m2 must be positive"):
        dataclasses.replace(arm, m2=-4.0)  # replace validates, like construction
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.m1 = 2.0  # type: ignore[misc]
    plant = PlantParams(arm=arm, wall=WallParams(stiffness=1e4), friction=False)
    assert pickle.loads(pickle.dumps(plant)) == plant
    assert typing.get_type_hints(PlantParams)["friction"] is bool
    assert typing.get_type_hints(WallParams)["stiffness"] is float
    randomization = RandomizationConfig(wall_stiffness=(500.0, 2e4))
    assert pickle.loads(pickle.dumps(randomization)) == randomization
    assert "``stiffness`` (N/m, default 2000.0, keyword ``wall_stiffness``)" in WallParams.__doc__


def test_randomization_draws_in_the_committed_order():
    # Changing it changes every seeded randomized trajectory (and the committed results).
    assert [f.name for f in dataclasses.fields(RandomizationConfig)] == [
        "wall_stiffness", "wall_position", "m1", "m2",
        "friction_scale", "force_noise_std", "disturbance_scale",
        "wall_friction", "wall_motion", "wall_stiffness_profile",  # appended last
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"draw": 0}, "draw numbers"),
        ({"randomize": None}, "randomize and draw go together"),
        ({"switch": "m1"}, "not a bool parameter"),
    ],
)
def test_a_table_that_would_derive_wrongly_is_refused(change, message):
    table = list(PLANT_PARAMETERS)
    table[-1] = dataclasses.replace(
        table[-1], **change
    )  # the last line (wall_stiffness_profile, draw 9)
    with pytest.raises(ValueError, match=message):
        check_table(tuple(table))


# One line added to the table's source (after ``g``, so every later kernel slot moves by one),
# executed as ``envs.config`` before ``envs`` is imported: nothing else of the project changes.
NEW_PARAMETER = (
    '    PlantParameter("joint_damping", 0.0, "N·m·s/rad", "viscous damping of the joints",\n'
    '                   check_non_negative, "arm.joint_damping", randomize="uniform", draw=10),\n'
)
# The arm starts at x ≈ −0.87 m, in a wall at −0.9 m: every moved slot shapes the trajectory.
IN_CONTACT = {"wall_position": -0.9, "friction_scale": 0.5, "disturbance_scale": 2.0}
EXTENDED_PROJECT = r"""
import dataclasses, inspect, json, sys, types
from pathlib import Path

path = Path("envs/config.py")
source, anchor = path.read_text(), '"arm.g"),\n'
assert source.count(anchor) == 1
# The edited table becomes forcetrack.envs.config before anything imports it (the package's
# __init__ is lazy: it does not import envs.config).
config = types.ModuleType("forcetrack.envs.config")
config.__file__ = str(path)
sys.modules["forcetrack.envs.config"] = config
exec(compile(source.replace(anchor, anchor + sys.argv[1]), str(path), "exec"), config.__dict__)

import numpy as np
from forcetrack.envs import ArmParams, PlantParams, RandomizationConfig, TwoLinkWallEnv
from forcetrack.envs.config import SLOT
from forcetrack.envs.episode import RESET_KEYS
from forcetrack.envs.vector import TwoLinkWallVectorEnv

def refused(make):
    try:
        make()
    except ValueError as error:
        return "joint_damping" in str(error)
    return False

found = {
    "slot": SLOT["joint_damping"],
    "wall_slot": SLOT["wall_stiffness"],
    "keyword": all(
        inspect.signature(env).parameters["joint_damping"].default == 0.0
        and "``joint_damping``" in env.__doc__
        for env in (TwoLinkWallEnv, TwoLinkWallVectorEnv)
    ),
    "reset_key": "joint_damping" in RESET_KEYS,
    "field": ArmParams(joint_damping=0.5).joint_damping,
    "validated": refused(lambda: ArmParams(joint_damping=-1.0))
    and refused(lambda: TwoLinkWallEnv(joint_damping=-1.0))
    and refused(lambda: RandomizationConfig(joint_damping=(-1.0, 1.0))),
    "round_trip": PlantParams.from_array(PlantParams(ArmParams(joint_damping=0.25)).to_array())
    .arm.joint_damping,
}
env = TwoLinkWallEnv(joint_damping=0.25)
found["env"] = env.plant.arm.joint_damping
env.reset(seed=0, options={"joint_damping": 0.5})
found["reset"] = [env.plant.arm.joint_damping, env.plant.to_array()[SLOT["joint_damping"]]]
vector = TwoLinkWallVectorEnv(2, joint_damping=0.25)
vector.reset(seed=0, options={"joint_damping": 0.5})
found["vector_reset"] = vector.plant_parameters[:, SLOT["joint_damping"]].tolist()
ranges = RandomizationConfig(wall_stiffness=(500.0, 2e4), joint_damping=(0.1, 0.2))
found["randomization_fields"] = [f.name for f in dataclasses.fields(ranges)]
env = TwoLinkWallEnv(randomization=ranges)
env.reset(seed=3)
found["drawn"] = [env.plant.wall.stiffness, env.plant.arm.joint_damping]
env = TwoLinkWallEnv(**json.loads(sys.argv[2]))  # the kernels read the moved slots
obs, _ = env.reset(seed=0)
for _ in range(50):
    obs, *_ = env.step(np.full(2, 0.1))
found["obs"] = obs.tolist()
print(json.dumps(found))
"""


@pytest.mark.slow
def test_a_parameter_added_to_the_table_is_a_keyword_field_reset_option_and_randomizable(
    tmp_path,
):
    project = ENVS.parent
    # Numba keys a cache on the kernel's own file, which this change leaves as it is: compile
    # afresh, or the kernels would keep the old slots (on disk, jit_cache sees the edit).
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(project)}
    run = subprocess.run(
        [sys.executable, "-c", EXTENDED_PROJECT, NEW_PARAMETER, json.dumps(IN_CONTACT)],
        cwd=project, env=environment, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.splitlines()[-1])
    assert found["slot"] == SLOT["g"] + 1 and found["wall_slot"] == SLOT["wall_stiffness"] + 1
    assert found["keyword"] and found["reset_key"] and found["validated"]
    assert found["field"] == 0.5 and found["round_trip"] == 0.25 and found["env"] == 0.25
    assert found["reset"] == [0.5, 0.5] and found["vector_reset"] == [0.5, 0.5]
    # Drawn last: the draws of the parameters before it are the same as without it.
    assert found["randomization_fields"][-1] == "joint_damping"
    env = TwoLinkWallEnv(randomization=RandomizationConfig(wall_stiffness=(500.0, 2e4)))
    env.reset(seed=3)
    stiffness, damping = found["drawn"]
    assert stiffness == env.plant.wall.stiffness and 0.1 <= damping <= 0.2
    env = TwoLinkWallEnv(**IN_CONTACT)  # same trajectory as without the new parameter
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step(np.full(2, 0.1))
    assert found["obs"] == obs.tolist()
