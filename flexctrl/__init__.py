"""flexctrl: control of manipulators on flexible (compliant) bases, on Pinocchio.

Reproduces and extends Hara, Sato and Kanamiya, "Path-Following Control of a
Flexible-Base Manipulator Considering Dynamic Singularities and External Force".
"""

from . import analysis, signals
from .analysis import VSMetrics, metrics_table, vs_metrics
from .controllers import (
    PFVS,
    PIVS,
    RLVS,
    Controller,
    ControlOutput,
    HandPosture,
    JointPD,
    Phase,
    PhaseSequence,
    RigidArm,
    VSController,
    computed_torque,
    reference_for,
)
from .errors import DivergedError, FlexctrlError, InputError, ModelError
from .loaders import (
    example_robot_urdf,
    load_robot,
    mount_on_compliant_base,
    paper_robot,
    robot_from_spec,
)
from .planning import MomentShiftPlan, RLMArea, goal_moment_range, plan_moment_shift, rlm_area
from .profiles import Constant, FromFunction, Impulse, PiecewiseConstant, TimeProfile, Zero
from .robot import FlexibleBaseRobot
from .sim import PinocchioPlant, Plant, StateBounds, Trajectory, simulate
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
from .urdf_export import write_urdf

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
    "HandPosture",
    "HoldPosition",
    "ImposedForceTask",
    "Impulse",
    "InputError",
    "JointPD",
    "ModelError",
    "MomentShiftPlan",
    "PathFollowingTask",
    "Phase",
    "PhaseSequence",
    "PiecewiseConstant",
    "PinocchioPlant",
    "Plant",
    "QuinticSegment",
    "RLMArea",
    "RigidArm",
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
    "analysis",
    "computed_torque",
    "example_robot_urdf",
    "goal_moment_range",
    "load_robot",
    "metrics_table",
    "mount_on_compliant_base",
    "paper_robot",
    "plan_moment_shift",
    "reference_for",
    "rlm_area",
    "robot_from_spec",
    "signals",
    "simulate",
    "vs_metrics",
    "write_urdf",
]

# the predecessors' controllers, Refs. [5]-[8] (flexctrl.controllers)
from .controllers import NullSpaceVS, RLMTracking, VSMomentumSwitch, VSSwitchOff

__all__ += ["NullSpaceVS", "RLMTracking", "VSMomentumSwitch", "VSSwitchOff"]
