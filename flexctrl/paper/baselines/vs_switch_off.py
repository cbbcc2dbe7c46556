"""Ref. [7]: pseudoinverse VS with VS switched off in the vicinity of a dynamic
singularity.

Sec. 1 and 2.2 of the paper: "through switching off VS in the vicinity [7] ... we could
achieve reactionless stable tracking control, based on proper definition of dynamics
singularities"; "it became possible to design a computed torque control law for
avoiding destabilization during the path-following, by simply removing the null-space
component in the last equation [Eq. (10)] while crossing the singularities [7]".

The law, with the switch of :class:`~flexctrl.controllers.switching.Hysteresis` on
:math:`|\\det A|`, :math:`A = [J_e; h_{bm}]`:

.. math::

    \\ddot q^{ref} = J_e^+ (\\dot v_e^{ref} - \\dot J_e \\dot q - \\dot v_b)
                     + s\\, \\beta\\, n_{J_e}(f_m^{ref}),
    \\qquad s = 1 \\text{ (VS on) or } 0 \\text{ (VS off)},

i.e. PIVS (Eq. (14), same Singularity-Consistent solver) while VS is on, and the
end-tip task alone, :math:`J_e^+ r_e`, while it is off.

Readings where the paper leaves details open: "the vicinity" is
:math:`|\\det A| <` ``threshold`` (kg m^3), the switch is evaluated on the
controller's model at each control step before solving, and it starts *on*; hysteresis
is an explicit option (``threshold_on``). While VS is on, beta follows PIVS's signed
clamp; with ``threshold >= 1/beta_max`` the clamp never acts and VS-on is
:math:`A^{-1} r`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from numpy.typing import ArrayLike

from ...controllers import PIVS
from ...model.robot import FlexibleBaseRobot
from ...sim.profiles import TimeProfile
from ...solvers import SingularityConsistentSolver
from ...solvers.linalg import min_norm_solution
from ...solvers.result import SolverResult
from ...tasks import EndTipTarget
from ...tasks.task import TaskRows
from ..laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from .switching import Hysteresis, SwitchingMixin

#: The paper's law beyond the gains (measured base acceleration, no gravity load, no
#: posture level) where vs.py names it, so that this baseline stays the paper's set-up.


@dataclass
class PrimaryOnlyWhenOff:
    """A solver that defers to ``inner`` while ``switch.active`` and otherwise returns
    the primary task's minimum-norm solution :math:`P^+ r_P` (beta reported as 0;
    ``det_A``, ``gram_root`` and ``beta_denominator`` still those of the full stack).

    Attributes:
        inner: the solver used while the switch is on.
        switch: the :class:`Hysteresis` read at each solve.
    """

    inner: SingularityConsistentSolver
    switch: Hysteresis

    def solve(self, tasks: Sequence[TaskRows]) -> SolverResult:
        """Solve ``tasks`` (primary first) according to the switch."""
        result = self.inner.solve(tasks)
        if self.switch.active:
            return result
        primary = tasks[0]
        qdd, degenerate = min_norm_solution(primary.rows, primary.reference - primary.drift,
                                            damping=0.0,
                                            rank_threshold=self.inner.rank_threshold,
                                            rcond=self.inner.rcond)
        return dataclasses.replace(result, qdd=qdd, beta=0.0, clamped=False,
                                   degenerate=degenerate, null_vector=None)


class VSSwitchOff(SwitchingMixin, PIVS):
    """PIVS with VS switched off while :math:`|\\det A|` is small [7].

    Logs, besides PIVS's signals, ``vs_active`` (1: VS on, 0: off) and
    ``switch_measure`` (the ``|det A|`` the switch used, kg m^3); ``describe()["switch"]``
    lists the switch times (s).

    Args:
        robot: the controller's model.
        target: desired end-tip motion, or a world point (3,) to hold, m.
        threshold: VS is switched off when ``|det A|`` falls below this, kg m^3 (> 0).
        threshold_on: VS is switched on again when ``|det A|`` reaches this, kg m^3
            (>= ``threshold``; default ``threshold``: no hysteresis).
        K_p, K_v, g_b, f_m_des, v_b_des, beta_max, directions: as for :class:`PIVS`
            (1/s^2, 1/s, N s/m, N, m/s, 1/(kg m^3)).
    """

    label = "VS-off [7]"

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike, *,
                 threshold: float, threshold_on: float | None = None,
                 K_p: ArrayLike = PAPER_K_P, K_v: ArrayLike = PAPER_K_V,
                 g_b: ArrayLike = PAPER_G_B,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, beta_max: float = PAPER_BETA_MAX,
                 directions: str | ArrayLike = "xy") -> None:
        self.switch = Hysteresis(threshold, threshold_on)
        self._paper_law(robot, target, K_p=K_p, K_v=K_v, g_b=g_b, f_m_des=f_m_des,
                        v_b_des=v_b_des, beta_max=beta_max, directions=directions, vs_axes=None,
                        static_load=None, vs_damping_ratio=1.0, base_acceleration="measured")
        self.solver = PrimaryOnlyWhenOff(self.solver, self.switch)
