"""Classical force-tracking controllers as policy objects: ANNPFTIC, its AFTIC and admittance
baselines, and ANNPFTIC variants for unknown walls (``annpftic-ee``, ``annpftic-robust``).

``policies.protocol.Policy`` is what the jobs call; ``docs/architecture.md`` shows the layers."""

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
