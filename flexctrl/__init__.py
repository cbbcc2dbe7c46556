"""flexctrl: control of manipulators on flexible (compliant) bases, on Pinocchio.

The library: a robot on a compliant base (:mod:`flexctrl.model`), tasks
(:mod:`flexctrl.tasks`), solvers (:mod:`flexctrl.solvers`), controllers
(:mod:`flexctrl.controllers`), the simulator (:mod:`flexctrl.sim`), analysis
(:mod:`flexctrl.analysis`), studies (:mod:`flexctrl.studies`) and views
(:mod:`flexctrl.views`). The paper it began with - Hara, Sato and Kanamiya,
"Path-Following Control of a Flexible-Base Manipulator Considering Dynamic
Singularities and External Force" - is a worked example built on it,
:mod:`flexctrl.paper` (imported on first use: ``flexctrl.paper.paper_robot()``).
"""

from . import _compat

_compat.install()

from . import analysis  # noqa: E402 - after the old module paths are installed
from .analysis import (  # noqa: E402
    VSComparison,
    VSMetrics,
    closed_loop_modes,
    compare_runs,
    metrics_table,
    vs_metrics,
)
from .controllers import (  # noqa: E402
    PFVS,
    PIVS,
    RLVS,
    Controller,
    ControlOutput,
    EndTipReachWarning,
    HandPosture,
    JointPD,
    Level,
    Phase,
    PhaseSequence,
    RigidArm,
    VSController,
    VSDampingWarning,
    VSReachWarning,
    computed_torque,
    reference_for,
)
from .errors import DivergedError, FlexctrlError, InputError, ModelError  # noqa: E402
from .model.loaders import example_robot_urdf, load_robot  # noqa: E402
from .model.mounting import mount_on_compliant_base, robot_from_spec  # noqa: E402
from .model.robot import FlexibleBaseRobot  # noqa: E402
from .model.state import RobotState  # noqa: E402
from .model.urdf_export import write_urdf  # noqa: E402
from .sim import PinocchioPlant, Plant, StateBounds, Trajectory, simulate  # noqa: E402
from .sim.profiles import (  # noqa: E402
    Constant,
    FromFunction,
    Impulse,
    PiecewiseConstant,
    TimeProfile,
    Zero,
)
from .solvers import (  # noqa: E402
    DampedLevel,
    ExactLevel,
    HierarchicalSolver,
    SignedClamp,
    SingularityConsistentLevel,
    SingularityConsistentSolver,
    SolverResult,
    StackedPseudoinverse,
)
from .tasks import (  # noqa: E402
    EndTipOrientationTask,
    EndTipTarget,
    EndTipTask,
    HoldPosition,
    ImposedForceTask,
    PathFollowingTask,
    PostureTask,
    QuinticSegment,
    Task,
    TaskRows,
    YieldingEndTipTask,
    YieldingPathFollowingTask,
)
from .views.figures import vs_figure  # noqa: E402

__version__ = "0.1.0"

#: imported on first use (they import meshcat, or the paper's example)
_LAZY = {"MeshcatView": "flexctrl.views.scene", "export_html": "flexctrl.views.html",
         "paper": "flexctrl.paper"}

__all__ = [
    "PFVS",
    "PIVS",
    "RLVS",
    "Constant",
    "ControlOutput",
    "Controller",
    "DampedLevel",
    "DivergedError",
    "EndTipOrientationTask",
    "EndTipReachWarning",
    "EndTipTarget",
    "EndTipTask",
    "ExactLevel",
    "FlexctrlError",
    "FlexibleBaseRobot",
    "FromFunction",
    "HandPosture",
    "HierarchicalSolver",
    "HoldPosition",
    "ImposedForceTask",
    "Impulse",
    "InputError",
    "JointPD",
    "Level",
    "MeshcatView",
    "ModelError",
    "PathFollowingTask",
    "Phase",
    "PhaseSequence",
    "PiecewiseConstant",
    "PinocchioPlant",
    "Plant",
    "PostureTask",
    "QuinticSegment",
    "RigidArm",
    "RobotState",
    "SignedClamp",
    "SingularityConsistentLevel",
    "SingularityConsistentSolver",
    "SolverResult",
    "StackedPseudoinverse",
    "StateBounds",
    "Task",
    "TaskRows",
    "TimeProfile",
    "Trajectory",
    "VSComparison",
    "VSController",
    "VSDampingWarning",
    "VSMetrics",
    "VSReachWarning",
    "YieldingEndTipTask",
    "YieldingPathFollowingTask",
    "Zero",
    "analysis",
    "closed_loop_modes",
    "compare_runs",
    "computed_torque",
    "example_robot_urdf",
    "export_html",
    "load_robot",
    "metrics_table",
    "mount_on_compliant_base",
    "reference_for",
    "robot_from_spec",
    "simulate",
    "vs_figure",
    "vs_metrics",
    "write_urdf",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module = importlib.import_module(_LAZY[name])
        return module if name == "paper" else getattr(module, name)
    return _compat.moved_name(__name__, name)
