"""The three vibration-suppression (VS) controllers of Sec. 4, for any robot.

Each is a task stack, a solver and the computed torque of Eq. (12):

* :class:`PIVS` - pseudoinverse VS, Eq. (14): end-tip task first, imposed force
  through a Singularity-Consistent null-space vector.
* :class:`RLVS` - reactionless VS, Eq. (13): imposed force first, end-tip task
  through the null-space vector.
* :class:`PFVS` - path-following VS, Eq. (15): the end-tip task normal to the path
  and the imposed force, stacked, :math:`\\ddot q = B^+ r`.

On the paper's robot with its arguments (``beta_max`` given, no posture level) they
are exactly the paper's laws, solved by
:class:`~flexctrl.solvers.SingularityConsistentSolver` and
:class:`~flexctrl.solvers.StackedPseudoinverse`. On any other robot the same stacks
are solved by :class:`~flexctrl.solvers.HierarchicalSolver`, with a posture level
below them where the arm is redundant, a scale-free Singularity-Consistent index, and
the gravity load and base acceleration handled as the docstrings say.

All log, at every control step (names and shapes: :mod:`flexctrl.signals`): ``det_A``
(:math:`\\det [J_e; H_{bm}]` over the end-tip directions; :math:`\\sqrt{\\det(A A^T)}` for
a wide stack; not logged for a stack with more rows than joints), ``beta`` (NaN for
PFVS), ``clamped``, ``det_B`` (PFVS only: :math:`\\sqrt{\\det(B B^T)}`),
``end_tip_error`` (:math:`x_e^{des} - x_e` along the task directions, m), ``f_m_ref``
(N) and ``qdd_ref`` (rad/s^2); with the hierarchical solver also ``level_index``
(:math:`\\mu_i` per level) and ``level_scale``, and with an orientation task
``orientation_error`` (rad).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..profiles import TimeProfile
from ..robot import FlexibleBaseRobot
from ..signals import (
    BETA,
    CLAMPED,
    DET_A,
    DET_B,
    END_TIP_ERROR,
    F_M_REF,
    LEVEL_INDEX,
    LEVEL_SCALE,
    ORIENTATION_ERROR,
    QDD_REF,
)
from ..solvers import (
    DampedLevel,
    ExactLevel,
    HierarchicalSolver,
    ReachDirection,
    SingularityConsistentLevel,
    SingularityConsistentSolver,
    StackedPseudoinverse,
    level_reach,
    small,
    stack_level,
)
from ..solvers.linalg import gram_root, singularity_measure
from ..state import RobotState
from ..tasks import (
    EndTipOrientationTask,
    EndTipTarget,
    EndTipTask,
    ImposedForceTask,
    PathFollowingTask,
    PostureTask,
    Task,
)
from .base import Controller, ControlOutput
from .computed_torque import computed_torque

#: Sec. 5.1's gains: K_v = diag(3, 3) x 1e2 1/s, K_p = diag(4, 4) x 1e4 1/s^2,
#: g_b = 20 N s/m, beta_max = 1e4.
PAPER_K_V = 3.0e2
PAPER_K_P = 4.0e4
PAPER_G_B = 20.0
PAPER_BETA_MAX = 1.0e4
#: The paper's choices beyond the gains: the measured base acceleration, no gravity
#: load (the robot moves in a horizontal plane) and no posture level.
PAPER_LAW = {"base_acceleration": "measured", "static_load": None, "posture": None}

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
#: level keeps only lambda^2/(sigma^2 + lambda^2) of each: with 0.3 the arms sweep saw
#: late growth on 6-DOF mounts (the UR10 with PIVS, the xArm7 and the Kinova Jaco2 with
#: PFVS); with 1.0 none.
DEFAULT_VS_DAMPING_LEAST_SQUARES = 1.0


def default_vs_method(robot: FlexibleBaseRobot, rows_above: int, vs_rows: int) -> DampedLevel:
    """The VS level's default method: :data:`DEFAULT_VS_DAMPING` if its ``vs_rows`` can
    be met in the ``robot.n - rows_above`` joints the levels above leave,
    :data:`DEFAULT_VS_DAMPING_LEAST_SQUARES` otherwise."""
    exact = vs_rows <= robot.n - rows_above
    return DampedLevel(DEFAULT_VS_DAMPING if exact else DEFAULT_VS_DAMPING_LEAST_SQUARES)
#: Below this reach index (:mod:`flexctrl.solvers.reach`) of a base direction, the
#: controller warns that VS can hardly act on it with the tasks above held
#: (:class:`VSReachWarning`): along it, at most 5 % of the base force per unit joint
#: acceleration that the arm could exert with those tasks free.
DEFAULT_REACH_THRESHOLD = 0.05

Level = Task | Sequence[Task]


def _level_tasks(level: Level) -> tuple[Task, ...]:
    return (level,) if isinstance(level, Task) else tuple(level)


class VSReachWarning(RuntimeWarning):
    """Vibration suppression can hardly act on a base direction at this state."""


class VSController(Controller):
    """A task stack solved by ``solver`` and turned into torque by Eq. (12).

    Args:
        robot: the controller's model.
        tasks: the stack, in the solver's order (primary first); an entry that is a
            sequence of tasks is one priority level (its rows stacked).
        solver: an object with ``solve(rows) -> SolverResult``, one TaskRows per entry.
        end_tip: the end-tip task over all its directions, used for ``det_A`` and the
            logged ``end_tip_error`` (it need not be in the stack).
        imposed_force: the imposed-force task (for ``det_A`` and ``f_m_ref``); None
            for a stack without vibration suppression (e.g. hand and posture only, the
            reference VS is compared with), which logs neither.
        name: short name for figures (``"PIVS"``, ...).
        base_acceleration: ``"measured"`` or ``"predicted"`` (see :class:`Controller`).
        reach_threshold: at the first state, every direction of the VS task whose reach
            index (:func:`~flexctrl.solvers.level_reach`, with the levels above held) is
            below this (dimensionless, in [0, 1]) raises a :class:`VSReachWarning` naming
            the base axes and the index; the directions are kept in :attr:`vs_reach`.
            0 turns the check off. Only for a :class:`HierarchicalSolver` stack: the
            paper's laws meet dynamic singularities by design and log det A.
    """

    def __init__(self, robot: FlexibleBaseRobot, tasks: Sequence[Level], solver, *,
                 end_tip: EndTipTask, imposed_force: ImposedForceTask | None, name: str,
                 base_acceleration: str = "measured",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD) -> None:
        super().__init__(robot, base_acceleration=base_acceleration)
        self.reach_threshold = _checks.nonnegative(reach_threshold, "reach_threshold")
        #: the VS task's reach at the first state (weakest first), once a step has run
        self.vs_reach: tuple[ReachDirection, ...] = ()
        self.levels = tuple(_level_tasks(level) for level in tasks)
        self.tasks = tuple(task for level in self.levels for task in level)
        self.solver = solver
        self.end_tip = end_tip
        self.imposed_force = imposed_force
        self.name = name
        if imposed_force is not None and not any(task is imposed_force for task in self.tasks):
            raise InputError("the imposed-force task must be part of the stack")
        self._done: list = []  # this step's TaskRows, in the order of self.tasks
        self._single = all(len(level) == 1 for level in self.levels)
        self._orientation = next((task for task in self.tasks
                                  if isinstance(task, EndTipOrientationTask)), None)
        slot = {task: i for i, task in enumerate(self.tasks)}
        self._end_tip_slot = slot.get(end_tip)
        self._force_slot = slot.get(imposed_force)
        self._orientation_slot = slot.get(self._orientation)
        self._slot = slot
        self._check_sizes()
        # the paper's laws meet singularities by design (the Singularity-Consistent
        # method, det A logged); the generic stacks say where VS cannot act
        self._checks_reach = imposed_force is not None and isinstance(solver, HierarchicalSolver)
        self._reach_pending = bool(self._checks_reach and self.reach_threshold)
        # PIVS solves exactly A = [J_e; H_bm] and RLVS its row permutation
        # [H_bm; J_e], whose determinant differs by (-1)^(k m): reuse the solver's.
        square = (imposed_force is not None
                  and imposed_force.dimension + end_tip.dimension == robot.n)
        simple = self._single and isinstance(solver, SingularityConsistentSolver)
        if simple and square and self.tasks == (end_tip, imposed_force):
            self._det_a_sign = 1.0
        elif simple and square and self.tasks == (imposed_force, end_tip):
            self._det_a_sign = (-1.0) ** (imposed_force.dimension * end_tip.dimension)
        else:
            self._det_a_sign = None
        # det [J_e; H_bm] is the paper's measure of a square or wide stack; for more
        # rows than joints it measures nothing the solver uses (level_index does)
        self._log_det_a = (imposed_force is not None
                           and imposed_force.dimension + end_tip.dimension <= robot.n)
        # [J_e (2 rows); H_bm (1 row)], 3 x 3 (the paper's arm): its determinant on floats
        self._det_a_3 = (imposed_force is not None and robot.n == 3
                         and end_tip.dimension == 2 and imposed_force.dimension == 1)

    @property
    def task_rows(self) -> dict:
        """This step's rows of each task of the stack (task -> TaskRows); empty before
        the first step."""
        return dict(zip(self.tasks, self._done, strict=True)) if self._done else {}

    def _check_sizes(self) -> None:
        """Refuse a stack that cannot be solved as asked, naming its rows and joints."""
        n = self.robot.n
        rows = [sum(task.dimension for task in level) for level in self.levels]
        names = ["+".join(task.name for task in level) for level in self.levels]
        if isinstance(self.solver, HierarchicalSolver):
            try:
                self.solver.check_sizes(rows, n, names)
            except InputError as exc:
                if self.imposed_force is None or self.imposed_force.dimension <= n:
                    raise
                axes = [b.removeprefix("flex_") for b in self.robot.base_joint_names]
                raise InputError(
                    f"{self.name}: {exc}. The VS task has one row per base axis "
                    f"({self.imposed_force.dimension}: {axes}) and this arm has {n} joints: "
                    f"pass vs_axes with at most {n} of them (e.g. vs_axes={tuple(axes[:n])!r})"
                ) from None
        elif isinstance(self.solver, SingularityConsistentSolver | StackedPseudoinverse):
            if sum(rows) > n:
                detail = ", ".join(f"{name}: {m}" for name, m in zip(names, rows, strict=True))
                raise InputError(
                    f"{self.name}: the stack has {sum(rows)} rows ({detail}) for the arm's "
                    f"{n} joints; {type(self.solver).__name__} needs at most {n}: choose "
                    "fewer end-tip directions or base axes, or a DampedLevel")

    def reset(self) -> None:
        super().reset()
        for task in {*self.tasks, self.end_tip}:
            task.reset()
        self.vs_reach = ()
        self._reach_pending = bool(self._checks_reach and self.reach_threshold)


    def _check_reach(self) -> None:
        """The VS task's reach with the levels above it held, at this step's rows;
        warns for directions below ``reach_threshold``."""
        self._reach_pending = False
        done, slot = self._done, self._slot
        level = next(i for i, lv in enumerate(self.levels) if self.imposed_force in lv)
        above = [done[slot[t]].rows for lv in self.levels[:level] for t in lv]
        force = done[self._force_slot]
        self.vs_reach = level_reach(force.rows, np.concatenate(above) if above else None,
                                    force.metric)
        axes = [self.robot.base_coordinate_names[i].removeprefix("flex_") for i in
                (range(self.robot.k) if self.imposed_force.axes is None
                 else self.imposed_force.axes)]
        weak = [r for r in self.vs_reach if r.index < self.reach_threshold]
        if weak:
            text = "; ".join(
                " ".join(f"{c:+.2f} {a}" for c, a in zip(r.direction, axes, strict=True)
                         if abs(c) >= 0.05) + f" (mostly {axes[r.dominant]}): reach index "
                f"{r.index:.3g}" for r in weak)
            held = "+".join(t.name for lv in self.levels[:level] for t in lv)
            why = (f"with {held} held, the arm cannot push the base along it without moving "
                   "what is held" if held else "the arm's own inertia coupling hardly "
                   "reaches it")
            warnings.warn(
                f"{self.name} on {self.robot.name!r}: vibration suppression can hardly act "
                f"on base direction(s) {text}, below reach_threshold = "
                f"{self.reach_threshold:g}: {why}, so that base mode keeps about the "
                "mount's own damping. Choose another posture, fewer held directions, or "
                "vs_axes without it.", VSReachWarning, stacklevel=4)

    def _evaluate(self, state: RobotState, t: float):
        """One TaskRows per level; each task is evaluated once, and its rows are kept
        (:attr:`task_rows`) for the step's logs."""
        self._done = done = [task.evaluate(state, t) for task in self.tasks]
        if self._single:
            return done
        slot = self._slot
        return [stack_level([done[slot[task]] for task in level]) for level in self.levels]

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        rows = self._evaluate(state, t)
        if self._reach_pending:  # the first step only
            self._check_reach()
        result = self.solver.solve(rows)
        tau = computed_torque(state, result.qdd)
        done = self._done
        end_tip = None if self._end_tip_slot is None else done[self._end_tip_slot]
        error = end_tip.error if end_tip is not None else self.end_tip.error(state, t)
        log = {BETA: result.beta, CLAMPED: 1.0 if result.clamped else 0.0,
               END_TIP_ERROR: error, QDD_REF: result.qdd}
        if self._force_slot is not None:
            force = done[self._force_slot]
            if self._det_a_sign is not None:
                log[DET_A] = self._det_a_sign * result.det_A
            elif self._log_det_a:
                rows_e = end_tip.rows if end_tip is not None else self.end_tip.rows(state)
                if self._det_a_3:  # the same a . (b x c) as singularity_measure's
                    a, b = rows_e.tolist()
                    log[DET_A] = small.dot(a, small.cross3(b, force.rows[0].tolist()))
                else:
                    log[DET_A] = singularity_measure(np.concatenate((rows_e, force.rows)))
            log[F_M_REF] = force.reference
        if result.measures:
            log[LEVEL_INDEX] = np.array(result.measures)
            log[LEVEL_SCALE] = np.array(result.scales)
        if self._orientation_slot is not None:
            log[ORIENTATION_ERROR] = done[self._orientation_slot].error
        log.update(self.extra_log(state, result))
        return ControlOutput(tau, log)

    def extra_log(self, state: RobotState, result) -> dict:
        """Controller-specific signals (PFVS adds ``det_B``)."""
        return {}

    def describe(self) -> dict:
        solver = {"type": type(self.solver).__name__}
        if isinstance(self.solver, HierarchicalSolver):
            solver["levels"] = [{"type": type(m).__name__, **vars(m)}
                                for m in self.solver.methods]
        else:
            solver.update({k: v for k, v in vars(self.solver).items() if isinstance(v, float)})
        return {"type": type(self).__name__, "name": self.name,
                "base_acceleration": self.base_acceleration,
                "levels": [[t.describe() for t in level] for level in self.levels],
                "solver": solver}


