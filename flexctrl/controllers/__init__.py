"""Controllers: turn a reference joint acceleration (or a plain law) into joint torque."""

from .base import Controller, ControlOutput
from .computed_torque import computed_torque
from .pd import JointPD
from .phases import Phase, PhaseSequence
from .vs import PFVS, PIVS, RLVS, VSController

__all__ = ["PFVS", "PIVS", "RLVS", "ControlOutput", "Controller", "JointPD", "Phase",
           "PhaseSequence", "VSController", "computed_torque"]
