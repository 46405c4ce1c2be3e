"""The scenario suite: named sets of env conditions every policy is scored on with shared seeds.

A scenario is data: constructor keywords for ``forcetrack/TwoLinkWall-v0`` (``env_kwargs``) plus
``reset(options=...)`` overrides (``options``). Controllers keep their own assumptions (wall at
1 m, K_e = 2000 N/m, §5's nominal arm), so every scenario that changes the true plant is a model
mismatch for them. To add one, append a ``Scenario`` to ``DEFAULT_SUITE`` (or build your own list
and pass it to ``train.evaluate.evaluate``).

``wide`` is a 100× range of unknown walls: K_e ∈ {300 … 30,000} N/m × offsets
{−2, 0, +2} cm × Case 1/2, plus σ = 0.5 N noise and F_d = 20 / 80 N on a few rows (41 scenarios).
``tuning`` is the same design on *other* walls (400 … 25,000 N/m, ±1.5 cm): ``annpftic-robust``
was tuned there only, so ``wide`` scores it on walls it was never tuned on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from forcetrack.envs import RandomizationConfig, SinusoidalTask
from forcetrack.policies.residual.env import SUITE_RANDOMIZATION

NOMINAL_WALL = 1.0
# The one definition of a sweep: a scenario placed on one of these axes by its ``sweep`` field.
SWEEP_AXES = ("wall_stiffness", "wall_offset_cm")
# §5's two cases: the sweep overview scores them apart (Case 1 also sits on the stiffness axis,
# at the assumed 2000 N/m, so the plots have their nominal point).
NOMINAL_SCENARIOS = ("nominal_case1", "nominal_case2")


@dataclass(frozen=True)
class Scenario:
    """One named condition. ``sweep``/``value`` place it on a plot axis (e.g. stiffness) and in
    the default suite's sweep overview; ``axes`` places it on several plot axes at once."""

    name: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    sweep: str | None = None
    value: float | None = None
    description: str = ""
    axes: dict[str, float] = field(default_factory=dict)
    # A stiffness change along the surface: the y range it lies in whatever the seed (m), for the
    # peak force error after it (``dynamic_metrics``); None: no change.
    change_y: tuple[float, float] | None = None

    def axis_value(self, axis: str) -> float | None:
        """Where this scenario sits on plot axis ``axis`` (None: not on it)."""
        if axis in self.axes:
            return self.axes[axis]
        return self.value if self.sweep == axis else None

    @property
    def on_sweep(self) -> bool:
        """It lies on one of the one-parameter sweeps (``SWEEP_AXES``); so does Case 1."""
        return self.sweep in SWEEP_AXES

    @property
    def noisy(self) -> bool:
        """The force sensor is noisy (such runs are scored against the noisy targets)."""
        return float(self.options.get("force_noise_std", 0.0)) > 0.0


def _stiffness(value: float) -> Scenario:
    return Scenario(
        f"stiffness_{value:g}",
        options={"wall_stiffness": value},
        sweep="wall_stiffness",
        value=value,
        description=f"true K_e = {value:g} N/m (controllers assume 2000)",
    )


def _offset(cm: float) -> Scenario:
    return Scenario(
        f"wall_offset_{cm:+g}cm",
        options={"wall_position": NOMINAL_WALL + cm / 100.0},
        sweep="wall_offset_cm",
        value=cm,
        description=f"true wall at x = {NOMINAL_WALL + cm / 100:.2f} m (controllers assume 1 m)",
    )


RANDOMIZED: RandomizationConfig = SUITE_RANDOMIZATION  # K_e 500…20000 N/m, x_e 1 m ± 2 cm

