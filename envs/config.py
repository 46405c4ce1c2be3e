"""Validated configuration objects of the simulated plant; the defaults are the paper's §5.

These describe the *true* plant. Controllers never read them: they carry their own nominal model
(``policies.NominalModel``), as a real controller would.

Every invalid value raises ``ValueError`` naming the field, at construction time (the
validators are ``envs.checks``). How the table becomes the envs' keywords (signatures, docs,
unknown-keyword errors) is ``envs.keywords``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property
from operator import attrgetter
from typing import Any, Literal, TypeVar

import numpy as np

from forcetrack.envs.checks import (
    check_bool,
    check_finite,
    check_non_negative,
    check_positive,
    check_range,
    check_real_array,
    check_vector,
)


@dataclass(frozen=True)
class PlantParameter:
    """One parameter of the true plant: a keyword of both envs and of ``reset(options)``.

    ``PLANT_PARAMETERS`` is the one table of them, and adding a parameter is one line there (plus
    its physics in the kernels, which read it from the row as ``p[SLOT["name"]]``). Derived from
    it: the envs' plant keywords, defaults and docs; the fields of ``ArmParams``, ``WallParams``
    and ``PlantParams`` (``plant_part``) and their validation; the kernels' parameter row
    (``SLOT``, ``P_*``) and back; the reset options; and ``RandomizationConfig``'s fields.

    Trade-off: those dataclass fields are added at import, so what reads the running code sees
    them (``help``, ``inspect.signature``, ``typing.get_type_hints``, ``dataclasses.fields``,
    ``replace``, pickling, completion on live objects in IPython), but static type checkers and
    the IDE completion built on them do not (they would flag ``ArmParams(m1=2.0)``; the project
    runs none). Declaring the fields by hand and checking them against the table at import would
    please them, at the price of a second edit per parameter: the design asks for one.
    """

    name: str  # the keyword, and the name in error messages
    default: float | bool
    unit: str
    description: str
    check: Callable[[str, Any], Any]  # validator: ``check(name, value)`` → value or ValueError
    attribute: str  # where ``PlantParams`` holds it: "arm.m1", "wall.stiffness", "friction"
    switch: str | None = None  # a bool parameter that zeroes this one in the kernels' row
    # How RandomizationConfig draws it ("interpolate": one u, low + u·(high − low), for a tuple).
    randomize: Literal["uniform", "log-uniform", "interpolate"] | None = None
    # Its place in the order of RandomizationConfig's draws from the rng (0, 1, …), which fixes
    # every seeded trajectory: a new randomizable parameter takes the next number, so the draws
    # of the others, and the committed results, stay as they were.
    draw: int | None = None
    # A parameter whose value is not one float (a tuple, or None for "off") takes ``size`` fixed
    # slots of the row: ``pack(value)`` gives them (``size`` floats) and ``unpack(slots)`` inverts
    # it; ``hint`` is its type hint; ``check_range(name, value)`` validates a randomization range
    # ``(low, high)`` of two values whose packed slots are drawn uniformly one by one.
    size: int = 1
    pack: Callable[[Any], list[float]] | None = None
    unpack: Callable[[np.ndarray], Any] | None = None
    hint: str | None = None
    check_range: Callable[[str, Any], Any] | None = None

    @property
    def in_row(self) -> bool:
        """Whether it has a slot in the kernels' row: a bool parameter is a switch, which has
        none of its own but zeroes the slot of the parameters that name it as their ``switch``."""
        return self.check is not check_bool

    @property
    def annotation(self) -> str:
        """Its field's type hint (a string, as ``from __future__ import annotations`` makes)."""
        if self.hint is not None:
            return self.hint
        return "float" if self.in_row else "bool"

    @cached_property  # read on every plant built: computed once (frozen allows it: no setattr)
    def owner(self) -> str:
        """The ``PlantParams`` field of the part that holds it (``"arm"``), ``""`` for itself."""
        return self.attribute.rpartition(".")[0]

    @cached_property
    def field_name(self) -> str:
        """Its field's name in the part that holds it (``"stiffness"`` for ``wall_stiffness``)."""
        return self.attribute.rpartition(".")[2]