def _end_tip_task(target, K_p, K_v, directions) -> EndTipTask:
    return EndTipTask(target, K_p=K_p, K_v=K_v, directions=directions, name="end_tip")


def _imposed_force_task(robot, g_b, f_m_des, v_b_des, axes=None, static_load=None,
                        damping_ratio=None) -> ImposedForceTask:
    return ImposedForceTask(G_b=g_b, f_m_des=f_m_des, v_b_des=v_b_des, k=robot.k, axes=axes,
                            static_load=static_load, damping_ratio=damping_ratio,
                            name="imposed_force")


def base_axis_indices(robot: FlexibleBaseRobot, axes) -> list[int] | None:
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


def _is_planar(robot: FlexibleBaseRobot) -> bool:
    """Whether the end-tip never leaves the x-y plane (the paper's robot)."""
    state = robot.state(robot.q_rest)
    J = state.end_tip_frame_jacobian
    return bool(np.abs(J[2]).max() < 1e-12 and np.abs(J[3:5]).max() < 1e-12)


class _RobotDefaults:
    """What the generic (non-paper) stacks share: posture level, vicinity, gravity."""

    @staticmethod
    def posture_level(robot, exact_rows: int, posture, gains) -> list:
        """A posture level if asked, or (``"auto"``) if the arm has joints beyond the
        rows met exactly (``exact_rows``): the self-motion they leave, and whatever a
        damped VS level gives up, is then held by the posture task."""
        if posture is None or posture is False:
            return []
        if isinstance(posture, str):
            if posture != "auto":
                raise InputError(f"posture must be 'auto', None or a posture, got {posture!r}")
            if robot.n <= exact_rows:
                return []
            nominal = None
        else:
            nominal = posture
        K_p, K_v = gains
        return [PostureTask(robot.n, K_p=K_p, K_v=K_v, nominal=nominal)]