DEFAULT_SUITE: tuple[Scenario, ...] = (
    Scenario(
        "nominal_case1",
        options={"case": 1},
        sweep="wall_stiffness",
        value=2000.0,
        description="the paper's Case 1: F_d = 50 N",
    ),
    Scenario(
        "nominal_case2", options={"case": 2}, description="the paper's Case 2: 50 + 20 sin 2t N"
    ),
    *(_stiffness(k) for k in (500.0, 1000.0, 5000.0, 10000.0, 20000.0)),
    *(_offset(cm) for cm in (-2.0, -1.0, 1.0, 2.0)),
    Scenario("payload_m2_+50pct", options={"m2": 4.5}, description="m2 = 4.5 kg (+50 %)"),
    Scenario("force_noise_0.5N", options={"force_noise_std": 0.5}, description="σ = 0.5 N noise"),
    Scenario("friction_x2", options={"friction_scale": 2.0}, description="joint friction ×2"),
    Scenario("disturbance_x3", options={"disturbance_scale": 3.0}, description="disturbance ×3"),
    Scenario("force_20N", options={"task": SinusoidalTask(force_mean=20.0)}, description="20 N"),
    Scenario("force_80N", options={"task": SinusoidalTask(force_mean=80.0)}, description="80 N"),
    Scenario(
        "randomized",
        env_kwargs={"randomization": RANDOMIZED},
        description="K_e log-uniform in [500, 20000] N/m, wall offset uniform in ±2 cm",
    ),
)

# ---------------------------------------------------------------------- the wide group
# A 100× range of walls no controller is told about: every stiffness × offset × case,
# then σ = 0.5 N sensor noise and F_d = 20 / 80 N on a few of them. One table of env options.
WIDE_STIFFNESS = (300.0, 1000.0, 3000.0, 10000.0, 30000.0)
WIDE_OFFSETS_CM = (-2.0, 0.0, 2.0)
WIDE_CASES = (1, 2)
WIDE_NOISE_STD = 0.5
# (K_e, offset cm, case) of the rows repeated with σ = 0.5 N noise, and of those with F_d = 20, 80.
WIDE_NOISY = ((300.0, 0.0, 1), (3000.0, 0.0, 1), (30000.0, 0.0, 1), (1000.0, 2.0, 2),
              (10000.0, -2.0, 2))  # fmt: skip
WIDE_FORCES = ((300.0, 0.0), (3000.0, -2.0), (30000.0, 0.0))
WIDE_FORCE_LEVELS = (20.0, 80.0)

# The walls annpftic-robust was tuned on (never the wide group's values): other stiffnesses,
# ±1.5 cm, the same cases, noise and force levels. Kept here so the tuning is repeatable.
TUNING_STIFFNESS = (400.0, 1500.0, 5000.0, 15000.0, 25000.0)
TUNING_OFFSETS_CM = (-1.5, 0.0, 1.5)
TUNING_NOISY = ((400.0, 0.0, 1), (5000.0, 1.5, 2), (25000.0, 0.0, 1), (1500.0, -1.5, 2))
TUNING_FORCES = ((400.0, 1.5), (25000.0, -1.5), (5000.0, 0.0))


def wall_scenario(
    stiffness: float,
    offset_cm: float,
    case: int = 1,
    noise_std: float = 0.0,
    force_mean: float | None = None,
    prefix: str = "wide",
) -> Scenario:
    """One unknown wall: true K_e, offset from the assumed 1 m, Case 1/2 (or a constant F_d of
    ``force_mean`` N), σ of the force-sensor noise. Noisy rows carry ``_noise`` in their name.
    Only the noise-free Case 1 rows at F_d = 50 N are placed on the plots over stiffness and
    offset (the plots show the mean and the range over the rows sharing a value)."""
    options: dict[str, Any] = {
        "wall_stiffness": stiffness,
        "wall_position": NOMINAL_WALL + offset_cm / 100.0,
    }
    name = f"{prefix}_k{stiffness:g}_{offset_cm:+g}cm"
    text = f"K_e = {stiffness:g} N/m, wall at {NOMINAL_WALL + offset_cm / 100:.3f} m"
    if force_mean is None:
        options["case"] = case
        name += f"_case{case}"
        text += f", Case {case}"
    else:
        options["task"] = SinusoidalTask(force_mean=force_mean)
        name += f"_fd{force_mean:g}"
        text += f", F_d = {force_mean:g} N"
    if noise_std > 0.0:
        options["force_noise_std"] = noise_std
        name += f"_noise{noise_std:g}"
        text += f", σ = {noise_std:g} N noise"
    plotted = noise_std == 0.0 and force_mean is None and case == 1
    axes = {"wall_stiffness": stiffness, "wall_offset_cm": offset_cm} if plotted else {}
    return Scenario(name, options=options, description=text, axes=axes)


