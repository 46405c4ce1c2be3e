"""``forcetrack/TwoLinkWallResidual-v0``: residual RL of ANNPFTIC's outer-loop gains on
``forcetrack/TwoLinkWall-v0``."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from forcetrack.envs.checks import (
    check_non_negative,
    check_positive,
    check_positive_int,
    check_range,
    dataclass_from,
)
from forcetrack.envs.config import RandomizationConfig
from forcetrack.envs.episode import check_randomization
from forcetrack.envs.failure import DIVERGED, FAILURE_NAMES
from forcetrack.envs.info import step_info
from forcetrack.envs.jit_cache import KernelEntries, entry_point
from forcetrack.envs.seeds import single_seed
from forcetrack.envs.simulation import STATUS_OK, TERMINATION_REASONS
from forcetrack.envs.task import SinusoidalTask
from forcetrack.envs.two_link_wall import FRAME_MODES, TwoLinkWallEnv
from forcetrack.policies.config import ControllerConfig
from forcetrack.policies.residual.action import (
    DEFAULT_ACTION,
    ResidualActionConfig,
    parse_residual_actions,
)
from forcetrack.policies.residual.controller import (
    AGENT_SCOPES,
    DEFAULT_AGENT_PERIOD,
    DEFAULT_END_ON_RELEASE,
    DEFAULT_SCOPE,
    ResidualController,
)
from forcetrack.policies.residual.kernel import (
    RUNNING,
    TRUNCATED,
    ResidualModel,
    advance_row,
    allocate_episodes,
)
from forcetrack.policies.residual.observation import (
    OBS_CLIP,
    check_error_window,
    derivative_lag_gain,
    observation_fields,
)
from forcetrack.policies.residual.surfaces import check_episode_sampler, episode_generator

# The walls a residual agent is trained on by default, and the suite's ``randomized`` scenario
# (``train.scenarios.RANDOMIZED`` is this one): stiffness log-uniform over 500…20000 N/m,
# position 1 m ± 2 cm. A training distribution, so not the plant's (``envs``); defined with the
# env that defaults to it, the lowest layer that needs it (``train`` imports it from here).
SUITE_RANDOMIZATION = RandomizationConfig(
    wall_stiffness=(500.0, 20000.0), wall_position=(0.98, 1.02)
)
DEFAULT_RANDOMIZATION = "suite"  # ``SUITE_RANDOMIZATION``, the suite's ranges


@dataclass(frozen=True)
class ResidualEnvSettings:
    """The residual env's own options (validated once), shared by the single and the vector env.

    See ``TwoLinkWallResidualEnv``'s Arguments for their meaning; everything else a residual env
    is given goes to the plant.
    """

    agent_period: int = DEFAULT_AGENT_PERIOD
    scope: str = DEFAULT_SCOPE
    end_on_release: bool = DEFAULT_END_ON_RELEASE
    action_config: ResidualActionConfig = DEFAULT_ACTION
    episode_time: float = 10.0
    force_margin: float = 50.0
    failure_penalty: float = 100.0
    force_weight: float = 1.0
    force_scale: float = 0.1
    y_weight: float = 0.2
    y_scale: float = 1e-3
    action_rate_weight: float = 0.5
    cost_cap: float = 7.0
    force_mean_range: tuple[float, float] | None = None
    force_amplitude_range: tuple[float, float] | None = None
    episode_sampler: Any = None
    error_window: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "error_window", check_error_window(self.error_window))
        set_(self, "episode_sampler", check_episode_sampler(self.episode_sampler))
        set_(self, "agent_period", check_positive_int("agent_period", self.agent_period))
        if self.scope not in AGENT_SCOPES:
            raise ValueError(f"scope must be one of {AGENT_SCOPES}, got {self.scope!r}")
        if not isinstance(self.end_on_release, (bool, np.bool_)):
            raise ValueError(f"end_on_release must be a bool, got {self.end_on_release!r}")
        set_(self, "end_on_release", bool(self.end_on_release))
        action = dataclass_from(ResidualActionConfig, "action_config", self.action_config)
        set_(self, "action_config", action)  # a mapping of its fields too (JSON specs, YAML)
        if not isinstance(self.action_config, ResidualActionConfig):
            raise ValueError(
                f"action_config must be a ResidualActionConfig, got {self.action_config!r}"
            )
        for name in ("episode_time", "force_margin", "force_scale", "y_scale", "cost_cap"):
            set_(self, name, check_positive(name, getattr(self, name)))
        for name in ("failure_penalty", "force_weight", "y_weight", "action_rate_weight"):
            set_(self, name, check_non_negative(name, getattr(self, name)))
        set_(self, "force_mean_range", check_range("force_mean_range", self.force_mean_range))
        amplitude = check_range("force_amplitude_range", self.force_amplitude_range)
        set_(self, "force_amplitude_range", amplitude)
        if self.force_mean_range is not None and self.force_mean_range[0] <= 0.0:
            raise ValueError(
                f"force_mean_range must be positive (a pushing force), got {self.force_mean_range}"
            )
        if amplitude is not None and amplitude[0] < 0.0:
            raise ValueError(f"force_amplitude_range must be >= 0, got {amplitude}")

    def failure_reward(self, agent_steps_left: Any) -> Any:
        """−[P + c·(w_F + w_y)·n_left] of a failure (a float, or an array of them).

        n_left agent steps at the worst capped cost: ending early is never cheaper than any
        continuation.
        """
        return -(
            self.failure_penalty
            + self.cost_cap * (self.force_weight + self.y_weight) * agent_steps_left
        )

    def agent_step_fps(self, dt: float) -> float:
        """Frames per simulated second when one frame is drawn per agent step (``render()``
        after each step, as video recorders call it): 1/(agent_period·dt), 50 at the defaults."""
        return 1.0 / (self.agent_period * dt)

    def kernel_model(
        self, dt: float, torque_limit: float, assumed_wall: float, step_by_step: bool = False
    ) -> ResidualModel:
        """The kernel's constants (``policies.residual.kernel``) for a plant of control period
        ``dt`` and a controller that assumes the wall at ``assumed_wall`` (m); ``step_by_step``:
        rows pause after every control period (a single env that draws frames)."""
        zero = np.zeros((1, self.action_config.dim))
        neutral = parse_residual_actions(zero, self.action_config)[0][0]  # a = 0
        return ResidualModel(
            agent_period=self.agent_period, horizon=round(self.episode_time / dt),
            contact_scope=self.scope == "contact", end_on_release=self.end_on_release, dt=dt,
            torque_limit=torque_limit, force_margin=self.force_margin,
            force_weight=self.force_weight, force_scale=self.force_scale,
            y_weight=self.y_weight, y_scale=self.y_scale, cost_cap=self.cost_cap,
            assumed_wall=assumed_wall, lag_gain=derivative_lag_gain(dt),
            neutral_factors=neutral, no_task=np.empty(0), step_by_step=step_by_step,
        )  # fmt: skip

    @classmethod
    def split(cls, **kwargs: Any) -> tuple[ResidualEnvSettings, dict[str, Any]]:
        """(settings, the remaining keywords for the plant) from a residual env's keywords."""
        names = {f.name for f in fields(cls)}
        own = {k: v for k, v in kwargs.items() if k in names}
        return cls(**own), {k: v for k, v in kwargs.items() if k not in names}


