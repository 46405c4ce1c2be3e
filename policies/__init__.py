"""Classical force-tracking controllers as policy objects: ANNPFTIC and its AFTIC baseline."""

from policies.config import (
    AdaptationConfig,
    AFTICGains,
    ContactLogicConfig,
    ControllerConfig,
    EnvironmentModel,
    InnerLoopGains,
    NominalModel,
    PIDImpedanceGains,
)
from policies.policy import (
    AFTICConfig,
    AFTICPolicy,
    ANNPFTICConfig,
    ANNPFTICPolicy,
    ControllerTrace,
    ImpedancePolicy,
)
from policies.rbf import RBFConfig

__all__ = [
    "AFTICConfig",
    "AFTICGains",
    "AFTICPolicy",
    "ANNPFTICConfig",
    "ANNPFTICPolicy",
    "AdaptationConfig",
    "ContactLogicConfig",
    "ControllerConfig",
    "ControllerTrace",
    "EnvironmentModel",
    "ImpedancePolicy",
    "InnerLoopGains",
    "NominalModel",
    "PIDImpedanceGains",
    "RBFConfig",
]
