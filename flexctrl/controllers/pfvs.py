"""PFVS (Eq. (15)): the end-tip task normal to a path and the imposed force, for any
robot, and as the paper printed it (:meth:`PFVS.paper`)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..model.state import RobotState
from ..sim.signals import DET_B
from ..solvers import DampedLevel, SingularityConsistentLevel, StackedPseudoinverse
from ..solvers.linalg import gram_root
from ..tasks import PathFollowingTask, YieldingPathFollowingTask
from .base import require_robot
from .defaults import (
    DEFAULT_HAND_TOLERANCE,
    DEFAULT_K_P,
    DEFAULT_K_V,
    DEFAULT_POSTURE_DAMPING_FACTORS,
    DEFAULT_POSTURE_DAMPING_GAIN,
    DEFAULT_POSTURE_GAINS,
    DEFAULT_REACH_THRESHOLD,
    DEFAULT_STABILIZING_DAMPINGS,
    DEFAULT_STABILIZING_SHARE,
    DEFAULT_VS_DAMPING_CHOICE_GAIN,
    DEFAULT_VS_DAMPING_CHOICE_THRESHOLD,
    DEFAULT_VS_DAMPING_RATIO,
    BaseAcceleration,
    default_vs_method,
    hand_tolerance_value,
    is_planar,
    posture_level,
    vs_damping_choices_value,
)
from .level import Level
from .prioritized import Force, end_tip_task, imposed_force_task
from .vs import VSController


def _directions(robot: FlexibleBaseRobot, directions: str | ArrayLike | None,
                plane: str | ArrayLike | None) -> str | ArrayLike:
    """PFVS's end-tip directions: ``directions``, or ``plane`` (its old name, with a
    warning), or the robot's default."""
    if plane is not None:
        if directions is not None:
            raise InputError("PFVS: give directions (plane is its old name), not both")
        warnings.warn("PFVS(plane=...) is now PFVS(directions=...), as for PIVS and RLVS; "
                      "the old name goes in the next release", DeprecationWarning, stacklevel=3)
        directions = plane
    if directions is None:
        return "xy" if is_planar(robot) else "xyz"
    return directions


