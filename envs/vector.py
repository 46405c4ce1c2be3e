"""``forcetrack/TwoLinkWall-v0`` as a native Gymnasium vector env: N arms advanced by one numba
call.

The env itself: its constructor's per-env defaults, reset (seeding, options, noise) and step.
Its kernels and row data are ``envs.vector_kernel``, its per-env defaults ``envs.vector_defaults``
and its reset rules ``envs.vector_reset``; what it shares with the single env about an
episode is ``envs.episode`` (arguments), ``envs.noise`` (sensor noise), ``envs.info`` (the info
dict); per-env values are parsed by ``envs.per_env`` and seeds by ``envs.seeds``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import get_num_threads

from forcetrack.envs.checks import (
    check_mapping,
    check_positive,
    check_positive_int,
    check_real_array,
    check_vector,
)
from forcetrack.envs.config import P_NOISE, PLANT_KEYS, PlantParams
from forcetrack.envs.episode import (
    DEFAULT_MAX_EPISODE_STEPS,
    DEFAULT_Q0,
    DEFAULT_TORQUE_LIMIT,
    build_plant,
    check_initial_outputs,
    check_render_mode,
    check_reset_options,
    check_substeps,
    episode_task,
    resolve_substeps,
    termination_reward,
)
from forcetrack.envs.info import batch_info
from forcetrack.envs.jit_cache import KernelEntries, entry_point
from forcetrack.envs.keywords import (
    check_plant_keywords,
    document_plant_keywords,
    with_plant_keywords,
)
from forcetrack.envs.noise import NoiseBlocks
from forcetrack.envs.observation import OBS_DIM
from forcetrack.envs.per_env import per_env_pairs, per_env_values
from forcetrack.envs.seeds import seed_list
from forcetrack.envs.simulation import A_REWARD, N_AUX, STATUS_OK
from forcetrack.envs.task import Task
from forcetrack.envs.vector_defaults import (
    check_max_episode_steps,
    default_plants,
    default_randomization,
    default_speeds,
    default_tasks,
    default_weights,
    row_substeps,
    write_task_rows,
)
from forcetrack.envs.vector_kernel import (
    PARALLEL_MIN_ENVS,
    ArmBatch,
    StepOutputs,
    VectorModel,
    reset_kernel,
    step_parallel,
    step_rows,
)
from forcetrack.envs.vector_reset import (
    AutoresetDisabledError,
    check_autoreset_mode,
    check_finite_actions,
    refuse_finished_rows,
    reset_mask_rows,
)
from forcetrack.envs.vector_views import VectorRowViews

__all__ = [
    "PARALLEL_MIN_ENVS",
    "ArmBatch",
    "AutoresetDisabledError",
    "TwoLinkWallVectorEnv",
    "refuse_finished_rows",
]


@document_plant_keywords
class TwoLinkWallVectorEnv(VectorRowViews, KernelEntries, VectorEnv):
    """
    ## Description

    ``num_envs`` independent copies of ``forcetrack/TwoLinkWall-v0`` (``envs.TwoLinkWallEnv``: read
    its
    docstring for the plant, task, observation and reward) stepped together: one ``step`` call
    advances every arm by one 1 ms control period in one parallel numba kernel
    (``envs.simulation.step_arm`` per row, ``prange`` over rows), so the per-env cost is the
    physics alone (batches under ``PARALLEL_MIN_ENVS`` = 256 run on the calling thread; the thread
    count is numba's, ``NUMBA_NUM_THREADS``, the core count by default). Each sub-env has its own
    plant (masses, wall, friction, noise…), task and random number generator, so one batch can
    hold a whole scenario sweep.

    Sub-env ``i`` reproduces, bit for bit, ``gym.make("forcetrack/TwoLinkWall-v0", **kwargs_i)``
    reset with seed ``seed_i`` and options ``options_i`` and stepped with the same actions,
    including force-sensor noise, domain randomization, termination and autoreset
    (``tests/test_vector.py``).

    ```python
    stiffness = np.geomspace(500.0, 20000.0, 1024)  # one wall per sub-env
    envs = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=1024, wall_stiffness=stiffness)
    obs, info = envs.reset(seed=0)  # seeds 0, 1, …, 1023
    obs, rewards, terminated, truncated, info = envs.step(actions)  # actions: (1024, 2)
    ```

    ## Action Space

    ``Box(-torque_limit, torque_limit, (num_envs, 2), float64)``; ``single_action_space`` is the
    single env's. Actions are clipped per row (``info["torque_saturated"]``); a non-finite action
    of a sub-env that is stepped raises ``ValueError`` before any sub-env moves (rows that are
    autoresetting this step are ignored, as in ``SyncVectorEnv``).

    ## Observation Space

    ``Box(-inf, inf, (num_envs, 19), float64)``, one row per sub-env in the single env's layout
    (``envs.unpack_obs`` works on the batch); ``single_observation_space`` is the single env's.

    ## Rewards

    Per row, the single env's reward; shape ``(num_envs,)``, float64.

    ## Starting State

    As the single env, per row: q(0) = (π/2, π/3) rad, q̇(0) = 0 unless ``q0``/``dq0`` say
    otherwise. Randomization and sensor noise draw only from the sub-env's own generator.

    ## Episode End

    - Truncation: after ``max_episode_steps`` steps of a sub-env (10,000 by default and as
      registered). ``gym.make_vec`` adds no ``TimeLimit`` to a vector entry point, it passes the
      spec's ``max_episode_steps`` to this constructor instead, so the env counts steps itself,
      exactly as ``TimeLimit`` over the single env does (the terminating step counts too, and
      ``truncated`` may be true together with ``terminated``). ``None`` or ``-1``: no limit.
    - Termination: per row, as the single env (non-finite state or joint speed above
      ``max_joint_speed``), with ``info["termination_reason"]`` for the terminated rows.
    - Autoreset (``autoreset_mode``, also in ``metadata["autoreset_mode"]``), exactly as
      ``SyncVectorEnv``: ``NEXT_STEP`` (the default): the step after a sub-env's episode ends
      resets that sub-env without seed or options, ignores its action, returns its first
      observation with reward 0, ``terminated = truncated = False`` and the reset's info.
      ``SAME_STEP``: the step that ends an episode resets the sub-env at once and returns the new
      episode's observation and reset info, with the last observation and step info in
      ``info["final_obs"]`` / ``info["final_info"]`` (masks ``_final_obs`` / ``_final_info``).
      ``DISABLED``: nothing resets by itself; stepping a finished sub-env before
      ``reset(options={"reset_mask": ...})`` raises ``AutoresetDisabledError``.

    ## Arguments

    ```python
    gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=N, max_episode_steps=10_000,
                 **single_env_kwargs)
    ```

    - ``num_envs``: number of sub-envs.
    - Every keyword of ``TwoLinkWallEnv``, each either one value shared by all sub-envs or a
      sequence of ``num_envs`` values, one per sub-env (kept across autoresets, so this is how a
      sweep persists): ``case``, ``task``, ``max_joint_speed``, ``randomization``,
      ``reward_weights``, ``q0``/``dq0`` (shape (2,) shared or (num_envs, 2)) and every plant
      keyword (``envs.config.PLANT_PARAMETERS``):

      <plant keywords>

      ``torque_limit``, ``substeps`` and ``dt`` are shared (they fix the action space and the
      clock); with ``substeps="auto"`` (the default) each sub-env's episode gets the substeps its
      own wall needs, as the single env picks them (``substeps`` property). A sub-env left out
      of every reset so far (``reset_mask``) cannot be stepped: ``step`` raises ``ResetNeeded``
      naming it.
    - ``max_episode_steps``: see Episode End.
    - ``render_mode``: ``"rgb_array"`` (``render()`` returns one frame per sub-env) or ``None``.

    ``reset(seed=..., options=...)`` follows ``SyncVectorEnv``:

    - ``seed``: ``None`` (keep each sub-env's generator), an int ``s`` (sub-env ``i`` gets
      ``s + i``) or a list of ``num_envs`` ints/``None``. Sub-env ``i`` seeded with ``s`` uses
      ``gymnasium.utils.seeding.np_random(s)``, as the single env does.
    - ``options``: the single env's reset options (``q0``, ``dq0``, ``case``, ``task`` and every
      plant keyword), for that episode only. Each value is either shared or per env: a scalar
      option as a scalar or a length-``num_envs`` sequence, ``q0``/``dq0`` as shape (2,) or
      (num_envs, 2), ``task`` as one task or a sequence of ``num_envs`` tasks. Unknown keys raise
      ``ValueError``.
    - ``options["reset_mask"]``: a bool array of shape (num_envs,) with at least one ``True``;
      only those sub-envs are reset (per-env option values are indexed by sub-env, so entries of
      the others are ignored); the other rows of the returned observation are their current ones
      and their info masks are ``False``.

    ``info`` (reset and step) has the single env's keys as arrays over sub-envs, each with its
    ``"_key"`` bool mask, with the keys, values, shapes and dtypes ``SyncVectorEnv`` gives:
    float/bool keys of shape (num_envs,), vector keys of shape (num_envs, 2), zeros and a
    ``False`` mask where a sub-env gave no info, ``termination_reason`` an object array (``None``
    where absent) present only on steps where some sub-env terminated. (To keep ``step`` cheap
    the arrays are views into three blocks allocated afresh per call, so some are strided.)

    A ``task`` without a numba kernel (``envs.CallableTask``) works, at the cost of one Python
    call per step for each such sub-env; ``SinusoidalTask`` (and ``case``) are evaluated in the
    kernel.

    ## Version History

    - v0: initial version.
    """

    _TRANSIENT = ("_renderer",)  # pygame surfaces do not pickle: drawn again on demand
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    @with_plant_keywords("Any")
    def __init__(
        self,
        num_envs: int = 1,
        case: Any = 1,
        task: Any = None,
        *,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        substeps: int | str | None = "auto",
        dt: float = 0.001,
        q0: Any = DEFAULT_Q0,
        dq0: Any = (0.0, 0.0),
        randomization: Any = None,
        reward_weights: Any = None,
        max_joint_speed: Any = 100.0,
        max_episode_steps: int | None = DEFAULT_MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **plant: Any,
    ) -> None:
        n = self.num_envs = check_positive_int("num_envs", num_envs)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.torque_limit = check_positive("torque_limit", torque_limit)
        self._substeps_setting = check_substeps(substeps)
        self.dt = check_positive("dt", dt)
        self.max_episode_steps = check_max_episode_steps(max_episode_steps)
        self.render_mode = check_render_mode(render_mode, self.metadata)

        # ---- per-env defaults (what a reset without options uses, autoresets included)
        plants = default_plants(check_plant_keywords(plant, "TwoLinkWallVectorEnv.__init__"), n)
        self._plant_values, self._default_plant = plants
        tasks = default_tasks(case, task, n)
        self._default_tasks, self._default_task_rows, self._default_has_task = tasks
        self._default_substeps = row_substeps(self._substeps_setting, self._default_plant, self.dt)
        self._default_q0 = per_env_pairs("q0", q0, n)
        self._default_dq0 = per_env_pairs("dq0", dq0, n)
        self._max_speed = default_speeds(max_joint_speed, n)
        self._randomization, self._randomized = default_randomization(randomization, n)
        self._weights = default_weights(reward_weights, n)

        # ---- spaces
        self.single_action_space = spaces.Box(
            -self.torque_limit, self.torque_limit, shape=(2,), dtype=np.float64
        )
        self.action_space = batch_space(self.single_action_space, n)
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64
        )
        self.observation_space = batch_space(self.single_observation_space, n)
        self._allocate_rows(n)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._needs_reset = True
        self._renderer = None

    def _allocate_rows(self, n: int) -> None:
        """Per-env state, preallocated (a step allocates only what it returns), and the kernels'
        entries for its bundles' types."""
        self._states = np.zeros((n, 4))
        self._plant = self._default_plant.copy()
        self._substeps = self._default_substeps.copy()
        self._ever_reset = np.zeros(n, dtype=np.bool_)  # rows that were never reset can't step
        self._all_reset = False
        self._tasks = self._default_tasks.copy()
        self._task_rows = self._default_task_rows.copy()
        self._has_task = self._default_has_task.copy()
        self._python_task_rows = np.flatnonzero(~self._has_task)
        self._no_task = np.empty(0)
        self._ref = np.zeros((n, 10))
        self._obs = np.zeros((n, OBS_DIM))
        self._aux = np.zeros((n, N_AUX))
        self._step_index = np.zeros(n, dtype=np.int64)
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._status = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._active = np.ones(n, dtype=np.bool_)
        # Noise blocks: allocated when a sub-env first has force_noise_std > 0 (the kernels read
        # them only for such rows, so a dummy stands in until then).
        self._noise = NoiseBlocks(n)
        # Generators are made on first use from the stored seed: seeding 16384 of them would cost
        # ~0.1 s per reset(seed=...) although most configurations never draw.
        self._model = VectorModel(
            self.dt,
            self.torque_limit,
            self.max_episode_steps or 0,
            termination_reward(self.dt),
            self._no_task,
        )
        self._arm = self._arm_batch()
        self._outputs = StepOutputs(
            self._elapsed, self._rewards, self._terminated, self._truncated, self._status
        )
        # The kernels' entries for these bundles' types: no per-step type dispatch (jit_cache).
        bundles = (self._model, self._arm, self._outputs, np.zeros((n, 2)), self._active)
        self._step_rows = entry_point(step_rows, 0, n, *bundles)
        self._step_parallel = entry_point(step_parallel, 1, *bundles)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        return self._reset(seed, options, check_all=True)

    def _reset(
        self, seed: int | list[int | None] | None, options: dict[str, Any] | None, check_all: bool
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """``reset``; ``check_all=False`` checks only the reset rows' options (``reset_rows``)."""
        n = self.num_envs
        seeds = seed_list(seed, n)
        options = check_mapping("options", options)
        mask = options.pop("reset_mask", None)
        rows = reset_mask_rows(mask, n)
        check_reset_options(options)
        per_env = {k: per_env_values(k, v, n) for k, v in options.items()}
        if options:
            # A reset that raises must change nothing: check the options before seeds and noise
            # are touched (randomized draws come from validated ranges and cannot fail). Every
            # row's values are checked, also those of rows a reset_mask leaves out: a bad value
            # is a bad call, whichever rows it resets (unless a composing env says that those
            # rows hold placeholders: ``reset_rows``).
            checked = np.arange(n) if check_all else rows
            self._build_rows(checked, options, per_env, randomize=False)

        for i in rows:
            if seeds[i] is not None:
                self._rngs[i] = None
                self._seeds[i] = seeds[i]
                self._noise.chunk_drawn[i] = 0  # a new generator: nothing left to discard
        try:
            self._reset_rows(rows, options, per_env)
        except BaseException:
            self._needs_reset = True  # some rows may be half reset
            raise
        self._needs_reset = False
        self._ever_reset[rows] = True
        self._all_reset = bool(self._ever_reset.all())
        self._terminated[rows] = False
        self._truncated[rows] = False
        self._autoreset[rows] = False
        return self._obs.copy(), self._info(None if mask is None else mask)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("Cannot call step() before calling reset()")
        if not self._all_reset:
            never = np.flatnonzero(~self._ever_reset).tolist()
            raise error.ResetNeeded(
                f"sub-envs {never} were never reset (a reset_mask left them out): reset them "
                "before step()"
            )
        n = self.num_envs
        actions = check_real_array("actions", actions)
        if actions.shape != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2), got shape {actions.shape}")
        resetting = self._autoreset
        any_resetting = bool(resetting.any())
        if any_resetting and self.autoreset_mode != AutoresetMode.NEXT_STEP:
            # SAME_STEP never leaves a finished row; DISABLED leaves it to the user.
            refuse_finished_rows(resetting)
        active = ~resetting if any_resetting else self._active
        check_finite_actions(actions, active)
        if self._noise.allocated:
            self._noise.refill(active, self._plant[:, P_NOISE], self._rng)
        if self._python_task_rows.size:
            for i in self._python_task_rows:
                if active[i]:
                    # t + dt, rounded as the single env rounds it
                    self._write_reference(i, float(self._step_index[i] * self.dt) + self.dt)
        # The entry points take exactly the types they were made for: C-ordered actions.
        bundles = (self._model, self._arm, self._outputs, np.ascontiguousarray(actions), active)
        if n >= PARALLEL_MIN_ENVS:
            self._step_parallel(min(n, get_num_threads()), *bundles)
        else:
            self._step_rows(0, n, *bundles)
        if any_resetting:
            self._reset_rows(np.flatnonzero(resetting), {}, {})
        np.logical_or(self._terminated, self._truncated, out=self._autoreset)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and self._autoreset.any():
            return self._same_step_autoreset()
        return (
            self._obs.copy(),
            self._rewards.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            self._info(None, self._status),
        )

    def _same_step_autoreset(
        self,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """SAME_STEP: reset the rows that just finished, within this step, as ``SyncVectorEnv``
        does: their last observation and step info go to ``final_obs`` / ``final_info``, the
        returned observation and info are the new episode's."""
        done = self._autoreset.copy()
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(done):
            final_obs[i] = self._obs[i].copy()
        final_info = self._info(done, np.where(done, self._status, STATUS_OK))
        self._reset_rows(np.flatnonzero(done), {}, {})
        self._autoreset[:] = False
        info = self._info(None, np.where(done, STATUS_OK, self._status))
        info.update(final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done)
        return (
            self._obs.copy(),
            self._rewards.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            info,
        )

    def render(self) -> tuple[np.ndarray | None, ...] | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render() without a render_mode; "
                'e.g. gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=4,'
                ' render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            from forcetrack.envs.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.render_mode, self.metadata["render_fps"])
        return tuple(
            self._renderer.draw(self._obs[i], PlantParams.from_array(self._plant[i]))
            for i in range(self.num_envs)
        )

    def close_extras(self, **kwargs: Any) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ helpers
    def _arm_batch(self) -> ArmBatch:
        return ArmBatch(
            state=self._states, step_index=self._step_index, plant=self._plant,
            max_speed=self._max_speed, task=self._task_rows, has_task=self._has_task,
            noise=self._noise.buffer, noise_index=self._noise.index, weights=self._weights,
            ref=self._ref, obs=self._obs, aux=self._aux, substeps=self._substeps,
        )  # fmt: skip

    def _default_values(self, i: int) -> dict[str, Any]:
        return {k: v[i] for k, v in self._plant_values.items()}

    def _rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, self._seeds[i] = seeding.np_random(self._seeds[i])
            self._rngs[i] = rng
        return rng

    def _write_reference(self, i: int, t: float) -> None:
        """Python tasks only: the reference of sub-env ``i`` at ``t`` into its kernel buffer."""
        for k, part in enumerate(self._tasks[i].reference(t)):
            self._ref[i, 2 * k : 2 * k + 2] = part

    def _reset_rows(
        self, rows: np.ndarray, options: dict[str, Any], per_env: dict[str, list[Any] | None]
    ) -> None:
        """Start a new episode in ``rows``: the single env's ``reset`` after its seeding."""
        self._noise.discard_rows(rows, self._rng)
        randomized = self._randomized[rows]
        if options or randomized.any():
            fast = rows[~randomized] if not options else rows[:0]
            slow = rows[randomized] if not options else rows
        else:
            fast, slow = rows, rows[:0]
        if fast.size:
            # No options and no randomization: the constructor's rows, copied in bulk.
            self._plant[fast] = self._default_plant[fast]
            self._substeps[fast] = self._default_substeps[fast]
            self._tasks[fast] = self._default_tasks[fast]
            self._task_rows[fast] = self._default_task_rows[fast]
            self._has_task[fast] = self._default_has_task[fast]
            self._states[fast, :2] = self._default_q0[fast]
            self._states[fast, 2:] = self._default_dq0[fast]
        if slow.size:
            self._reset_slow(slow, options, per_env)
        self._python_task_rows = np.flatnonzero(~self._has_task)
        self._step_index[rows] = 0
        self._elapsed[rows] = 0

        noisy = rows[self._plant[rows, P_NOISE] != 0.0]
        if noisy.size:
            if self._noise.allocate():
                self._arm = self._arm_batch()  # same types: the step's entry point still fits
            for i in noisy:
                self._noise.draw(i, self._plant[i, P_NOISE], self._rng(i))
        for i in rows[~self._has_task[rows]]:
            self._write_reference(i, 0.0)
        reset_kernel(rows, self._arm)
        finite = np.isfinite(self._obs[rows]).all(axis=1) & np.isfinite(self._aux[rows, A_REWARD])
        if not finite.all():
            i = int(rows[np.flatnonzero(~finite)[0]])
            try:
                check_initial_outputs(self._obs[i], float(self._aux[i, A_REWARD]))
            except ValueError as problem:
                raise ValueError(f"sub-env {i}: {problem}") from None

    def _reset_slow(
        self, rows: np.ndarray, options: dict[str, Any], per_env: dict[str, list[Any] | None]
    ) -> None:
        """Options or randomization: the single env's reset logic, row by row."""
        # Everything is validated before a row is written, so a bad option leaves the state alone.
        plants, tasks, starts = self._build_rows(rows, options, per_env, randomize=True)
        for i, plant, task, start in zip(rows, plants, tasks, starts, strict=True):
            plant.to_array(self._plant[i])
            self._substeps[i] = resolve_substeps(self._substeps_setting, plant, self.dt)
            self._tasks[i] = task
            self._states[i] = start
        write_task_rows(rows, tasks, self._task_rows, self._has_task)

    def _build_rows(
        self,
        rows: np.ndarray,
        options: dict[str, Any],
        per_env: dict[str, list[Any] | None],
        randomize: bool,
    ) -> tuple[list[PlantParams], list[Task], list[np.ndarray]]:
        """Each row's validated plant, task and start; writes nothing (draws only if randomize)."""
        plants, tasks, starts = [], [], []
        for i in rows:
            opts = {k: (v if per_env[k] is None else per_env[k][i]) for k, v in options.items()}
            values = self._default_values(i)
            config = self._randomization[i]
            if config is not None and randomize:
                values.update(config.sample(self._rng(i)))
            values.update({k: v for k, v in opts.items() if k in PLANT_KEYS})
            plant = build_plant(values)
            resolve_substeps(self._substeps_setting, plant, self.dt)  # refuses impossible walls
            plants.append(plant)
            tasks.append(episode_task(opts, self._default_tasks[i]))
            q0 = check_vector("q0", opts.get("q0", self._default_q0[i]))
            dq0 = check_vector("dq0", opts.get("dq0", self._default_dq0[i]))
            starts.append(np.concatenate((q0, dq0)))
        return plants, tasks, starts

    def _info(self, mask: np.ndarray | None, status: np.ndarray | None = None) -> dict[str, Any]:
        """The info dict ``SyncVectorEnv`` would build from the sub-envs' infos (``batch_info``)."""
        return batch_info(self._aux, self._step_index * self.dt, mask, status)
