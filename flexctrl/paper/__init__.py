"""The paper as a worked example: Hara, Sato and Kanamiya, "Path-Following Control of a
Flexible-Base Manipulator Considering Dynamic Singularities and External Force",
written against flexctrl's public API.

* :mod:`~flexctrl.paper.robot` - its robot (Table 1);
* :mod:`~flexctrl.paper.laws` - its Sec. 5.1 gains (``PIVS.paper(robot, **PAPER_GAINS)``);
* :mod:`~flexctrl.paper.scenarios` - its Sec. 5 set-ups as data and one-call runs;
* :mod:`~flexctrl.paper.baselines` - Refs. [5]-[8];
* :mod:`~flexctrl.paper.rlm`, :mod:`~flexctrl.paper.moment` - the 1-DOF planning of
  Sec. 3: the reactionless-motion area and the imposed force that shifts it;
* :mod:`~flexctrl.paper.figures`, :mod:`~flexctrl.paper.reproduction` - Figs. 4-7;
* :mod:`~flexctrl.paper.sweeps`, :mod:`~flexctrl.paper.compare` - its studies on the
  sweep engine (its scenario kind ``paper`` is an entry point: specs load it by name).
"""

from . import sweeps
from .baselines import NullSpaceVS, RLMTracking, VSMomentumSwitch, VSSwitchOff
from .laws import (
    PAPER_BETA_MAX,
    PAPER_G_B,
    PAPER_GAINS,
    PAPER_K_P,
    PAPER_K_V,
    PAPER_LAW,
    PAPER_PFVS_GAINS,
)
from .moment import MomentShiftPlan, RestPrediction, plan_moment_shift, predict_rest
from .rlm import GoalMomentRange, RLMArea, arm_moment, goal_moment_range, joint_limits, rlm_area
from .robot import paper_robot
from .scenarios import (
    PAPER_Q0_DEG,
    GrossMotionStudy,
    VSStudy,
    paper_impulse,
    paper_initial_configuration,
)

__all__ = [
    "PAPER_BETA_MAX",
    "PAPER_GAINS",
    "PAPER_G_B",
    "PAPER_K_P",
    "PAPER_K_V",
    "PAPER_LAW",
    "PAPER_PFVS_GAINS",
    "PAPER_Q0_DEG",
    "GoalMomentRange",
    "GrossMotionStudy",
    "MomentShiftPlan",
    "NullSpaceVS",
    "RLMArea",
    "RLMTracking",
    "RestPrediction",
    "VSMomentumSwitch",
    "VSStudy",
    "VSSwitchOff",
    "arm_moment",
    "goal_moment_range",
    "joint_limits",
    "paper_impulse",
    "paper_initial_configuration",
    "paper_robot",
    "plan_moment_shift",
    "predict_rest",
    "rlm_area",
    "sweeps",
]
