"""The three vibration-suppression (VS) controllers of Sec. 4.

Each is a task stack, a solver and the computed torque of Eq. (12):

* :class:`PIVS` - pseudoinverse VS, Eq. (14): end-tip task first, imposed force
  through a Singularity-Consistent null-space vector.
* :class:`RLVS` - reactionless VS, Eq. (13): imposed force first, end-tip task
  through the null-space vector.
* :class:`PFVS` - path-following VS, Eq. (15): the end-tip task normal to the path
  and the imposed force, stacked, :math:`\\ddot q = B^+ r`.

All three log, at every control step: ``det_A`` (:math:`\\det [J_e; H_{bm}]` over the
end-tip plane), ``beta`` (NaN for PFVS), ``clamped``, ``det_B`` (PFVS only:
:math:`\\sqrt{\\det(B B^T)}`), ``end_tip_error`` (:math:`x_e^{des} - x_e` in the
plane, m), ``f_m_ref`` (N) and ``qdd_ref`` (rad/s^2).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..profiles import TimeProfile
from ..robot import FlexibleBaseRobot
from ..solvers import SingularityConsistentSolver, StackedPseudoinverse
from ..solvers.linalg import singularity_measure
from ..state import RobotState
from ..tasks import EndTipTarget, EndTipTask, ImposedForceTask, PathFollowingTask, Task
from .base import Controller, ControlOutput
from .computed_torque import computed_torque

#: Sec. 5.1's gains: K_v = diag(3, 3) x 1e2 1/s, K_p = diag(4, 4) x 1e4 1/s^2,
#: g_b = 20 N s/m, beta_max = 1e4.
PAPER_K_V = 3.0e2
PAPER_K_P = 4.0e4
PAPER_G_B = 20.0
PAPER_BETA_MAX = 1.0e4


class VSController(Controller):
    """A task stack solved by ``solver`` and turned into torque by Eq. (12).

    Args:
        robot: the controller's model.
        tasks: the stack, in the solver's order (primary first).
        solver: an object with ``solve(rows) -> SolverResult``.
        end_tip: the end-tip task over the whole plane, used for ``det_A`` and the
            logged ``end_tip_error`` (it need not be in the stack).
        imposed_force: the imposed-force task (for ``det_A`` and ``f_m_ref``).
        name: short name for figures (``"PIVS"``, ...).
    """

    def __init__(self, robot: FlexibleBaseRobot, tasks: Sequence[Task], solver, *,
                 end_tip: EndTipTask, imposed_force: ImposedForceTask, name: str) -> None:
        super().__init__(robot)
        self.tasks = tuple(tasks)
        self.solver = solver
        self.end_tip = end_tip
        self.imposed_force = imposed_force
        self.name = name
        if not any(task is imposed_force for task in self.tasks):
            raise InputError("the imposed-force task must be part of the stack")
        self._force_index = next(i for i, task in enumerate(self.tasks) if task is imposed_force)
        self._end_tip_index = next((i for i, task in enumerate(self.tasks) if task is end_tip),
                                   None)
        # PIVS solves exactly A = [J_e; H_bm] and RLVS its row permutation
        # [H_bm; J_e], whose determinant differs by (-1)^(k m): reuse the solver's.
        square = robot.k + end_tip.dimension == robot.n
        if square and self.tasks == (end_tip, imposed_force):
            self._det_a_sign = 1.0
        elif square and self.tasks == (imposed_force, end_tip):
            self._det_a_sign = (-1.0) ** (robot.k * end_tip.dimension)
        else:
            self._det_a_sign = None

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        rows = [task.evaluate(state, t) for task in self.tasks]
        result = self.solver.solve(rows)
        tau = computed_torque(state, result.qdd)
        if self._det_a_sign is not None:
            det_a = self._det_a_sign * result.determinant
        else:
            det_a = singularity_measure(np.concatenate((self.end_tip.rows(state), state.H_bm)))
        error = (rows[self._end_tip_index].error if self._end_tip_index is not None
                 else self.end_tip.error(state, t))
        log = {"det_A": det_a, "beta": result.beta, "clamped": float(result.clamped),
               "end_tip_error": error,
               "f_m_ref": rows[self._force_index].reference, "qdd_ref": result.qdd}
        log.update(self.extra_log(state, result))
        return ControlOutput(tau, log)

    def extra_log(self, state: RobotState, result) -> dict:
        """Controller-specific signals (PFVS adds ``det_B``)."""
        return {}

    def describe(self) -> dict:
        return {"type": type(self).__name__, "name": self.name,
                "tasks": [t.describe() for t in self.tasks],
                "solver": {"type": type(self.solver).__name__, **{
                    k: v for k, v in vars(self.solver).items() if isinstance(v, float)}}}


def _end_tip_task(target, K_p, K_v, directions) -> EndTipTask:
    return EndTipTask(target, K_p=K_p, K_v=K_v, directions=directions, name="end_tip")


def _imposed_force_task(robot, g_b, f_m_des, v_b_des) -> ImposedForceTask:
    return ImposedForceTask(G_b=g_b, f_m_des=f_m_des, v_b_des=v_b_des, k=robot.k,
                            name="imposed_force")


class _PrioritizedVS(VSController):
    """PIVS and RLVS: the end-tip and imposed-force tasks, one of them primary,
    solved by the Singularity-Consistent solver. Subclasses set ``end_tip_first``."""

    end_tip_first: bool
    label: str

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike, *,
                 K_p: ArrayLike = PAPER_K_P, K_v: ArrayLike = PAPER_K_V,
                 g_b: ArrayLike = PAPER_G_B,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, beta_max: float = PAPER_BETA_MAX,
                 directions: str | ArrayLike = "xy") -> None:
        end_tip = _end_tip_task(target, K_p, K_v, directions)
        force = _imposed_force_task(robot, g_b, f_m_des, v_b_des)
        stack = [end_tip, force] if self.end_tip_first else [force, end_tip]
        super().__init__(robot, stack, SingularityConsistentSolver(beta_max=beta_max),
                         end_tip=end_tip, imposed_force=force, name=self.label)


class PIVS(_PrioritizedVS):
    """Pseudoinverse VS, Eq. (14): the end-tip task (Eq. (6)) as primary task,
    the imposed force (Eq. (3)/(5)) through the Singularity-Consistent null-space
    vector:

    .. math::

        \\ddot q^{ref} = J_e^+ (\\dot v_e^{ref} - \\dot J_e \\dot q - \\dot v_b)
                         + \\beta\\, n_{J_e}(f_m^{ref}).

    Args:
        robot: the controller's model.
        target: desired end-tip motion, or a world point (3,) to hold, m.
        K_p: end-tip position gain, 1/s^2 (paper: 4e4 on x and y).
        K_v: end-tip velocity gain, 1/s (paper: 3e2).
        g_b: inertial damping :math:`G_b`, N s/m (paper: 20).
        f_m_des: desired imposed force, N (profile, function, constant or None).
        v_b_des: desired base velocity, m/s (zero).
        beta_max: clamp of :math:`|\\beta|`, units of 1/det A (paper: 1e4).
        directions: end-tip directions (``"xy"``).
    """

    end_tip_first = True
    label = "PIVS"


class RLVS(_PrioritizedVS):
    """Reactionless VS, Eq. (13): the imposed force as primary task, the end-tip
    task through the Singularity-Consistent null-space vector:

    .. math::

        \\ddot q^{ref} = h_{bm}^+ (f_m^{ref} - c_b) + \\beta\\, n_{h_{bm}}(\\dot v_e^{ref}).

    With :math:`f_m^{des} = 0` and :math:`g_b = 0` this is reactionless motion: the
    arm imposes no force on the base. Arguments as for :class:`PIVS`.
    """

    end_tip_first = False
    label = "RLVS"


class PFVS(VSController):
    """Path-following VS, Eq. (15): the end-tip task normal to a straight path and
    the imposed force, at equal priority, :math:`\\ddot q^{ref} = B^+ r` with
    :math:`B = [J_{ey}; h_{bm}]` for the paper's path along x. Motion along the path
    is free, so :math:`f_m^{des}` can shift the end-tip along it (Sec. 5.2).

    Args:
        robot: the controller's model.
        path_point: a point of the path (3,), m; the logged ``end_tip_error`` is
            measured from it.
        path_tangent: direction of the path (3,) (paper: x).
        K_p: normal position gain :math:`k_p`, 1/s^2 (paper: 4e4).
        K_v: normal velocity gain :math:`k_v`, 1/s (paper: 3e2).
        g_b, f_m_des, v_b_des: as for :class:`PIVS`.
        plane: the end-tip plane (``"xy"``).
        damping, rank_threshold: regularization of :math:`B^+`
            (:class:`~flexctrl.solvers.StackedPseudoinverse`).
    """

    def __init__(self, robot: FlexibleBaseRobot, path_point: ArrayLike,
                 path_tangent: ArrayLike = (1.0, 0.0, 0.0), *,
                 K_p: ArrayLike = PAPER_K_P, K_v: ArrayLike = PAPER_K_V,
                 g_b: ArrayLike = PAPER_G_B,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, plane: str | ArrayLike = "xy",
                 damping: float = 0.0, rank_threshold: float = 1e-12) -> None:
        path = PathFollowingTask(path_point, path_tangent, K_p=K_p, K_v=K_v, plane=plane)
        force = _imposed_force_task(robot, g_b, f_m_des, v_b_des)
        # The whole-plane end-tip task is only measured (det A, errors), never solved;
        # its gains are irrelevant.
        plane_task = _end_tip_task(path_point, 0.0, 0.0, plane)
        super().__init__(robot, [path, force],
                         StackedPseudoinverse(damping=damping, rank_threshold=rank_threshold),
                         end_tip=plane_task, imposed_force=force, name="PFVS")

    def extra_log(self, state: RobotState, result) -> dict:
        return {"det_B": result.determinant}
