"""flexctrl: control of manipulators on flexible (compliant) bases, on Pinocchio.

Reproduces and extends Hara, Sato and Kanamiya, "Path-Following Control of a
Flexible-Base Manipulator Considering Dynamic Singularities and External Force".
"""

from .controllers import Controller, ControlOutput, JointPD
from .errors import DivergedError, FlexctrlError, InputError, ModelError
from .profiles import Constant, FromFunction, Impulse, PiecewiseConstant, TimeProfile, Zero
from .robot import FlexibleBaseRobot, load_robot, mount_on_compliant_base, paper_robot
from .sim import StateBounds, Trajectory, simulate
from .state import RobotState

__version__ = "0.1.0"

__all__ = [
    "Constant",
    "ControlOutput",
    "Controller",
    "DivergedError",
    "FlexctrlError",
    "FlexibleBaseRobot",
    "FromFunction",
    "Impulse",
    "InputError",
    "JointPD",
    "ModelError",
    "PiecewiseConstant",
    "RobotState",
    "StateBounds",
    "TimeProfile",
    "Trajectory",
    "Zero",
    "load_robot",
    "mount_on_compliant_base",
    "paper_robot",
    "simulate",
]