PROFILE_MAX = 8  # breakpoints of a stiffness profile (its fixed slots in the row)
MIN_STIFFNESS = 1.0  # N/m: the softest wall K_e (uniform or any profile breakpoint); see below


def check_stiffness(name: str, value: object) -> float:
    """``value`` as a float K_e in N/m; ``ValueError`` naming ``name`` unless it is finite and at
    least ``MIN_STIFFNESS``. A softer "wall" is no wall for these arms: at 1 N/m it pushes back
    2 N across the two-link arm's whole 2 m reach, less than the tasks' force setpoints; and
    K_e → 0 makes the contact terms B_e/K_e and √(K_e/m) (the release event and the substep
    count, ``envs.integrator``) overflow or vanish (1e-300 was accepted). The one rule of both
    plants (the Panda's table is a ``WallParams`` too)."""
    number = check_finite(name, value)
    if number < MIN_STIFFNESS:
        raise ValueError(f"{name} must be at least {MIN_STIFFNESS:g} N/m, got {value!r}")
    return number


MAX_LINK_LENGTH = 10.0  # m: the longest link the plant accepts; see below


def check_link_length(name: str, value: object) -> float:
    """``value`` as a float link length in m; ``ValueError`` naming ``name`` unless it is positive
    and at most ``MAX_LINK_LENGTH``: the arm must reach a wall at about a metre with a workspace the
    tasks' references live in, and a far longer link makes the tip's terms overflow (1e308 m was
    refused only as "a non-finite reward at reset", naming no field)."""
    number = check_positive(name, value)
    if number > MAX_LINK_LENGTH:
        raise ValueError(f"{name} must be at most {MAX_LINK_LENGTH:g} m, got {value!r}")
    return number


def check_profile(name: str, value: object) -> tuple[tuple[float, float], ...] | None:
    """``None``, or a stiffness profile: 1 … ``PROFILE_MAX`` (y [m], K_e [N/m]) breakpoints with y
    non-decreasing (at most two at one y: a step) and K_e > 0, as a tuple of float pairs."""
    if value is None:
        return None
    table = check_real_array(name, value)
    if table.ndim != 2 or table.shape[1] != 2 or not 1 <= len(table) <= PROFILE_MAX:
        raise ValueError(f"{name} must be None or 1 to {PROFILE_MAX} (y, K_e) pairs, got {value!r}")
    if not np.all(np.isfinite(table)):
        raise ValueError(f"{name} must be finite, got {table.tolist()}")
    y, k = table[:, 0], table[:, 1]
    if np.any(np.diff(y) < 0.0) or np.any(y[2:] == y[:-2]):
        raise ValueError(
            f"{name}: y must increase (a step is two breakpoints at one y), got {value!r}"
        )
    if np.any(k < MIN_STIFFNESS):  # the uniform wall's rule (check_stiffness)
        raise ValueError(f"{name}: every K_e must be at least {MIN_STIFFNESS:g} N/m, got {value!r}")
    return tuple((float(a), float(b)) for a, b in table)


def pack_profile(value: tuple[tuple[float, float], ...] | None) -> list[float]:
    """[n, y_1 … y_8, K_1 … K_8] (zero-padded; n = 0: no profile)."""
    pairs = value or ()
    pad = [0.0] * (PROFILE_MAX - len(pairs))
    return [float(len(pairs)), *(y for y, _ in pairs), *pad, *(k for _, k in pairs), *pad]


def unpack_profile(slots: np.ndarray) -> tuple[tuple[float, float], ...] | None:
    n = int(slots[0])
    if n == 0:
        return None
    return tuple((float(slots[1 + i]), float(slots[1 + PROFILE_MAX + i])) for i in range(n))


def check_profile_range(name: str, value: object) -> tuple[Any, Any]:
    """A (low, high) pair of profiles with as many breakpoints; a draw is low + u·(high − low)
    for one uniform u (``randomize="interpolate"``), a valid profile whenever both ends are (a
    step in both stays a step, e.g. one that moves along the surface)."""
    low, high = _pair(name, value)
    low, high = check_profile(f"{name}[0]", low), check_profile(f"{name}[1]", high)
    if low is None or high is None or len(low) != len(high):
        raise ValueError(f"{name} must be two profiles with as many breakpoints, got {value!r}")
    return low, high