class _PrioritizedVS(VSController):
    """PIVS and RLVS: the end-tip and imposed-force tasks, one of them primary.
    Subclasses set ``end_tip_first``."""

    end_tip_first: bool
    label: str

    def __init__(self, robot: FlexibleBaseRobot, target: EndTipTarget | ArrayLike | None = None,
                 *, K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
                 g_b: ArrayLike | None = None,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, beta_max: float | None = None,
                 directions: str | ArrayLike | None = None,
                 orientation: ArrayLike | bool | None = None,
                 vs_axes: Sequence[str | int] | None = None,
                 vs_method: SingularityConsistentLevel | DampedLevel | None = None,
                 posture: ArrayLike | str | None = "auto",
                 posture_gains: tuple[ArrayLike, ArrayLike] = DEFAULT_POSTURE_GAINS,
                 static_load: ArrayLike | str | None = "initial",
                 vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
                 base_acceleration: str = "predicted",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD) -> None:
        if directions is None:
            directions = "xy" if _is_planar(robot) else "xyz"
        end_tip = _end_tip_task(target, K_p, K_v, directions)
        force = _imposed_force_task(robot, g_b, f_m_des, v_b_des,
                                    axes=base_axis_indices(robot, vs_axes),
                                    static_load=static_load,
                                    damping_ratio=None if g_b is not None else vs_damping_ratio)
        hand: list[Task] = [end_tip]
        if orientation is not None and orientation is not False:
            rotation = None if orientation is True else orientation
            hand.append(_orientation_task(robot, rotation, K_p, K_v))
        first, second = (hand, [force]) if self.end_tip_first else ([force], hand)
        rows = sum(t.dimension for t in hand) + force.dimension
        paper_law = (beta_max is not None and len(hand) == 1 and vs_method is None
                     and (posture is None or (isinstance(posture, str) and rows >= robot.n)))
        posture_level = [] if paper_law else _RobotDefaults.posture_level(
            robot, sum(t.dimension for t in first), posture, posture_gains)
        if paper_law:
            stack, solver = [first[0], second[0]], SingularityConsistentSolver(beta_max=beta_max)
        else:
            if beta_max is not None:
                raise InputError(
                    "beta_max (in units of 1/det A) applies to the paper's two-level stack "
                    "only; this stack has an orientation task, a posture level or a vs_method: "
                    "give vs_method=SingularityConsistentLevel(mu_min=...) instead")
            method = vs_method if vs_method is not None else default_vs_method(
                robot, sum(t.dimension for t in first) if self.end_tip_first else 0,
                force.dimension)
            levels = [first, second, *posture_level]
            methods = [ExactLevel(), method, *[ExactLevel()] * len(posture_level)]
            stack, solver = levels, HierarchicalSolver(tuple(methods))
        super().__init__(robot, stack, solver, end_tip=end_tip, imposed_force=force,
                         name=self.label, base_acceleration=base_acceleration,
                         reach_threshold=reach_threshold)


