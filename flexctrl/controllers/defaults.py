"""The generic VS controllers' defaults for any robot, each with its reason, and the
helpers that pick them from the robot at construction (the VS level's damping, the
posture level, the base axes by name)."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..solvers import DampedLevel
from ..tasks import PostureTask

#: where the base acceleration :math:`\dot V_b` of a step comes from (see
#: :class:`~flexctrl.controllers.Controller`)
BaseAcceleration = Literal["measured", "predicted"]

#: Default end-tip gains for any robot: a 200 rad/s loop with damping ratio 0.75
#: (K_p = 200^2 1/s^2, K_v = 2 * 0.75 * 200 1/s), a fifth of a 1 kHz control rate.
#: Acceleration-level gains do not depend on the robot's size or mass (computed
#: torque takes the inertia out of the loop); they equal the paper's Sec. 5.1 values.
DEFAULT_K_P = 4.0e4
DEFAULT_K_V = 3.0e2
#: Default damping ratio of the base mode under VS when g_b is not given: critical (see
#: :class:`~flexctrl.tasks.ImposedForceTask`): the paper's g_b = 20 N s/m gives 0.69.
DEFAULT_VS_DAMPING_RATIO = 1.0
#: Default posture gains of the lowest level (1/s^2, 1/s): a 10 rad/s, critically
#: damped spring on every joint, slow against the end-tip loop.
DEFAULT_POSTURE_GAINS = (100.0, 20.0)
#: Default damping of the VS level (:class:`~flexctrl.solvers.DampedLevel`,
#: dimensionless: rows normalized so that the longest has unit length) where the VS
#: rows can be met exactly (no more rows than the joints the levels above leave).
#: Chosen with :func:`flexctrl.analysis.closed_loop_modes` (scanning 1, 0.5, 0.3, 0.2,
#: 0.1 on the Panda and the UR10) and the shipped ``arms`` sweep (benchmarks/bench_modes.py
#: gives each x-y-z case's slowest base mode at both): 0.3 raises it for PFVS on every
#: arm (zeta 0.022-0.094 -> 0.038-0.61) and for PIVS on the Panda and the UR10
#: (0.017-0.023 -> 0.020-0.034); for PIVS it leaves the Kinova Jaco2's about as it was
#: (0.020-0.022 -> 0.020-0.023) and lowers the xArm7's (0.021-0.032 -> 0.021-0.023);
#: 0.1 and below take the self-motion's authority from the
#: posture level (a slow self-motion mode grows). A direction the arm
#: can hardly reach is met by sigma^2/(sigma^2 + lambda^2) whatever lambda: that is
#: physics (see ``DEFAULT_REACH_THRESHOLD``), not tuning.
DEFAULT_VS_DAMPING = 0.3
#: ... and where they cannot (more VS rows than joints left: least squares, as on a
#: 6-DOF mount). Then the VS level takes every self-motion direction, and the posture
#: level keeps only lambda^2/(sigma^2 + lambda^2) of each, so lambda trades the base
#: modes' damping (lower is more) against the self-motion's (higher is more), and too
#: low a lambda loses the loop. Chosen with :func:`flexctrl.analysis.closed_loop_modes`
#: as the lambda whose slowest mode (any mode, the self-motion's included) decays
#: fastest in the worst of the 24 6-DOF starts of the shipped ``arms`` spec (four arms,
#: three postures, PIVS and PFVS): decay rate 0.00, 0.40, 0.45, 0.36, 0.09 1/s at
#: lambda = 2, 1, 0.7, 0.5, 0.4, and growing modes at 0.3 (the UR10 with PIVS, the
#: xArm7, the Panda and the Kinova Jaco2 with PFVS). The worst start at 0.5 and below is
#: the UR10 with PIVS, whose hand leaves VS one base direction it can reach at all (reach
#: index 0.07): pushing the base along it takes large joint motion, and below 0.7 that
#: motion's own dynamics take the damping back. On the 96 6-DOF cases of the ``arms``
#: sweep 0.7 leaves fewer axes worse than the rigid arm (8 cases against 15 with 1.0)
#: and meets the 3x late-energy bar more often (83 / 76 of 96 against no VS / the rigid
#: arm, against 76 / 66 with 1.0). PIVS and PFVS may choose another at a run's first state
#: (:data:`DEFAULT_VS_DAMPING_CHOICES`).
DEFAULT_VS_DAMPING_LEAST_SQUARES = 0.7


def default_vs_method(robot: FlexibleBaseRobot, rows_above: int, vs_rows: int) -> DampedLevel:
    """The VS level's default method: :data:`DEFAULT_VS_DAMPING` if its ``vs_rows`` can
    be met in the ``robot.n - rows_above`` joints the levels above leave,
    :data:`DEFAULT_VS_DAMPING_LEAST_SQUARES` otherwise."""
    exact = vs_rows <= robot.n - rows_above
    return DampedLevel(DEFAULT_VS_DAMPING if exact else DEFAULT_VS_DAMPING_LEAST_SQUARES)
#: Below this reach index (:mod:`flexctrl.solvers.reach`) of a base direction, the
#: controller warns that VS can hardly act on it with the tasks above held
#: (:class:`VSReachWarning`): along it, at most 5 % of the base force per unit joint
#: acceleration that the arm could exert with those tasks free; and, where the end-tip is
#: held exactly below the VS level (RLVS), that an end-tip direction is out of reach
#: (:class:`EndTipReachWarning`).
DEFAULT_REACH_THRESHOLD = 0.05
#: PIVS's and PFVS's default ``hand_tolerance``, m: where the held end-tip directions
#: block VS from a base direction (reach index below ``DEFAULT_REACH_THRESHOLD``, or a
#: direction the damped VS level realizes less than half of) and the VS rows fit in
#: the joints the end-tip task leaves, the end-tip yields toward it, within this
#: distance of its held point (:class:`~flexctrl.tasks.YieldingEndTipTask`); where they
#: do not (PIVS and PFVS on a 6-DOF mount), it yields for a base mode the least-squares
#: VS level leaves undamped, where the controller's linearized loop says that helps,
#: trying first, where they exceed them by one, the yield toward the one blocked
#: direction (:func:`~flexctrl.controllers.first_step.decide_end_tip_yield`). The yield
#: spends the stroke on the blocked mode, and a stroke that runs out first leaves the
#: rest of the push's energy to the mount's own damping: on the shipped ``arms`` spec's
#: 72 x-y-z cases (docs/studies.md) 0.9 mm meets the 0.04 % energy bar in 72, 0.7 mm in
#: 70 (the Kinova Jaco2 pushed along x and the UR10 along z, each at one posture), the
#: hand held exactly in 27; on arms-more and arms-far 63 of 72 and 90 of 96 (57 and 85
#: at 0.7 mm). The largest hand error over those runs is 0.909 mm (0.959 mm with PIVS's
#: least-squares damping chosen per start, on the five-joint SO-ARM100), inside the 1 mm
#: that "holding the hand" is measured by. The stroke itself cannot
#: be used more fully: the damping's share of it (``margin``, 0.7) at 1 rings against
#: the bound (at 0.7 mm: the energy bar in 27 of the 72 x-y-z cases; at 0.85, 21 of
#: the first 54 of them).
DEFAULT_HAND_TOLERANCE = 9.0e-4
#: PIVS's and PFVS's default ``stabilizing_dampings``: where the VS level is solved in
#: least squares (more VS rows than the joints the end-tip leaves: a 6-DOF mount) and,
#: at a run's first state, the loop with the end-tip held exactly decays slower than
#: ``DEFAULT_STABILIZING_SHARE`` of the rate of the same stack without VS, the level's
#: damping is raised through these until it does not
#: (:func:`~flexctrl.controllers.first_step.raise_vs_damping`). Up to 10, where the
#: level realizes about 1 % of what it is asked: the stack without VS, nearly. On the
#: UR10 on the 6-DOF mount at a posture up to 0.6 rad from the documented one (arms-far,
#: seed 4), 0.7
#: made the loop grow at 0.88 1/s, where without VS it decays at 0.39 1/s; 1.5 decays at
#: 0.27 (measured while building this; tests/test_controllers_first_step.py checks
#: that start). No start of the shipped arms spec raises it.
DEFAULT_STABILIZING_DAMPINGS = (1.0, 1.5, 2.0, 3.0, 5.0, 10.0)
#: The share of the no-VS loop's slowest decay rate below which the damping is raised:
#: half. A VS level that slows the slowest mode a little (the Unitree Z1 on the 6-DOF
#: mount, arms-more posture 2: 0.555 against 0.577 1/s without VS) while it damps the
#: others is left alone (a share of 1 raised it to 10 there, VS off but for the yield).
DEFAULT_STABILIZING_SHARE = 0.5
#: The factors a posture task's damping K_v is tried at, at a run's first state, where
#: the VS rows fit in the joints the levels above leave
#: (:func:`~flexctrl.controllers.posture_damping.choose_posture_damping`): 1 (the
#: posture's own, critical for its own 10 rad/s spring), 2 and 3. Below the damped VS
#: level the posture keeps a share s of its command along the directions VS takes, so
#: its return there has zeta sqrt(s), about 0.3 at the default VS damping; 2 and 3 span
#: the damping that makes it critical again (sqrt(1/s) for s = 0.25 to 0.11).
DEFAULT_POSTURE_DAMPING_FACTORS = (1.0, 2.0, 3.0)
#: A larger factor is kept only where the settling modes decay faster by more than this
#: share (dimensionless): 0.1.
DEFAULT_POSTURE_DAMPING_GAIN = 0.1


#: PIVS's and PFVS's default ``vs_damping_choices``: where the VS level is solved in
#: least squares (a 6-DOF mount; a five-joint arm on an x-y-z mount) and the level's own
#: damping leaves some base axis less than ``DEFAULT_VS_DAMPING_CHOICE_THRESHOLD`` times
#: below doing nothing (PIVS: the no-VS stack; PFVS: the arm held rigid) in its
#: linearized loop, the dampings tried besides it at a run's first state, keeping the
#: one whose loop leaves the least late base energy against that on its worst base
#: axis, of those whose loop with the end-tip held exactly decays at least
#: ``stabilizing_share`` of that reference's rate
#: (:func:`~flexctrl.controllers.vs_damping_choice.choose_vs_damping`). Below the level's
#: own 0.7, steps of 0.1: the
#: score is sharp in lambda, because which coupled base mode rings late switches over a
#: narrow band; on the xArm7 under PFVS (the arms spec's 6-DOF posture 1) it reads 13.5,
#: 155, 336, 116 and 53.2 at 0.3, 0.35, 0.4, 0.45 and 0.5, and a torque about z leaves
#: its rz axis at 0.73 of the no-VS stack's late RMS at 0.5, at 1.62x below it at 0.4.
DEFAULT_VS_DAMPING_CHOICES = (0.3, 0.4, 0.5)
#: Another damping than the level's own is kept only where the worst axis's ratio gains
#: more than this share (dimensionless): 0.1.
DEFAULT_VS_DAMPING_CHOICE_GAIN = 0.1
#: The others are tried only where the level's own damping leaves a base axis less than
#: this many times below the no-VS stack's late energy in the linear loop (dimensionless):
#: 10. Above it, the 50 N pushes of the arms spec saturate the yield's stroke and the
#: linear ranking is not the runs': on the Panda's documented 6-DOF start 0.3 scored 166
#: against 61.5 for 0.7, and its runs left 1.6x more late base energy (3000x below the
#: rigid arm's against 4900x; about z 4.6x against 68x).
DEFAULT_VS_DAMPING_CHOICE_THRESHOLD = 10.0


def increasing_values(values: Sequence[float], name: str,
                      check: Callable[[float, str], float]) -> tuple[float, ...]:
    """A sequence of numbers (not a string, not one number) named ``name``, each passing
    ``check``, strictly increasing; else an InputError naming it."""
    if isinstance(values, str | bytes | set | frozenset) or not hasattr(values, "__iter__"):
        raise InputError(f"{name} must be a sequence of numbers, got {values!r}")
    out = tuple(check(v, name) for v in values)
    if any(b <= a for a, b in itertools.pairwise(out)):
        raise InputError(f"{name} must increase, got {out}")
    return out


def posture_damping_factors_value(values: Sequence[float]) -> tuple[float, ...]:
    """``posture_damping_factors`` checked at the door: increasing, > 0, the first 1."""
    out = increasing_values(values, "posture_damping_factors", _checks.positive)
    if out and out[0] != 1.0:
        raise InputError(f"posture_damping_factors must start at 1 (the posture's own "
                         f"damping), got {out}")
    return out


def vs_damping_choices_value(choices: Sequence[float] | None, vs_method: object,
                             default: Sequence[float] = DEFAULT_VS_DAMPING_CHOICES
                             ) -> Sequence[float]:
    """A controller's ``vs_damping_choices``: as given; for None, ``default``, or none
    where a ``vs_method`` is given (it is then run as given)."""
    if choices is not None:
        return choices
    return () if vs_method is not None else default


def hand_tolerance_value(value: float | None) -> float | None:
    """A ``hand_tolerance`` checked at the door: a finite length > 0 in m, or None."""
    if value is None:
        return None
    tolerance = float(value)
    if not np.isfinite(tolerance) or tolerance <= 0.0:
        raise InputError(f"hand_tolerance must be a positive length in m or None, got "
                         f"{value!r}")
    return tolerance


def base_axis_indices(robot: FlexibleBaseRobot, axes: Sequence[str | int] | str | None
                      ) -> list[int] | None:
    """Base coordinate indices from names: base joint names, the mount's axis letters
    (``"x"``, ``"rz"``, ...), or indices; None (all) if ``axes`` is None."""
    if axes is None:
        return None
    if isinstance(axes, str):
        axes = [axes]
    letters = {name.removeprefix("flex_"): i for i, name in enumerate(robot.base_joint_names)}
    out = []
    for a in axes:
        if isinstance(a, str):
            if a in robot.base_joint_names:
                out.append(robot.base_joint_names.index(a))
            elif a in letters:
                out.append(letters[a])
            else:
                raise InputError(f"base axis {a!r} is not one of the robot's base coordinates "
                                 f"{list(robot.base_joint_names)}")
        else:
            out.append(int(a))
    return out


def is_planar(robot: FlexibleBaseRobot) -> bool:
    """Whether the end-tip never leaves the x-y plane (the paper's robot): the default
    end-tip directions are then ``"xy"``, else ``"xyz"``."""
    state = robot.state(robot.q_rest)
    J = state.end_tip_frame_jacobian
    return bool(np.abs(J[2]).max() < 1e-12 and np.abs(J[3:5]).max() < 1e-12)


def posture_level(robot: FlexibleBaseRobot, exact_rows: int,
                  posture: ArrayLike | Literal["auto"] | None,
                  gains: tuple[ArrayLike, ArrayLike]) -> list[PostureTask]:
    """The lowest level: a posture task if asked, or (``"auto"``) if the arm has joints
    beyond the rows met exactly (``exact_rows``): the self-motion they leave, and
    whatever a damped VS level gives up, is then held by the posture task. None (or
    False): none."""
    if posture is None or posture is False:
        return []
    if isinstance(posture, str):
        if posture != "auto":
            raise InputError(f"posture must be 'auto', None or a posture, got {posture!r}")
        if robot.n <= exact_rows:
            return []
        nominal = None
    else:
        nominal = arm_posture(robot, posture)
    K_p, K_v = gains
    return [PostureTask(robot.n, K_p=K_p, K_v=K_v, nominal=nominal)]


def arm_posture(robot: FlexibleBaseRobot, posture: ArrayLike) -> np.ndarray:
    """A posture to hold, checked: the arm's configuration (nq - k,) of finite values,
    in Pinocchio's coordinates (a continuous joint as its (cos, sin) pair)."""
    size = robot.nq - robot.base_nq
    try:
        q = np.array(posture, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"posture must be numbers, got {posture!r}") from None
    if q.shape != (size,) or not np.all(np.isfinite(q)):
        raise InputError(f"posture must be the arm's configuration, {size} finite values "
                         f"(robot.nq - robot.base_nq; a continuous joint takes its (cos, sin) "
                         f"pair), got shape {q.shape}")
    return q