def resolve_randomization(
    randomization: RandomizationConfig | str | None,
) -> RandomizationConfig | None:
    """A residual env's ``randomization`` keyword as the plant's: ``"suite"`` (the default) is
    ``SUITE_RANDOMIZATION``; ``ValueError`` for anything but those three kinds."""
    if isinstance(randomization, str) and randomization == DEFAULT_RANDOMIZATION:
        return SUITE_RANDOMIZATION
    if randomization is not None and not isinstance(randomization, (RandomizationConfig, Mapping)):
        raise ValueError(
            f"randomization must be 'suite', None or a RandomizationConfig, got {randomization!r}"
        )
    return check_randomization(randomization)  # a mapping of its fields too (JSON, YAML)


def draw_task(
    rng: np.random.Generator,
    mean_range: tuple[float, float] | None,
    amplitude_range: tuple[float, float] | None,
) -> SinusoidalTask:
    """The paper's path with F_d = mean + amplitude·sin 2t drawn from ``rng`` (uniformly).

    The amplitude is capped at mean/2, so F_d stays ≥ mean/2 > 0: a profile that reaches 0 N
    would make contact loss the task.
    """
    mean, amplitude = (
        float(rng.uniform(*r)) if r is not None else d
        for r, d in zip((mean_range, amplitude_range), (50.0, 0.0), strict=True)
    )
    return SinusoidalTask(force_mean=mean, force_amplitude=min(amplitude, 0.5 * abs(mean)))


