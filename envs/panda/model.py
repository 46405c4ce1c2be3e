"""The Franka Panda's MuJoCo model: ``load_panda_model`` and what the env writes into it.

The asset is gymnasium-robotics' Franka (``envs/assets/kitchen_franka/franka_assets``: MJCF
``chain.xml`` + meshes, MIT licence, 1.4.2 is the version tested), loaded from the installed
package's files (the package itself is never imported). ``docs/panda.md`` says why this one and
where its inertial parameters come from. What the loader changes, and why:

- **Franka's joint conventions.** The asset writes link 6's and link 7's frames as Euler angles
  (1.57, 0, 1.57) and (1.57, 0, 0.7854): Franka's frames turned about their own joint axis by
  π/2 and π/4, with 1.57 for π/2. They are written here as Franka's exact Rx(π/2), so q is the
  Panda's own joint angle (Franka's DH table, the ranges of its datasheet) and the kinematics are
  exact; what those links carry (meshes, inertia, link 7) is unchanged in space.
- **Torque motors** (``TORQUE_LIMITS``: 87 N·m joints 1–4, 12 N·m joints 5–7) instead of the
  asset's position servos; the fingers are welded (no finger joints: nq = nu = 7); joint damping
  0 (the asset's 100 / 10 are a servo's tuning; ``joint_friction`` is the plant's own).
- **The tool**: a site ``tool_tip`` ``TOOL_LENGTH`` beyond the flange along link 7's z axis, and
  a body ``payload`` there (a point mass, ``payload_mass``).
- **No contacts** (``mjDSBL_CONTACT``): the surface's force is applied explicitly by the env
  (``envs.panda.surface``); the collision meshes stay only for their inertia.
- No timestep in the asset's sense: the env sets ``opt.timestep`` = dt / substeps.

``load_panda_model`` compiles once per process and hands out copies; ``apply_plant`` rewrites a
model's plant parameters in place (a reset never recompiles).
"""

from __future__ import annotations

import copy
import functools
import importlib.util
import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from forcetrack.envs.checks import check_non_negative, check_positive, check_vector

if TYPE_CHECKING:
    import mujoco

N_JOINTS = 7
TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # N·m, Franka's datasheet
# Franka's joint ranges (rad), datasheet; joint 4 never reaches 0.
JOINT_RANGES = (
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
)
FLANGE_OFFSET = 0.107  # m: the flange along link 7's z (Franka's DH table)
TOOL_LENGTH = 0.1  # m: the rigid tool's tip beyond the flange along link 7's z
LINK_BODIES = tuple(f"panda0_link{i}" for i in range(1, 8))
TOOL_BODY = "panda0_link7"
TIP_SITE = "tool_tip"
PAYLOAD_BODY = "payload"
ASSET_PACKAGE = "gymnasium_robotics"
ASSET_DIR = ("envs", "assets", "kitchen_franka", "franka_assets")
_RX_HALF_PI = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)  # Franka's Rx(π/2) between links


def asset_dir() -> str:
    """The folder of the Franka MJCF and meshes in the installed asset package (not imported);
    ``ModuleNotFoundError`` naming the ``panda`` extra without it."""
    spec = importlib.util.find_spec(ASSET_PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            f"the Panda's assets need the package {ASSET_PACKAGE!r}: "
            "pip install 'forcetrack[panda]'"
        )
    return os.path.join(spec.submodule_search_locations[0], *ASSET_DIR)


