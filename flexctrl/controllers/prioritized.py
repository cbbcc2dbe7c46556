"""PIVS and RLVS (Eqs. (13)-(14)): the end-tip task and the imposed force at two
priorities, for any robot, and as the paper printed them (:meth:`PIVS.paper`)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..sim.profiles import TimeProfile
from ..solvers import DampedLevel, SingularityConsistentLevel, SingularityConsistentSolver
from ..tasks import (
    EndTipOrientationTask,
    EndTipTarget,
    EndTipTask,
    HoldPosition,
    ImposedForceTask,
    Task,
    YieldingEndTipTask,
)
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
    DEFAULT_VS_DAMPING_CHOICES,
    DEFAULT_VS_DAMPING_RATIO,
    BaseAcceleration,
    base_axis_indices,
    default_vs_method,
    hand_tolerance_value,
    is_planar,
    posture_level,
    vs_damping_choices_value,
)
from .level import Level
from .vs import VSController

Target = EndTipTarget | ArrayLike | None
_Law = TypeVar("_Law", bound="_PrioritizedVS")
Force = TimeProfile | Callable | ArrayLike | None


def end_tip_task(robot: FlexibleBaseRobot, target: Target, K_p: ArrayLike, K_v: ArrayLike,
                 directions: str | ArrayLike | None) -> EndTipTask:
    """The end-tip task of Eq. (6) over ``directions`` (``"xy"`` for a planar robot,
    ``"xyz"`` otherwise when None)."""
    if directions is None:
        directions = "xy" if is_planar(robot) else "xyz"
    return EndTipTask(target, K_p=K_p, K_v=K_v, directions=directions, name="end_tip")


def imposed_force_task(robot: FlexibleBaseRobot, g_b: ArrayLike | None, f_m_des: Force = None,
                       v_b_des: ArrayLike | None = None,
                       vs_axes: Sequence[str | int] | None = None,
                       static_load: ArrayLike | str | None = None,
                       vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO) -> ImposedForceTask:
    """The imposed-force task of Eqs. (3)/(5) on the ``vs_axes`` (all when None); g_b
    None chooses G_b at the first state for ``vs_damping_ratio``."""
    return ImposedForceTask(G_b=g_b, f_m_des=f_m_des, v_b_des=v_b_des, k=robot.k,
                            axes=base_axis_indices(robot, vs_axes), static_load=static_load,
                            damping_ratio=None if g_b is not None else vs_damping_ratio,
                            name="imposed_force")


class _PrioritizedVS(VSController):
    """PIVS and RLVS: the end-tip and imposed-force tasks, one of them primary.
    Subclasses set ``end_tip_first``, ``label`` and ``posture_damping_default``."""

    end_tip_first: bool
    label: str
    posture_damping_default: tuple[float, ...]
    vs_damping_choices_default: tuple[float, ...]

    def __init__(self, robot: FlexibleBaseRobot, target: Target = None, *,
                 K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
                 g_b: ArrayLike | None = None, f_m_des: Force = None,
                 v_b_des: ArrayLike | None = None,
                 directions: str | ArrayLike | None = None,
                 orientation: ArrayLike | bool | None = None,
                 vs_axes: Sequence[str | int] | None = None,
                 vs_method: SingularityConsistentLevel | DampedLevel | None = None,
                 posture: ArrayLike | Literal["auto"] | None = "auto",
                 posture_gains: tuple[ArrayLike, ArrayLike] = DEFAULT_POSTURE_GAINS,
                 static_load: ArrayLike | Literal["initial"] | None = "initial",
                 vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
                 base_acceleration: BaseAcceleration = "predicted",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD,
                 hand_tolerance: float | None = DEFAULT_HAND_TOLERANCE,
                 stabilizing_dampings: Sequence[float] = DEFAULT_STABILIZING_DAMPINGS,
                 stabilizing_share: float = DEFAULT_STABILIZING_SHARE,
                 posture_damping_factors: Sequence[float] | None = None,
                 posture_damping_gain: float = DEFAULT_POSTURE_DAMPING_GAIN,
                 vs_damping_choices: Sequence[float] | None = None,
                 vs_damping_choice_gain: float = DEFAULT_VS_DAMPING_CHOICE_GAIN,
                 vs_damping_choice_threshold: float = DEFAULT_VS_DAMPING_CHOICE_THRESHOLD,
                 beta_max: float | None = None) -> None:
        require_robot(robot, self.label)
        if beta_max is not None:  # the old spelling of the paper's law (one release)
            self._deprecated_paper_law(robot, target, locals())
            return
        end_tip = end_tip_task(robot, target, K_p, K_v, directions)
        force = imposed_force_task(robot, g_b, f_m_des, v_b_des, vs_axes, static_load,
                                   vs_damping_ratio)
        tolerance = self._yield_tolerance(robot, end_tip, force, target, orientation,
                                          hand_tolerance)
        if tolerance is not None:
            end_tip = YieldingEndTipTask(force, tolerance, target, K_p=K_p, K_v=K_v)
        hand: list[Task] = [end_tip]
        if orientation is not None and orientation is not False:
            hand.append(EndTipOrientationTask(None if orientation is True else orientation,
                                              K_p, K_v))
        first, second = (hand, [force]) if self.end_tip_first else ([force], hand)
        rows_first = sum(t.dimension for t in first)
        method = vs_method if vs_method is not None else default_vs_method(
            robot, rows_first if self.end_tip_first else 0, force.dimension)
        hand_level = Level(hand)
        force_level = Level(force, method)
        levels = [hand_level, force_level] if self.end_tip_first else [force_level, hand_level]
        levels += [Level(t) for t in posture_level(robot, rows_first, posture, posture_gains)]
        super().__init__(robot, levels, end_tip=end_tip, imposed_force=force, name=self.label,
                         base_acceleration=base_acceleration, reach_threshold=reach_threshold,
                         stabilizing_dampings=stabilizing_dampings,
                         stabilizing_share=stabilizing_share,
                         posture_damping_factors=(self.posture_damping_default
                                                  if posture_damping_factors is None
                                                  else posture_damping_factors),
                         posture_damping_gain=posture_damping_gain,
                         vs_damping_choices=vs_damping_choices_value(
                             vs_damping_choices, vs_method, self.vs_damping_choices_default),
                         vs_damping_choice_gain=vs_damping_choice_gain,
                         vs_damping_choice_threshold=vs_damping_choice_threshold)

    def _yield_tolerance(self, robot: FlexibleBaseRobot, end_tip: EndTipTask,
                         force: ImposedForceTask, target: Target, orientation,
                         hand_tolerance: float | None) -> float | None:
        """The checked ``hand_tolerance`` (m) where the end-tip task may yield
        (:class:`YieldingEndTipTask`), else None: PIVS, the end-tip held at a point in
        x, y and z alone. Whether it does yield is decided at the first state
        (:func:`~flexctrl.controllers.first_step.decide_end_tip_yield`)."""
        tolerance = hand_tolerance_value(hand_tolerance)
        if tolerance is None or not self.end_tip_first:
            return None
        if end_tip.selection.shape != (3, 3) or not np.array_equal(end_tip.selection,
                                                                    np.eye(3)):
            return None
        if orientation is not None and orientation is not False:
            return None
        if isinstance(target, EndTipTarget) and not isinstance(target, HoldPosition):
            return None
        return tolerance

    def _deprecated_paper_law(self, robot, target, args: dict) -> None:
        hand_only = args["orientation"] is None or args["orientation"] is False
        posture = args["posture"]
        rows = (end_tip_task(robot, target, args["K_p"], args["K_v"], args["directions"]).dimension
                + len(base_axis_indices(robot, args["vs_axes"]) or range(robot.k)))
        if not (hand_only and args["vs_method"] is None
                and (posture is None or (isinstance(posture, str) and rows >= robot.n))):
            raise InputError(
                "beta_max (in units of 1/det A) applies to the paper's two-level stack "
                "only; this stack has an orientation task, a posture level or a vs_method: "
                "give vs_method=SingularityConsistentLevel(mu_min=...) instead")
        warnings.warn(f"{self.label}(robot, beta_max=...) is the paper's law: spell it "
                      f"{self.label}.paper(robot, beta_max=..., g_b=...) (the old spelling "
                      "goes in the next release)", DeprecationWarning, stacklevel=3)
        self._paper_law(robot, target, K_p=args["K_p"], K_v=args["K_v"], g_b=args["g_b"],
                        f_m_des=args["f_m_des"], v_b_des=args["v_b_des"],
                        beta_max=args["beta_max"], directions=args["directions"],
                        vs_axes=args["vs_axes"], static_load=args["static_load"],
                        vs_damping_ratio=args["vs_damping_ratio"],
                        base_acceleration=args["base_acceleration"])

    def _paper_law(self, robot, target, *, K_p, K_v, g_b, f_m_des, v_b_des, beta_max,
                   directions, vs_axes, static_load, vs_damping_ratio,
                   base_acceleration) -> None:
        end_tip = end_tip_task(robot, target, K_p, K_v, directions)
        force = imposed_force_task(robot, g_b, f_m_des, v_b_des, vs_axes, static_load,
                                   vs_damping_ratio)
        stack = [end_tip, force] if self.end_tip_first else [force, end_tip]
        VSController.__init__(self, robot, stack, SingularityConsistentSolver(beta_max=beta_max),
                              end_tip=end_tip, imposed_force=force, name=self.label,
                              base_acceleration=base_acceleration)

    @classmethod
    def paper(cls: type[_Law], robot: FlexibleBaseRobot, target: Target = None, *,
              beta_max: float,
              g_b: ArrayLike | None = None, K_p: ArrayLike = DEFAULT_K_P,
              K_v: ArrayLike = DEFAULT_K_V, f_m_des: Force = None,
              v_b_des: ArrayLike | None = None, directions: str | ArrayLike | None = None,
              vs_axes: Sequence[str | int] | None = None,
              static_load: ArrayLike | Literal["initial"] | None = None,
              vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
              base_acceleration: BaseAcceleration = "measured") -> _Law:
        """The law as the paper prints it (Eq. (14) for PIVS, Eq. (13) for RLVS): two
        levels, the end-tip task and the imposed force, solved by
        :class:`~flexctrl.solvers.SingularityConsistentSolver` with the clamp
        :math:`|\\beta| \\le \\beta_{max}`; the measured base acceleration; no static
        load (the paper's robot moves in a horizontal plane); no posture level. The
        paper's Sec. 5.1 numbers are :data:`flexctrl.paper.PAPER_GAINS`.

        Args:
            robot: the controller's model (the stack must have at most ``robot.n`` rows).
            target: desired end-tip motion, a world point (3,) to hold, m, or None to
                hold the end-tip where the run starts.
            beta_max: the clamp of :math:`|\\beta|`, in units of 1/det A (the paper's 1e4
                is 1e4 1/(kg m^3) for its robot); required, since its units depend on
                the robot.
            g_b: inertial damping :math:`G_b`, N s/m or N m s/rad per VS axis (the
                paper's 20 N s/m); None chooses it at the first state for
                ``vs_damping_ratio``.
            K_p, K_v: end-tip gains, 1/s^2 and 1/s (the paper's 4e4 and 300).
            f_m_des, v_b_des, directions, vs_axes: as for the generic constructor.
            static_load, vs_damping_ratio, base_acceleration: as for the generic
                constructor, with the paper's defaults (no static load, the measured
                base acceleration).
        """
        self = cls.__new__(cls)
        self._paper_law(robot, target, K_p=K_p, K_v=K_v, g_b=g_b, f_m_des=f_m_des,
                        v_b_des=v_b_des, beta_max=beta_max, directions=directions,
                        vs_axes=vs_axes, static_load=static_load,
                        vs_damping_ratio=vs_damping_ratio, base_acceleration=base_acceleration)
        return self


class PIVS(_PrioritizedVS):
    """Pseudoinverse VS, Eq. (14): the end-tip task (Eq. (6)) as primary task, the
    imposed force (Eq. (3)/(5)) in its null space. :meth:`paper` is the paper's law,
    the null-space vector taken by the Singularity-Consistent method,

    .. math::

        \\ddot q^{ref} = J_e^+ (\\dot v_e^{ref} - \\dot J_e \\dot q - \\dot v_b)
                         + \\beta\\, n_{J_e}(f_m^{ref});

    this constructor is the same stack for any robot: three
    :class:`~flexctrl.controllers.Level` objects of a
    :class:`~flexctrl.solvers.HierarchicalSolver` - the hand exactly, the VS task by
    ``vs_method`` (damped by default), and a posture where the arm is redundant.
    ``print(controller)`` shows the stack it built.

    Args:
        robot: the controller's model.
        target: desired end-tip motion, a world point (3,) to hold, m, or None to hold
            the end-tip where the run starts.
        K_p: end-tip position gain, 1/s^2 (default 4e4: a 200 rad/s loop; the paper's).
        K_v: end-tip velocity gain, 1/s (default 300: damping ratio 0.75; the paper's).
        g_b: inertial damping :math:`G_b`, N s/m or N m s/rad per VS axis; by default
            chosen at the first state so that every base mode of the VS axes gets the
            damping ratio ``vs_damping_ratio`` (:func:`~flexctrl.tasks.critical_damping_gain`,
            from the coupled base inertia).
        f_m_des: desired imposed force, N (profile, function, constant or None).
        v_b_des: desired base velocity, m/s (zero).
        directions: end-tip directions: ``"xy"`` for a planar robot (its end-tip never
            leaves the x-y plane, as the paper's), ``"xyz"`` otherwise (default: chosen so).
        orientation: also hold the end-tip frame's orientation at this rotation
            matrix, or (``True``) at the orientation of the first state: a 6-D hand task.
        vs_axes: base coordinates the VS task acts on (names such as ``"x"``, ``"rz"``
            or base joint names, or indices); all by default.
        vs_method: how the VS level is solved: ``DampedLevel(damping)`` (default:
            damping 0.3 where the VS rows fit in the joints the hand leaves, 0.7 where
            they do not, :func:`~flexctrl.controllers.default_vs_method`) or
            ``SingularityConsistentLevel(mu_min)`` (the Singularity-Consistent method
            on the scale-free index of :mod:`flexctrl.solvers.hierarchy`).
        posture: the lowest level, a posture task on every joint: ``"auto"`` (default)
            adds it where the arm is redundant (n > rows above it) and holds the first
            state's posture; a posture to hold; None for none.
        posture_gains: its (K_p 1/s^2, K_v 1/s), default (100, 20).
        static_load: the gravity load the VS reference is measured from
            (:class:`~flexctrl.tasks.ImposedForceTask`); ``"initial"`` (default) takes
            the static load at the first state: start at :meth:`robot.equilibrium`.
        vs_damping_ratio: the base mode's damping ratio that sets the default g_b.
        base_acceleration: ``"predicted"`` (default: stable whatever the robot, exact
            with an exact model) or ``"measured"`` (the paper's; see
            :class:`~flexctrl.controllers.Controller`).
        reach_threshold: warn (:class:`~flexctrl.controllers.VSReachWarning`) at the
            first state for base directions whose reach index is below this, and, under
            RLVS, for end-tip directions below it with VS above
            (:class:`~flexctrl.controllers.EndTipReachWarning`) (dimensionless, default
            0.05; see :class:`~flexctrl.controllers.VSController`).
        hand_tolerance: m, or None to hold the end-tip exactly. Where the held end-tip
            blocks VS from base directions at the first state (reach index below
            ``reach_threshold``, or realized by the damped VS level by less than half,
            :meth:`~flexctrl.tasks.YieldingEndTipTask.reaches_too_little`), the end-tip
            yields toward them, within this distance of its held point
            (:class:`~flexctrl.tasks.YieldingEndTipTask`; default 0.9 mm,
            :data:`~flexctrl.controllers.DEFAULT_HAND_TOLERANCE`); where the VS rows
            outnumber the joints the end-tip leaves (a 6-DOF mount), it yields for a
            base mode the least-squares VS level leaves undamped: the slowest predicted
            first, of up to ``candidates`` (2), the first whose linearized loop decays
            faster than with the end-tip held exactly
            (:mod:`~flexctrl.controllers.blocked_modes`); where they outnumber them by
            one only (a five-joint arm on an x-y-z mount), the yield toward the one
            blocked direction is tried first, on the same condition
            (:func:`~flexctrl.controllers.first_step.decide_end_tip_yield`). Only
            for an end-tip held at a point in x, y and z without an orientation task, and
            F_m^des = 0, V_b^des = 0; ``reach_threshold=0`` (no reach check) holds it
            exactly too. RLVS does not use it (its end-tip is below VS).
        stabilizing_dampings, stabilizing_share: where the VS level is solved in least
            squares, the dampings its own is raised through at a run's first state
            while the loop (the end-tip held exactly) decays slower than this share of
            the rate without VS (defaults
            :data:`~flexctrl.controllers.DEFAULT_STABILIZING_DAMPINGS`, 0.5; an empty
            sequence for none; see :class:`~flexctrl.controllers.VSController`).
        posture_damping_factors, posture_damping_gain: (None: the class's; RLVS none,
            unmeasured with VS first) where the VS rows fit in the
            joints the end-tip leaves, the factors the posture level's damping is tried at
            at a run's first state, kept where its loop's settling modes decay faster by
            more than the gain (defaults
            :data:`~flexctrl.controllers.DEFAULT_POSTURE_DAMPING_FACTORS`, 0.1; an empty
            sequence for none; :mod:`~flexctrl.controllers.posture_damping`).
        vs_damping_choices, vs_damping_choice_gain: (None: the class's, PIVS
            :data:`~flexctrl.controllers.DEFAULT_VS_DAMPING_CHOICES`, RLVS none: its VS
            level comes first, and its rows fit the arm's joints; none where
            ``vs_method`` is given, which is then run as given) where the VS level is
            solved in least squares, the dampings it is tried at, at a run's first state
            besides its own,
            kept where the worst base axis's late energy against the stack without VS
            gains more than the share ``vs_damping_choice_gain`` (0.1; an empty sequence
            for none; :mod:`~flexctrl.controllers.vs_damping_choice`), tried only where
            the level's own damping scores below ``vs_damping_choice_threshold`` (10).
        beta_max: deprecated: the old spelling of :meth:`paper`.
    """

    end_tip_first = True
    label = "PIVS"
    #: the posture damping factors by default (``posture_damping_factors=None``)
    posture_damping_default: tuple[float, ...] = DEFAULT_POSTURE_DAMPING_FACTORS
    #: the least-squares VS dampings tried by default (``vs_damping_choices=None``)
    vs_damping_choices_default: tuple[float, ...] = DEFAULT_VS_DAMPING_CHOICES


class RLVS(_PrioritizedVS):
    """Reactionless VS, Eq. (13): the imposed force as primary task, the end-tip task
    in its null space. :meth:`paper` is the paper's law (the Singularity-Consistent
    null-space vector),

    .. math::

        \\ddot q^{ref} = h_{bm}^+ (f_m^{ref} - c_b) + \\beta\\, n_{h_{bm}}(\\dot v_e^{ref});

    this constructor is the same stack for any robot (the VS level first, by
    ``vs_method``; the hand; a posture where the arm is redundant). With
    :math:`f_m^{des} = 0` and :math:`g_b = 0` this is reactionless motion: the arm
    imposes no force on the base (beyond its static load).

    Args: as for :class:`PIVS` (but ``hand_tolerance``: the end-tip is below VS here, and
        it never yields; and ``posture_damping_factors``: none by default, the posture
        damping choice is not measured with VS first).
    """

    end_tip_first = False
    label = "RLVS"
    posture_damping_default: tuple[float, ...] = ()
    vs_damping_choices_default: tuple[float, ...] = ()