def _orientation_task(robot, rotation, K_p, K_v) -> EndTipOrientationTask:
    return EndTipOrientationTask(rotation, K_p, K_v)


_COMMON_ARGS = """
        K_p: end-tip position gain, 1/s^2 (default 4e4: a 200 rad/s loop; the paper's).
        K_v: end-tip velocity gain, 1/s (default 300: damping ratio 0.75; the paper's).
        g_b: inertial damping :math:`G_b`, N s/m or N m s/rad per VS axis; by default
            chosen at the first state so that the base mode gets the damping ratio
            ``vs_damping_ratio``: :math:`G_{b,i} = 2\\zeta\\sqrt{K_{b,ii} H_{b,ii}} - D_{b,ii}`
            (the paper's 20 N s/m is :math:`\\zeta = 0.69`).
        f_m_des: desired imposed force, N (profile, function, constant or None).
        v_b_des: desired base velocity, m/s (zero).
        beta_max: the paper's clamp of :math:`|\\beta|`, in units of 1/det A (the
            paper's 1e4 is 1e4 1/(kg m^3)); only for the paper's two-level stack. Its
            units depend on the robot's size, so by default the VS level uses
            ``vs_method`` instead.
        directions: end-tip directions: ``"xy"`` for a planar robot (its end-tip never
            leaves the x-y plane, as the paper's), ``"xyz"`` otherwise (default: chosen so).
        orientation: also hold the end-tip frame's orientation at this rotation
            matrix, or (``True``) at the orientation of the first state: a 6-D hand task.
        vs_axes: base coordinates the VS task acts on (names such as ``"x"``, ``"rz"``
            or base joint names, or indices); all by default.
        vs_method: how the VS level is solved: ``DampedLevel(damping)`` (default:
            damping 0.3 where the VS rows fit in the joints the hand leaves, 1.0 where
            they do not, :func:`default_vs_method`: damped least squares in the VS
            task's metric, which also allows more VS rows than joints left) or
            ``SingularityConsistentLevel(mu_min)`` (the Singularity-Consistent method
            on the scale-free index of :mod:`flexctrl.solvers.hierarchy`).
        posture: the lowest level, a posture task on every joint: ``"auto"`` (default)
            adds it where the arm is redundant (n > rows above it) and holds the first
            state's posture; a posture (n,) to hold; None for none.
        posture_gains: its (K_p 1/s^2, K_v 1/s), default (100, 20).
        static_load: the gravity load the VS reference is measured from
            (:class:`~flexctrl.tasks.ImposedForceTask`); ``"initial"`` (default) takes
            the static load at the first state: start at :meth:`robot.equilibrium`.
        vs_damping_ratio: the base mode's damping ratio that sets the default g_b.
        base_acceleration: ``"predicted"`` (default: stable whatever the robot, exact
            with an exact model) or ``"measured"`` (the paper's; see
            :class:`~flexctrl.controllers.Controller`).
        reach_threshold: warn (:class:`VSReachWarning`) at the first state for base
            directions whose reach index is below this (default 0.05; see
            :class:`VSController`)."""


