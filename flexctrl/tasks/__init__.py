"""Tasks: each gives rows over the arm's joint accelerations, a drift and a reference,
so that ``rows @ qdd = reference - drift``. One task per file."""

from ..model.directions import world_directions
from .end_tip import EndTipTask
from .imposed_force import ImposedForceTask
from .orientation import EndTipOrientationTask
from .path_following import PathFollowingTask, normal_directions
from .posture import PostureTask
from .targets import EndTipTarget, HoldPosition, QuinticSegment
from .task import Task, TaskRows
from .yielding_end_tip import HandYield, YieldingEndTipTask
from .yielding_path_following import YieldingPathFollowingTask

__all__ = [
    "EndTipOrientationTask",
    "EndTipTarget",
    "EndTipTask",
    "HandYield",
    "HoldPosition",
    "ImposedForceTask",
    "PathFollowingTask",
    "PostureTask",
    "QuinticSegment",
    "Task",
    "TaskRows",
    "YieldingEndTipTask",
    "YieldingPathFollowingTask",
    "normal_directions",
    "world_directions",
]
