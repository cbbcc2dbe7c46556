"""The predecessors the paper compares itself with, Refs. [5]-[8]: reactionless
tracking [5], null-space VS [6], VS switched off near a singularity [7], and the
momentum switch [8]."""

from .nullspace_vs import ClassicalPrioritySolver, NullSpaceVS
from .rlm_tracking import RLMTracking
from .switching import Hysteresis
from .vs_momentum_switch import VSMomentumSwitch
from .vs_switch_off import VSSwitchOff

__all__ = ["ClassicalPrioritySolver", "Hysteresis", "NullSpaceVS", "RLMTracking",
           "VSMomentumSwitch", "VSSwitchOff"]