class PIVS(_PrioritizedVS):
    __doc__ = """Pseudoinverse VS, Eq. (14): the end-tip task (Eq. (6)) as primary task,
    the imposed force (Eq. (3)/(5)) in its null space - with the paper's arguments
    (``beta_max``) through the Singularity-Consistent null-space vector,

    .. math::

        \\ddot q^{ref} = J_e^+ (\\dot v_e^{ref} - \\dot J_e \\dot q - \\dot v_b)
                         + \\beta\\, n_{J_e}(f_m^{ref}),

    and by default as a damped level of :class:`~flexctrl.solvers.HierarchicalSolver`
    (``vs_method``), with a posture level below it on a redundant arm.

    Args:
        robot: the controller's model.
        target: desired end-tip motion, a world point (3,) to hold, m, or None to hold
            the end-tip where the run starts.""" + _COMMON_ARGS

    end_tip_first = True
    label = "PIVS"


class RLVS(_PrioritizedVS):
    __doc__ = """Reactionless VS, Eq. (13): the imposed force as primary task, the end-tip
    task in its null space (with ``beta_max``: through the Singularity-Consistent
    null-space vector; by default: a damped level):

    .. math::

        \\ddot q^{ref} = h_{bm}^+ (f_m^{ref} - c_b) + \\beta\\, n_{h_{bm}}(\\dot v_e^{ref}).

    With :math:`f_m^{des} = 0` and :math:`g_b = 0` this is reactionless motion: the
    arm imposes no force on the base (beyond its static load).

    Args:
        robot: the controller's model.
        target: desired end-tip motion, a world point (3,) to hold, m, or None to hold
            the end-tip where the run starts.""" + _COMMON_ARGS

    end_tip_first = False
    label = "RLVS"