class TwoLinkWallResidualEnv(KernelEntries, gym.Env):
    """
    ## Description

    ``forcetrack/TwoLinkWall-v0`` with the paper's ANNPFTIC controller inside: the classical
    controller
    computes every 1 kHz torque, and the agent, acting every ``agent_period`` inner steps
    (default 20, i.e. 50 Hz), only rescales the gains (B, K, K_p, K_i, K_d) of its PID-like
    impedance outer loop (and optionally offsets the force setpoint). The agent can thus adapt
    where the fixed gains are wrong — an unknown wall stiffness, a shifted wall — while the
    classical loop keeps the arm safe. The wall is domain-randomized by default (stiffness
    log-uniform in [500, 20000] N/m, position 1 ± 0.02 m: the suite's ``randomized`` ranges).

    The machinery (action parsing, observation, agent schedule) is
    ``policies.residual.controller.ResidualController``, shared with ``ResidualANNPFTICPolicy``
    (``policies.residual.agent``), which runs a trained agent on the plain env for evaluation.

    ## Action Space

    ``Box(-1, 1, (k,), float32)``, k = 5 (or 6 with ``force_offset_limit`` > 0), parsed by
    ``policies.residual.action.parse_residual_action``: gain factor g_i = r_i^{a_i} for
    (B, K, K_p, K_i, K_d), with r_i = ``up[i]`` for a_i ≥ 0 and ``down[i]`` for a_i < 0, so
    g_i ∈ [1/down_i, up_i] = B [1, 2], K [1/4, 2], K_p [1/4, 1.5], K_i [1/4, 400], K_d [1/2, 1]
    by default (every corner checked stable, see ``policies.residual.action``); the optional
    sixth entry is a force-setpoint offset ``force_offset_limit·a_5`` N. **a = 0 is the
    base controller, bit for bit**: the factors of ``action_config.center`` (1: plain ANNPFTIC,
    the default here; ``forcetrack train`` centres them on ``annpftic-tuned``'s). Entries outside
    [−1, 1] are clipped; a wrong shape or a non-finite entry raises ``ValueError``. The factors
    hold until the next agent step.

    ## Observation Space

    ``Box(-10, 10, (13 + k,), float32)``, fixed physical normalizations
    (``policies.residual.observation.OBS_FIELDS``; slog(v, s) = sign(v)·ln(1 + |v|/s)):

    | index | field                  | meaning                                              |
    |-------|------------------------|------------------------------------------------------|
    | 0     | `force_error`          | slog(F_d − F, 0.1 N)/7 (measured F), 0 out of contact |
    | 1     | `force_error_rate`     | slog(its dirty derivative at 50 rad/s, 1 N/s)/7       |
    | 2     | `force_error_integral` | slog(∫(F_d − F)dt since engagement, 0.01 N·s)/7       |
    | 3     | `in_contact`           | 1 while the controller is in contact mode             |
    | 4     | `force`                | measured F_x / 50 N                                   |
    | 5     | `penetration`          | (x − x̂_e)/5 cm, x̂_e: x at engagement (else 1 m)      |
    | 6     | `velocity_x`           | ẋ (dirty derivative of x at 50 rad/s) / 0.5 m/s       |
    | 7     | `error_y`              | (y − y_d) / 1 mm                                      |
    | 8     | `stiffness_estimate`   | log10(K̂_e/2000), K̂_e = ΔF/Δx since engagement        |
    | 9     | `path_depth`           | (x_d − 1 m)/10 cm (> 0: path inside the assumed wall) |
    | 10    | `path_velocity`        | ẋ_d / 0.7 m/s (with 9: time to the path's release)    |
    | 11    | `force_des`            | F_d / 50 N                                            |
    | 12    | `time_in_contact`      | min(t − t_engage, 3 s)/3 s                            |
    | 13…   | `prev_action_i`        | the previous action (the factors in force are r^a)    |

    With ``error_window`` W > 0 (memory; 0 by default), ``force_error_lag_1…W`` and
    ``error_y_lag_1…W`` (fields 0 and 7 as they were 1…W agent steps ago, 0 before the episode)
    come between ``time_in_contact`` and the previous action: (13 + 2W + k,).

    Only what the controller measures is used (measured force and position, the reference); the
    current gain factors are a function of the previous action, so they are not repeated.

    ## Rewards

    Per agent step, averaged over its inner steps (only steps in contact mode contribute the
    tracking terms; c = 7 caps each per-step cost):

        r = −w_F·mean[min(ln(1 + |F_x − F_d|/s_F), c)]        (true force, in contact mode)
            −w_y·mean[min(ln(1 + |y − y_d|/s_y), c)]           (in contact mode)
            −w_Δ·mean_i (a_i − a_prev,i)²
            −[P + c·(w_F + w_y)·n_left]                         (on a failure, which terminates)

    Defaults: w_F = 1, s_F = 0.1 N, w_y = 0.2, s_y = 1 mm, w_Δ = 0.5, P = 100; n_left is the
    number of agent steps left in the episode, so ending early is never cheaper than any
    continuation. The logarithm resolves 0.02 N and 3 N errors alike (the RMS errors of ANNPFTIC
    on the nominal and on a soft wall). Failures are the failure monitor's (``envs.failure``, the
    one ``train.metrics`` scores runs with): the inner env terminates (``"diverged:<reason>"``);
    the contact force exceeds F_d + ``force_margin`` (``"force_limit"``, a stop the evaluation
    does not have); contact is lost for more than 10 ms in total inside the contact window (from
    the first true contact until the path leaves the wall) after its first 0.1 s
    (``"lost_contact"``); a torque is clipped at the limit (``"torque_saturated"``). ``info`` has
    ``reward_force``, ``reward_y``, ``reward_action_rate`` and ``reward_failure``.

    ## Starting State

    The inner env's (q(0) = (π/2, π/3), q̇(0) = 0) with the wall drawn from ``randomization``
    by the inner env's ``np_random``: ``reset(seed=s)`` seeds it, so the same seed gives the same
    wall as ``forcetrack/TwoLinkWall-v0`` with the same randomization. With ``scope="contact"``
    reset first
    runs the inner loop (a = 0) until the controller engages contact.

    ## Episode End

    - Truncation: when the inner env reaches ``episode_time`` (10 s = 10,000 inner steps; 500
      agent steps with ``scope="always"``), or at contact release if ``end_on_release``.
    - Termination: on a failure (see Rewards), with ``info["failure_reason"]``.

    ## Arguments

    ```python
    gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", agent_period=20,
             scope="contact", action_config=ResidualActionConfig(), randomization="suite",
             end_on_release=True)
    ```

    - ``agent_period``: inner 1 ms steps per agent step (20).
    - ``scope``: ``"always"`` (the agent acts at every agent step) or ``"contact"`` (only while
      the controller is in contact mode, the only time the outer-loop gains act; elsewhere a = 0
      is applied and those steps are run inside ``reset``/``step`` without the agent).
    - ``end_on_release``: truncate once the controller releases contact (nothing the agent does
      matters afterwards; saves a third of the simulation in training).
    - ``action_config``: a ``ResidualActionConfig`` (bounds, optional force offset).
    - ``randomization``: ``"suite"`` (default), a ``RandomizationConfig`` or ``None``.
    - ``episode_time`` (s): 10.
    - ``force_margin`` (N): 50; ``failure_penalty`` P: 100; ``force_weight``, ``force_scale``,
      ``y_weight``, ``y_scale``, ``action_rate_weight``: the reward's w_F, s_F, w_y, s_y, w_Δ.
    - ``force_mean_range``, ``force_amplitude_range`` (N): if given, each episode's task is the
      paper's path with F_d = mean + amplitude·sin 2t drawn uniformly from them, the amplitude
      capped at mean/2 (unless ``reset(options=...)`` names a ``task`` or ``case``); off by
      default (Case 1).
    - ``episode_sampler``: None (default) or an object with ``sample(rng) -> reset options``
      that set the same keys every draw (``policies.residual.surfaces.SurfaceSampler``, or its
      ``to_dict`` record): every episode, the initial reset's and each later one, starts from a
      draw, under the ``reset(options=...)`` given; the generator is the sampler's own
      (``surfaces.episode_generator`` of the reset seed), so the vector env's row with the same
      seed draws the same episodes. A draw with ``case`` or ``task`` sets the force task.
    - ``error_window``: agent steps of force/y-error memory in the observation (0, at most 16).
    - ``controller_config``: ANNPFTIC's ``ControllerConfig`` (§5's by default).
    - ``render_mode``: passed to the inner env (``render()`` is its rendering).
    - any other keyword (``case``, ``task``, ``wall_stiffness``, ``friction``, …) goes to the inner
      ``TwoLinkWallEnv``; ``reset(options=...)`` is forwarded to it as well.

    ## Version History

    - v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = TwoLinkWallEnv.metadata

    def __init__(
        self,
        *,
        randomization: RandomizationConfig | str | None = DEFAULT_RANDOMIZATION,
        controller_config: ControllerConfig | None = None,
        **kwargs: Any,
    ) -> None:
        # The residual options (``ResidualEnvSettings``'s fields, defined and validated there
        # only); every other keyword goes to the plant.
        settings, inner_kwargs = ResidualEnvSettings.split(**kwargs)
        self.settings = settings
        randomization = resolve_randomization(randomization)
        self.inner = TwoLinkWallEnv(randomization=randomization, **inner_kwargs)
        self.render_mode = self.inner.render_mode
        self.core = ResidualController(
            settings.agent_period, settings.action_config, settings.scope, controller_config,
            settings.error_window,
        )  # fmt: skip
        self.agent_period = settings.agent_period
        self.scope = settings.scope
        self.horizon = round(settings.episode_time / self.inner.dt)

        k = self.core.action_dim
        self.action_space = spaces.Box(-1.0, 1.0, shape=(k,), dtype=np.float32)
        self.observation_space = spaces.Box(
            -OBS_CLIP, OBS_CLIP, shape=(self.core.observation_dim,), dtype=np.float32
        )
        self.observation_fields = observation_fields(k, settings.error_window)
        # The schedule runs on the vector env's kernel (``policies.residual.kernel``) over a
        # one-row batch: the plant's buffers (``TwoLinkWallEnv.arm_batch``), the controller's
        # and the features' records, and the episode's bookkeeping (costs, the failure monitor's
        # window, the outcome), whose previous action is the controller's.
        config = self.core.controller.config
        # In the drawing modes the plant draws a frame every 40th step: the kernel pauses after
        # each step for it (slow, as drawing is).
        self._frames = self.render_mode in FRAME_MODES
        # render_fps, exact so that recorded videos play in real time: in rgb_array mode a frame
        # per render() call, one per agent step; the drawing modes keep the plant's own rate.
        fps = self.inner.metadata["render_fps"] if self._frames else None
        fps = fps or settings.agent_step_fps(self.inner.dt)
        self.metadata = {**self.metadata, "render_fps": fps}
        self._model = settings.kernel_model(
            self.inner.dt, self.inner.torque_limit, config.environment.position, self._frames
        )
        self._episode = allocate_episodes(1, k)
        self.core.prev_action = self._episode.prev_action[0]
        # The kernel's entry for these records' types: no per-call typing of six NamedTuples.
        controller = self.core.controller
        self._advance = entry_point(
            advance_row, 0, self._model, controller.model, self.inner.arm_batch(),
            controller.data, self.core.builder.state, self._episode,
        )  # fmt: skip
        self._pending: tuple[bool, bool, str | None] | None = None
        self._needs_reset = True
        self._sampler_rng: np.random.Generator | None = None  # the episode sampler's draws

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = single_seed(seed)  # the vector env's rule (np.int64 yes, True no)
        generator = (self._np_random, copy.deepcopy(self._np_random), self._np_random_seed)
        sampler_state = copy.deepcopy(self._sampler_rng)
        try:
            super().reset(seed=seed)
            options = self._draw_task(self._draw_episode(seed, options))
            obs, _ = self.inner.reset(seed=seed, options=options)
        except BaseException:  # a reset that raises changes nothing: not even the generators
            self._np_random, self._np_random_seed = generator[0], generator[2]
            if generator[0] is not None:
                generator[0].bit_generator.state = generator[1].bit_generator.state
            self._sampler_rng = sampler_state
            raise
        self.core.reset(obs)
        for field in self._episode:
            field[:] = 0  # as the vector env's reset of a row
        self._pending = None
        self._needs_reset = False
        if self.scope == "contact":
            # Run the classical loop (a = 0) until the agent has something to do.
            terminated, truncated, reason = self._run()
            if terminated or truncated:
                self._pending = terminated, truncated, reason
        return self.core.features(), self._info(0.0, 0.0, None)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        prev = self.core.prev_action.astype(np.float64)
        self.core.apply_action(action)  # validates (ValueError) and clips
        rate = float(np.mean((self.core.prev_action - prev) ** 2))
        ep = self._episode
        ep.reward_force[0] = ep.reward_y[0] = 0.0
        if self._pending is not None:  # the episode ended while reset() skipped ahead
            terminated, truncated, reason = self._pending
        else:
            terminated, truncated, reason = self._run()
        failure = 0.0
        if terminated:
            left = max(0, self.horizon - self.core.steps) / self.agent_period
            failure = self.settings.failure_reward(left)
        reward_rate = -self.settings.action_rate_weight * rate
        reward = float(ep.reward_force[0]) + float(ep.reward_y[0]) + reward_rate + failure
        if terminated or truncated:
            self._needs_reset = True
        info = self._info(reward_rate, failure, reason)
        return self.core.features(), float(reward), terminated, truncated, info

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        # A copy turns the view into an array of its own: the previous action is the episode's
        # record again, which the kernel clears with a = 0.
        self.core.prev_action = self._episode.prev_action[0]

    @property
    def plant_observation(self) -> np.ndarray:
        """A copy of the plant's last observation (19,): what the controller saw last."""
        return self.inner.arm_batch().obs[0].copy()

    def render(self) -> np.ndarray | None:
        """The inner env's rendering (``render_mode`` is passed to it)."""
        return self.inner.render()

    def close(self) -> None:
        self.inner.close()

    # ------------------------------------------------------------------ internals
    def _draw_episode(
        self, seed: int | None, options: dict[str, Any] | None
    ) -> dict[str, Any] | None:
        """The episode sampler's reset options (if there is one), under the given ``options``.

        Drawn from the sampler's own generator (``surfaces.episode_generator``), re-seeded by a
        seeded reset and continued by an unseeded one, as each vector-env row's.
        """
        sampler = self.settings.episode_sampler
        if sampler is None:
            return options
        if seed is not None or self._sampler_rng is None:
            self._sampler_rng = episode_generator(seed)
        return {**sampler.sample(self._sampler_rng), **(options or {})}

    def _draw_task(self, options: dict[str, Any] | None) -> dict[str, Any] | None:
        """The paper's path with a random force profile, if asked for and no task is given.

        Drawn from this env's ``np_random`` (the inner env's draws of the wall are unchanged).
        """
        ranges = (self.settings.force_mean_range, self.settings.force_amplitude_range)
        if ranges == (None, None) or (options and ("task" in options or "case" in options)):
            return options
        task = draw_task(self.np_random, *ranges)
        return {**(options or {}), "task": task}

    def _run(self) -> tuple[bool, bool, str | None]:
        """The agent block, then (scope "contact") a = 0 blocks until contact: ``advance_row``
        on the one-row batch, resumed until it no longer pauses (a new noise chunk, a Python
        task's reference); the episode's end, if it ended."""
        inner, core, ep = self.inner, self.core, self._episode
        controller = core.controller
        while True:
            inner.write_next_reference()
            arm = inner.arm_batch()
            steps = ep.steps[0]
            self._advance(
                0, self._model, controller.model, arm, controller.data, core.builder.state, ep
            )
            inner.adopt_batch(arm)
            if self._frames and ep.steps[0] > steps:  # one period ran (step_by_step)
                inner.frame_after_step(terminated=ep.inner_status[0] != STATUS_OK)
            if not ep.paused[0]:
                break
            inner.refill_noise()
        core.steps = int(ep.steps[0])
        core.builder.adopt(arm.obs[0])
        outcome = int(ep.outcome[0])
        if outcome == TRUNCATED:
            return False, True, None
        if outcome == DIVERGED:
            return True, False, f"diverged:{TERMINATION_REASONS[int(ep.inner_status[0])]}"
        if outcome != RUNNING:
            return True, False, FAILURE_NAMES[outcome]
        return False, False, None

    def _info(self, rate: float, failure: float, reason: str | None) -> dict[str, Any]:
        inner, ep = self.inner, self._episode
        info = step_info(inner.arm_batch().aux[0], inner.time)  # the plant's, as its step gives
        if ep.inner_status[0] != STATUS_OK:
            info["termination_reason"] = TERMINATION_REASONS[int(ep.inner_status[0])]
        info.update(
            {
                "reward_force": float(ep.reward_force[0]),
                "reward_y": float(ep.reward_y[0]),
                "reward_action_rate": rate,
                "reward_failure": failure,
                "failure_reason": reason,
                "gain_factors": self.core.factors,
                "force_offset": self.core.force_offset,
                "inner_steps": self.core.steps,
                "controller_mode": self.core.mode,
            }
        )
        return info
