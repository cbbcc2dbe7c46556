"""Controllers: turn a reference joint acceleration (or a plain law) into joint torque."""

from .base import Controller, ControlOutput, FeedthroughWarning
from .computed_torque import computed_torque
from .nullspace_vs import ClassicalPrioritySolver, NullSpaceVS
from .pd import JointPD
from .phases import Phase, PhaseSequence
from .reference import HandPosture, RigidArm, reference_for
from .rlm_tracking import RLMTracking
from .switching import Hysteresis
from .vs import (
    DEFAULT_K_P,
    DEFAULT_K_V,
    DEFAULT_POSTURE_GAINS,
    DEFAULT_VS_DAMPING,
    DEFAULT_VS_DAMPING_LEAST_SQUARES,
    DEFAULT_VS_DAMPING_RATIO,
    PAPER_LAW,
    PFVS,
    PIVS,
    RLVS,
    VSController,
    VSReachWarning,
    default_vs_method,
)
from .vs_momentum_switch import VSMomentumSwitch
from .vs_switch_off import VSSwitchOff

__all__ = [
    "DEFAULT_K_P",
    "DEFAULT_K_V",
    "DEFAULT_POSTURE_GAINS",
    "DEFAULT_VS_DAMPING",
    "DEFAULT_VS_DAMPING_LEAST_SQUARES",
    "DEFAULT_VS_DAMPING_RATIO",
    "PAPER_LAW",
    "PFVS",
    "PIVS",
    "RLVS",
    "ControlOutput",
    "Controller",
    "FeedthroughWarning",
    "HandPosture",
    "JointPD",
    "Phase",
    "PhaseSequence",
    "RigidArm",
    "VSController",
    "VSReachWarning",
    "computed_torque",
    "default_vs_method",
    "reference_for",
]
# the predecessors' controllers, Refs. [5]-[8]
__all__ += ["ClassicalPrioritySolver", "Hysteresis", "NullSpaceVS", "RLMTracking",
            "VSMomentumSwitch", "VSSwitchOff"]