class PFVS(VSController):
    """Path-following VS, Eq. (15): the end-tip task normal to a straight path and
    the imposed force, at equal priority, :math:`\\ddot q^{ref} = B^+ r` with
    :math:`B = [J_{ey}; h_{bm}]` for the paper's path along x. Motion along the path
    is free, so :math:`f_m^{des}` can shift the end-tip along it (Sec. 5.2).

    On a redundant arm (a posture level, the default there) or with a ``vs_method``
    the stack becomes three levels: the path's normal rows exactly, the VS task in
    what they leave - the motion along the path included - by ``vs_method``
    (damped by default), and the posture. Equal priority with an exact :math:`B^+`
    would meet the VS rows exactly at any conditioning of B, which on the Panda
    (whose B nearly loses rank) asks for unbounded accelerations.

    Args:
        robot: the controller's model.
        path_point: a point of the path (3,), m; the logged ``end_tip_error`` is
            measured from it. By default the end-tip position at the first state (the
            start of the run).
        path_tangent: direction of the path (3,) (default: x, the paper's).
        K_p: normal position gain :math:`k_p`, 1/s^2 (default 4e4, as for PIVS).
        K_v: normal velocity gain :math:`k_v`, 1/s (default 300).
        g_b, f_m_des, v_b_des, vs_axes, vs_method, posture, posture_gains, static_load,
            vs_damping_ratio, base_acceleration, reach_threshold: as for :class:`PIVS`.
        plane: the directions the end-tip task spans: ``"xy"`` for a planar robot
            (its end-tip never leaves the x-y plane), ``"xyz"`` otherwise (default:
            chosen so).
        damping, rank_threshold: regularization of :math:`B^+`
            (:class:`~flexctrl.solvers.StackedPseudoinverse`).
    """

    def __init__(self, robot: FlexibleBaseRobot, path_point: ArrayLike | None = None,
                 path_tangent: ArrayLike = (1.0, 0.0, 0.0), *,
                 K_p: ArrayLike = DEFAULT_K_P, K_v: ArrayLike = DEFAULT_K_V,
                 g_b: ArrayLike | None = None,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, plane: str | ArrayLike | None = None,
                 damping: float = 0.0, rank_threshold: float = 1e-12,
                 vs_axes: Sequence[str | int] | None = None,
                 posture: ArrayLike | str | None = "auto",
                 posture_gains: tuple[ArrayLike, ArrayLike] = DEFAULT_POSTURE_GAINS,
                 static_load: ArrayLike | str | None = "initial",
                 vs_damping_ratio: float = DEFAULT_VS_DAMPING_RATIO,
                 vs_method: SingularityConsistentLevel | DampedLevel | None = None,
                 base_acceleration: str = "predicted",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD) -> None:
        if plane is None:
            plane = "xy" if _is_planar(robot) else "xyz"
        path = PathFollowingTask(path_point, path_tangent, K_p=K_p, K_v=K_v, plane=plane)
        force = _imposed_force_task(robot, g_b, f_m_des, v_b_des,
                                    axes=base_axis_indices(robot, vs_axes),
                                    static_load=static_load,
                                    damping_ratio=None if g_b is not None else vs_damping_ratio)
        # The whole-plane end-tip task is only measured (det A, errors), never solved;
        # its gains are irrelevant.
        plane_task = _end_tip_task(path_point, 0.0, 0.0, plane)
        posture_level = _RobotDefaults.posture_level(robot, path.dimension, posture,
                                                     posture_gains)
        if not posture_level and vs_method is None:
            # Eq. (15) as printed: both tasks at equal priority, B^+ r
            stack = [path, force]
            solver = StackedPseudoinverse(damping=damping, rank_threshold=rank_threshold)
        else:
            if damping:
                raise InputError("PFVS: damping of B^+ applies to the paper's equal-priority "
                                 "stack only (posture=None, no vs_method); give vs_method="
                                 "DampedLevel(...) instead")
            method = vs_method if vs_method is not None else default_vs_method(
                robot, path.dimension, force.dimension)
            stack = [path, force, *posture_level]
            solver = HierarchicalSolver((ExactLevel(), method,
                                         *[ExactLevel()] * len(posture_level)))
        super().__init__(robot, stack, solver, end_tip=plane_task, imposed_force=force,
                         name="PFVS", base_acceleration=base_acceleration,
                         reach_threshold=reach_threshold)
        self._path, self._force = path, force

    def extra_log(self, state: RobotState, result) -> dict:
        if isinstance(self.solver, StackedPseudoinverse):
            return {DET_B: result.gram_root}
        done, slot = self._done, self._slot  # this step's rows, evaluated once
        return {DET_B: gram_root(np.concatenate((done[slot[self._path]].rows,
                                                 done[slot[self._force]].rows)))}