def wall_group(
    stiffness: tuple[float, ...],
    offsets_cm: tuple[float, ...],
    noisy: tuple[tuple[float, float, int], ...],
    forces: tuple[tuple[float, float], ...],
    prefix: str,
) -> tuple[Scenario, ...]:
    """Every stiffness × offset × case, then the noisy rows and the F_d = 20 / 80 N rows."""
    grid = [
        wall_scenario(k, cm, case, prefix=prefix)
        for k in stiffness
        for cm in offsets_cm
        for case in WIDE_CASES
    ]
    grid += [wall_scenario(k, cm, case, WIDE_NOISE_STD, prefix=prefix) for k, cm, case in noisy]
    grid += [
        wall_scenario(k, cm, force_mean=f, prefix=prefix)
        for k, cm in forces
        for f in WIDE_FORCE_LEVELS
    ]
    return tuple(grid)


WIDE_SUITE = wall_group(WIDE_STIFFNESS, WIDE_OFFSETS_CM, WIDE_NOISY, WIDE_FORCES, "wide")
TUNING_SUITE = wall_group(
    TUNING_STIFFNESS, TUNING_OFFSETS_CM, TUNING_NOISY, TUNING_FORCES, "tuning"
)


# ---------------------------------------------------------------------- the dynamic group
# Surfaces that change under the tool (``envs.wall``): the contact point slides from
# y ≈ +0.9 to −0.98 m at 0.5–0.7 m/s while the path is inside the wall (t ≈ 3.2–6.3 s).
# Every row is combined with a wall offset and Case 1 or 2; the seed moves what a seed can:
# where the stiffness change lies (±2 cm), the phase of the wall's motion, μ (±0.02).
DYNAMIC_CHANGES = ((2000.0, 6000.0), (6000.0, 2000.0), (1500.0, 15000.0), (15000.0, 1500.0))
DYNAMIC_WIDTHS_CM = (1.0, 5.0)  # the surface over which K_e changes (linearly)
DYNAMIC_CHANGE_Y = 0.3  # m: where the change is centred (crossed ~1 s into contact)
DYNAMIC_MOTIONS = ((0.001, 0.2), (0.001, 2.0), (0.005, 0.2), (0.005, 2.0))  # (A m, f Hz)
DYNAMIC_MOTION_STIFFNESS = 5000.0
DYNAMIC_FRICTION = (0.1, 0.3, 0.5)
DYNAMIC_FRICTION_STIFFNESS = 3000.0
DYNAMIC_OFFSETS_CM = (-1.5, 1.5)
# The rows the successor was tuned on (never the values above, each at least a tolerance away:
# ratios 2.5×/8× vs 3×/10×, widths 2/4 vs 1/5 cm, centre y 0.1 vs 0.3, A 2/4 vs 1/5 mm,
# f 0.5/1.2 vs 0.2/2 Hz, μ 0.2/0.4 vs 0.1/0.3/0.5, offsets ±1 vs ±1.5 cm; seeds 2000+).
DYNAMIC_TUNING_CHANGES = ((2500.0, 6250.0), (6250.0, 2500.0), (1200.0, 9600.0), (9600.0, 1200.0))
DYNAMIC_TUNING_WIDTHS_CM = (2.0, 4.0)
DYNAMIC_TUNING_CHANGE_Y = 0.1
DYNAMIC_TUNING_MOTIONS = ((0.002, 0.5), (0.004, 1.2))
DYNAMIC_TUNING_MOTION_STIFFNESS = 4000.0
DYNAMIC_TUNING_FRICTION = (0.2, 0.4)
DYNAMIC_TUNING_FRICTION_STIFFNESS = 2500.0
DYNAMIC_TUNING_OFFSETS_CM = (-1.0, 1.0)
CHANGE_SHIFT = 0.02  # m: the seed moves the change by up to this much either way
FRICTION_JITTER = 0.02


