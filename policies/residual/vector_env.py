"""``forcetrack/TwoLinkWallResidual-v0`` as a native Gymnasium vector env: N residual envs, one
numba call."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from forcetrack.envs.checks import check_mapping
from forcetrack.envs.config import RandomizationConfig
from forcetrack.envs.failure import DIVERGED, FAILURE_NAMES
from forcetrack.envs.seeds import seed_list
from forcetrack.envs.simulation import TERMINATION_REASONS
from forcetrack.envs.vector import TwoLinkWallVectorEnv, refuse_finished_rows
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.model import (
    forget_rows,
    gain_factors,
    set_gain_factors,
    set_observer_factors,
)
from forcetrack.policies.modes import FREE
from forcetrack.policies.policy import ANNPFTICConfig, ANNPFTICPolicy
from forcetrack.policies.residual.action import (
    check_numeric_action,
    parse_observer_factors,
    parse_residual_actions,
)
from forcetrack.policies.residual.env import (
    DEFAULT_RANDOMIZATION,
    ResidualEnvSettings,
    draw_task,
    resolve_randomization,
)
from forcetrack.policies.residual.kernel import (
    RUNNING,
    TRUNCATED,
    advance_rows,
    allocate_episodes,
    apply_neutral,
    write_features_rows,
)
from forcetrack.policies.residual.observation import (
    OBS_CLIP,
    allocate_features,
    observation_dim,
    observation_fields,
    observe_row,
)
from forcetrack.policies.residual.surfaces import episode_generator


class TwoLinkWallResidualVectorEnv(VectorEnv):
    """
    ## Description

    ``num_envs`` independent copies of ``forcetrack/TwoLinkWallResidual-v0``
    (``policies.residual.env.TwoLinkWallResidualEnv``: read its docstring for the action,
    observation, reward and episode end) stepped together. One ``step`` advances every sub-env
    through its agent period — 20 control periods of arm + ANNPFTIC by default and, with
    ``scope="contact"``, the a = 0 blocks up to the next decision — in one numba call, rows
    spread over the cores (``policies.residual.kernel``). Per agent step that is ~10–40 µs of
    compiled work per row instead of ~270 µs of Python.

    Sub-env ``i`` reproduces, bit for bit,
    ``gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", **kw)``
    reset with seed ``seed_i`` and stepped with the same actions, through failures,
    truncations and autoresets, force-sensor noise and randomized walls included
    (``tests/test_residual_vector.py``).

    ```python
    envs = gym.make_vec("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
                        num_envs=64, scope="contact")
    obs, info = envs.reset(seed=0)  # seeds 0 … 63
    obs, rewards, terminated, truncated, info = envs.step(actions)  # actions: (64, 5) in [-1, 1]
    ```

    ## Spaces

    ``single_observation_space`` and ``single_action_space`` are the single env's (float32);
    ``observation_space``/``action_space`` their batches.

    ## Episode End and Autoreset

    As the single env per row. ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default, as
    ``SyncVectorEnv``: the step after a sub-env's episode ended resets it, ignores its action and
    returns reward 0), ``AutoresetMode.SAME_STEP`` (the finished sub-env is reset within the
    step; its last observation and info are in ``info["final_obs"]`` and ``info["final_info"]``,
    as ``SyncVectorEnv`` does — what ``train.rl.sb3_vec_env`` uses for SB3) or
    ``AutoresetMode.DISABLED`` (nothing resets by itself: ``reset(options={"reset_mask": m})``
    resets the rows in ``m`` only, and stepping a finished sub-env before that raises
    ``envs.vector.AutoresetDisabledError``, a ``ResetNeeded`` and ``AssertionError`` as
    ``SyncVectorEnv``'s assert; the refused step changes nothing).

    ## Arguments

    ```python
    gym.make_vec(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", num_envs=N,
        autoreset_mode=..., **kwargs
    )
    ```

    Every keyword of the single env (``agent_period``, ``scope``, ``end_on_release``,
    ``action_config``, ``randomization``, ``episode_time``, the reward weights,
    ``force_mean_range``, ``force_amplitude_range``, ``controller_config``), shared by all
    sub-envs, and every keyword of the plain ``forcetrack/TwoLinkWall-v0`` vector env, each shared
    or one
    value per sub-env (``wall_stiffness=[...]``, ``case``, ``force_noise_std``, …; see
    ``envs.vector.TwoLinkWallVectorEnv``). Tasks must be ``SinusoidalTask`` (or ``case``): a
    ``CallableTask`` needs Python at every 1 ms step, use the single env for it.

    ``reset(seed=..., options=...)``: as ``TwoLinkWallVectorEnv`` (an int seed gives sub-env
    ``i`` seed ``s + i``; options shared or per sub-env; ``options["reset_mask"]``).

    ``info`` (reset and step): the single env's keys as arrays with their ``"_key"`` masks:
    the plant's (``time``, ``contact_force``, …), ``reward_force``, ``reward_y``,
    ``reward_action_rate``, ``reward_failure``, ``gain_factors`` (n, 5), ``force_offset``,
    ``inner_steps``, ``controller_mode``, and ``failure_reason`` (object array, ``None`` where
    none). ``termination_reason`` appears when some sub-env's plant diverged.

    ## Version History

    - v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        randomization: RandomizationConfig | str | None = DEFAULT_RANDOMIZATION,
        controller_config: ControllerConfig | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        # The residual options are ``ResidualEnvSettings``' fields (the single env's too); every
        # other keyword goes to the plant.
        settings, inner_kwargs = ResidualEnvSettings.split(**kwargs)
        self.settings = settings
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            names = [m.value for m in AutoresetMode]
            raise ValueError(
                f"autoreset_mode must be an AutoresetMode or one of {names}, got {autoreset_mode!r}"
            ) from None
        self.autoreset_mode = mode
        randomization = resolve_randomization(randomization)
        self.inner = TwoLinkWallVectorEnv(
            num_envs, randomization=randomization, max_episode_steps=None,
            render_mode=render_mode, **inner_kwargs,
        )  # fmt: skip
        # One frame set per step, one per agent step of simulated time (exact: videos in real
        # time).
        fps = settings.agent_step_fps(self.inner.dt)
        self.metadata = {**self.metadata, "autoreset_mode": mode, "render_fps": fps}
        n = self.num_envs = self.inner.num_envs
        self.render_mode = render_mode
        self.horizon = round(settings.episode_time / self.inner.dt)
        if controller_config is not None and not isinstance(controller_config, ControllerConfig):
            raise ValueError(
                f"controller_config must be a ControllerConfig, got {controller_config!r}"
            )
        controller = ANNPFTICPolicy(controller_config or ANNPFTICConfig())
        self.controller_config = controller.config
        if self.controller_config.dt != self.inner.dt:
            raise ValueError(
                f"controller_config.dt ({self.controller_config.dt}) must equal the env's dt "
                f"({self.inner.dt})"
            )
        controller.reset(n)  # one controller row per sub-env, SB3's batch layout
        self._controllers = controller.data
        self._model = settings.kernel_model(
            self.inner.dt, self.inner.torque_limit, self.controller_config.environment.position
        )
        self._controller_model = controller.model
        self._features = allocate_features(n)
        k = settings.action_config.dim
        self._episodes = allocate_episodes(n, k)
        dim = observation_dim(k, settings.error_window)
        self._obs = np.zeros((n, dim), dtype=np.float32)
        self._rngs: list[np.random.Generator | None] = [None] * n  # force profiles
        self._sampler_rngs: list[np.random.Generator | None] = [None] * n  # episode sampler
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._needs_reset = True

        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(k,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self.single_observation_space = spaces.Box(
            -OBS_CLIP, OBS_CLIP, shape=(dim,), dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, n)
        self.observation_fields = observation_fields(k, settings.error_window)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        options = check_mapping("options", options)
        mask = options.pop("reset_mask", None)
        seeds = seed_list(seed, n)  # validated, as the plain vector env's
        rows = np.arange(n) if mask is None else None
        if mask is not None:
            rows = np.flatnonzero(np.asarray(mask, dtype=bool))  # the inner env checks it fully
        # The plant's reset validates everything and changes nothing when it raises; the force
        # profiles drawn before it are put back then, so a reset that raises changes nothing.
        saved = self._save_generators()
        try:
            inner_options = {**options, **self._draw_episodes(rows, seeds, options)}
            if mask is not None:
                inner_options["reset_mask"] = mask
            self.inner.reset(seed=seeds, options=inner_options)
        except BaseException:
            self._restore_generators(saved)
            # The inner env may have reset some rows: as the plain vector env, this env then
            # needs a reset before it steps again (never steps on with half-reset rows).
            self._needs_reset = True
            raise
        self._start_episodes(rows)
        self._needs_reset = False
        self._autoreset[rows] = False
        info = self._info(rows=rows)
        self._episodes.reward_force[rows] = 0.0
        self._episodes.reward_y[rows] = 0.0
        return self._obs.copy(), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("Cannot call step() before calling reset()")
        n, k = self.num_envs, self.settings.action_config.dim
        check_numeric_action("actions", actions)
        try:
            actions = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions must be an array of shape ({n}, {k})") from None
        if actions.shape != (n, k):
            raise ValueError(f"actions must have shape ({n}, {k}), got shape {actions.shape}")
        if self.autoreset_mode == AutoresetMode.DISABLED:
            refuse_finished_rows(self._autoreset)  # before anything changes
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        resetting = self._autoreset.copy() if next_step else np.zeros(n, dtype=np.bool_)
        stepped = np.flatnonzero(~resetting)
        ep = self._episodes
        factors, offsets = parse_residual_actions(actions[stepped], self.settings.action_config)
        prev = ep.prev_action[stepped].astype(np.float64)
        set_gain_factors(self._controllers, stepped, factors, offsets)
        observer = parse_observer_factors(actions[stepped], self.settings.action_config)
        set_observer_factors(self._controllers, stepped, observer)
        ep.prev_action[stepped] = np.clip(actions[stepped], -1.0, 1.0)
        rate = np.mean((ep.prev_action[stepped] - prev) ** 2, axis=1)
        ep.reward_force[stepped] = 0.0
        ep.reward_y[stepped] = 0.0
        self._run(stepped[ep.outcome[stepped] == RUNNING])  # the others ended during reset

        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=np.bool_)
        truncated = np.zeros(n, dtype=np.bool_)
        outcome = ep.outcome[stepped]
        terminated[stepped] = outcome > RUNNING
        truncated[stepped] = outcome == TRUNCATED
        failure = np.zeros(n)
        s = self.settings
        left = np.maximum(0, self.horizon - ep.steps[stepped]) / s.agent_period
        failure[stepped] = np.where(outcome > RUNNING, s.failure_reward(left), 0.0)
        reward_rate = np.zeros(n)
        reward_rate[stepped] = -s.action_rate_weight * rate
        rewards[stepped] = (
            ep.reward_force[stepped] + ep.reward_y[stepped] + reward_rate[stepped]
            + failure[stepped]
        )  # fmt: skip
        self._write_observations()
        info = self._info(reward_rate, failure, stepped_mask=~resetting)
        done = terminated | truncated
        if resetting.any():
            self._autoreset_rows(np.flatnonzero(resetting), info, record_final=False)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                final_obs = self._obs.copy()
                self._autoreset_rows(np.flatnonzero(done), info, record_final=True, final=final_obs)
        else:
            self._autoreset[:] = done  # NEXT_STEP resets these rows next step; DISABLED refuses
        return self._obs.copy(), rewards, terminated, truncated, info

    def render(self) -> tuple[np.ndarray | None, ...] | None:
        """The plant's frames (``render_mode="rgb_array"``), one per sub-env."""
        return self.inner.render()

    def close_extras(self, **kwargs: Any) -> None:
        self.inner.close()

    # ------------------------------------------------------------------ introspection
    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """The plant's seeds (the force-profile generators are seeded alike, as the single env)."""
        return self.inner.np_random_seed

    @property
    def gain_factors(self) -> np.ndarray:
        """The factors (B, K, K_p, K_i, K_d) in effect, (n, 5)."""
        return gain_factors(self._controllers)

    # ------------------------------------------------------------------ internals
    def _save_generators(self) -> list[list[tuple[np.random.Generator | None, Any]]]:
        return [
            [(r, None if r is None else r.bit_generator.state) for r in rngs]
            for rngs in (self._rngs, self._sampler_rngs)
        ]

    def _restore_generators(
        self, saved: list[list[tuple[np.random.Generator | None, Any]]]
    ) -> None:
        for rngs, rows in zip((self._rngs, self._sampler_rngs), saved, strict=True):
            for i, (rng, state) in enumerate(rows):
                if rng is not None:
                    rng.bit_generator.state = state
                rngs[i] = rng

    def _draw_episodes(
        self, rows: np.ndarray, seeds: list[int | None], options: dict[str, Any]
    ) -> dict[str, list[Any]]:
        """The reset options drawn for ``rows``, one list per key (the other rows get a copy of
        the first's): the episode sampler's draws and the force profiles, each from the row's
        own generator, under the given ``options`` (the single env's rules)."""
        s, n = self.settings, self.num_envs
        drawn: dict[int, dict[str, Any]] = {int(i): {} for i in rows}
        if s.episode_sampler is not None and rows.size:
            for i in rows:
                if seeds[i] is not None or self._sampler_rngs[i] is None:
                    self._sampler_rngs[i] = episode_generator(seeds[i])
                sample = s.episode_sampler.sample(self._sampler_rngs[i])
                drawn[int(i)] = {k: v for k, v in sample.items() if k not in options}
            keys = {tuple(sorted(d)) for d in drawn.values()}
            if len(keys) > 1:
                raise ValueError(
                    f"episode_sampler's draws must set the same keys each time, got {sorted(keys)}"
                )
        ranges = (s.force_mean_range, s.force_amplitude_range)
        given = set(options) | (set(drawn[int(rows[0])]) if rows.size else set())
        if ranges != (None, None) and not given & {"task", "case"}:
            for i in rows:
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
                elif self._rngs[i] is None:
                    self._rngs[i] = seeding.np_random(None)[0]
                drawn[int(i)]["task"] = draw_task(self._rngs[i], *ranges)
        if not rows.size:
            return {}
        fill = drawn[int(rows[0])]
        return {key: [drawn.get(i, fill)[key] for i in range(n)] for key in fill}

    def _start_episodes(self, rows: np.ndarray) -> None:
        """The single env's reset after its plant reset: controller, features, schedule."""
        if self.inner.python_task_rows.size:
            bad = self.inner.python_task_rows.tolist()
            self._needs_reset = True
            raise ValueError(
                f"sub-envs {bad} have a task without a numba kernel (CallableTask); the native "
                "residual vector env needs SinusoidalTask or case (use gym.make for the others)"
            )
        c, f, ep = self._controllers, self._features, self._episodes
        forget_rows(c, rows)  # as ImpedancePolicy._forget
        f[rows] = 0  # every field of the rows' feature records, as the builder's reset
        for field in ep:
            field[rows] = 0
        arm = self.inner.arm_batch()
        for i in rows:
            m = self._model
            observe_row(f, i, arm.obs[i], FREE, m.dt, m.lag_gain, m.agent_period)
        if self.settings.scope == "contact":
            for i in rows:
                apply_neutral(i, self._model, c, ep)
            self._run(rows)
        self._write_observations()

    def _run(self, rows: np.ndarray) -> None:
        """``advance_rows`` until no row is paused for a fresh noise block."""
        ep = self._episodes
        while rows.size:
            mask = np.zeros(self.num_envs, dtype=np.bool_)
            mask[rows] = True
            self.inner.refill_noise(mask)
            advance_rows(rows, self._model, self._controller_model, self.inner.arm_batch(),
                         self._controllers, self._features, ep)  # fmt: skip
            rows = rows[ep.paused[rows]]

    def _write_observations(self) -> None:
        write_features_rows(
            self._features, self.inner.arm_batch(), self._episodes, self._model, self._obs
        )

    def _autoreset_rows(
        self, rows: np.ndarray, info: dict[str, Any], record_final: bool,
        final: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Reset ``rows`` (no seed, no options) and put their reset info into ``info``."""
        if record_final:
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                final_obs[i] = final[i]
            done = np.zeros(self.num_envs, dtype=np.bool_)
            done[rows] = True
            info["final_obs"], info["_final_obs"] = final_obs, done
            info["final_info"] = {
                k: (v.copy() if isinstance(v, np.ndarray) else v)
                for k, v in info.items()
                if k not in ("final_obs", "_final_obs")
            }
            info["_final_info"] = done
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[rows] = True
        seeds: list[int | None] = [None] * self.num_envs
        # The draws' lists repeat the first row's values in the rows not reset: placeholders.
        self.inner.reset_rows(mask, self._draw_episodes(rows, seeds, {}))
        self._start_episodes(rows)
        reset_info = self._info(rows=rows)
        for key, value in reset_info.items():
            if key.startswith("_") or key not in info:
                continue
            info[key][rows] = value[rows]
        for key in ("failure_reason", "termination_reason"):
            if key in info:
                info[key][rows] = None
                info["_" + key][rows] = key == "failure_reason"
        self._episodes.reward_force[rows] = 0.0
        self._episodes.reward_y[rows] = 0.0

    def _info(
        self,
        reward_rate: np.ndarray | None = None,
        failure: np.ndarray | None = None,
        rows: np.ndarray | None = None,
        stepped_mask: np.ndarray | None = None,
    ) -> dict[str, Any]:
        """The single env's info keys as arrays (SyncVectorEnv's layout) with their masks."""
        n = self.num_envs
        ep = self._episodes
        diverged = ep.outcome == DIVERGED
        status = np.where(diverged, ep.inner_status, 0) if stepped_mask is not None else None
        masks = np.ones(n, dtype=np.bool_)
        if rows is not None and rows.size != n:
            masks = np.zeros(n, dtype=np.bool_)
            masks[rows] = True
        # The plant's keys as SyncVectorEnv lays out a masked reset: zeros where no info came.
        info = self.inner.step_info(status, None if masks.all() else masks)
        reasons = np.full(n, None, dtype=object)
        if stepped_mask is not None:
            for i in np.flatnonzero(stepped_mask & (ep.outcome > RUNNING)):
                code = int(ep.outcome[i])
                reason = FAILURE_NAMES[code]
                if code == DIVERGED:
                    reason = f"diverged:{TERMINATION_REASONS[int(ep.inner_status[i])]}"
                reasons[i] = reason
        values = {
            "reward_force": ep.reward_force.copy(),
            "reward_y": ep.reward_y.copy(),
            "reward_action_rate": reward_rate if reward_rate is not None else np.zeros(n),
            "reward_failure": failure if failure is not None else np.zeros(n),
            "failure_reason": reasons,
            "gain_factors": self.gain_factors,
            "force_offset": self._controllers.state["force_offset"].copy(),
            "inner_steps": ep.steps.copy(),
            "controller_mode": self._controllers.state["mode"].copy(),
        }
        for key, value in values.items():
            if not masks.all():
                value[~masks] = None if value.dtype == object else 0
            info[key] = value
            info["_" + key] = masks.copy()
        if "termination_reason" in info:
            info["termination_reason"] = info["termination_reason"].copy()
            info["_termination_reason"] = info["_termination_reason"].copy()
        return info
