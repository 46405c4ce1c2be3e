"""Classical force-tracking controllers as policy objects: ANNPFTIC, its AFTIC and admittance
baselines, and ANNPFTIC variants for unknown walls (``annpftic-ee``, ``annpftic-robust``).

``policies.protocol.Policy`` is what the jobs call; ``docs/architecture.md`` shows the layers.

Importing this package is cheap, as ``envs`` is: the names below load their modules (and numba)
on first access, so ``import policies.residual`` (a ``gymnasium.envs`` entry point, called at
``import gymnasium``) loads no controller."""

from __future__ import annotations

from typing import TYPE_CHECKING

from forcetrack.envs.lazy import lazy_attributes

# Public name -> the module that defines it (loaded on first access, PEP 562).
_LAZY = {
    "AdaptationConfig": "forcetrack.policies.config",
    "ContactLogicConfig": "forcetrack.policies.config",
    "ControllerConfig": "forcetrack.policies.config",
    "EnvironmentEstimation": "forcetrack.policies.config",
    "EnvironmentModel": "forcetrack.policies.config",
    "InnerLoopGains": "forcetrack.policies.config",
    "NominalModel": "forcetrack.policies.config",
    "AdmittanceGains": "forcetrack.policies.outer_admittance",
    "AFTICGains": "forcetrack.policies.outer_aftic",
    "OuterGains": "forcetrack.policies.outer_gains",
    "PIDImpedanceGains": "forcetrack.policies.outer_pid",
    "AFTICConfig": "forcetrack.policies.policy",
    "AFTICPolicy": "forcetrack.policies.policy",
    "ANNPFTICConfig": "forcetrack.policies.policy",
    "ANNPFTICEstimatorPolicy": "forcetrack.policies.policy",
    "ANNPFTICPolicy": "forcetrack.policies.policy",
    "ANNPFTICRobustConfig": "forcetrack.policies.policy",
    "ANNPFTICRobustPolicy": "forcetrack.policies.policy",
    "ControllerTrace": "forcetrack.policies.policy",
    "ImpedancePolicy": "forcetrack.policies.policy",
    "Policy": "forcetrack.policies.protocol",
    "RBFConfig": "forcetrack.policies.rbf",
    "RobustConfig": "forcetrack.policies.robust",
    "WallEstimatorConfig": "forcetrack.policies.wall_estimator",
}

if TYPE_CHECKING:
    from forcetrack.policies.config import (
        AdaptationConfig,
        ContactLogicConfig,
        ControllerConfig,
        EnvironmentEstimation,
        EnvironmentModel,
        InnerLoopGains,
        NominalModel,
    )
    from forcetrack.policies.outer_admittance import AdmittanceGains
    from forcetrack.policies.outer_aftic import AFTICGains
    from forcetrack.policies.outer_gains import OuterGains
    from forcetrack.policies.outer_pid import PIDImpedanceGains
    from forcetrack.policies.policy import (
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
    from forcetrack.policies.protocol import Policy
    from forcetrack.policies.rbf import RBFConfig
    from forcetrack.policies.robust import RobustConfig
    from forcetrack.policies.wall_estimator import WallEstimatorConfig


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