@dataclass(frozen=True)
class Surface:
    """One dynamic surface: a stiffness change (K before, K after, width cm), a wall motion
    (A m, f Hz) and/or a friction coefficient, on a wall of ``stiffness`` elsewhere."""

    stiffness: float
    change: tuple[float, float, float] | None = None
    motion: tuple[float, float] | None = None
    friction: float = 0.0
    change_y: float = DYNAMIC_CHANGE_Y

    def name(self) -> str:
        parts = []
        if self.change is not None:
            before, after, width = self.change
            parts.append(f"k{before:g}to{after:g}_w{width:g}cm")
        else:
            parts.append(f"k{self.stiffness:g}")
        if self.motion is not None:
            parts.append(f"motion{1e3 * self.motion[0]:g}mm_{self.motion[1]:g}hz")
        if self.friction > 0.0:
            parts.append(f"mu{self.friction:g}")
        return "_".join(parts)

    def profile(self, shift: float) -> tuple[tuple[float, float], ...]:
        """K_e(y): ``before`` above the change (the tool meets it first: y decreases in contact),
        ``after`` below it, linear over the width."""
        before, after, width = self.change  # type: ignore[misc]
        top, bottom = self.change_y + shift + width / 200.0, self.change_y + shift - width / 200.0
        return ((bottom, after), (top, before))

    def randomization(self) -> RandomizationConfig:
        """What the seed draws (see the group's comment)."""
        ranges: dict[str, Any] = {}
        if self.change is not None:
            ranges["wall_stiffness_profile"] = (
                self.profile(-CHANGE_SHIFT),
                self.profile(CHANGE_SHIFT),
            )
        if self.motion is not None:
            a, f = self.motion
            ranges["wall_motion"] = ((a, f, 0.0), (a, f, 2.0 * math.pi))
        if self.friction > 0.0:
            mu = self.friction
            ranges["wall_friction"] = (mu - FRICTION_JITTER, mu + FRICTION_JITTER)
        return RandomizationConfig(**ranges)


def dynamic_scenario(surface: Surface, offset_cm: float, case: int, prefix: str) -> Scenario:
    """One dynamic surface at a wall offset, Case 1/2 (the seed draws ``surface.randomization``)."""
    name = f"{prefix}_{surface.name()}_{offset_cm:+g}cm_case{case}"
    text = f"{surface.name()}, wall at {NOMINAL_WALL + offset_cm / 100:.3f} m, Case {case}"
    change_y = None
    if surface.change is not None:
        half = surface.change[2] / 200.0 + CHANGE_SHIFT
        change_y = (surface.change_y - half, surface.change_y + half)
    return Scenario(
        name,
        env_kwargs={"randomization": surface.randomization()},
        options={
            "wall_stiffness": surface.stiffness,
            "wall_position": NOMINAL_WALL + offset_cm / 100.0,
            "case": case,
        },
        description=text,
        change_y=change_y,
    )


def dynamic_surfaces(
    changes: tuple[tuple[float, float], ...],
    widths_cm: tuple[float, ...],
    motions: tuple[tuple[float, float], ...],
    friction: tuple[float, ...],
    stiffness: tuple[float, float],
    change_y: float,
) -> tuple[Surface, ...]:
    """The group's surfaces: every change × width, every motion, every μ, and two combined
    (the first change with the last motion and μ, and the last change with the first)."""
    motion_k, friction_k = stiffness
    found = [Surface(a, (a, b, w), change_y=change_y) for a, b in changes for w in widths_cm]
    found += [Surface(motion_k, motion=m) for m in motions]
    found += [Surface(friction_k, friction=mu) for mu in friction]
    (a0, b0), (a1, b1) = changes[0], changes[-1]
    found += [
        Surface(a0, (a0, b0, widths_cm[-1]), motions[-1], friction[-1], change_y),
        Surface(a1, (a1, b1, widths_cm[0]), motions[0], friction[0], change_y),
    ]
    return tuple(found)


def dynamic_group(surfaces: tuple[Surface, ...], offsets_cm: tuple[float, ...], prefix: str):
    """Every surface × offset × case."""
    return tuple(
        dynamic_scenario(surface, cm, case, prefix)
        for surface in surfaces
        for cm in offsets_cm
        for case in WIDE_CASES
    )


DYNAMIC_SUITE = dynamic_group(
    dynamic_surfaces(
        DYNAMIC_CHANGES, DYNAMIC_WIDTHS_CM, DYNAMIC_MOTIONS, DYNAMIC_FRICTION,
        (DYNAMIC_MOTION_STIFFNESS, DYNAMIC_FRICTION_STIFFNESS), DYNAMIC_CHANGE_Y,
    ),
    DYNAMIC_OFFSETS_CM,
    "dynamic",
)  # fmt: skip
DYNAMIC_TUNING_SUITE = dynamic_group(
    dynamic_surfaces(
        DYNAMIC_TUNING_CHANGES, DYNAMIC_TUNING_WIDTHS_CM, DYNAMIC_TUNING_MOTIONS,
        DYNAMIC_TUNING_FRICTION,
        (DYNAMIC_TUNING_MOTION_STIFFNESS, DYNAMIC_TUNING_FRICTION_STIFFNESS),
        DYNAMIC_TUNING_CHANGE_Y,
    ),
    DYNAMIC_TUNING_OFFSETS_CM,
    "dyntuning",
)  # fmt: skip