def build_panda_spec(visual: bool = False) -> mujoco.MjSpec:
    """The edited MJCF (see the module docstring) as an ``MjSpec``, not compiled.

    Without ``visual`` the geoms and meshes are removed once MuJoCo has computed the links'
    inertia from them: each body keeps exactly the compiled inertial (mass, centre of mass,
    principal axes and moments) as an explicit one, and the model is a few kB instead of 25 MB
    (an env and each vector row own a copy). ``visual`` keeps them, for drawing.
    """
    import mujoco

    folder = asset_dir()
    xml = (
        f'<mujoco model="panda"><include file="{folder}/assets.xml"/>'
        f'<worldbody><include file="{folder}/chain.xml"/></worldbody></mujoco>'
    )
    spec = mujoco.MjSpec.from_string(xml)
    for mesh in spec.meshes:  # the includes' paths resolve against the include's folder
        mesh.file = os.path.join(folder, "meshes", os.path.relpath(mesh.file, folder))
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    for name in ("panda0_link6", "panda0_link7"):
        body = spec.body(name)
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        body.quat = _RX_HALF_PI
    for joint in list(spec.joints):
        if "finger" in joint.name:
            spec.delete(joint)
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for i, joint in enumerate(spec.joints):
        joint.range = JOINT_RANGES[i]
        spec.add_actuator(
            name=f"torque{i + 1}",
            target=joint.name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=True,
            ctrlrange=(-TORQUE_LIMITS[i], TORQUE_LIMITS[i]),
            forcelimited=True,
            forcerange=(-TORQUE_LIMITS[i], TORQUE_LIMITS[i]),
        )
    link7 = spec.body(TOOL_BODY)
    tip = (0.0, 0.0, FLANGE_OFFSET + TOOL_LENGTH)
    link7.add_site(name=TIP_SITE, pos=tip, size=(0.005, 0.005, 0.005))
    # sensordata: the tip's position and linear velocity (world), envs.panda.surface's S_*.
    spec.add_sensor(
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=TIP_SITE
    )
    spec.add_sensor(
        type=mujoco.mjtSensor.mjSENS_FRAMELINVEL,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=TIP_SITE,
    )
    payload = link7.add_body(name=PAYLOAD_BODY, pos=tip)
    payload.explicitinertial = True
    payload.mass = 0.0
    payload.inertia = (0.0, 0.0, 0.0)
    if not visual:
        compiled = spec.compile()
        for body in spec.bodies[1:]:
            i = compiled.body(body.name).id
            body.explicitinertial = True
            body.mass = float(compiled.body_mass[i])
            body.ipos = compiled.body_ipos[i].copy()
            body.iquat = compiled.body_iquat[i].copy()
            body.inertia = compiled.body_inertia[i].copy()
        for geom in list(spec.geoms):
            spec.delete(geom)
        for mesh in list(spec.meshes):
            spec.delete(mesh)
    return spec


@functools.lru_cache(maxsize=2)
def _base_model(visual: bool = False) -> mujoco.MjModel:
    model = build_panda_spec(visual).compile()
    # The asset's joint damping is a servo's tuning; the plant's friction is ``joint_friction``.
    model.dof_damping[:] = 0.0
    model.dof_armature[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    return model


def load_panda_model(
    *,
    payload_mass: float = 0.0,
    link_mass_scale: Sequence[float] | None = None,
    joint_friction: float = 0.0,
    timestep: float = 0.001,
    visual: bool = False,
) -> mujoco.MjModel:
    """A fresh ``MjModel`` of the Panda with its tool (copies of one compiled base model).

    ``payload_mass`` (kg): a point mass at the tool tip. ``link_mass_scale``: 7 factors on the
    masses and inertias of links 1–7 (None: the asset's). ``joint_friction`` (N·m): Coulomb
    friction on every joint (MuJoCo's ``frictionloss``). ``timestep`` (s): the physics step.
    ``visual``: keep the meshes (for drawing; the physics is the same).
    """
    model = copy.deepcopy(_base_model(visual))
    apply_plant(model, payload_mass, link_mass_scale, joint_friction, timestep)
    return model


def apply_plant(
    model: mujoco.MjModel,
    payload_mass: float,
    link_mass_scale: Sequence[float] | None,
    joint_friction: float,
    timestep: float,
) -> None:
    """Write the plant parameters into ``model`` in place, from the base model's values (so it
    can be called again with others); recomputes MuJoCo's derived constants."""
    import mujoco

    base = _base_model(False)  # the physics' values (the visual model's are the same)
    payload_mass = check_non_negative("payload_mass", payload_mass)
    scale = (
        np.ones(N_JOINTS)
        if link_mass_scale is None
        else check_vector("link_mass_scale", link_mass_scale, N_JOINTS)
    )
    for i, factor in enumerate(scale):
        check_positive(f"link_mass_scale[{i}]", factor)
    ids = link_body_ids(model)
    model.body_mass[ids] = base.body_mass[ids] * scale
    model.body_inertia[ids] = base.body_inertia[ids] * scale[:, None]
    payload = model.body(PAYLOAD_BODY).id
    model.body_mass[payload] = payload_mass
    model.dof_frictionloss[:] = check_non_negative("joint_friction", joint_friction)
    model.opt.timestep = check_positive("timestep", timestep)
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)


def link_body_ids(model: mujoco.MjModel) -> np.ndarray:
    """Body ids of links 1–7 in ``model``."""
    return np.array([model.body(name).id for name in LINK_BODIES])
