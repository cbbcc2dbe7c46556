"""The references a vibration-suppression run is compared with: doing nothing.

Two ways of doing nothing about the base:

* :class:`HandPosture` - the VS controller's own stack without its VS level: the hand
  held, then the posture. It shows what VS adds to the same task. On a compliant
  mount holding the hand fixed in the world is not neutral for the base: the arm moves
  against the base's motion, and that coupling can add or remove damping (on the
  Panda's x-y-z mount of the README it removes it: the base mode grows, damping
  ratio -0.012 by :func:`~flexctrl.analysis.closed_loop_modes`).
* :class:`RigidArm` - the arm held rigid at its first posture (a stiff joint loop):
  the base rings with its own damping only. This is the baseline that never diverges
  where the mount is stable.

:func:`reference_for` builds the :class:`HandPosture` that matches a VS controller
(the same hand directions, orientation, gains and posture).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..tasks import (
    EndTipOrientationTask,
    EndTipTarget,
    EndTipTask,
    PathFollowingTask,
    PostureTask,
    Task,
)
from .base import require_robot
from .defaults import (
    DEFAULT_K_P,
    DEFAULT_K_V,
    DEFAULT_POSTURE_GAINS,
    BaseAcceleration,
    arm_posture,
    is_planar,
    posture_level,
)
from .level import Level
from .vs import VSController


class HandPosture(VSController):
    """The hand (and, where the arm is redundant, the posture) without vibration
    suppression: levels [hand], [posture], both exact.

    Args:
        robot: the controller's model.
        target: the end-tip motion (an :class:`~flexctrl.tasks.EndTipTarget`) or a point
            to hold (3,), m; None holds the first state's.
        K_p, K_v: end-tip gains, 1/s^2 and 1/s (the VS controllers' defaults).
        directions: end-tip directions (``"xy"`` for a planar robot, ``"xyz"``
            otherwise by default).
        orientation: also hold the end-tip orientation (a rotation matrix, or True for
            the first state's).
        posture: ``"auto"`` (a posture level where the arm has joints beyond the hand's
            rows), None, or a posture (n,) to hold.
        posture_gains: the posture's (K_p 1/s^2, K_v 1/s).
        base_acceleration: ``"predicted"`` (default) or ``"measured"``.
    """

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike | None = None,
                 *,
                 K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
                 directions: str | ArrayLike | None = None,
                 orientation: ArrayLike | bool | None = None,
                 posture: ArrayLike | str | None = "auto",
                 posture_gains: tuple[ArrayLike, ArrayLike] = DEFAULT_POSTURE_GAINS,
                 base_acceleration: BaseAcceleration = "predicted", name: str = "no VS") -> None:
        require_robot(robot, "HandPosture")
        if directions is None:
            directions = "xy" if is_planar(robot) else "xyz"
        hand_task = EndTipTask(target, K_p=K_p, K_v=K_v, directions=directions,
                               name="end_tip")
        hand: list[Task] = [hand_task]
        if orientation is not None and orientation is not False:
            hand.append(EndTipOrientationTask(None if orientation is True else orientation,
                                              K_p, K_v))
        # the posture level exactly as the VS controllers add it ("auto": where n
        # exceeds the hand's rows)
        levels = [Level(hand), *[Level(t) for t in posture_level(
            robot, sum(t.dimension for t in hand), posture, posture_gains)]]
        super().__init__(robot, levels, end_tip=hand_task, imposed_force=None, name=name,
                         base_acceleration=base_acceleration)


class RigidArm(VSController):
    """The arm held rigid at its first posture: computed torque (Eq. (12)) with a stiff
    joint loop, :math:`\\ddot q^{ref} = K_p (q^0 \\ominus q) - K_v \\dot q`. The hand
    rides on the base; the base rings with the mount's own damping (and the arm's
    inertia): what a controller that ignores the base does.

    Args:
        robot: the controller's model.
        K_p: joint stiffness per unit inertia, 1/s^2 (default 4e4: a 200 rad/s loop,
            as the VS controllers' end-tip loop).
        K_v: joint damping per unit inertia, 1/s (default 300: damping ratio 0.75).
        posture: the posture to hold (n,), or None for the first state's.
        directions: end-tip directions whose error is logged (measured only).
        base_acceleration: ``"predicted"`` (default) or ``"measured"``.
    """

    def __init__(self, robot: FlexibleBaseRobot, *, K_p: ArrayLike = DEFAULT_K_P,
                 K_v: ArrayLike = DEFAULT_K_V, posture: ArrayLike | None = None,
                 directions: str | ArrayLike | None = None,
                 base_acceleration: BaseAcceleration = "predicted",
                 name: str = "rigid arm") -> None:
        require_robot(robot, "RigidArm")
        if directions is None:
            directions = "xy" if is_planar(robot) else "xyz"
        measured = EndTipTask(None, K_p=0.0, K_v=0.0, directions=directions, name="end_tip")
        hold = PostureTask(robot.n, K_p=K_p, K_v=K_v, name="rigid",
                           nominal=None if posture is None else arm_posture(robot, posture))
        super().__init__(robot, [Level(hold)], end_tip=measured,
                         imposed_force=None, name=name, base_acceleration=base_acceleration)


def _own_damping(controller, posture: PostureTask) -> np.ndarray:
    """The posture's K_v as the controller was built with it: a run's first step may
    have scaled it for that run (its ``posture_damping``), which the reference, with no
    VS level to leak through, does not need."""
    chosen = getattr(controller, "posture_damping", None)
    return (posture.K_v if chosen is None else chosen.K_v_before).copy()


def reference_for(controller: VSController, name: str = "no VS") -> HandPosture:
    """The :class:`HandPosture` that matches ``controller``: its end-tip directions,
    target and gains (for PFVS the path's whole plane, held at the path point with the
    largest of the path's gains: without VS nothing else fixes the motion along the
    path), its orientation task and its posture level, without the VS level.

    Args:
        controller: a :class:`VSController` with an imposed-force task.
        name: the reference's name in figures and tables.
    """
    if not isinstance(controller, VSController) or controller.imposed_force is None:
        raise InputError("reference_for needs a VS controller (a VSController with an "
                         f"imposed-force task), got {type(controller).__name__}")
    hand = next((t for t in controller.tasks if isinstance(t, EndTipTask)), None)
    if hand is None:
        raise InputError(f"{controller.name} has no end-tip task to keep without VS")
    orientation = next((t for t in controller.tasks
                        if isinstance(t, EndTipOrientationTask)), None)
    posture = next((t for t in controller.tasks if isinstance(t, PostureTask)), None)
    target = None if hand._latch else hand.target
    # a path's gains act on its normal rows only; the whole point takes their largest
    whole = isinstance(hand, PathFollowingTask)
    return HandPosture(
        controller.robot, target,
        K_p=float(np.diag(hand.K_p).max()) if whole else hand.K_p,
        K_v=float(np.diag(hand.K_v).max()) if whole else hand.K_v,
        directions=controller.end_tip.selection,
        orientation=(None if orientation is None else
                     True if orientation._given is None else orientation._given),
        posture=(None if posture is None else
                 "auto" if posture._given is None else posture._given),
        posture_gains=((posture.K_p.copy(), _own_damping(controller, posture))
                       if posture is not None else DEFAULT_POSTURE_GAINS),
        base_acceleration=controller.base_acceleration, name=name)