# ---------------------------------------------------------------------- the Panda
# The ``panda`` group for ``forcetrack/PandaWall-v0`` (``--env forcetrack/PandaWall-v0 --suite
# panda``): every condition of the Panda's table task the controllers do not know. They assume
# the task's table (z = 0.30 m, K_e = 2000 N/m, B_e = 5 N·s/m), their nominal arm and no payload
# or friction; each row changes the true plant through reset options
# (``envs.panda.plant.PLANT_DEFAULTS``). Case 1 is F_d = 20 N, Case 2 20 + 8 sin 2t N.
_NOMINAL_HEIGHT = 0.30  # m: the task's table (envs.panda.task.SURFACE_HEIGHT)


def _panda_row(name: str, description: str, **options: object) -> Scenario:
    return Scenario(f"panda_{name}", options=dict(options), description=description)


PANDA_SUITE: tuple[Scenario, ...] = (
    _panda_row("nominal_case1", "the assumed table, Case 1", case=1),
    _panda_row("nominal_case2", "the assumed table, Case 2", case=2),
    _panda_row("stiffness_300", "K_e = 300 N/m (assumed 2000)", wall_stiffness=300.0),
    _panda_row("stiffness_8000", "K_e = 8000 N/m", wall_stiffness=8000.0),
    _panda_row("stiffness_30000", "K_e = 30 000 N/m", wall_stiffness=30_000.0),
    _panda_row("low_2cm_case2", "the table 2 cm lower than assumed, Case 2", case=2,
               wall_position=_NOMINAL_HEIGHT - 0.02),
    _panda_row("high_2cm", "the table 2 cm higher than assumed",
               wall_position=_NOMINAL_HEIGHT + 0.02),
    _panda_row("noise_0.5N", "σ = 0.5 N sensor noise per component", force_noise_std=0.5),
    _panda_row("payload_1kg", "an unknown 1 kg payload at the tool", payload_mass=1.0),
    _panda_row("friction", "joint friction 0.5 N·m and surface friction μ = 0.2",
               joint_friction=0.5, wall_friction=0.2),
    _panda_row("link_masses", "link masses and inertias +20 % (links 1–4) and −20 % (5–7)",
               link_mass_scale=(1.2, 1.2, 1.2, 1.2, 0.8, 0.8, 0.8)),
    _panda_row("stiffness_step", "K_e from 2000 to 8000 N/m across y = 0 along the slide",
               wall_stiffness_profile=((-0.01, 2000.0), (0.01, 8000.0))),
    _panda_row("moving_surface", "the table moving ±5 mm at 0.5 Hz along the normal",
               wall_motion=(0.005, 0.5, 0.0)),
)  # fmt: skip


# The ``panda-test`` group: held out. Two controller choices (the outer loop's acceleration bound,
# adding annpftic-robust-dynamic) were made on the ``panda`` group's first results, so ``panda`` is
# a development set; ``panda-test`` covers the same axes on other values, fixed before any of its
# numbers were seen and scored once. Every row's surface is off the assumed one in stiffness and
# height (each a value no ``panda`` row uses), and every other condition it sets is ≥ 15 % from
# the ``panda`` group's value of it (``tests/test_panda_evaluation.py`` checks the tolerances:
# ``PANDA_TEST_TOLERANCES``); its seeds are ``PANDA_TEST_SEED_BASE`` + k.
PANDA_TEST_SEED_BASE = 3_000  # no other group's seeds (1000+, 5000+, 7000+, 100 000+)
# Relative distance for stiffness (10 %) and every other value (15 %), absolute for offsets (m).
PANDA_TEST_TOLERANCES = {"stiffness": 0.10, "offset": 0.003, "other": 0.15}


