"""Classical force-tracking controllers as policy objects: ANNPFTIC, its AFTIC and admittance
baselines, and ANNPFTIC variants for unknown walls (``annpftic-ee``, ``annpftic-robust``).

``policies.protocol.Policy`` is what the jobs call; ``docs/architecture.md`` shows the layers.

Importing this package is cheap, as ``envs`` is: the names below load their modules (and numba)
on first access, so ``import policies.residual`` (a ``gymnasium.envs`` entry point, called at
``import gymnasium``) loads no controller."""

from __future__ import annotations

from typing import TYPE_CHECKING

from envs.lazy import lazy_attributes

# Public name -> the module that defines it (loaded on first access, PEP 562).
_LAZY = {
    "AdaptationConfig": "policies.config",
    "ContactLogicConfig": "policies.config",
    "ControllerConfig": "policies.config",
    "EnvironmentEstimation": "policies.config",
    "EnvironmentModel": "policies.config",
    "InnerLoopGains": "policies.config",
    "NominalModel": "policies.config",
    "AdmittanceGains": "policies.outer_admittance",
    "AFTICGains": "policies.outer_aftic",
    "OuterGains": "policies.outer_gains",
    "PIDImpedanceGains": "policies.outer_pid",
    "AFTICConfig": "policies.policy",
    "AFTICPolicy": "policies.policy",
    "ANNPFTICConfig": "policies.policy",
    "ANNPFTICEstimatorPolicy": "policies.policy",
    "ANNPFTICPolicy": "policies.policy",
    "ANNPFTICRobustConfig": "policies.policy",
    "ANNPFTICRobustPolicy": "policies.policy",
    "ControllerTrace": "policies.policy",
    "ImpedancePolicy": "policies.policy",
    "Policy": "policies.protocol",
    "RBFConfig": "policies.rbf",
    "RobustConfig": "policies.robust",
    "WallEstimatorConfig": "policies.wall_estimator",
}

if TYPE_CHECKING:
    from policies.config import (
        AdaptationConfig,
        ContactLogicConfig,
        ControllerConfig,
        EnvironmentEstimation,
        EnvironmentModel,
        InnerLoopGains,
        NominalModel,
    )
    from policies.outer_admittance import AdmittanceGains
    from policies.outer_aftic import AFTICGains
    from policies.outer_gains import OuterGains
    from policies.outer_pid import PIDImpedanceGains
    from policies.policy import (
        AFTICConfig,
        AFTICPolicy,
        ANNPFTICConfig,
        ANNPFTICEstimatorPolicy,
        ANNPFTICPolicy,
        ANNPFTICRobustConfig,
        ANNPFTICRobustPolicy,
        ControllerTrace,
        ImpedancePolicy,
    )
    from policies.protocol import Policy
    from policies.rbf import RBFConfig
    from policies.robust import RobustConfig
    from policies.wall_estimator import WallEstimatorConfig


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())


__all__ = [
    "AFTICConfig",
    "AFTICGains",
    "AFTICPolicy",
    "ANNPFTICConfig",
    "ANNPFTICEstimatorPolicy",
    "ANNPFTICPolicy",
    "ANNPFTICRobustConfig",
    "ANNPFTICRobustPolicy",
    "AdaptationConfig",
    "AdmittanceGains",
    "ContactLogicConfig",
    "ControllerConfig",
    "ControllerTrace",
    "EnvironmentEstimation",
    "EnvironmentModel",
    "ImpedancePolicy",
    "InnerLoopGains",
    "NominalModel",
    "OuterGains",
    "PIDImpedanceGains",
    "Policy",
    "RBFConfig",
    "RobustConfig",
    "WallEstimatorConfig",
]
