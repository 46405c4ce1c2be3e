"""The one registry of named policies, used by every job (``evaluate``, ``reproduce``, the study).

``build_policy(spec)`` accepts

- a registered name (``POLICIES``: ``annpftic``, ``aftic``, ``annpftic-robust``, …);
- ``package.module:Class`` — any importable class (or factory) that builds a ``Policy``
  (``policies.protocol``) with no arguments: ``forcetrack evaluate --policy mypkg.ctrl:MyPolicy``
  runs a user's controller without touching the project;
- the path of an SB3 residual model (``*.zip``,
  ``policies.residual.agent.ResidualANNPFTICPolicy``).

To add a classical controller, add one line to ``POLICIES``.
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import sys
from collections.abc import Callable

from forcetrack.policies import (
    AdmittanceGains,
    AFTICPolicy,
    ANNPFTICConfig,
    ANNPFTICEstimatorPolicy,
    ANNPFTICPolicy,
    ANNPFTICRobustConfig,
    ANNPFTICRobustPolicy,
    ControllerConfig,
    EnvironmentModel,
    ImpedancePolicy,
)
from forcetrack.policies.policy import RETUNED_GAINS, ANNPFTICRobustDynamicConfig
from forcetrack.policies.protocol import Policy
from forcetrack.train.rollout import BadActionError, policy_call


def _retuned() -> Policy:
    """ANNPFTIC with the residual box's corner a = (+1, −1, +1, +1, −1) held constant: B×2, K/4,
    K_p×1.5, K_i×400, K_d/2 — the fixed retune a residual agent has to beat to be worth it."""
    return ANNPFTICPolicy(ANNPFTICConfig(outer=RETUNED_GAINS))


def _tuned() -> Policy:
    """ANNPFTIC with the best constant factors in the residual box, tuned by Optuna on the
    training distribution (``train.study.tune_baseline``; gains in
    ``results/annpftic_tuned.json``)."""
    from forcetrack.train.study.tune_baseline import load_tuned_gains

    return ANNPFTICPolicy(ANNPFTICConfig(outer=load_tuned_gains()))


def _oracle() -> Policy:
    """PRIVILEGED, a bound and not a controller: ``annpftic-robust`` whose wall estimate is
    replaced by the true local wall (K_e(y), x_e(t), ẋ_e(t)) read at every step from the
    privileged observation (``envs.privileged``; the jobs wrap the env for it): x_e(t), ẋ_e(t)
    directly, K_e(y) the way a perfect estimate enters robust (a drop at once, a rise with its
    blend_time, bumpless, R3; docs/surfaces.md)."""
    return ANNPFTICRobustPolicy(ANNPFTICRobustConfig(environment=EnvironmentModel(privileged=True)))


def _robust_dynamic() -> Policy:
    """``annpftic-robust`` for walls that change under the tool
    (``policies.policy.robust_dynamic_settings``)."""
    return ANNPFTICRobustPolicy(ANNPFTICRobustDynamicConfig())


# The privileged reference every dynamic-surface comparison divides by (issue 20).
ORACLE = "annpftic-oracle"

POLICIES: dict[str, Callable[[], Policy]] = {
    "annpftic": ANNPFTICPolicy,
    "annpftic-literal": lambda: ANNPFTICPolicy(literal=True),
    "annpftic-retuned": _retuned,
    "annpftic-tuned": _tuned,
    "aftic": AFTICPolicy,
    "annpftic-ee": ANNPFTICEstimatorPolicy,
    "annpftic-robust": ANNPFTICRobustPolicy,
    "annpftic-admittance": lambda: ImpedancePolicy(ControllerConfig(outer=AdmittanceGains())),
    "annpftic-robust-dynamic": _robust_dynamic,
    ORACLE: _oracle,  # PRIVILEGED: reads the true wall (a bound, issue 20)
}


# The Panda's controllers (``policies.panda``, ``forcetrack/PandaWall-v0``): the two-link names
# run the Panda's n-joint version of the same controller when the env is the Panda's
# (``build_policy(spec, plant=PANDA)``); the bound has its own name. docs/panda-controllers.md.
PANDA = "panda"
PANDA_ORACLE = "panda-osc-oracle"
PANDA_POLICIES = ("annpftic", "aftic", "annpftic-robust", "annpftic-robust-dynamic", PANDA_ORACLE)


def plant_of_env(env_id: str) -> str:
    """The plant an env id simulates: ``PANDA`` for ``PandaWall``, else ``"two-link"``."""
    return PANDA if "PandaWall" in env_id else "two-link"


def _panda_policy(spec: str) -> Policy:
    from forcetrack.envs.panda.task import panda_task
    from forcetrack.policies.panda.config import PandaGeometry
    from forcetrack.policies.panda.osc_oracle import PandaOSCOracle
    from forcetrack.policies.panda.policy import PandaImpedancePolicy, panda_controller_config

    task = panda_task(1)  # the geometry is the same for both cases; F_d is observed
    if spec == PANDA_ORACLE:
        return PandaOSCOracle(task.q_home, task.R_des, surface_height=task.surface_height)
    geometry = PandaGeometry(q_home=task.q_home, r_des=task.R_des, normal=task.normal)
    return PandaImpedancePolicy(panda_controller_config(spec, geometry, task.surface_height))


def is_model(spec: str) -> bool:
    """An SB3 residual model's path."""
    return spec.endswith(".zip")