# Bounds of a moving wall x_e(t) = x_e + A·sin(2π f t + φ). At the paper's 1 kHz control step
# f ≤ 50 Hz keeps at least 20 steps per period (the controllers and the motion observer see a
# sampled sine, not an alias of one); A ≤ 0.1 m (a tenth of a link) keeps the wall's peak speed
# 2π·A·f ≤ 31 m/s, so its force stays finite (a 1e300 Hz wall gave an infinite reward).
MAX_MOTION_FREQUENCY = 50.0  # Hz
MAX_MOTION_AMPLITUDE = 0.1  # m


def _check_motion_bounds(name: str, motion: np.ndarray, value: object) -> None:
    if motion[0] < 0.0 or motion[1] < 0.0:
        raise ValueError(f"{name}: amplitude and frequency must be non-negative, got {value!r}")
    if motion[0] > MAX_MOTION_AMPLITUDE or motion[1] > MAX_MOTION_FREQUENCY:
        raise ValueError(
            f"{name}: amplitude must be at most {MAX_MOTION_AMPLITUDE} m and frequency at most "
            f"{MAX_MOTION_FREQUENCY:g} Hz (20 steps per period at the 1 kHz step), got {value!r}"
        )


def check_motion(name: str, value: object) -> tuple[float, float, float] | None:
    """``None`` (a still wall), or (A [m] ≥ 0, f [Hz] ≥ 0, φ [rad]) within ``MAX_MOTION_*``;
    A = 0 is ``None``."""
    if value is None:
        return None
    motion = check_vector(name, value, 3)
    _check_motion_bounds(name, motion, value)
    if motion[0] == 0.0:
        return None
    return float(motion[0]), float(motion[1]), float(motion[2])


def pack_motion(value: tuple[float, float, float] | None) -> list[float]:
    """[A, f, φ] (zeros: a still wall)."""
    return [0.0, 0.0, 0.0] if value is None else [float(v) for v in value]


def unpack_motion(slots: np.ndarray) -> tuple[float, float, float] | None:
    return check_motion("wall_motion", slots)


def check_motion_range(name: str, value: object) -> tuple[Any, Any]:
    """A (low, high) pair of motions, low ≤ high entry by entry (A, f, φ drawn uniformly)."""
    low, high = _pair(name, value)
    low, high = check_vector(f"{name}[0]", low, 3), check_vector(f"{name}[1]", high, 3)
    if np.any(low > high) or low[0] < 0.0 or low[1] < 0.0:
        raise ValueError(f"{name} must have 0 <= low <= high (A, f), low <= high (φ): {value!r}")
    _check_motion_bounds(f"{name}[1]", high, value)
    return tuple(low.tolist()), tuple(high.tolist())


def _pair(name: str, value: object) -> tuple[Any, Any]:
    try:
        low, high = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be None or a (low, high) pair, got {value!r}") from None
    return low, high


