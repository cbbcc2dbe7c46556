"""Planning: the reactionless-motion area and the desired imposed force that shifts it."""

from .moment import MomentShiftPlan, RestPrediction, plan_moment_shift, predict_rest
from .rlm import GoalMomentRange, RLMArea, arm_moment, goal_moment_range, joint_limits, rlm_area
from .singularity import det_A, det_A_grid, det_A_many

__all__ = ["GoalMomentRange", "MomentShiftPlan", "RLMArea", "RestPrediction", "arm_moment",
           "det_A", "det_A_grid", "det_A_many", "goal_moment_range", "joint_limits",
           "plan_moment_shift", "predict_rest", "rlm_area"]
