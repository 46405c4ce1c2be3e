"""The plant-parameter table and the named kernel data derived from it (issue 11, envs side)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

from envs import RandomizationConfig, TwoLinkWallEnv
from envs.config import (
    N_PLANT_PARAMS,
    PLANT_KEYS,
    PLANT_PARAMETERS,
    SLOT,
    ArmParams,
    PlantParams,
    WallParams,
)
from envs.two_link_wall import RESET_KEYS
from envs.vector import TwoLinkWallVectorEnv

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
