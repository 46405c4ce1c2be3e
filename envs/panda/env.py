"""``forcetrack/PandaWall-v0``: a 7-joint Franka Panda pressing its tool on a table, on MuJoCo.

The env itself; the model is ``envs.panda.model``, the contact law ``envs.panda.surface``, the
keywords ``envs.panda.plant``, the task ``envs.panda.task``, the observation
``envs.panda.observation``. ``docs/panda.md`` describes the plant, the task and the keywords.

One ``step`` (1 kHz control): the 7 torques, clipped at ``torque_limit``, are held over ``dt``;
MuJoCo (semi-implicit Euler) advances the arm in ``substeps`` physics steps, before each of which
the surface's force at the current tip state is applied at the tip (explicitly: MuJoCo's
contacts are off). ``PandaPhysics`` is that per-row machinery, shared with the vector env
(``envs.panda.vector``), so each vector row is this env's arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from forcetrack.envs.checks import check_mapping, check_positive, check_real_array, check_vector
from forcetrack.envs.config import RewardWeights
from forcetrack.envs.episode import check_render_mode, check_reward_weights, termination_reward
from forcetrack.envs.episode import check_substeps as check_substep_setting
from forcetrack.envs.integrator import auto_substeps, stiffness_bound
from forcetrack.envs.panda import observation as layout
from forcetrack.envs.panda.model import (
    N_JOINTS,
    PAYLOAD_BODY,
    TIP_SITE,
    TORQUE_LIMITS,
    apply_plant,
    load_panda_model,
)
from forcetrack.envs.panda.plant import (
    PLANT_KEYS,
    PandaPlant,
    PandaRandomization,
    check_plant_keywords,
    check_randomization,
)
from forcetrack.envs.panda.step import (
    N_TERMS,
    R_EFFORT,
    R_FORCE,
    R_NORMAL,
    R_TANGENT,
    R_TOTAL,
    STATUS_OK,
    TERMINATION_REASONS,
    TORQUE_NOT_FINITE,
    StepBuffers,
    command,
    finish,
    measure,
    panda_reward,
)
from forcetrack.envs.panda.surface import (
    C_HEIGHT,
    C_IN_CONTACT,
    C_STIFFNESS,
    C_VELOCITY,
    N_CONTACT,
    apply_contact,
)
from forcetrack.envs.panda.task import PandaTask, panda_task
from forcetrack.envs.seeds import single_seed

RESET_KEYS = frozenset(PLANT_KEYS) | {"q0", "dq0", "case", "task"}
DEFAULT_MAX_JOINT_SPEED = 20.0  # rad/s: runaway threshold (the Panda's limits are 2.2–2.6)
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION  # MuJoCo's whole state to continue from


def check_torque_limit(value: object) -> np.ndarray:
    """``None`` (Franka's 87 ×4, 12 ×3 N·m), one positive float for every joint, or 7."""
    if value is None:
        return np.array(TORQUE_LIMITS)
    array = check_real_array("torque_limit", value)
    limits = np.broadcast_to(array, (N_JOINTS,)).copy() if array.ndim == 0 else array
    if limits.shape != (N_JOINTS,):
        raise ValueError(f"torque_limit must be one float or {N_JOINTS}, got {value!r}")
    for i, limit in enumerate(limits):
        check_positive(f"torque_limit[{i}]", limit)
    return limits


def effective_mass(model: mujoco.MjModel, q: np.ndarray) -> float:
    """The tool tip's effective mass along the normal (+z) at ``q``: 1/(n·J M⁻¹ Jᵀ·n)."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, model.site(TIP_SITE).id)
    row = jacp[2:3]
    inverse = np.zeros((model.nv, 1))
    mujoco.mj_solveM(model, data, inverse.T, row)
    return float(1.0 / (row @ inverse)[0, 0])


@dataclass
class PandaPhysics:
    """One arm's MuJoCo model and data and the buffers a step reads and writes."""

    model: mujoco.MjModel
    data: mujoco.MjData
    wall: np.ndarray  # the wall row (envs.config P_* slots)
    contact: np.ndarray  # (N_CONTACT,) envs.panda.surface C_* at the last evaluation
    xfrc: np.ndarray  # view: the payload body's xfrc_applied row
    sensordata: np.ndarray  # view: tip position and velocity
    substeps: int
    # How many times any arm's data was replaced (``configure``): a vector env whose compiled
    # loop addresses its rows' data checks them only when this has moved.
    replacements: ClassVar[int] = 0

    @classmethod
    def build(cls, plant: PandaPlant, dt: float, setting: int | None, q0: np.ndarray) -> Any:
        model = load_panda_model(
            payload_mass=plant.payload_mass, link_mass_scale=plant.link_mass_scale,
            joint_friction=plant.joint_friction, timestep=dt,
        )  # fmt: skip
        physics = cls(model, mujoco.MjData(model), plant.wall_row(), np.zeros(N_CONTACT),
                      np.empty(0), np.empty(0), 1)  # fmt: skip
        physics.configure(plant, dt, setting, q0)
        return physics

    def configure(self, plant: PandaPlant, dt: float, setting: int | None, q0: np.ndarray):
        """Write ``plant`` into the model and resolve the substeps (``resolve_substeps``)."""
        apply_plant(self.model, plant.payload_mass, plant.link_mass_scale,
                    plant.joint_friction, dt)  # fmt: skip
        self.wall = plant.wall_row()
        self.substeps = resolve_substeps(setting, plant, self.model, q0, dt)
        self.model.opt.timestep = dt / self.substeps
        self.data = mujoco.MjData(self.model)
        PandaPhysics.replacements += 1
        self.xfrc = self.data.xfrc_applied[self.model.body(PAYLOAD_BODY).id]
        self.sensordata = self.data.sensordata

    def start(self, q0: np.ndarray, dq0: np.ndarray, t: float) -> None:
        """Set the state and evaluate it (``mj_step1``: kinematics, sensors, the contact)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q0
        self.data.qvel[:] = dq0
        mujoco.mj_step1(self.model, self.data)
        apply_contact(t, self.sensordata, self.wall, self.contact, self.xfrc)

    def advance(self, t: float, dt: float) -> None:
        """One control period from ``t`` under the torque held in ``ctrl``: per physics step,
        the contact force at the current state (the first one was applied at the end of the
        previous step, ``envs.panda.step.finish``), then ``mj_step2`` and ``mj_step1`` (the new
        state evaluated)."""
        model, data = self.model, self.data
        h = dt / self.substeps
        for k in range(self.substeps):
            if k > 0:
                apply_contact(t + k * h, self.sensordata, self.wall, self.contact, self.xfrc)
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)


def resolve_substeps(
    setting: int | None, plant: PandaPlant, model: mujoco.MjModel, q0: np.ndarray, dt: float
) -> int:
    """``setting``, or (auto) the two-link rule ``envs.integrator.auto_substeps`` for this
    table: (√(K_e/m) + B_e/m)·h ≤ 0.1 with K_e the stiffest part of the profile and m the tip's
    effective mass along the normal at the episode's start pose."""
    if setting is not None:
        return setting
    stiffness = stiffness_bound(plant.wall_row())
    mass = effective_mass(model, q0)
    return auto_substeps(stiffness, plant.wall.damping, mass, dt)


class PandaWallEnv(gym.Env):
    """A Franka Panda (MuJoCo) pressing on a table with a desired force while sliding.

    Action: 7 joint torques (N·m), ``Box(-torque_limit, torque_limit)``; outside it they are
    clipped and ``info["torque_saturated"]`` says so. Observation: 39 float64
    (``envs.panda.observation``). Reward: the two-link env's bounded form r = −c/(1 + c) of

        c = w_F·((F_n − F_d)/s_F)² [in contact] + w_X·((z − z_d)/s_X)² [not in contact]
            + w_X·(((x − x_d)² + (y − y_d)²)/s_X²) + w_τ·(‖τ‖/s_τ)²

    (``RewardWeights``), and −H at a termination (non-finite state or a joint faster than
    ``max_joint_speed``), H the 10 s horizon's steps. Truncation at 10 s (``gym.make``'s
    ``TimeLimit``). Keywords: ``docs/panda.md``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        case: int = 1,
        task: PandaTask | None = None,
        *,
        torque_limit: float | tuple[float, ...] | None = None,
        substeps: int | str | None = "auto",
        dt: float = 0.001,
        q0: tuple[float, ...] | None = None,
        dq0: tuple[float, ...] | None = None,
        randomization: PandaRandomization | None = None,
        reward_weights: RewardWeights | None = None,
        max_joint_speed: float = DEFAULT_MAX_JOINT_SPEED,
        render_mode: str | None = None,
        **plant: Any,
    ) -> None:
        self._plant_defaults = check_plant_keywords(plant, "PandaWallEnv.__init__")
        self.plant = PandaPlant.from_keywords(self._plant_defaults)
        self._default_task = resolve_task(case, task)
        self.task = self._default_task
        self.torque_limit = check_torque_limit(torque_limit)
        self._substeps_setting = check_substep_setting(substeps)
        self.dt = check_positive("dt", dt)
        self._default_q0 = self._check_q("q0", q0, self.task.q_home)
        self._default_dq0 = self._check_q("dq0", dq0, (0.0,) * N_JOINTS)
        self.randomization = check_randomization(randomization)
        self.reward_weights = check_reward_weights(reward_weights) or RewardWeights()
        self._weights = self.reward_weights.to_array()
        self.max_joint_speed = check_positive("max_joint_speed", max_joint_speed)
        self.render_mode = check_render_mode(render_mode, self.metadata)
        self._termination_reward = termination_reward(self.dt)
        self.action_space = spaces.Box(-self.torque_limit, self.torque_limit, dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (layout.OBS_DIM,), np.float64)
        self.physics = PandaPhysics.build(self.plant, self.dt, self._substeps_setting,
                                          self._default_q0)  # fmt: skip
        self.physics.model.actuator_ctrlrange[:] = np.c_[-self.torque_limit, self.torque_limit]
        self._obs = np.zeros(layout.OBS_DIM)
        self._torque = np.zeros(N_JOINTS)
        self._terms = np.zeros(N_TERMS)
        self._no_noise = np.zeros(3)
        self._task_row = self.task.to_array()
        self._saturated = False
        self._step_index = 0
        self._needs_reset = True
        self._renderer = None

    @staticmethod
    def _check_q(name: str, value: object, default: tuple[float, ...]) -> np.ndarray:
        return check_vector(name, default if value is None else value, N_JOINTS)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = check_mapping("options", options)
        unknown = set(options) - RESET_KEYS
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; "
                             f"known: {sorted(RESET_KEYS)}")  # fmt: skip
        super().reset(seed=single_seed(seed))
        values = dict(self._plant_defaults)
        if self.randomization is not None:
            values.update(self.randomization.sample(self.np_random))
        values.update({k: v for k, v in options.items() if k in PLANT_KEYS})
        plant = PandaPlant.from_keywords(values)
        task = episode_task(options, self._default_task)
        q0 = self._check_q("q0", options.get("q0"), tuple(self._default_q0))
        dq0 = self._check_q("dq0", options.get("dq0"), tuple(self._default_dq0))
        self.physics.configure(plant, self.dt, self._substeps_setting, q0)
        self.plant, self.task = plant, task
        self._task_row = task.to_array()
        self._step_index = 0
        self._torque[:] = 0.0
        self._saturated = False
        self.physics.start(q0, dq0, 0.0)
        self.bundle()
        self._measure(0.0)
        panda_reward(self._obs, self.physics.contact, self._torque, self._weights, self._terms)
        self._needs_reset = False
        return self._obs.copy(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        status = self.advance(action)
        if status != STATUS_OK:
            info = self._info()
            info["termination_reason"] = TERMINATION_REASONS[status]
            return self._obs.copy(), self._termination_reward, True, False, info
        reward = self._reward()  # before the info, which reports its terms
        return self._obs.copy(), reward, False, False, self._info()

    def advance(self, action: np.ndarray) -> int:
        """The step's physics and observation (no reward, no info); ``STATUS_OK``, or a
        termination code (the observation then stays the last finite one, and the env needs a
        reset)."""
        if not (isinstance(action, np.ndarray) and action.dtype == np.float64):
            action = check_real_array("action", action)
        if action.shape != (N_JOINTS,):
            raise ValueError(f"action must have shape ({N_JOINTS},), got shape {action.shape}")
        clipped = command(action, self.torque_limit, self._torque, self._ctrl)
        if clipped == TORQUE_NOT_FINITE:
            raise ValueError(f"action must be finite, got {action.tolist()}")
        self._saturated = clipped == 1
        t = self._step_index * self.dt
        self.physics.advance(t, self.dt)
        std = self.plant.force_noise_std
        noise = std * self.np_random.standard_normal(3) if std != 0.0 else self._no_noise
        status = finish(self._buffers, t + self.dt, noise, self.max_joint_speed)
        if status != STATUS_OK:
            # The observation stays the last finite one; MuJoCo's state is lost (restoring it
            # would cost a copy every step): the episode must be reset.
            self._needs_reset = True
            return status
        self._step_index += 1
        return STATUS_OK

    def bundle(self) -> None:
        """Gather the step's buffers (``StepBuffers``) after any of them was replaced (a reset,
        or a vector env that made them rows of its batch)."""
        physics, data = self.physics, self.physics.data
        self._ctrl = data.ctrl
        self._buffers = StepBuffers(
            data.qpos, data.qvel, physics.sensordata, physics.wall, physics.contact, physics.xfrc,
            self._task_row, self._obs, self._torque, self._weights, self._terms,
        )  # fmt: skip

    def _measure(self, t: float) -> None:
        """The observation of the current (evaluated) state at time ``t``."""
        std = self.plant.force_noise_std
        noise = std * self.np_random.standard_normal(3) if std != 0.0 else self._no_noise
        data = self.physics.data
        measure(t, data.qpos, data.qvel, self.physics.sensordata, self.physics.contact, noise,
                self._task_row, self._obs)  # fmt: skip

    def _reward(self) -> float:
        """The bounded reward of the current observation and applied torque (class docstring),
        as ``finish`` wrote it; the terms (signed as −c's) go to ``info``."""
        return float(self._terms[R_TOTAL])

    def _info(self) -> dict[str, Any]:
        contact = self.physics.contact
        return {
            "time": self._step_index * self.dt,
            "contact_force": contact[0:3].copy(),
            "in_contact": bool(contact[C_IN_CONTACT] > 0.5),
            "applied_torque": self._torque.copy(),
            "torque_saturated": self._saturated,
            "reward_force": float(self._terms[R_FORCE]),
            "reward_position_normal": float(self._terms[R_NORMAL]),
            "reward_position_tangent": float(self._terms[R_TANGENT]),
            "reward_effort": float(self._terms[R_EFFORT]),
            "surface_stiffness": float(contact[C_STIFFNESS]),
            "surface_height": float(contact[C_HEIGHT]),
            "surface_velocity": float(contact[C_VELOCITY]),
        }

    @property
    def time(self) -> float:
        """Simulation time of the current state (s)."""
        return self._step_index * self.dt

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._visual = load_panda_model(visual=True)
            self._visual_data = mujoco.MjData(self._visual)
            self._renderer = mujoco.Renderer(self._visual, 240, 320)
        self._visual_data.qpos[:] = self.physics.data.qpos
        mujoco.mj_forward(self._visual, self._visual_data)
        self._renderer.update_scene(self._visual_data)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        """MuJoCo's model and data go as the plant and MuJoCo's full integration state: the
        model is rebuilt from the loader, so a pickle is kilobytes and continues bit for bit."""
        state = self.__dict__.copy()
        physics = state.pop("physics")
        state.pop("_renderer")
        state.pop("_buffers", None)  # views of MuJoCo's data: gathered again on loading
        state.pop("_ctrl", None)
        for name in ("_visual", "_visual_data"):
            state.pop(name, None)
        saved = np.empty(mujoco.mj_stateSize(physics.model, INTEGRATION))
        mujoco.mj_getState(physics.model, physics.data, saved, INTEGRATION)
        state["_mujoco_state"] = saved
        state["_contact"] = physics.contact.copy()
        state["_substeps"] = physics.substeps
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        saved = state.pop("_mujoco_state")
        contact = state.pop("_contact")
        self.__dict__.update({k: v for k, v in state.items() if k != "_substeps"})
        self._renderer = None
        # The episode's substep count as it was resolved (the state's pose is not the start's).
        physics = PandaPhysics.build(self.plant, self.dt, state["_substeps"], self._default_q0)
        physics.model.actuator_ctrlrange[:] = np.c_[-self.torque_limit, self.torque_limit]
        self.physics = physics
        mujoco.mj_setState(physics.model, physics.data, saved, INTEGRATION)
        mujoco.mj_step1(physics.model, physics.data)
        physics.contact[:] = contact
        physics.xfrc[0:3] = contact[0:3]
        self.bundle()


def resolve_task(case: int, task: PandaTask | None) -> PandaTask:
    """``task`` if given, else Case ``case``'s ``panda_task``."""
    if task is None:
        return panda_task(case)
    if not isinstance(task, PandaTask):
        raise ValueError(f"task must be a PandaTask, got {task!r}")
    return task


def episode_task(options: dict[str, Any], default: PandaTask) -> PandaTask:
    """The task a reset's ``options`` ask for (``task`` wins over ``case``), else ``default``."""
    if options.get("task") is not None:
        return resolve_task(1, options["task"])
    if "case" in options:
        return panda_task(options["case"])
    return default
