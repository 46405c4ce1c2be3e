"""Classical force-tracking controllers as policy objects: ANNPFTIC and its AFTIC baseline."""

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
    ControllerTrace,
    ImpedancePolicy,
)
from policies.rbf import RBFConfig
from policies.wall_estimator import WallEstimatorConfig

__all__ = [
    "AFTICConfig",
    "AFTICGains",
    "AFTICPolicy",
    "ANNPFTICConfig",
    "ANNPFTICEstimatorPolicy",
    "ANNPFTICPolicy",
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
    "WallEstimatorConfig",
]
