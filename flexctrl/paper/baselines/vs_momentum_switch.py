"""Ref. [8]: switching from VS to momentum conservation (reactionless motion) in the
vicinity of a dynamic singularity, and back.

Sec. 1 of the paper: "through switching off VS in the vicinity [7] or switching from
VS to momentum conservation (and vice versa) [8] we could achieve reactionless stable
tracking control, based on proper definition of dynamics singularities. These
switching control strategies show a good performance but the setting of control gains
and proper thresholds for the definition of dynamic singularities is not as
straightforward."

The law: the stack of RLVS (Eq. (13)), the imposed force first and the end-tip task
through the Singularity-Consistent null vector, with the imposed-force reference
switched by :class:`~flexctrl.controllers.switching.Hysteresis` on :math:`|\\det A|`:

.. math::

    f_m^{ref} = \\begin{cases} f_m^{des} + g_b v_b & \\text{VS on} \\\\
                               0 & \\text{VS off (momentum conservation)} \\end{cases}

With :math:`f_m^{ref} = 0` the arm's momentum relative to the base is conserved
(:math:`\\ddot X = F_m = 0`): the motion is reactionless, the end-tip task of
Ref. [5] (:class:`~flexctrl.controllers.rlm_tracking.RLMTracking`).

Readings where the paper leaves details open: the vicinity is
:math:`|\\det A| <` ``threshold`` (kg m^3), evaluated on the controller's model before
each solve; the switch starts on; hysteresis is the explicit option ``threshold_on``.
The priority is an explicit option: ``primary="force"`` (default, RLVS's stack:
momentum is conserved exactly while off) or ``"end_tip"`` (PIVS's stack, the force
through the null vector).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ...controllers import VSController
from ...controllers.prioritized import end_tip_task, imposed_force_task
from ...errors import InputError
from ...model.robot import FlexibleBaseRobot
from ...model.state import RobotState
from ...sim.profiles import TimeProfile
from ...solvers import SingularityConsistentSolver
from ...tasks import EndTipTarget, ImposedForceTask
from ...tasks.task import TaskRows
from ..laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from .switching import Hysteresis, SwitchingMixin


class SwitchedImposedForce(ImposedForceTask):
    """The imposed-force task of ``task`` with its reference replaced by zero while
    ``switch`` is off (momentum conservation). Rows and drift are unchanged."""

    def __init__(self, task: ImposedForceTask, switch: Hysteresis) -> None:
        self.__dict__.update(task.__dict__)
        self.switch = switch
        self._zero = np.zeros(task.dimension)

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        if self.switch.active:
            return super().reference(state, t)
        return self._zero.copy()

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        return TaskRows(self.name, state.H_bm, state.c_b, self.reference(state, t))


class VSMomentumSwitch(SwitchingMixin, VSController):
    """VS away from dynamic singularities, momentum conservation near them [8].

    Logs, besides RLVS's signals, ``vs_active`` (1: VS, 0: momentum conservation) and
    ``switch_measure`` (the ``|det A|`` the switch used, kg m^3); ``describe()["switch"]``
    lists the switch times (s).

    Args:
        robot: the controller's model.
        target: desired end-tip motion, or a world point (3,) to hold, m.
        threshold: switch to momentum conservation when ``|det A|`` falls below this,
            kg m^3 (> 0).
        threshold_on: back to VS when ``|det A|`` reaches this, kg m^3 (>= ``threshold``;
            default ``threshold``: no hysteresis).
        primary: ``"force"`` (RLVS's stack) or ``"end_tip"`` (PIVS's stack).
        K_p, K_v, g_b, f_m_des, v_b_des, beta_max, directions: as for
            :class:`~flexctrl.controllers.vs.RLVS` (1/s^2, 1/s, N s/m, N, m/s,
            1/(kg m^3)).
    """

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike, *,
                 threshold: float, threshold_on: float | None = None,
                 primary: str = "force",
                 K_p: ArrayLike = PAPER_K_P, K_v: ArrayLike = PAPER_K_V,
                 g_b: ArrayLike = PAPER_G_B,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, beta_max: float = PAPER_BETA_MAX,
                 directions: str | ArrayLike = "xy") -> None:
        if primary not in ("force", "end_tip"):
            raise InputError(f"primary must be 'force' or 'end_tip', got {primary!r}")
        self.switch = Hysteresis(threshold, threshold_on)
        self.primary = primary
        end_tip = end_tip_task(robot, target, K_p, K_v, directions)
        force = SwitchedImposedForce(imposed_force_task(robot, g_b, f_m_des, v_b_des),
                                     self.switch)
        stack = [force, end_tip] if primary == "force" else [end_tip, force]
        super().__init__(robot, stack, SingularityConsistentSolver(beta_max=beta_max),
                         end_tip=end_tip, imposed_force=force, name="VS/MC [8]")

    def describe(self) -> dict:
        return {**super().describe(), "primary": self.primary}
