"""Controllers: turn a reference joint acceleration (or a plain law) into joint torque."""

from .base import Controller, ControlOutput, FeedthroughWarning
from .computed_torque import computed_torque
from .defaults import (
    DEFAULT_HAND_TOLERANCE,
    DEFAULT_K_P,
    DEFAULT_K_V,
    DEFAULT_POSTURE_DAMPING_FACTORS,
    DEFAULT_POSTURE_DAMPING_GAIN,
    DEFAULT_POSTURE_GAINS,
    DEFAULT_REACH_THRESHOLD,
    DEFAULT_STABILIZING_DAMPINGS,
    DEFAULT_STABILIZING_SHARE,
    DEFAULT_VS_DAMPING,
    DEFAULT_VS_DAMPING_CHOICE_GAIN,
    DEFAULT_VS_DAMPING_CHOICE_THRESHOLD,
    DEFAULT_VS_DAMPING_CHOICES,
    DEFAULT_VS_DAMPING_LEAST_SQUARES,
    DEFAULT_VS_DAMPING_RATIO,
    default_vs_method,
)
from .first_step import VSDampingWarning
from .level import Level
from .pd import JointPD
from .pfvs import PFVS
from .phases import Phase, PhaseSequence
from .prioritized import PIVS, RLVS
from .reach_warnings import EndTipReachWarning, VSReachWarning
from .reference import HandPosture, RigidArm, reference_for
from .vs import VSController

__all__ = [
    "DEFAULT_HAND_TOLERANCE",
    "DEFAULT_K_P",
    "DEFAULT_K_V",
    "DEFAULT_POSTURE_DAMPING_FACTORS",
    "DEFAULT_POSTURE_DAMPING_GAIN",
    "DEFAULT_POSTURE_GAINS",
    "DEFAULT_REACH_THRESHOLD",
    "DEFAULT_STABILIZING_DAMPINGS",
    "DEFAULT_STABILIZING_SHARE",
    "DEFAULT_VS_DAMPING",
    "DEFAULT_VS_DAMPING_CHOICES",
    "DEFAULT_VS_DAMPING_CHOICE_GAIN",
    "DEFAULT_VS_DAMPING_CHOICE_THRESHOLD",
    "DEFAULT_VS_DAMPING_LEAST_SQUARES",
    "DEFAULT_VS_DAMPING_RATIO",
    "PFVS",
    "PIVS",
    "RLVS",
    "ControlOutput",
    "Controller",
    "EndTipReachWarning",
    "FeedthroughWarning",
    "HandPosture",
    "JointPD",
    "Level",
    "Phase",
    "PhaseSequence",
    "RigidArm",
    "VSController",
    "VSDampingWarning",
    "VSReachWarning",
    "computed_torque",
    "default_vs_method",
    "reference_for",
]


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
