"""Study v3's splits: changing surfaces, held out by a tolerance from every fixed set.

The protocol and the pre-registered goal are in ``docs/study-v3.md``. Here: the values.

- **Held-out test set** ``TEST_V3`` (groups ``profile``, ``motion``, ``friction``, ``noise``,
  ``combined``): concrete changing surfaces, every one more than a tolerance
  (``surfaces_close``) from each fixed surface any method was tuned, checked or developed on —
  ``dynamic``, ``dynamic-tuning``, robust-dynamic's own development rows (``OWN_SURFACES``) and
  the validation set below. Episode seeds ``TEST_V3_SEED_BASE + k``.
- **Episode variation per (scenario, seed)** (``SURFACE_VARIATION``): each episode draws its own
  small variation of its scenario from a stream keyed on the scenario's *name* and the seed, so
  no two scenarios share a variation vector and seeds always change the episode.
- **Validation set** ``VALIDATION_V3``: draws of the training distribution ``TRAINING_V3``, made
  once with their own generator, keeping only draws outside the test set's tolerance. The only
  set that training callbacks and model selection look at.
- **Training distribution** ``TRAINING_V3``: a mixture of static walls and changing surfaces;
  ``sample`` redraws any episode within the tolerance of a held-out or fixed evaluation surface.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from forcetrack.train.scenarios import (
    DYNAMIC_SUITE,
    DYNAMIC_TUNING_SUITE,
    NOMINAL_WALL,
    Scenario,
)

TEST_V3_SEED_BASE = 7_000  # + k: below every training (100 000+) and tuning (200 000+) seed
VALIDATION_V3_SEED_BASE = 950_000
VALIDATION_V3_DRAW_SEED = 737_373
VARIATION_KEY_V3 = 23  # the variation's own stream: SeedSequence((KEY, crc32(name), seed))
CHANGE_Y = 0.15  # m: where test_v3's changes are centred (dynamic: 0.3, tuning: 0.1, own: 0.2)
CHANGE_SHIFT_V3 = 0.02  # m: the variation moves a change by up to this much either way

# Tolerances of the disjointness rule (per component shared by two surfaces, after variation).
STIFFNESS_TOLERANCE = 0.10  # relative, each stiffness of a change
AMPLITUDE_TOLERANCE = 0.15  # relative
FREQUENCY_TOLERANCE = 0.10  # relative
FRICTION_TOLERANCE = 0.10  # relative


@dataclass(frozen=True)
class SurfaceVariation:
    """What each episode seed draws around its scenario (uniform): initial joints ± ``joints``
    rad; every stiffness (the wall's and each breakpoint of a change) × [1 − s, 1 + s], each its
    own factor; the change moved along y by ± ``change_shift``; the wall ± ``position`` m; the
    motion's amplitude × [1 ± ``amplitude``], frequency × [1 ± ``frequency``], phase in [0, 2π);
    μ ± ``friction``; the sensor noise σ at least ``min_noise_std`` N."""

    joints: float = 0.02
    stiffness: float = 0.03
    change_shift: float = CHANGE_SHIFT_V3
    position: float = 0.001
    amplitude: float = 0.05
    frequency: float = 0.03
    friction: float = 0.01
    min_noise_std: float = 0.05

    def rng(self, scenario: Scenario, seed: int) -> np.random.Generator:
        """The stream of one (scenario, seed): keyed on the name, so scenarios never share it."""
        return np.random.default_rng((VARIATION_KEY_V3, zlib.crc32(scenario.name.encode()), seed))

    def options(self, scenario: Scenario, seed: int) -> dict[str, Any]:
        """The reset options of ``scenario``'s episode ``seed``."""
        from forcetrack.envs.two_link_wall import DEFAULT_Q0

        rng, o = self.rng(scenario, seed), dict(scenario.options)
        s = self.stiffness
        o["q0"] = tuple(
            float(v) for v in np.add(DEFAULT_Q0, rng.uniform(-self.joints, self.joints, 2))
        )
        o["wall_stiffness"] = float(o["wall_stiffness"] * rng.uniform(1 - s, 1 + s))
        o["wall_position"] = float(o["wall_position"] + rng.uniform(-self.position, self.position))
        if o.get("wall_stiffness_profile") is not None:
            shift = rng.uniform(-self.change_shift, self.change_shift)
            o["wall_stiffness_profile"] = tuple(
                (float(y + shift), float(k * rng.uniform(1 - s, 1 + s)))
                for y, k in o["wall_stiffness_profile"]
            )
        if o.get("wall_motion") is not None:
            a, f, _ = o["wall_motion"]
            o["wall_motion"] = (
                float(a * rng.uniform(1 - self.amplitude, 1 + self.amplitude)),
                float(f * rng.uniform(1 - self.frequency, 1 + self.frequency)),
                float(rng.uniform(0.0, 2.0 * math.pi)),
            )
        if o.get("wall_friction", 0.0) > 0.0:
            mu = o["wall_friction"]
            o["wall_friction"] = float(mu + rng.uniform(-self.friction, self.friction))
        o["force_noise_std"] = max(float(o.get("force_noise_std", 0.0)), self.min_noise_std)
        return o


SURFACE_VARIATION = SurfaceVariation()


@dataclass(frozen=True)
class SurfaceValues:
    """The values that define a changing surface, compared by ``surfaces_close``: a change
    (K before, K after) along the path, a motion (A m, f Hz) along the normal, a friction μ,
    and the wall's offset from where the controllers assume it (m)."""

    offset: float
    change: tuple[float, float] | None = None
    motion: tuple[float, float] | None = None
    friction: float = 0.0


def _middle(pair: Any) -> Any:
    """A randomization range's middle: ``(low, high)`` of numbers, or of tuples of numbers."""
    low, high = pair
    return tuple(np.add(np.asarray(low, float), np.asarray(high, float)) / 2.0)


def surface_values(scenario: Scenario) -> SurfaceValues:
    """A scenario's surface, from its options or (the ``dynamic`` groups) the middle of its
    randomization ranges."""
    options = dict(scenario.options)
    randomization = scenario.env_kwargs.get("randomization")
    for key in ("wall_stiffness_profile", "wall_motion", "wall_friction"):
        drawn = getattr(randomization, key, None) if randomization is not None else None
        if drawn is not None:
            low, high = drawn
            middle = (
                tuple(_middle((a, b)) for a, b in zip(low, high, strict=True))
                if key == "wall_stiffness_profile"
                else _middle(drawn)
                if key == "wall_motion"
                else (low + high) / 2.0
            )
            options[key] = middle
    change = None
    if (profile := options.get("wall_stiffness_profile")) is not None:
        ordered = sorted(profile)  # by y: the tool meets the highest y first
        change = (float(ordered[-1][1]), float(ordered[0][1]))
    motion = options.get("wall_motion")
    return SurfaceValues(
        offset=float(options.get("wall_position", NOMINAL_WALL)) - NOMINAL_WALL,
        change=change,
        motion=None if motion is None or motion[0] == 0.0 else (float(motion[0]), float(motion[1])),
        friction=float(options.get("wall_friction", 0.0)),
    )


def _near(a: float, b: float, relative: float, variation: float) -> bool:
    """Whether ``a`` varied by ± ``variation`` (relative) lies within ``relative`` of ``b``."""
    return a * (1 - variation) <= b * (1 + relative) and a * (1 + variation) >= b * (1 - relative)


def surfaces_close(
    test: SurfaceValues, fixed: SurfaceValues, variation: SurfaceVariation = SURFACE_VARIATION
) -> bool:
    """Whether a test surface (any of its episodes' variations) is within the tolerance of a fixed
    one: at least one component (change, motion, friction) in both, and every component in both
    near. The offset is not compared: a known change at another offset is not a new surface
    (the estimator finds the offset within a few hundred ms). Conservative: a test change with
    motion is close to a fixed change alone with the same stiffnesses."""
    shared = []
    if test.change is not None and fixed.change is not None:
        shared.append(
            all(
                _near(k, kf, STIFFNESS_TOLERANCE, variation.stiffness)
                for k, kf in zip(test.change, fixed.change, strict=True)
            )
        )
    if test.motion is not None and fixed.motion is not None:
        (a, f), (af, ff) = test.motion, fixed.motion
        shared.append(
            _near(a, af, AMPLITUDE_TOLERANCE, variation.amplitude)
            and _near(f, ff, FREQUENCY_TOLERANCE, variation.frequency)
        )
    if test.friction > 0.0 and fixed.friction > 0.0:
        limit = FRICTION_TOLERANCE * fixed.friction + variation.friction
        shared.append(abs(test.friction - fixed.friction) <= limit)
    return bool(shared) and all(shared)


# ------------------------------------------------------------------------ the held-out test set
def _profile(before: float, after: float, width_cm: float) -> tuple[tuple[float, float], ...]:
    half = width_cm / 200.0
    return ((CHANGE_Y - half, after), (CHANGE_Y + half, before))


def _v3(
    name: str,
    offset_cm: float,
    case: int,
    stiffness: float,
    description: str,
    **surface: Any,
) -> Scenario:
    options: dict[str, Any] = {
        "wall_stiffness": stiffness,
        "wall_position": round(NOMINAL_WALL + offset_cm / 100.0, 6),
        "case": case,
        **surface,
    }
    change_y = None
    if (profile := surface.get("wall_stiffness_profile")) is not None:
        ys = [y for y, _ in profile]
        change_y = (min(ys) - CHANGE_SHIFT_V3, max(ys) + CHANGE_SHIFT_V3)
    text = f"{description}, wall {offset_cm:+g} cm, Case {case}"
    return Scenario(f"v3_{name}_{offset_cm:+g}cm_case{case}", options=options,
                    description=text, change_y=change_y)  # fmt: skip


# Each surface twice: at +0.5 cm in Case 1 and at −0.5 cm in Case 2 (offsets 5 mm from every
# fixed set's 0, ±1, ±1.5, ±2 cm). Values chosen away from every fixed surface (the test checks).
OFFSETS_CASES = ((0.5, 1), (-0.5, 2))
TEST_V3_CHANGES = (
    (800.0, 4000.0, 3.0), (4000.0, 800.0, 3.0), (3500.0, 14000.0, 1.5),
    (14000.0, 3500.0, 2.5), (600.0, 1800.0, 6.0), (20000.0, 7000.0, 3.0),
)  # fmt: skip
TEST_V3_MOTIONS = ((0.0015, 0.8), (0.003, 1.6), (0.0025, 3.0), (0.006, 0.7), (0.0007, 1.5))
TEST_V3_MOTION_STIFFNESS = 3300.0
TEST_V3_FRICTION = ((0.25, 1800.0), (0.6, 6000.0))
TEST_V3_NOISE = (  # (σ N, what it is on)
    (0.3, {"wall_motion": (0.003, 1.6, 0.0)}),
    (0.6, {"wall_motion": (0.0015, 0.8, 0.0)}),
    (0.6, {"wall_stiffness_profile": _profile(800.0, 4000.0, 3.0)}),
)


def _test_v3_groups() -> dict[str, tuple[Scenario, ...]]:
    def each(name, stiffness, description, **surface):
        return [_v3(name, cm, case, stiffness, description, **surface)
                for cm, case in OFFSETS_CASES]  # fmt: skip

    profile, motion, friction, noise, combined = [], [], [], [], []
    for before, after, width in TEST_V3_CHANGES:
        profile += each(f"k{before:g}to{after:g}_w{width:g}cm", before,
                        f"K_e {before:g} -> {after:g} N/m over {width:g} cm",
                        wall_stiffness_profile=_profile(before, after, width))  # fmt: skip
    for a, f in TEST_V3_MOTIONS:
        text = f"wall moving {1e3 * a:g} mm at {f:g} Hz"
        motion += each(f"motion{1e3 * a:g}mm_{f:g}hz", TEST_V3_MOTION_STIFFNESS, text,
                       wall_motion=(a, f, 0.0))  # fmt: skip
    for mu, k in TEST_V3_FRICTION:
        friction += each(f"mu{mu:g}_k{k:g}", k, f"μ = {mu:g} on {k:g} N/m", wall_friction=mu)
    for sigma, surface in TEST_V3_NOISE:
        kind = "motion" if "wall_motion" in surface else "change"
        noise += each(f"noise{sigma:g}_{kind}{len(noise) // 2}", TEST_V3_MOTION_STIFFNESS
                      if kind == "motion" else 800.0, f"σ = {sigma:g} N, {kind}",
                      force_noise_std=sigma, **surface)  # fmt: skip
    combined += each("k3500to14000_motion3mm_1.6hz", 3500.0, "stiffening 4x while moving",
                     wall_stiffness_profile=_profile(3500.0, 14000.0, 1.5),
                     wall_motion=(0.003, 1.6, 0.0))  # fmt: skip
    combined += each("k14000to3500_motion2.5mm_3hz_mu0.25", 14000.0,
                     "softening 4x while moving fast, μ = 0.25",
                     wall_stiffness_profile=_profile(14000.0, 3500.0, 2.5),
                     wall_motion=(0.0025, 3.0, 0.0), wall_friction=0.25)  # fmt: skip
    combined += each("k800to4000_motion1.5mm_noise0.3", 800.0, "stiffening 5x, moving, σ 0.3 N",
                     wall_stiffness_profile=_profile(800.0, 4000.0, 3.0),
                     wall_motion=(0.0015, 0.8, 0.0), force_noise_std=0.3)  # fmt: skip
    groups = {"profile": profile, "motion": motion, "friction": friction, "noise": noise,
              "combined": combined}  # fmt: skip
    return {group: tuple(rows) for group, rows in groups.items()}


TEST_V3_GROUPS: dict[str, tuple[Scenario, ...]] = _test_v3_groups()
TEST_V3: tuple[Scenario, ...] = tuple(s for rows in TEST_V3_GROUPS.values() for s in rows)


def test_v3_group_of(name: str) -> str:
    """The test_v3 group a test_v3 scenario belongs to."""
    for group, scenarios in TEST_V3_GROUPS.items():
        if any(s.name == name for s in scenarios):
            return group
    raise KeyError(f"{name!r} is not a test_v3 scenario")


# ------------------------------------------------ robust-dynamic's own development surfaces
# The rows annpftic-robust-dynamic was developed or checked on besides ``dynamic-tuning``
# (docs/surfaces.md's tables of own scenarios at y = 0.2 m, offsets 0 / +1 cm, and the surfaces
# of tests/test_surfaces.py and tests/test_wall_change.py): (K before, K after) changes,
# (A, f) motions, μ. Each at both offsets.
OWN_CHANGES = ((1250.0, 10000.0), (1250.0, 12000.0), (1100.0, 13200.0), (12000.0, 1250.0),
               (5200.0, 1700.0), (7000.0, 2400.0), (3000.0, 9000.0), (2000.0, 6000.0))  # fmt: skip
OWN_MOTIONS = ((0.003, 1.0), (0.002, 1.0), (0.004, 2.0), (0.003, 0.5), (0.004, 1.2))
OWN_FRICTION = (0.1, 0.2, 0.3, 0.5)
OWN_OFFSETS = (0.0, 0.01)


def own_surfaces() -> list[SurfaceValues]:
    """robust-dynamic's own development surfaces (above), as values."""
    rows: list[SurfaceValues] = []
    for offset in OWN_OFFSETS:
        rows += [SurfaceValues(offset, change=c) for c in OWN_CHANGES]
        rows += [SurfaceValues(offset, motion=m) for m in OWN_MOTIONS]
        rows += [SurfaceValues(offset, friction=mu) for mu in OWN_FRICTION]
    return rows


# ---------------------------------------------------------------- the training distribution
@dataclass(frozen=True)
class SurfaceDistribution:
    """Study v3's training distribution: each episode is a static wall or a changing surface.

    Kinds (probabilities ``weights``): static, change, motion, friction, combined (a change and
    a motion, with friction half the time). Stiffness log-uniform over ``stiffness``; a change
    multiplies it by a log-uniform factor within ``change_ratio`` either way (clipped to the
    stiffness range), over ``width`` m centred in ``change_y``; motion amplitude uniform over
    ``amplitude`` m, frequency log-uniform over ``frequency`` Hz, phase uniform; μ uniform; noise
    σ uniform over ``noise`` N; offset uniform; Case 1 or 2.
    Draws within the tolerance of an ``exclude`` surface are redrawn."""

    weights: tuple[float, ...] = (0.2, 0.25, 0.2, 0.1, 0.25)
    stiffness: tuple[float, float] = (300.0, 30_000.0)
    change_ratio: float = 10.0
    width: tuple[float, float] = (0.01, 0.06)
    change_y: tuple[float, float] = (0.0, 0.4)
    amplitude: tuple[float, float] = (0.0005, 0.006)
    frequency: tuple[float, float] = (0.1, 3.0)
    friction: tuple[float, float] = (0.05, 0.7)
    noise: tuple[float, float] = (0.0, 0.6)
    offset: tuple[float, float] = (-0.02, 0.02)

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's reset options (no exclusion)."""
        kind = rng.choice(len(self.weights), p=np.divide(self.weights, sum(self.weights)))
        log_k = np.log(self.stiffness)
        k = float(np.exp(rng.uniform(*log_k)))
        options: dict[str, Any] = {
            "wall_stiffness": k,
            "wall_position": float(NOMINAL_WALL + rng.uniform(*self.offset)),
            "case": int(rng.integers(1, 3)),
            "force_noise_std": float(rng.uniform(*self.noise)),
        }
        if kind in (1, 4):
            ratio = float(np.exp(rng.uniform(-1.0, 1.0) * np.log(self.change_ratio)))
            after = float(np.clip(k * ratio, *self.stiffness))
            y, half = rng.uniform(*self.change_y), rng.uniform(*self.width) / 2.0
            options["wall_stiffness_profile"] = ((float(y - half), after), (float(y + half), k))
        if kind in (2, 4):
            a = float(rng.uniform(*self.amplitude))
            f = float(np.exp(rng.uniform(*np.log(self.frequency))))
            options["wall_motion"] = (a, f, float(rng.uniform(0.0, 2.0 * math.pi)))
        if kind == 3 or (kind == 4 and rng.uniform() < 0.5):
            options["wall_friction"] = float(rng.uniform(*self.friction))
        return options

    def sample(
        self, rng: np.random.Generator, exclude: Iterable[SurfaceValues] = ()
    ) -> dict[str, Any]:
        """One episode's reset options, redrawn while within the tolerance of ``exclude``."""
        excluded = tuple(exclude)
        while True:
            options = self.draw(rng)
            values = surface_values(Scenario("draw", options=options))
            if not any(surfaces_close(values, fixed) for fixed in excluded):
                return options


TRAINING_V3 = SurfaceDistribution()


def held_out_surfaces() -> list[SurfaceValues]:
    """What neither training nor validation may come near: the test set."""
    return [surface_values(s) for s in TEST_V3]


def _validation_v3(n: int = 24) -> tuple[Scenario, ...]:
    rng = np.random.default_rng(VALIDATION_V3_DRAW_SEED)
    excluded = held_out_surfaces()
    return tuple(
        Scenario(
            f"validation_v3_{k:02d}",
            options=TRAINING_V3.sample(rng, excluded),
            description="training draw",
        )
        for k in range(n)
    )


VALIDATION_V3: tuple[Scenario, ...] = _validation_v3()


def fixed_surface_sets() -> dict[str, list[SurfaceValues]]:
    """Every fixed set of surfaces any method was tuned, checked or developed on."""
    return {
        "dynamic": [surface_values(s) for s in DYNAMIC_SUITE],
        "dynamic-tuning": [surface_values(s) for s in DYNAMIC_TUNING_SUITE],
        "robust-dynamic's own rows": own_surfaces(),
        "validation_v3": [surface_values(s) for s in VALIDATION_V3],
    }


# test_v2 (study v2's test set, scored once) was built before ``dynamic-tuning`` existed: these
# of its walls lie within its static tolerance of dynamic-tuning's walls, on which
# annpftic-robust-dynamic was tuned. Study v3's "does no harm" on test_v2 is reported with and
# without them (``tests/test_splits_v3.py`` derives the list from the code).
TEST_V2_NEAR_DYNAMIC_TUNING = (
    "v2_cond_F60sin15_K9000_x+0.75", "v2_cond_noise0.25_K5500_x+0.75",
    "v2_extra_F95_K3500_x+0.75", "v2_extra_noise0.8_K1100_x-0.75",
    "v2_grid_K2500_x-0.75cm_case1", "v2_grid_K2500_x-0.75cm_case2",
    "v2_grid_K7000_x+0.75cm_case1", "v2_grid_K7000_x+0.75cm_case2",
    "v2_grid_K7000_x-0.75cm_case1", "v2_grid_K7000_x-0.75cm_case2",
)  # fmt: skip
