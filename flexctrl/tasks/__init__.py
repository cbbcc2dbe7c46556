"""Tasks: each gives rows over the arm's joint accelerations, a drift and a reference,
so that ``rows @ qdd = reference - drift``. One task per file."""

from .end_tip import EndTipTask, world_directions
from .imposed_force import ImposedForceTask
from .path_following import PathFollowingTask, normal_directions
from .targets import EndTipTarget, HoldPosition, QuinticSegment
from .task import Task, TaskRows

__all__ = [
    "EndTipTarget",
    "EndTipTask",
    "HoldPosition",
    "ImposedForceTask",
    "PathFollowingTask",
    "QuinticSegment",
    "Task",
    "TaskRows",
    "normal_directions",
    "world_directions",
]