PLANT_PARAMETERS = (
    PlantParameter("m1", 2.0, "kg", "true mass of link 1", check_positive, "arm.m1",
                   randomize="uniform", draw=2),
    PlantParameter("m2", 3.0, "kg", "true mass of link 2 (the tip)", check_positive, "arm.m2",
                   randomize="uniform", draw=3),
    PlantParameter("l1", 1.0, "m", "true length of link 1", check_link_length, "arm.l1"),
    PlantParameter("l2", 1.0, "m", "true length of link 2", check_link_length, "arm.l2"),
    PlantParameter("g", 9.8, "m/s²", "gravity", check_non_negative, "arm.g"),
    PlantParameter("wall_stiffness", 2000.0, "N/m", "wall stiffness K_e", check_stiffness,
                   "wall.stiffness", randomize="log-uniform", draw=0),  # spans decades
    PlantParameter("wall_damping", 5.0, "N·s/m", "wall damping B_e", check_non_negative,
                   "wall.damping"),
    PlantParameter("wall_position", 1.0, "m", "wall position x_e", check_finite,
                   "wall.position", randomize="uniform", draw=1),
    PlantParameter("friction", True, "bool", "the §5 joint friction is on", check_bool,
                   "friction"),
    PlantParameter("friction_scale", 1.0, "", "scale of the joint friction", check_non_negative,
                   "friction_scale", switch="friction", randomize="uniform", draw=4),
    PlantParameter("disturbance", True, "bool", "the §5 disturbance torque is on", check_bool,
                   "disturbance"),
    PlantParameter("disturbance_scale", 1.0, "", "scale of the disturbance torque",
                   check_non_negative, "disturbance_scale", switch="disturbance",
                   randomize="uniform", draw=6),
    PlantParameter("force_noise_std", 0.0, "N", "standard deviation of white Gaussian noise on "
                   "each measured force component", check_non_negative, "force_noise_std",
                   randomize="uniform", draw=5),
    # Surfaces that change under the tool (envs.wall, docs/surfaces.md).
    PlantParameter("wall_friction", 0.0, "", "Coulomb friction coefficient μ of the wall's "
                   "surface (smoothed below 5 cm/s)", check_non_negative, "wall.friction",
                   randomize="uniform", draw=7),
    PlantParameter("wall_motion", None, "m, Hz, rad", "(A, f, φ): the wall moves as x_e(t) = x_e "
                   "+ A·sin(2πft + φ); None: still", check_motion, "wall.motion",
                   randomize="uniform", draw=8, size=3, pack=pack_motion, unpack=unpack_motion,
                   hint="tuple[float, float, float] | None", check_range=check_motion_range),
    PlantParameter("wall_stiffness_profile", None, "m, N/m", "up to 8 (y, K_e) breakpoints: K_e "
                   "piecewise linear in the contact point's y, constant beyond the ends "
                   "(replaces wall_stiffness); None: uniform", check_profile,
                   "wall.stiffness_profile", randomize="interpolate", draw=9,
                   size=1 + 2 * PROFILE_MAX, pack=pack_profile, unpack=unpack_profile,
                   hint="tuple[tuple[float, float], ...] | None", check_range=check_profile_range),
)  # fmt: skip


def check_table(table: tuple[PlantParameter, ...]) -> None:
    """``ValueError`` for a table the derivations below would get silently wrong."""
    names = [p.name for p in table]
    if len(set(names)) != len(names):
        raise ValueError(f"PLANT_PARAMETERS names a parameter twice: {names}")
    switches = {p.name for p in table if not p.in_row}
    for p in table:
        if p.switch is not None and p.switch not in switches:
            raise ValueError(f"{p.name}: switch {p.switch!r} is not a bool parameter")
        if (p.randomize is None) != (p.draw is None):
            raise ValueError(f"{p.name}: randomize and draw go together")
    draws = sorted(p.draw for p in table if p.draw is not None)
    if draws != list(range(len(draws))):
        raise ValueError(f"PLANT_PARAMETERS' draw numbers must be 0…{len(draws) - 1}: {draws}")


check_table(PLANT_PARAMETERS)
PLANT = {parameter.name: parameter for parameter in PLANT_PARAMETERS}
PLANT_KEYS = tuple(PLANT)  # the plant keywords of both envs and of reset(options)
PLANT_DEFAULTS = {parameter.name: parameter.default for parameter in PLANT_PARAMETERS}
# Layout of the flat parameter row the numba kernels read (one row per arm in a batch): the
# table's order, switches left out (a switched-off parameter's slot holds 0).
ROW_PARAMETERS = tuple(parameter for parameter in PLANT_PARAMETERS if parameter.in_row)
# Each parameter's first slot (a multi-slot parameter's take ``size`` consecutive slots).
SLOT = {
    parameter.name: sum(p.size for p in ROW_PARAMETERS[:k])
    for k, parameter in enumerate(ROW_PARAMETERS)
}
N_PLANT_PARAMS = sum(parameter.size for parameter in ROW_PARAMETERS)
P_M1, P_M2, P_L1, P_L2, P_G = (SLOT[name] for name in ("m1", "m2", "l1", "l2", "g"))
P_KE, P_BE, P_XE = (SLOT[name] for name in ("wall_stiffness", "wall_damping", "wall_position"))
P_FRICTION, P_DISTURBANCE = SLOT["friction_scale"], SLOT["disturbance_scale"]  # 0 when off
P_NOISE = SLOT["force_noise_std"]  # force-sensor noise standard deviation, N
P_MU = SLOT["wall_friction"]  # the wall's Coulomb coefficient μ
P_MOTION = SLOT["wall_motion"]  # A, f, φ of x_e(t) (A = 0: a still wall)
P_PROFILE = SLOT["wall_stiffness_profile"]  # n, y_1 … y_8, K_1 … K_8 (n = 0: uniform K_e)
# The parameters each part of PlantParams holds, by owner ("arm", "wall", "": itself).
HELD = {
    owner: tuple(p for p in PLANT_PARAMETERS if p.owner == owner)
    for owner in dict.fromkeys(p.owner for p in PLANT_PARAMETERS)
}
# RandomizationConfig's fields, in the order of its draws from the rng.
RANDOMIZABLE = tuple(sorted((p for p in PLANT_PARAMETERS if p.randomize), key=attrgetter("draw")))