def is_import_spec(spec: str) -> bool:
    """A ``package.module:Class`` spec."""
    return ":" in spec and not is_model(spec)


_DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def _import_builder(spec: str) -> Callable[[], Policy]:
    module_name, _, attribute = spec.partition(":")
    if not _DOTTED.fullmatch(module_name) or not attribute.isidentifier():
        raise ValueError(
            f"policy {spec!r} must be package.module:Class (an absolute module path, importable "
            "from the working directory or PYTHONPATH, and a name in it)"
        )
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())  # a module in the working directory, as `python -m` finds
    try:  # ImportError, or anything the module raises while importing (a SystemExit(0) too)
        module = policy_call("it", lambda: importlib.import_module(module_name))
    except BadActionError as error:
        raise ValueError(f"policy {spec!r}: cannot import {module_name!r} ({error})") from None
    builder = getattr(module, attribute, None)
    if not callable(builder):
        raise ValueError(f"policy {spec!r}: {module_name!r} has no callable {attribute!r}")
    return builder


def build_policy(spec: str, plant: str = "two-link") -> Policy:
    """A fresh policy from a name, a ``package.module:Class`` spec or a model ``.zip`` path;
    ``plant=PANDA`` (``plant_of_env``) picks the Panda's controllers for the names that have one.
    """
    if plant == PANDA:
        if spec not in PANDA_POLICIES:
            raise ValueError(f"policy {spec!r} has no Panda version; known: {PANDA_POLICIES}")
        return _panda_policy(spec)
    if spec == PANDA_ORACLE:
        raise ValueError(f"policy {spec!r} runs on forcetrack/PandaWall-v0 only")
    if is_model(spec):
        from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

        return ResidualANNPFTICPolicy(spec)
    if is_import_spec(spec):
        builder = _import_builder(spec)
        try:  # it needs arguments (TypeError), or its __init__ raised (a SystemExit(0) too)
            policy = policy_call("it", builder)
        except BadActionError as error:
            raise ValueError(
                f"policy {spec!r}: building it with no arguments failed ({error})"
            ) from None
        if not isinstance(policy, Policy):
            raise ValueError(f"policy {spec!r} lacks predict/reset (see policies.protocol)")
        return policy
    if spec not in POLICIES:
        raise ValueError(
            f"unknown policy {spec!r}; known: {sorted(POLICIES)}, package.module:Class or a "
            "model .zip"
        )
    return POLICIES[spec]()


@functools.cache
def is_privileged(spec: str) -> bool:
    """Whether ``spec`` names a registered policy that reads the true wall (``Policy.privileged``):
    a bound, never a controller; tables label it so."""
    if spec == PANDA_ORACLE:
        return True
    return spec in POLICIES and bool(getattr(POLICIES[spec](), "privileged", False))
