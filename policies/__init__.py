"""Classical force-tracking controllers as policy objects: ANNPFTIC, its AFTIC baseline, and
ANNPFTIC variants for unknown walls (``annpftic-ee``, ``annpftic-robust``)."""

from policies.config import (
    AdaptationConfig,
    AFTICGains,
    ContactLogicConfig,
    ControllerConfig,
    EnvironmentEstimation,
    EnvironmentModel,
    InnerLoopGains,
    NominalModel,
    PIDImpedanceGains,
)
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
    "ContactLogicConfig",
    "ControllerConfig",
    "ControllerTrace",
    "EnvironmentEstimation",
    "EnvironmentModel",
    "ImpedancePolicy",
    "InnerLoopGains",
    "NominalModel",
    "PIDImpedanceGains",
    "RBFConfig",
    "RobustConfig",
    "WallEstimatorConfig",
]