def field_docs(rows: list[tuple[str, str]], indent: str = "    ") -> str:
    """Docstring bullets ``- ``name`` (note): text.`` (for the table-derived classes)."""
    return "\n".join(f"{indent}- ``{name}`` {text}." for name, text in rows)


T = TypeVar("T")


def frozen_dataclass_with(
    cls: type[T], new_fields: list[tuple[str, str, Any]], docs: str
) -> type[T]:
    """``cls`` as a frozen dataclass with ``(name, annotation, dataclasses.field)`` appended
    after its own fields, and ``docs`` after its docstring: the class keeps its name, module,
    methods and docstring, so it pickles, compares, repr()s and ``replace``s as if written out."""
    annotations = dict(inspect.get_annotations(cls))  # its own, as strings
    for name, annotation, spec in new_fields:
        annotations[name] = annotation
        setattr(cls, name, spec)
    cls.__annotations__ = annotations
    cls.__doc__ = f"{(cls.__doc__ or '').rstrip()}\n\n{docs}\n"
    return dataclass(frozen=True)(cls)


# The parts of PlantParams that hold table parameters ("arm": ArmParams, …), by owner.
PARTS: dict[str, type] = {}


def plant_part(owner: str) -> Callable[[type[T]], type[T]]:
    """Make a class the frozen dataclass whose fields (after any of its own) are the table's
    parameters held at ``owner`` (``"arm"`` for ``arm.m1``; ``""``: ``PlantParams`` itself)."""

    def decorate(cls: type[T]) -> type[T]:
        held = HELD.get(owner, ())
        new_fields = [
            (p.field_name, p.annotation, field(default=p.default, metadata={"parameter": p}))
            for p in held
        ]
        docs = field_docs([(p.field_name, _part_field_note(p)) for p in held])
        part = frozen_dataclass_with(
            cls, new_fields, f"    Fields from ``PLANT_PARAMETERS``:\n\n{docs}"
        )
        if owner:
            PARTS[owner] = part
        return part

    return decorate


def _part_field_note(p: PlantParameter) -> str:
    unit = f"{p.unit}, " if p.unit else ""
    keyword = f", keyword ``{p.name}``" if p.name != p.field_name else ""
    return f"({unit}default {p.default!r}{keyword}): {p.description}"


def _check_part(part: object, owner: str) -> None:
    """Validate (and convert) the table's parameters held by ``part`` (an ``ArmParams``, …)."""
    for parameter in HELD.get(owner, ()):
        value = parameter.check(parameter.name, getattr(part, parameter.field_name))
        object.__setattr__(part, parameter.field_name, value)


@plant_part("arm")
class ArmParams:
    """Masses (kg), link lengths (m) and gravity (m/s²) of the two-link arm.

    Defaults are the *actual* parameters of §5: m1 = 2, m2 = 3, l1 = l2 = 1, g = 9.8.
    """

    def __post_init__(self) -> None:
        _check_part(self, "arm")


