"""Planning: the reactionless-motion area and the desired imposed force that shifts it."""

from .rlm import GoalMomentRange, RLMArea, arm_moment, goal_moment_range, joint_limits, rlm_area

__all__ = ["GoalMomentRange", "RLMArea", "arm_moment", "goal_moment_range", "joint_limits",
           "rlm_area"]