def _test_row(name: str, description: str, stiffness: float | None, offset_mm: float,
              **options: object) -> Scenario:  # fmt: skip
    """A ``panda-test`` row: its table at ``offset_mm`` from the assumed height, with stiffness
    ``stiffness`` (None: a ``wall_stiffness_profile`` in ``options``)."""
    if stiffness is not None:
        options["wall_stiffness"] = stiffness
    options["wall_position"] = round(_NOMINAL_HEIGHT + offset_mm / 1000.0, 6)
    return Scenario(f"panda_test_{name}", options=options, description=description)


PANDA_TEST_SUITE: tuple[Scenario, ...] = (
    _test_row("k5000_low8_case2", "K_e 5000 N/m, table 8 mm low, Case 2", 5000.0, -8.0, case=2),
    _test_row("k340_high8", "K_e 340 N/m, table 8 mm high", 340.0, 8.0),
    _test_row("k500_low14_case2", "K_e 500 N/m, table 14 mm low, Case 2", 500.0, -14.0, case=2),
    _test_row("k12000_high14", "K_e 12 000 N/m, table 14 mm high", 12_000.0, 14.0),
    _test_row("k26000_low5", "K_e 26 000 N/m, table 5 mm low", 26_000.0, -5.0),
    _test_row("k20000_low17_case2", "K_e 20 000 N/m, table 17 mm low, Case 2", 20_000.0, -17.0,
              case=2),
    _test_row("k1200_high17", "K_e 1200 N/m, table 17 mm high", 1200.0, 17.0),
    _test_row("noise_0.3N", "σ = 0.3 N noise; K_e 1200 N/m, 5 mm low", 1200.0, -5.0,
              force_noise_std=0.3),
    _test_row("noise_0.7N_case2", "σ = 0.7 N noise, Case 2; K_e 5000 N/m, 8 mm high", 5000.0,
              8.0, force_noise_std=0.7, case=2),
    _test_row("payload_0.6kg", "an unknown 0.6 kg payload; K_e 3000 N/m, 14 mm low", 3000.0,
              -14.0, payload_mass=0.6),
    _test_row("friction", "joint friction 0.3 N·m, surface μ = 0.35; K_e 12 000 N/m, 5 mm high",
              12_000.0, 5.0, joint_friction=0.3, wall_friction=0.35),
    _test_row("link_masses", "links 1–4 −15 %, 5–7 +15 %, 0.3 kg payload; K_e 1200 N/m, 8 mm low",
              1200.0, -8.0, link_mass_scale=(0.85, 0.85, 0.85, 0.85, 1.15, 1.15, 1.15),
              payload_mass=0.3),
    _test_row("stiffness_drop", "K_e from 5000 to 1200 N/m across y = +3.5 cm; 5 mm high", None,
              5.0, wall_stiffness_profile=((0.025, 5000.0), (0.045, 1200.0))),
    _test_row("stiffness_rise_case2", "K_e from 500 to 12 000 N/m across y = −3.5 cm, Case 2; "
              "5 mm low", None, -5.0, wall_stiffness_profile=((-0.045, 500.0), (-0.025, 12_000.0)),
              case=2),
    _test_row("moving_fast", "the table moving ±3 mm at 0.8 Hz; K_e 3000 N/m, 8 mm high", 3000.0,
              8.0, wall_motion=(0.003, 0.8, 1.0)),
    _test_row("moving_slow_case2", "the table moving ±7 mm at 0.3 Hz, Case 2; K_e 12 000 N/m, "
              "8 mm low", 12_000.0, -8.0, wall_motion=(0.007, 0.3, 0.0), case=2),
)  # fmt: skip
# The seeds a group's episodes get (``forcetrack evaluate``), where not ``EVAL_SEED_BASE``.
SUITE_SEED_BASES: dict[str, int] = {"panda-test": PANDA_TEST_SEED_BASE}


SUITES: dict[str, tuple[Scenario, ...]] = {
    "default": DEFAULT_SUITE,
    "nominal": DEFAULT_SUITE[:2],
    "tiny": (DEFAULT_SUITE[0], _stiffness(5000.0)),
    "wide": WIDE_SUITE,
    "tuning": TUNING_SUITE,
    "dynamic": DYNAMIC_SUITE,
    "dynamic-tuning": DYNAMIC_TUNING_SUITE,
    "panda": PANDA_SUITE,
    "panda-test": PANDA_TEST_SUITE,
}


def get_suite(name: str) -> tuple[Scenario, ...]:
    """A suite by name (a key of ``SUITES``)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known: {sorted(SUITES)}")
    return SUITES[name]