@plant_part("wall")
class WallParams:
    """The wall of eq. (20): stiffness K_e (N/m), damping B_e (N·s/m), position x_e (m), and the
    surface options of ``envs.wall``: friction μ, motion (A, f, φ), stiffness profile.

    Defaults are §5's K_e = 2000, B_e = 5, x_e = 1: a still, frictionless, uniform wall.
    """

    def __post_init__(self) -> None:
        _check_part(self, "wall")


@plant_part("")
class PlantParams:
    """Everything that defines the true plant: arm, wall, friction, disturbance, sensor noise.

    ``arm`` and ``wall`` are an ``ArmParams`` and a ``WallParams``; the other fields are the
    table's parameters held by the plant itself (the sensor noise is 0, a perfect sensor as in the
    paper, by default).
    """

    arm: ArmParams = field(default_factory=ArmParams)
    wall: WallParams = field(default_factory=WallParams)

    def __post_init__(self) -> None:
        for owner, part in PARTS.items():
            if not isinstance(getattr(self, owner), part):
                raise ValueError(f"{owner} must be a {part.__name__}, got {getattr(self, owner)!r}")
        _check_part(self, "")

    @classmethod
    def from_keywords(cls, values: Mapping[str, Any]) -> PlantParams:
        """A validated plant from flat keywords (every name of ``PLANT_KEYS``)."""
        parts: dict[str, dict[str, Any]] = {owner: {} for owner in ("", *PARTS)}
        for parameter in PLANT_PARAMETERS:
            parts[parameter.owner][parameter.field_name] = values[parameter.name]
        own = parts.pop("")
        return cls(**{owner: PARTS[owner](**held) for owner, held in parts.items()}, **own)

    @classmethod
    def from_array(cls, p: np.ndarray) -> PlantParams:
        """The plant of a kernel row (``to_array``'s inverse; switches on where scales are > 0)."""
        values: dict[str, Any] = {}
        for parameter in ROW_PARAMETERS:
            slot = SLOT[parameter.name]
            if parameter.unpack is not None:
                values[parameter.name] = parameter.unpack(p[slot : slot + parameter.size])
                continue
            values[parameter.name] = float(p[slot])
            if parameter.switch is not None:
                values[parameter.switch] = bool(p[SLOT[parameter.name]] > 0.0)
        return cls.from_keywords(values)

    def keywords(self) -> dict[str, Any]:
        """This plant as flat keywords (``PLANT_KEYS``): ``from_keywords``' inverse."""
        return {p.name: attrgetter(p.attribute)(self) for p in PLANT_PARAMETERS}

    def to_array(self, out: np.ndarray | None = None) -> np.ndarray:
        """The flat parameter vector read by the numba kernels (layout: ``SLOT``, ``P_*``)."""
        row = np.empty(N_PLANT_PARAMS) if out is None else out
        values = self.keywords()
        for parameter in ROW_PARAMETERS:
            slot = SLOT[parameter.name]
            if parameter.pack is not None:
                row[slot : slot + parameter.size] = parameter.pack(values[parameter.name])
                continue
            on = parameter.switch is None or values[parameter.switch]
            row[slot] = values[parameter.name] if on else 0.0
        return row


def check_owners(table: tuple[PlantParameter, ...]) -> None:
    """``ValueError`` for a parameter held by a part PlantParams lacks (``"sensor.x"``: a new
    part is a ``@plant_part("sensor")`` class and a field of ``PlantParams``)."""
    for p in table:
        if p.owner and p.owner not in PARTS:
            raise ValueError(f"{p.name}: no part of PlantParams holds {p.attribute!r}")


check_owners(PLANT_PARAMETERS)


def randomization_fields(cls: type[T]) -> type[T]:
    """Make ``cls`` the frozen dataclass of ``RANDOMIZABLE``'s ranges, in draw order."""
    new_fields = [
        (p.name, f"tuple[{p.hint or 'float'}, {p.hint or 'float'}] | None",
         field(default=None, metadata={"parameter": p}))
        for p in RANDOMIZABLE
    ]  # fmt: skip
    docs = field_docs([(p.name, _range_field_note(p)) for p in RANDOMIZABLE])
    return frozen_dataclass_with(cls, new_fields, f"    Fields, in draw order:\n\n{docs}")


def _range_field_note(p: PlantParameter) -> str:
    unit = f"{p.unit}, " if p.unit else ""
    return f"({unit}{p.randomize}): {p.description}"


