"""flexctrl: control of manipulators on flexible (compliant) bases, on Pinocchio.

Reproduces and extends Hara, Sato and Kanamiya, "Path-Following Control of a
Flexible-Base Manipulator Considering Dynamic Singularities and External Force".
"""

from .analysis import VSMetrics, metrics_table, vs_metrics
from .controllers import (
    PFVS,
    PIVS,
    RLVS,
    Controller,
    ControlOutput,
    JointPD,
    VSController,
    computed_torque,
)
from .errors import DivergedError, FlexctrlError, InputError, ModelError
from .profiles import Constant, FromFunction, Impulse, PiecewiseConstant, TimeProfile, Zero
from .robot import FlexibleBaseRobot, load_robot, mount_on_compliant_base, paper_robot
from .sim import StateBounds, Trajectory, simulate
from .solvers import SignedClamp, SingularityConsistentSolver, SolverResult, StackedPseudoinverse
from .state import RobotState
from .tasks import (
    EndTipTarget,
    EndTipTask,
    HoldPosition,
    ImposedForceTask,
    PathFollowingTask,
    QuinticSegment,
    Task,
    TaskRows,
)

__version__ = "0.1.0"

__all__ = [
    "PFVS",
    "PIVS",
    "RLVS",
    "Constant",
    "ControlOutput",
    "Controller",
    "DivergedError",
    "EndTipTarget",
    "EndTipTask",
    "FlexctrlError",
    "FlexibleBaseRobot",
    "FromFunction",
    "HoldPosition",
    "ImposedForceTask",
    "Impulse",
    "InputError",
    "JointPD",
    "ModelError",
    "PathFollowingTask",
    "PiecewiseConstant",
    "QuinticSegment",
    "RobotState",
    "SignedClamp",
    "SingularityConsistentSolver",
    "SolverResult",
    "StackedPseudoinverse",
    "StateBounds",
    "Task",
    "TaskRows",
    "TimeProfile",
    "Trajectory",
    "VSController",
    "VSMetrics",
    "Zero",
    "computed_torque",
    "load_robot",
    "metrics_table",
    "mount_on_compliant_base",
    "paper_robot",
    "simulate",
    "vs_metrics",
]
