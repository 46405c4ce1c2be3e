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

from typing import Any

import numpy as np

from forcetrack.policies.residual.surfaces import (  # their home: the envs draw from them
    AMPLITUDE_TOLERANCE,
    CHANGE_SHIFT_V3,
    FREQUENCY_TOLERANCE,
    FRICTION_TOLERANCE,
    STIFFNESS_TOLERANCE,
    SURFACE_VARIATION,
    VARIATION_KEY_V3,
    SurfaceDistribution,
    SurfaceSampler,
    SurfaceValues,
    SurfaceVariation,
    options_surface_values,
    surfaces_close,
)
from forcetrack.train.scenarios import (
    DYNAMIC_SUITE,
    DYNAMIC_TUNING_SUITE,
    NOMINAL_WALL,
    Scenario,
)

__all__ = [
    "AMPLITUDE_TOLERANCE", "CHANGE_SHIFT_V3", "FREQUENCY_TOLERANCE", "FRICTION_TOLERANCE",
    "STIFFNESS_TOLERANCE", "SURFACE_VARIATION", "TEST_V3", "TEST_V3_GROUPS", "TRAINING_V3",
    "VALIDATION_V3", "VARIATION_KEY_V3", "SurfaceDistribution", "SurfaceSampler",
    "SurfaceValues", "SurfaceVariation", "fixed_surface_sets", "held_out_surfaces",
    "surface_values", "surfaces_close", "training_sampler_v3",
]  # fmt: skip

TEST_V3_SEED_BASE = 7_000  # + k: below every training (100 000+) and tuning (200 000+) seed
VALIDATION_V3_SEED_BASE = 950_000
VALIDATION_V3_DRAW_SEED = 737_373
CHANGE_Y = 0.15  # m: where test_v3's changes are centred (dynamic: 0.3, tuning: 0.1, own: 0.2)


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
    return options_surface_values(options)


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
# Study v3's training distribution: static walls and changing surfaces (``SurfaceDistribution``'s
# defaults are its values), redrawn near the held-out surfaces.
TRAINING_V3 = SurfaceDistribution()


def held_out_surfaces() -> list[SurfaceValues]:
    """What neither training nor validation may come near: the test set."""
    return [surface_values(s) for s in TEST_V3]


def training_sampler_v3() -> SurfaceSampler:
    """The residual envs' episode sampler of ``TRAINING_V3`` (``--distribution v3``): every
    training episode a draw of it away from the held-out surfaces."""
    return SurfaceSampler(TRAINING_V3, tuple(held_out_surfaces()))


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
