"""``forcetrack/TwoLinkWall-v0``: the uncertain two-link arm of the paper's §5 pressing on a stiff
wall.

The env itself; what it shares with the vector env (``envs.vector``) about an episode lives in
``envs.episode`` (arguments, defaults), ``envs.noise`` (sensor noise) and ``envs.info`` (the
info dict).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from forcetrack.envs.checks import check_mapping, check_positive, check_real_array, check_vector
from forcetrack.envs.config import P_NOISE, PLANT_KEYS, RandomizationConfig, RewardWeights
from forcetrack.envs.episode import (
    DEFAULT_Q0,
    DEFAULT_TORQUE_LIMIT,
    build_plant,
    check_initial_outputs,
    check_randomization,
    check_render_mode,
    check_reset_options,
    check_reward_weights,
    check_substeps,
    episode_task,
    resolve_substeps,
    resolve_task,
    termination_reward,
)
from forcetrack.envs.info import step_info
from forcetrack.envs.jit_cache import KernelEntries, entry_point
from forcetrack.envs.keywords import (
    check_plant_keywords,
    document_plant_keywords,
    with_plant_keywords,
)
from forcetrack.envs.noise import draw_chunk
from forcetrack.envs.observation import OBS_DIM
from forcetrack.envs.seeds import single_seed
from forcetrack.envs.simulation import (
    A_REWARD,
    N_AUX,
    STATUS_OK,
    TERMINATION_REASONS,
    ArmData,
    measure,
    reward,
    step_arm,
)
from forcetrack.envs.task import N_TASK_PARAMS, SinusoidalTask, Task
from forcetrack.envs.vector_kernel import ArmBatch

# Frames per second of simulated time in the drawing modes: a sane video rate (a frame every
# 40 steps at 1 ms), and 251 frames (~190 MB) for a 10 s episode. Rendering every 1 ms step would
# be 7.5 GB, and labelled 50 fps it played 20x slow.
RENDER_FPS = 25
FRAME_MODES = ("human", "rgb_array_list")


@document_plant_keywords
class TwoLinkWallEnv(KernelEntries, gym.Env):
    """
    ## Description

    The simulated plant of Yang et al.'s ANNPFTIC paper (§5): a two-link planar arm with point
    masses at the link ends (true m1 = 2 kg, m2 = 3 kg, l1 = l2 = 1 m, g = 9.8 m/s²), joint
    friction and disturbance torques, whose end-effector follows the path
    X_d(t) = [1.4·sin(0.5t − π/4), 1.4·sin(0.5t + π/4)] m and meets a stiff, frictionless wall at
    x = x_e = 1 m, modelled as a unilateral spring-damper F_x = max(0, K_e(x − x_e) + B_e·ẋ)
    (K_e = 2000 N/m, B_e = 5 N·s/m). Between t ≈ 3.16 s and 6.26 s the path lies inside the wall;
    there the task is to press with the desired force F_d (Case 1: 50 N; Case 2: 50 + 20·sin 2t N)
    while y keeps tracking y_d.

    The dynamics are eq. (7) with the Christoffel Coriolis matrix (the printed one is wrong, see
    ``envs.arm``), integrated by RK4 with contact-event location (``envs.integrator``) under a
    zero-order hold of the torque over each 1 ms step (1 kHz control).

    ## Action Space

    Joint torques in N·m, ``Box(-torque_limit, torque_limit, (2,), float64)``. Actions outside the
    box are clipped (an actuator saturates) and ``info["torque_saturated"]`` says so. Non-finite
    actions raise ``ValueError``.

    ## Observation Space

    A flat float64 ``Box`` of shape (19,); ``envs.unpack_obs(obs)`` names the fields:

    | index | field        | meaning                                        | unit  |
    |-------|--------------|------------------------------------------------|-------|
    | 0–1   | `q`          | joint angles                                   | rad   |
    | 2–3   | `dq`         | joint velocities                               | rad/s |
    | 4–5   | `x`          | end-effector position (task-space sensor)      | m     |
    | 6–7   | `force`      | measured contact force (plus sensor noise)     | N     |
    | 8–9   | `x_des`      | desired position X_d(t)                        | m     |
    | 10–11 | `dx_des`     | desired velocity                               | m/s   |
    | 12–13 | `ddx_des`    | desired acceleration                           | m/s²  |
    | 14–15 | `force_des`  | desired contact force F_d(t)                   | N     |
    | 16–17 | `dforce_des` | its time derivative                            | N/s   |
    | 18    | `time`       | simulation time                                | s     |

    True masses, link lengths and wall parameters are never observed.

    ## Rewards

    With e_F = F_x − F_d,x (true force), e_x = x − x_d, e_y = y − y_d and the applied torque τ,
    the step's cost is

        c = w_F·(e_F/s_F)²  [in contact]  +  w_X·(e_x/s_X)²  [not in contact]
            + w_X·(e_y/s_X)²  +  w_τ·(‖τ‖/s_τ)²

    with the ``RewardWeights`` defaults w_F = w_X = 1, w_τ = 1e-3, s_F = 10 N, s_X = 1 cm and
    s_τ = 100 N·m, and the reward is bounded: r = −c/(1 + c) ∈ (−1, 0] (≈ −c while the tracking
    is good). The step that **terminates** the episode (see Episode End) is rewarded −H instead,
    H = 10,000 (the 10 s horizon's steps at this ``dt``, ``envs.episode.termination_reward``).
    So every episode that lasts the 10 s returns more than −H and every episode ended early by a
    termination returns at most −H: no policy can gain by crashing the arm (full torque into the
    joint-speed limit, say). The cost's terms, unbounded and signed as −c's, are in ``info``
    (``reward_force``, ``reward_position_x``, ``reward_position_y``, ``reward_effort``).

    ## Starting State

    q(0) = (π/2, π/3) rad, q̇(0) = 0 (the paper's), overridable by ``q0``/``dq0`` in the
    constructor or in ``reset(options=...)``. The start is deterministic unless domain
    randomization or force-sensor noise is enabled; both draw only from ``self.np_random``.

    ## Episode End

    - Truncation: after 10,000 steps (10 s at the default ``dt``, the paper's horizon) through
      ``gym.make``'s ``TimeLimit``. At another ``dt`` pass ``max_episode_steps=round(10 / dt)``
      to ``gym.make`` for 10 s (``envs.episode_steps(dt)``; the limit counts steps, not seconds).
    - Termination: if the state becomes non-finite or a joint speed exceeds ``max_joint_speed``,
      the episode ends with ``terminated=True`` and ``info["termination_reason"]``
      (``"non_finite_state"`` or ``"joint_speed_limit"``); the returned observation is the last
      finite one.

    ## Arguments

    ```python
    gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", case=1, wall_stiffness=2000.0,
             wall_damping=5.0, wall_position=1.0, friction=True, disturbance=True,
             torque_limit=5000.0, substeps=1)
    ```

    - ``case``: 1 (F_d = 50 N) or 2 (F_d = 50 + 20·sin 2t N); ignored if ``task`` is given.
    - ``task``: a custom task (``envs.SinusoidalTask``, ``envs.CallableTask`` or anything with a
      ``reference(t)`` method).
    - The true plant, one keyword each (``envs.config.PLANT_PARAMETERS``; ``friction_scale`` and
      ``disturbance_scale`` act only while ``friction`` / ``disturbance`` are on):

      <plant keywords>

    - ``torque_limit`` (N·m): actuator limit, default 5000 (well above the paper's controllers).
    - ``substeps``: RK4 substeps per control step; ``"auto"`` (the default) picks, at every reset,
      enough for that episode's wall (√(K_e/m2)·h ≤ 0.1, ``envs.integrator.auto_substeps``): 1 for
      walls up to ~25 kN/m at 1 ms, 6 at 1e6 N/m; an integer is used as given.
    - ``dt`` (s): control period, 0.001.
    - ``q0``, ``dq0``: initial joint state.
    - ``randomization``: a ``RandomizationConfig`` (off by default).
    - ``reward_weights``: a ``RewardWeights``.
    - ``max_joint_speed`` (rad/s): runaway threshold, default 100.
    - ``render_mode``: ``"rgb_array"`` (``render()`` draws the current state), ``"rgb_array_list"``
      (``render()`` returns the frames drawn since the last call, one per 1/25 s of simulated time:
      the mode for ``gymnasium.wrappers.RecordVideo``, whose videos then play in real time) or
      ``"human"`` (a window; without a display it warns and draws nowhere).

    ``reset(options=...)`` accepts ``q0``, ``dq0``, ``case``, ``task`` and every plant keyword
    above, for that episode only; unknown keys raise ``ValueError``.

    ## Version History

    - v0: initial version.
    """

    # Frames are drawn at RENDER_FPS of *simulated* time (every 40th 1 ms step): an instance's
    # metadata["render_fps"] is the exact rate at its dt, so RecordVideo's videos play in real time.
    # pygame surfaces do not pickle: drawn again on demand; the one-row batch is views of the
    # buffers, which a copy would turn into arrays of their own: arm_batch() builds it again.
    _TRANSIENT = ("_renderer", "_batch")
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array", "rgb_array_list"],
        "render_fps": RENDER_FPS,
    }

    @with_plant_keywords()
    def __init__(
        self,
        case: int = 1,
        task: Task | None = None,
        *,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        substeps: int | str | None = "auto",
        dt: float = 0.001,
        q0: tuple[float, float] = DEFAULT_Q0,
        dq0: tuple[float, float] = (0.0, 0.0),
        randomization: RandomizationConfig | None = None,
        reward_weights: RewardWeights | None = None,
        max_joint_speed: float = 100.0,
        render_mode: str | None = None,
        **plant: Any,
    ) -> None:
        self._plant_defaults = check_plant_keywords(plant, "TwoLinkWallEnv.__init__")
        self.plant = build_plant(self._plant_defaults)
        self._default_task = resolve_task(case, task)
        self.task: Task = self._default_task
        self.torque_limit = check_positive("torque_limit", torque_limit)
        self._substeps_setting = check_substeps(substeps)
        self.dt = check_positive("dt", dt)
        # RK4 substeps of the current episode (auto: from its wall; see ``resolve_substeps``).
        self.substeps = resolve_substeps(self._substeps_setting, self.plant, self.dt)
        self.max_joint_speed = check_positive("max_joint_speed", max_joint_speed)
        self._termination_reward = termination_reward(self.dt)
        self._default_q0 = check_vector("q0", q0)
        self._default_dq0 = check_vector("dq0", dq0)
        self.randomization = check_randomization(randomization)
        self.reward_weights = check_reward_weights(reward_weights) or RewardWeights()
        self.render_mode = check_render_mode(render_mode, self.metadata)

        self.action_space = spaces.Box(
            -self.torque_limit, self.torque_limit, shape=(2,), dtype=np.float64
        )
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)

        # Preallocated buffers: the step kernel writes into them, so a step allocates nothing but
        # the returned copies.
        self._state = np.zeros(4)
        self._p = self.plant.to_array()
        self._weights = self.reward_weights.to_array()
        self._ref = np.zeros(10)
        self._obs = np.zeros(OBS_DIM)
        self._aux = np.zeros(N_AUX)
        self._task_p = np.empty(0)
        self._arm = self._arm_data()
        # The kernel's entry for these buffers' types: no per-step type dispatch (jit_cache).
        self._step_arm = entry_point(step_arm, self._arm, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
        self._noise = np.zeros((0, 2))
        self._noise_index = 0
        self._batch: ArmBatch | None = None
        self._step_index = 0
        self._needs_reset = True
        self._renderer = None
        self._render_every = max(1, round(1.0 / (RENDER_FPS * self.dt)))
        self.metadata = {**self.metadata, "render_fps": 1.0 / (self._render_every * self.dt)}
        self._frames: list[np.ndarray] = []  # rgb_array_list: the frames since the last render()

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = check_mapping("options", options)
        check_reset_options(options)
        # A reset that raises must change nothing, the generator included: everything is built
        # and checked first and written only once it all succeeded.
        seed = single_seed(seed)
        saved_rng = self._save_rng()
        try:
            super().reset(seed=seed)
            episode = self._new_episode(options)
        except BaseException:
            self._restore_rng(saved_rng)
            raise
        self._start(*episode)
        self._frames = []
        self._render_frame()
        return self._obs.copy(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        if not (isinstance(action, np.ndarray) and action.dtype == np.float64):  # fast path
            action = check_real_array("action", action)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {action.shape}")
        tau1 = float(action[0])
        tau2 = float(action[1])
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ValueError(f"action must be finite, got {[tau1, tau2]}")
        t = self._step_index * self.dt
        if self._task_p.size == 0:  # a Python task; the kernel evaluates a SinusoidalTask itself
            self._write_reference(t + self.dt)
        noise_x, noise_y = self._next_noise()
        status = self._step_arm(
            self._arm, t, tau1, tau2, self.dt, self.torque_limit, noise_x, noise_y
        )
        terminated = status != STATUS_OK
        if not terminated:
            self._step_index += 1
        info = self._info()
        if terminated:
            info["termination_reason"] = TERMINATION_REASONS[status]
        if self.render_mode is not None:
            self.frame_after_step(terminated)
        reward_value = self._termination_reward if terminated else float(self._aux[A_REWARD])
        return self._obs.copy(), reward_value, terminated, False, info

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        """``rgb_array``: the current frame. ``rgb_array_list``: the frames drawn since the last
        call (or reset), one per 1/``metadata["render_fps"]`` s of simulated time, which is what
        ``gymnasium.wrappers.RecordVideo`` records (a 10 s episode: 251 frames, ~190 MB, playing
        in real time). ``human``: draws into the window (the steps draw on their own at the same
        rate) and returns ``None``."""
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return self._draw()

    def _render_frame(self) -> None:
        """A step's frame in the modes that draw on their own (``human``, ``rgb_array_list``)."""
        if self.render_mode == "human":
            self._draw()
        elif self.render_mode == "rgb_array_list":
            self._frames.append(self._draw())

    def _draw(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render() without a render_mode; "
                'e.g. gym.make("forcetrack/TwoLinkWall-v0", render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from forcetrack.envs.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.render_mode, round(self.metadata["render_fps"]))
        return self._renderer.draw(self._obs, self.plant)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ composing kernels
    def arm_batch(self) -> ArmBatch:
        """The current episode as a one-row ``ArmBatch`` for kernels that step the arm
        themselves (``policies.residual.env``), as ``TwoLinkWallVectorEnv.arm_batch`` gives its
        rows. Views of the episode's buffers, but the step index and the noise cursor are
        copies: hand the batch back to ``adopt_batch`` once the kernel has stepped it. Valid
        until the next ``reset`` or ``refill_noise``.
        """
        if self._batch is None:
            task = np.zeros((1, N_TASK_PARAMS))
            task[0, : self._task_p.size] = self._task_p
            self._batch = ArmBatch(
                state=self._state[None], step_index=np.zeros(1, dtype=np.int64),
                plant=self._p[None], max_speed=np.array([self.max_joint_speed]), task=task,
                has_task=np.array([self._task_p.size > 0]), noise=self._noise[None],
                noise_index=np.zeros(1, dtype=np.int64), weights=self._weights[None],
                ref=self._ref[None], obs=self._obs[None], aux=self._aux[None],
                substeps=np.array([self.substeps], dtype=np.int64),
            )  # fmt: skip
        self._batch.step_index[0] = self._step_index
        self._batch.noise_index[0] = self._noise_index
        return self._batch

    def adopt_batch(self, batch: ArmBatch) -> None:
        """Take the step index and noise cursor of ``arm_batch()``'s batch after a kernel ran."""
        self._step_index = int(batch.step_index[0])
        self._noise_index = int(batch.noise_index[0])

    def frame_after_step(self, terminated: bool) -> None:
        """What ``step`` draws after its physics in the drawing modes (``human``,
        ``rgb_array_list``): a frame every 1/``RENDER_FPS`` s of simulated time and at a
        termination. For kernels that step the arm one period per call in those modes."""
        if self.render_mode in FRAME_MODES and (
            terminated or self._step_index % self._render_every == 0
        ):
            self._render_frame()

    def refill_noise(self) -> None:
        """Draw the next noise chunk if the sensor is noisy and the chunk is used up (what
        ``step`` does before its sample; a kernel pauses for it where the buffer ends)."""
        std = self._p[P_NOISE]
        if std != 0.0 and self._noise_index >= len(self._noise):
            self._noise = draw_chunk(std, self.np_random)
            self._noise_index = 0
            self._batch = None

    def write_next_reference(self) -> None:
        """A Python task's reference at the next step's time, as ``step`` writes it first (a
        ``SinusoidalTask`` is evaluated in the kernel: nothing to do)."""
        if self._task_p.size == 0:
            self._write_reference(self._step_index * self.dt + self.dt)

    # ------------------------------------------------------------------ helpers
    @property
    def time(self) -> float:
        """Simulation time of the current state (s)."""
        return self._step_index * self.dt

    def _write_reference(self, t: float, task: Task | None = None, ref: np.ndarray | None = None):
        """Copy the task reference at ``t`` into the kernel's buffer (Python tasks only, or t=0)."""
        ref = self._ref if ref is None else ref
        for i, part in enumerate((task or self.task).reference(t)):
            ref[2 * i : 2 * i + 2] = part

    def _save_rng(self) -> tuple[Any, Any, Any]:
        rng = self._np_random
        return rng, self._np_random_seed, None if rng is None else rng.bit_generator.state

    def _restore_rng(self, saved: tuple[Any, Any, Any]) -> None:
        rng, self._np_random_seed, state = saved
        self._np_random = rng
        if rng is not None:
            rng.bit_generator.state = state

    def _new_episode(self, options: dict[str, Any]) -> tuple:
        """Everything a reset writes, built and validated without touching the env."""
        values = dict(self._plant_defaults)
        if self.randomization is not None:
            values.update(self.randomization.sample(self.np_random))
        values.update({k: v for k, v in options.items() if k in PLANT_KEYS})
        plant = build_plant(values)
        task = episode_task(options, self._default_task)
        state = np.concatenate(
            (
                check_vector("q0", options.get("q0", self._default_q0)),
                check_vector("dq0", options.get("dq0", self._default_dq0)),
            )
        )
        p = plant.to_array()
        ref, obs, aux = np.zeros(10), np.zeros(OBS_DIM), np.zeros(N_AUX)
        self._write_reference(0.0, task, ref)
        std = p[P_NOISE]
        noise = draw_chunk(std, self.np_random) if std else np.zeros((0, 2))
        noise_x, noise_y = (float(noise[0, 0]), float(noise[0, 1])) if std else (0.0, 0.0)
        measure(state, 0.0, p, noise_x, noise_y, ref, obs, aux)
        check_initial_outputs(obs, reward(obs, aux, self._weights))
        substeps = resolve_substeps(self._substeps_setting, plant, self.dt)
        return plant, task, state, p, ref, obs, aux, noise, substeps

    def _start(self, plant, task, state, p, ref, obs, aux, noise, substeps) -> None:
        """Commit a new episode built by ``_new_episode``."""
        self.plant, self.task, self.substeps = plant, task, substeps
        self._p, self._state, self._ref, self._obs, self._aux = p, state, ref, obs, aux
        self._task_p = task.to_array() if isinstance(task, SinusoidalTask) else np.empty(0)
        self._arm = self._arm_data()
        self._batch = None  # arm_batch() builds it when asked
        self._noise = noise
        self._noise_index = 1 if len(noise) else 0
        self._step_index = 0
        self._needs_reset = False

    def _arm_data(self) -> ArmData:
        """The kernel's view of the current episode's buffers (rebuilt when they are replaced)."""
        return ArmData(
            self._state, self._p, self._task_p, self._weights, self._ref, self._obs, self._aux,
            self.substeps, self.max_joint_speed,
        )  # fmt: skip

    def _next_noise(self) -> tuple[float, float]:
        std = self._p[P_NOISE]
        if std == 0.0:
            return 0.0, 0.0
        if self._noise_index >= len(self._noise):
            self.refill_noise()
        row = self._noise[self._noise_index]
        self._noise_index += 1
        return float(row[0]), float(row[1])

    def _info(self) -> dict[str, Any]:
        return step_info(self._aux, self._step_index * self.dt)