class PFVS(VSController):
    """Path-following VS, Eq. (15): the end-tip task normal to a straight path and the
    imposed force. Motion along the path is free, so :math:`f_m^{des}` can shift the
    end-tip along it (Sec. 5.2).

    :meth:`paper` is the paper's law: both tasks at equal priority,
    :math:`\\ddot q^{ref} = B^+ r` with :math:`B = [J_{ey}; h_{bm}]` for its path along
    x. This constructor is the same tasks for any robot as levels of a
    :class:`~flexctrl.solvers.HierarchicalSolver`: the path's normal rows exactly, the
    VS task in what they leave - the motion along the path included - by ``vs_method``
    (damped by default), and a posture where the arm is redundant. (Equal priority with
    an exact :math:`B^+` would meet the VS rows exactly at any conditioning of B, which
    on the Panda, whose B nearly loses rank, asks for unbounded accelerations.)

    Args:
        robot: the controller's model.
        path_point: a point of the path (3,), m; the logged ``end_tip_error`` is
            measured from it. By default the end-tip position at the first state (the
            start of the run).
        path_tangent: direction of the path (3,) (default: x, the paper's).
        K_p: normal position gain :math:`k_p`, 1/s^2 (default 4e4, as for PIVS).
        K_v: normal velocity gain :math:`k_v`, 1/s (default 300).
        g_b, f_m_des, v_b_des, vs_axes, vs_method, posture, posture_gains: as for
            :class:`~flexctrl.controllers.PIVS`.
        static_load, vs_damping_ratio, base_acceleration, reach_threshold: as for
            :class:`~flexctrl.controllers.PIVS`.
        directions: the directions the end-tip task spans (the path's plane or space):
            ``"xy"`` for a planar robot (its end-tip never leaves the x-y plane),
            ``"xyz"`` otherwise (default: chosen so); the same argument as PIVS's.
        hand_tolerance: m, or None to hold the path's normal directions exactly. Where
            they block VS from base directions at the first state (reach index below
            ``reach_threshold``, or realized by the damped VS level by less than half),
            the end-tip yields normal to the path toward them, within this distance of
            the path (:class:`~flexctrl.tasks.YieldingPathFollowingTask`; default 0.9 mm);
            where the VS rows outnumber the joints the path task leaves (a 6-DOF
            mount), as for :class:`~flexctrl.controllers.PIVS` (for a 7-joint arm by
            one: the yield toward the blocked direction is tried first and kept only
            where the linearized loop gains; on the Panda it grows, so the end-tip
            yields for a base mode).
        stabilizing_dampings, stabilizing_share: as for :class:`~flexctrl.controllers.PIVS`.
        posture_damping_factors, posture_damping_gain: as for
            :class:`~flexctrl.controllers.PIVS`.
        vs_damping_choices, vs_damping_choice_gain, vs_damping_choice_threshold: as for
            :class:`~flexctrl.controllers.PIVS`, but the scores compare with the arm held
            rigid (``vs_damping_reference="rigid"``): PFVS's stack without VS, linearized
            at the first state, can grow where its run does not (the xArm7 of the arms
            spec, posture 1: at 0.77 1/s).
        plane: deprecated: the old name of ``directions``.
    """

    def __init__(self, robot: FlexibleBaseRobot, path_point: ArrayLike | None = None,
                 path_tangent: ArrayLike = (1.0, 0.0, 0.0), *,
                 K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
                 g_b: ArrayLike | None = None, f_m_des: Force = None,
                 v_b_des: ArrayLike | None = None,
                 directions: str | ArrayLike | None = None,
                 vs_axes: Sequence[str | int] | None = None,
                 posture: ArrayLike | Literal["auto"] | None = "auto",
                 posture_gains: tuple[ArrayLike, ArrayLike] = DEFAULT_POSTURE_GAINS,
                 static_load: ArrayLike | Literal["initial"] | None = "initial",
                 vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
                 vs_method: SingularityConsistentLevel | DampedLevel | None = None,
                 base_acceleration: BaseAcceleration = "predicted",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD,
                 hand_tolerance: float | None = DEFAULT_HAND_TOLERANCE,
                 stabilizing_dampings: Sequence[float] = DEFAULT_STABILIZING_DAMPINGS,
                 stabilizing_share: float = DEFAULT_STABILIZING_SHARE,
                 posture_damping_factors: Sequence[float] = DEFAULT_POSTURE_DAMPING_FACTORS,
                 posture_damping_gain: float = DEFAULT_POSTURE_DAMPING_GAIN,
                 vs_damping_choices: Sequence[float] | None = None,
                 vs_damping_choice_gain: float = DEFAULT_VS_DAMPING_CHOICE_GAIN,
                 vs_damping_choice_threshold: float = DEFAULT_VS_DAMPING_CHOICE_THRESHOLD,
                 damping: float | None = None, rank_threshold: float | None = None,
                 plane: str | ArrayLike | None = None) -> None:
        require_robot(robot, "PFVS")
        plane = _directions(robot, directions, plane)
        path: PathFollowingTask = PathFollowingTask(path_point, path_tangent, K_p=K_p, K_v=K_v,
                                                    plane=plane)
        posture_tasks = posture_level(robot, path.dimension, posture, posture_gains)
        if (posture is None and vs_method is None) or damping or rank_threshold is not None:
            # the old spelling of the paper's law (one release): no posture level and
            # no vs_method selected Eq. (15)'s B^+
            if vs_method is not None or posture_tasks:
                raise InputError("PFVS: damping of B^+ applies to the paper's equal-priority "
                                 "stack only (PFVS.paper); give vs_method=DampedLevel(...) "
                                 "instead")
            warnings.warn("PFVS(robot, posture=None) is the paper's law (Eq. (15)'s B^+): "
                          "spell it PFVS.paper(robot, g_b=...) (the old spelling goes in "
                          "the next release); PFVS(..., posture=None, vs_method=DampedLevel"
                          "(...)) is the generic stack without a posture level",
                          DeprecationWarning, stacklevel=2)
            self._paper_law(robot, path, path_point, plane, g_b=g_b, f_m_des=f_m_des,
                            v_b_des=v_b_des, vs_axes=vs_axes, static_load=static_load,
                            vs_damping_ratio=vs_damping_ratio, damping=damping or 0.0,
                            rank_threshold=1e-12 if rank_threshold is None else rank_threshold,
                            base_acceleration=base_acceleration)
            return
        force = imposed_force_task(robot, g_b, f_m_des, v_b_des, vs_axes, static_load,
                                   vs_damping_ratio)
        tolerance = hand_tolerance_value(hand_tolerance)
        if tolerance is not None:
            path = YieldingPathFollowingTask(force, tolerance, path_point, path_tangent,
                                                 K_p=K_p, K_v=K_v, plane=plane)
        method = vs_method if vs_method is not None else default_vs_method(
            robot, path.dimension, force.dimension)
        # the whole-plane end-tip task is only measured (det A, errors), never solved
        plane_task = end_tip_task(robot, path_point, 0.0, 0.0, plane)
        levels = [Level(path), Level(force, method), *[Level(t) for t in posture_tasks]]
        super().__init__(robot, levels, end_tip=plane_task, imposed_force=force, name="PFVS",
                         base_acceleration=base_acceleration, reach_threshold=reach_threshold,
                         stabilizing_dampings=stabilizing_dampings,
                         stabilizing_share=stabilizing_share,
                         posture_damping_factors=posture_damping_factors,
                         posture_damping_gain=posture_damping_gain,
                         vs_damping_choices=vs_damping_choices_value(vs_damping_choices,
                                                                     vs_method),
                         vs_damping_choice_gain=vs_damping_choice_gain,
                         vs_damping_choice_threshold=vs_damping_choice_threshold,
                         vs_damping_reference="rigid")
        self._path, self._force = path, force

    def _paper_law(self, robot, path, path_point, plane, *, g_b, f_m_des, v_b_des, vs_axes,
                   static_load, vs_damping_ratio, damping, rank_threshold,
                   base_acceleration) -> None:
        force = imposed_force_task(robot, g_b, f_m_des, v_b_des, vs_axes, static_load,
                                   vs_damping_ratio)
        plane_task = end_tip_task(robot, path_point, 0.0, 0.0, plane)
        VSController.__init__(self, robot, [path, force],
                              StackedPseudoinverse(damping=damping, rank_threshold=rank_threshold),
                              end_tip=plane_task, imposed_force=force, name="PFVS",
                              base_acceleration=base_acceleration)
        self._path, self._force = path, force

    @classmethod
    def paper(cls, robot: FlexibleBaseRobot, path_point: ArrayLike | None = None,
              path_tangent: ArrayLike = (1.0, 0.0, 0.0), *, g_b: ArrayLike | None = None,
              K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
              f_m_des: Force = None, v_b_des: ArrayLike | None = None,
              directions: str | ArrayLike | None = None,
              vs_axes: Sequence[str | int] | None = None,
              static_load: ArrayLike | Literal["initial"] | None = None,
              vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
              damping: float = 0.0, rank_threshold: float = 1e-12,
              base_acceleration: BaseAcceleration = "measured",
              plane: str | ArrayLike | None = None) -> PFVS:
        """Eq. (15) as the paper prints it: the path's normal rows and the imposed force
        at equal priority, :math:`\\ddot q^{ref} = B^+ r`
        (:class:`~flexctrl.solvers.StackedPseudoinverse`); the measured base
        acceleration, no static load, no posture level.

        Args:
            robot, path_point, path_tangent, K_p, K_v, directions, plane: as for the
                constructor.
            g_b: inertial damping, N s/m (the paper's 20); None chooses it at the first
                state for ``vs_damping_ratio``.
            f_m_des, v_b_des, vs_axes, static_load, vs_damping_ratio, base_acceleration:
                as for the constructor, with the paper's defaults.
            damping, rank_threshold: regularization of :math:`B^+` (dimensionless; see
                :class:`~flexctrl.solvers.StackedPseudoinverse`).
        """
        plane = _directions(robot, directions, plane)
        path = PathFollowingTask(path_point, path_tangent, K_p=K_p, K_v=K_v, plane=plane)
        self = cls.__new__(cls)
        self._paper_law(robot, path, path_point, plane, g_b=g_b, f_m_des=f_m_des,
                        v_b_des=v_b_des, vs_axes=vs_axes, static_load=static_load,
                        vs_damping_ratio=vs_damping_ratio, damping=damping,
                        rank_threshold=rank_threshold, base_acceleration=base_acceleration)
        return self

    def _compiled_det_b(self):
        """``det_B`` of [path rows; force rows], as :meth:`extra_log` (the hierarchical
        stack; the paper's law is not compiled)."""
        if isinstance(self.solver, StackedPseudoinverse) or \
                type(self).extra_log is not PFVS.extra_log:
            return False
        return self._path

    def extra_log(self, state: RobotState, result) -> dict:
        if isinstance(self.solver, StackedPseudoinverse):
            return {DET_B: result.gram_root}
        done, slot = self._done, self._slot  # this step's rows, evaluated once
        return {DET_B: gram_root(np.concatenate((done[slot[self._path]].rows,
                                                 done[slot[self._force]].rows)))}