@randomization_fields
class RandomizationConfig:
    """Optional domain randomization, drawn at every ``reset`` from the env's ``np_random``.

    Each field is ``None`` (not randomized) or an absolute ``(low, high)`` range of a table
    parameter marked ``randomize`` (``"log-uniform"`` for the wall stiffness, which spans
    decades); they are drawn in ``PlantParameter.draw`` order. A tuple-valued parameter
    takes a (low, high) pair of its values: ``wall_motion`` draws A, f, φ uniformly one by one
    (e.g. the phase), ``wall_stiffness_profile`` one u ∈ [0, 1) and takes low + u·(high − low)
    (e.g. where a step lies, which stays a step). Explicit
    ``reset(options=...)`` overrides win over randomized values.
    """

    def __post_init__(self) -> None:
        for f in fields(self):
            check = PLANT[f.name].check
            if PLANT[f.name].check_range is not None:
                bounds = getattr(self, f.name)
                value = None if bounds is None else PLANT[f.name].check_range(f.name, bounds)
                object.__setattr__(self, f.name, value)
                continue
            value = check_range(f.name, getattr(self, f.name), positive=check is check_positive)
            if value is not None:
                check(f"{f.name}[0]", value[0])  # e.g. a noise level can't be drawn below 0
            object.__setattr__(self, f.name, value)

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        """Draw one set of overrides (keys as in ``reset(options=...)``) from ``rng``."""
        draws: dict[str, Any] = {}
        for f in fields(self):  # in field order: the order of the draws from ``rng``
            bounds = getattr(self, f.name)
            if bounds is None:
                continue
            low, high = bounds
            parameter = PLANT[f.name]
            if parameter.randomize == "interpolate":  # one u for the whole value
                lo, hi = np.array(parameter.pack(low)), np.array(parameter.pack(high))
                draws[f.name] = parameter.unpack(lo + rng.uniform() * (hi - lo))
            elif parameter.pack is not None:  # every slot uniformly, in slot order
                slots = rng.uniform(parameter.pack(low), parameter.pack(high))
                draws[f.name] = parameter.unpack(slots)
            elif parameter.randomize == "log-uniform":
                draws[f.name] = float(np.exp(rng.uniform(np.log(low), np.log(high))))
            else:
                draws[f.name] = float(rng.uniform(low, high))
        return draws


@dataclass(frozen=True)
class RewardWeights:
    """Weights and normalizing scales of the reward terms (see ``TwoLinkWallEnv``'s docstring).

    The step's cost and its bounded reward (``envs.simulation.reward``):

    c = force·((F_x − F_d,x)/force_scale)²   while in contact
      + position·((x − x_d)/position_scale)²   while not in contact
      + position·((y − y_d)/position_scale)²   always
      + effort·(‖τ‖/torque_scale)²,
    r = −c/(1 + c) ∈ (−1, 0].
    """

    force: float = 1.0
    position: float = 1.0
    effort: float = 1e-3
    force_scale: float = 10.0
    position_scale: float = 0.01
    torque_scale: float = 100.0

    def __post_init__(self) -> None:
        for name in ("force", "position", "effort"):
            object.__setattr__(
                self, name, check_non_negative(f"reward.{name}", getattr(self, name))
            )
        for name in ("force_scale", "position_scale", "torque_scale"):
            object.__setattr__(self, name, check_positive(f"reward.{name}", getattr(self, name)))

    def to_array(self) -> np.ndarray:
        """``[w_force/s_F², w_pos/s_x², w_effort/s_τ²]``: the kernel's pre-divided weights
        (layout ``W_FORCE``, ``W_POSITION``, ``W_EFFORT``)."""
        row = np.empty(N_WEIGHTS)
        row[W_FORCE] = self.force / self.force_scale**2
        row[W_POSITION] = self.position / self.position_scale**2
        row[W_EFFORT] = self.effort / self.torque_scale**2
        return row


# Layout of ``RewardWeights.to_array``, the row the reward kernel reads.
W_FORCE, W_POSITION, W_EFFORT = 0, 1, 2
N_WEIGHTS = 3
