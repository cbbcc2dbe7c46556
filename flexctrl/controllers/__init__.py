"""Controllers: turn a reference joint acceleration (or a plain law) into joint torque."""

from .base import Controller, ControlOutput
from .pd import JointPD

__all__ = ["ControlOutput", "Controller", "JointPD"]
