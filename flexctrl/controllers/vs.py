"""The generic vibration-suppression (VS) formulation of Sec. 4 for any robot: a
stack of priority levels (tasks, each level with its method), a solver, and the
computed torque of Eq. (12). :class:`~flexctrl.controllers.PIVS`,
:class:`~flexctrl.controllers.RLVS` and :class:`~flexctrl.controllers.PFVS` are stacks
of it; the paper's laws are their ``.paper(...)`` constructors.

Every VS controller logs, at every control step (names and shapes:
:mod:`flexctrl.sim.signals`): ``det_A`` (:math:`\\det [J_e; H_{bm}]` over the end-tip
directions; :math:`\\sqrt{\\det(A A^T)}` for a wide stack; not logged for a stack with
more rows than joints), ``beta`` (NaN for PFVS), ``clamped``, ``det_B`` (PFVS only:
:math:`\\sqrt{\\det(B B^T)}`), ``end_tip_error`` (:math:`x_e^{des} - x_e` along the
task directions, m), ``f_m_ref`` (N) and ``qdd_ref`` (rad/s^2); with the hierarchical
solver also ``level_index`` (:math:`\\mu_i` per level) and ``level_scale``, and with an
orientation task ``orientation_error`` (rad).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from .. import _checks
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..model.state import RobotState
from ..sim.signals import (
    BETA,
    CLAMPED,
    DET_A,
    END_TIP_ERROR,
    F_M_REF,
    LEVEL_INDEX,
    LEVEL_SCALE,
    ORIENTATION_ERROR,
    QDD_REF,
)
from ..solvers import (
    HierarchicalSolver,
    ReachDirection,
    SingularityConsistentLevel,
    SingularityConsistentSolver,
    StackedPseudoinverse,
    small,
    stack_level,
)
from ..solvers.linalg import singularity_measure
from ..tasks import (
    EndTipOrientationTask,
    EndTipTask,
    ImposedForceTask,
    PostureTask,
    Task,
    YieldingEndTipTask,
)
from .base import Controller, ControlOutput
from .computed_torque import computed_torque
from .defaults import (
    DEFAULT_REACH_THRESHOLD,
    BaseAcceleration,
    increasing_values,
    posture_damping_factors_value,
)
from .first_step import RaisedDamping, VSDampingWarning, decide  # noqa: F401 - the warnings lived here
from .fused import CompiledStep, compile_step
from .level import Level
from .posture_damping import PostureDamping
from .reach_warnings import VSReachWarning  # noqa: F401 - it lived here
from .vs_damping_choice import VSDampingChoice

#: a level given as bare tasks, for a solver of the paper's laws
Tasks = Task | Sequence[Task]


def _level_tasks(level: Level | Tasks) -> tuple[Task, ...]:
    if isinstance(level, Level):
        return level.tasks
    return (level,) if isinstance(level, Task) else tuple(level)


class VSController(Controller):
    """A task stack solved by ``solver`` and turned into torque by Eq. (12).

    The generic stack is a list of :class:`~flexctrl.controllers.Level` objects (tasks
    and method each), solved by the :class:`~flexctrl.solvers.HierarchicalSolver` of
    their methods. The paper's laws give bare tasks and their own solver.

    Args:
        robot: the controller's model.
        levels: the stack, primary first: :class:`~flexctrl.controllers.Level` objects
            (then ``solver`` must be None), or, with a ``solver``, tasks or sequences of
            tasks (one priority level each, its rows stacked).
        solver: for bare tasks only, an object with ``solve(rows) -> SolverResult``,
            one TaskRows per level (e.g. :class:`~flexctrl.solvers.SingularityConsistentSolver`).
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
            The same cut-off applies to a level below VS that holds the end-tip exactly
            (RLVS): its directions below it raise an
            :class:`~flexctrl.controllers.EndTipReachWarning`
            (:func:`~flexctrl.controllers.reach_warnings.end_tip_reach`). 0 turns both
            checks off. Only for a :class:`HierarchicalSolver` stack: the
            paper's laws meet dynamic singularities by design and log det A.
        stabilizing_dampings: where the VS level is a
            :class:`~flexctrl.solvers.DampedLevel` with more rows than the joints the
            levels above leave (least squares), the dampings (dimensionless) its own is
            raised through at a run's first state while the loop, with the end-tip
            held exactly, decays slower than ``stabilizing_share`` of the rate without
            VS (:func:`~flexctrl.controllers.first_step.raise_vs_damping`; a
            :class:`VSDampingWarning` says so, :attr:`raised_damping` keeps it);
            empty (default) for none. PIVS and PFVS pass
            :data:`~flexctrl.controllers.DEFAULT_STABILIZING_DAMPINGS`.
        stabilizing_share: that share, in (0, 1] (default 0.5, dimensionless).
        posture_damping_factors: where the VS level is a
            :class:`~flexctrl.solvers.DampedLevel` whose rows fit in the joints the
            levels above leave and a posture task is below it, the factors
            (dimensionless, the first 1) its K_v is scaled by at a run's first state,
            keeping the one whose loop's settling modes decay fastest, from the next step
            on (:func:`~flexctrl.controllers.posture_damping.choose_posture_damping`;
            :attr:`posture_damping` keeps it); empty (default) for none. PIVS and PFVS
            pass :data:`~flexctrl.controllers.DEFAULT_POSTURE_DAMPING_FACTORS`. Made with
            the reach check (none with ``reach_threshold=0``).
        posture_damping_gain: a larger factor is kept only where its settling modes
            decay faster by more than this share (default 0.1, dimensionless; PIVS and
            PFVS pass :data:`~flexctrl.controllers.DEFAULT_POSTURE_DAMPING_GAIN`).
        vs_damping_choices: where the VS level is a least-squares DampedLevel, the
            dampings (dimensionless, > 0, increasing) tried besides its own at a run's
            first state, keeping the one whose linearized loop leaves the least late
            base energy against the stack without VS on its worst base axis, of those
            whose loop with the end-tip held decays at least ``stabilizing_share`` of
            the rate without VS (also with no ``stabilizing_dampings``)
            (:func:`~flexctrl.controllers.first_step.choose_least_squares_damping`;
            :attr:`vs_damping_choice` keeps it); empty (default) for none. PIVS and PFVS
            pass :data:`~flexctrl.controllers.DEFAULT_VS_DAMPING_CHOICES`
            (:func:`~flexctrl.controllers.defaults.vs_damping_choices_value`).
        vs_damping_choice_gain: another damping than the level's own is kept only where
            that ratio gains more than this share (default 0.1, dimensionless).
        vs_damping_choice_threshold: the others are tried only where the own damping's
            ratio is below this (default 10, dimensionless;
            :data:`~flexctrl.controllers.DEFAULT_VS_DAMPING_CHOICE_THRESHOLD`).
        vs_damping_reference: what the scores compare with: ``"no_vs"`` (the stack
            without VS, linearized) or ``"rigid"`` (the arm held rigid; PFVS, whose
            no-VS loop linearized at the first state may grow while its run does not).
    """

    def __init__(self, robot: FlexibleBaseRobot, levels: Sequence[Level] | Sequence[Tasks],
                 solver=None, *, end_tip: EndTipTask, imposed_force: ImposedForceTask | None,
                 name: str, base_acceleration: BaseAcceleration = "measured",
                 reach_threshold: float = DEFAULT_REACH_THRESHOLD,
                 stabilizing_dampings: Sequence[float] = (),
                 stabilizing_share: float = 0.5,
                 posture_damping_factors: Sequence[float] = (),
                 posture_damping_gain: float = 0.1,
                 vs_damping_choices: Sequence[float] = (),
                 vs_damping_choice_gain: float = 0.1,
                 vs_damping_choice_threshold: float = 10.0,
                 vs_damping_reference: Literal["no_vs", "rigid"] = "no_vs") -> None:
        super().__init__(robot, base_acceleration=base_acceleration)
        explicit = [isinstance(level, Level) for level in levels]
        if any(explicit):
            if not all(explicit):
                raise InputError("give every level as a Level(tasks, method), or every level "
                                 "as bare tasks with a solver; not a mix")
            if solver is not None:
                raise InputError("Level objects carry their methods: the solver is the "
                                 "HierarchicalSolver of those methods (pass solver=None)")
            solver = HierarchicalSolver(tuple(level.method for level in levels
                                              if isinstance(level, Level)))
        elif solver is None:
            raise InputError("bare tasks need a solver; or give Level(tasks, method) objects")
        self.reach_threshold = _checks.nonnegative(reach_threshold, "reach_threshold")
        self.stabilizing_dampings = increasing_values(stabilizing_dampings,
                                                      "stabilizing_dampings", _checks.nonnegative)
        self.stabilizing_share = _checks.positive(stabilizing_share, "stabilizing_share")
        if self.stabilizing_share > 1.0:
            raise InputError(f"stabilizing_share must be in (0, 1], got {stabilizing_share!r}")
        self.posture_damping_factors = posture_damping_factors_value(posture_damping_factors)
        self.posture_damping_gain = _checks.nonnegative(posture_damping_gain,
                                                        "posture_damping_gain")
        self.vs_damping_choices = increasing_values(vs_damping_choices, "vs_damping_choices",
                                                    _checks.positive)
        self.vs_damping_choice_threshold = _checks.positive(vs_damping_choice_threshold,
                                                            "vs_damping_choice_threshold")
        if vs_damping_reference not in ("no_vs", "rigid"):
            raise InputError(f"vs_damping_reference must be 'no_vs' or 'rigid', got "
                             f"{vs_damping_reference!r}")
        self.vs_damping_reference = vs_damping_reference
        self.vs_damping_choice_gain = _checks.nonnegative(vs_damping_choice_gain,
                                                          "vs_damping_choice_gain")
        #: what the run's first state tried for the least-squares VS level's damping and
        #: kept, or None where it tried nothing
        self.vs_damping_choice: VSDampingChoice | None = None
        #: the VS level's damping as the run's first state raised it, or None
        self.raised_damping: RaisedDamping | None = None
        #: what the run's first state tried for the posture's damping and kept (factor 1:
        #: its own), or None where it tried nothing
        self.posture_damping: PostureDamping | None = None
        self._damped_posture: PostureTask | None = None  # the task it scaled
        #: the VS task's reach at the first state (weakest first), once a step has run
        self.vs_reach: tuple[ReachDirection, ...] = ()
        self.levels = tuple(_level_tasks(level) for level in levels)
        self.tasks = tuple(task for level in self.levels for task in level)
        self.solver = solver
        self._solver = solver  # as constructed: a raised damping lasts one run
        self.end_tip = end_tip
        self.imposed_force = imposed_force
        self.name = name
        if imposed_force is not None and not any(task is imposed_force for task in self.tasks):
            raise InputError("the imposed-force task must be part of the stack")
        self._done: list = []  # this step's TaskRows, in the order of self.tasks
        self._single = all(len(level) == 1 for level in self.levels)
        self._orientation = next((task for task in self.tasks
                                  if isinstance(task, EndTipOrientationTask)), None)
        slot: dict[Task | None, int] = {task: i for i, task in enumerate(self.tasks)}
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
        self._det_a_sign: float | None
        if simple and square and self.tasks == (end_tip, imposed_force):
            self._det_a_sign = 1.0
        elif imposed_force is not None and simple and square and self.tasks == (
                imposed_force, end_tip):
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

    #: run the steps after a run's first in C++ where the stack allows
    #: (:mod:`flexctrl.controllers.fused`; the same arithmetic, agreeing to round-off).
    #: The compiled step holds the tasks' parameters as they were after that first step
    #: (targets, gains, G_b, static load, posture): a task changed during a run is seen
    #: after the next ``reset()`` (each run's start). False keeps every step on the
    #: Python path (the reference), which reads the tasks anew at every step; setting it
    #: takes effect at the next ``reset()`` too.
    compiled_step: bool = True

    @property
    def task_rows(self) -> dict:
        """This step's rows of each task of the stack (task -> TaskRows); empty before
        the first step."""
        compiled = self._compiled
        if isinstance(compiled, CompiledStep) and compiled.last is not None:  # it made none
            t, q, v, a = compiled.last
            compiled.last = None
            self._evaluate(RobotState(self.robot, q, v, "predicted" if
                                      self.base_acceleration == "predicted" else a), t)
        return dict(zip(self.tasks, self._done, strict=True)) if self._done else {}

    def compile(self) -> CompiledStep | None:
        """The compiled step (:func:`~flexctrl.controllers.fused.compile_step`), unless
        :attr:`compiled_step` is False."""
        return compile_step(self) if self.compiled_step else None

    def _check_sizes(self) -> None:
        """Refuse a stack that cannot be solved as asked, naming its rows and joints."""
        n = self.robot.n
        rows = [sum(task.dimension for task in level) for level in self.levels]
        names = ["+".join(task.name for task in level) for level in self.levels]
        if isinstance(self.solver, HierarchicalSolver):
            try:
                self.solver.check_sizes(rows, n, names)
            except InputError as exc:
                vs = self.imposed_force
                level = next((i for i, lv in enumerate(self.levels) if vs in lv), None)
                if vs is None or level is None:
                    raise
                method = self.solver.methods[level]
                allowed = max(0, n - sum(rows[:level])) if isinstance(
                    method, SingularityConsistentLevel) else n
                fewer = [min(m, allowed) if i == level else m for i, m in enumerate(rows)]
                try:  # is it the VS level's rows that the check refuses?
                    self.solver.check_sizes(fewer, n, names)
                except InputError:
                    raise exc from None
                if allowed == 0:
                    raise
                axes = [b.removeprefix("flex_") for b in self.robot.base_joint_names]
                raise InputError(
                    f"{self.name}: {exc}. The VS task has one row per base axis "
                    f"({vs.dimension}: {axes}) and this arm has {n} joints: pass vs_axes with "
                    f"at most {allowed} of them (e.g. vs_axes={tuple(axes[:allowed])!r})"
                    + (", or a DampedLevel for the VS level (least squares: any number)"
                       if level > 0 else "")
                ) from None
        elif isinstance(self.solver, SingularityConsistentSolver | StackedPseudoinverse):
            if sum(rows) > n:
                detail = ", ".join(f"{name}: {m}" for name, m in zip(names, rows, strict=True))
                raise InputError(
                    f"{self.name}: the stack has {sum(rows)} rows ({detail}) for the arm's "
                    f"{n} joints; {type(self.solver).__name__} needs at most {n}: choose "
                    "fewer end-tip directions or base axes, or a DampedLevel")

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget the last run; with ``state0``, every task takes what it latches from
        it now (targets held, the static load, a g_b chosen from the base mode)."""
        for task in {*self.tasks, self.end_tip}:
            task.reset(state0)
        self.vs_reach = ()
        self.solver = self._solver
        self.raised_damping = None
        self.vs_damping_choice = None
        if self.posture_damping is not None:  # a chosen posture damping lasts one run
            assert self._damped_posture is not None, "a choice names its task"
            self._damped_posture.K_v = self.posture_damping.K_v_before.copy()
            self.posture_damping = None
        self._reach_pending = bool(self._checks_reach and self.reach_threshold)
        super().reset(state0)

    def __repr__(self) -> str:
        lines = [f"{self.name}({self.robot.name!r}, base_acceleration="
                 f"{self.base_acceleration!r}, solver={type(self.solver).__name__}"
                 + (f", reach_threshold={self.reach_threshold:g})" if self._checks_reach
                    else ")")]
        methods = (self.solver.methods if isinstance(self.solver, HierarchicalSolver)
                   else (None,) * len(self.levels))
        if not isinstance(self.solver, HierarchicalSolver):
            lines[0] += f" with {self.solver!r}"
        for i, (level, method) in enumerate(zip(self.levels, methods, strict=True), 1):
            rows = sum(t.dimension for t in level)
            tasks = " + ".join(t.name for t in level)
            lines.append(f"  {i}. {tasks} ({rows} rows)" + (f": {method!r}" if method else ""))
            lines += [f"     {t.name}: {t.yield_summary()}" for t in level
                      if isinstance(t, YieldingEndTipTask)]
            choice = self.vs_damping_choice
            if choice is not None and method is not None and self.imposed_force in level:
                lines.append(f"     {choice.message()}")
            raised = self.raised_damping
            if raised is not None and method is not None and self.imposed_force in level:
                lines.append(f"     raised from DampedLevel(damping={raised.damping_before:g})"
                             f" at the first step: the loop decayed at "
                             f"{raised.decay_before:.3g} 1/s, {raised.decay_without_vs:.3g}"
                             f" without VS; {raised.decay:.3g} now")
            if self.posture_damping is not None and any(isinstance(t, PostureTask)
                                                        for t in level):
                lines.append(f"     {self.posture_damping.message()}")
        return "\n".join(lines)

    def _check_reach(self, state: RobotState, t: float) -> None:
        """The first step's decisions (:func:`~flexctrl.controllers.first_step.decide`):
        the VS reach and its warning, the least-squares VS damping chosen or raised, the
        end-tip's yield, the posture's damping."""
        self._reach_pending = False
        decide(self, state, t)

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
            self._check_reach(state, t)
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

    def _compiled_det_b(self) -> Task | bool | None:
        """For the compiled step: the task whose rows, with the imposed force's, give
        ``det_B`` (:math:`\\sqrt{\\det(B B^T)}`), None for no ``det_B``, False where
        :meth:`extra_log` logs what the compiled step does not."""
        return None if type(self).extra_log is VSController.extra_log else False

    def describe(self) -> dict:
        solver: dict[str, object] = {"type": type(self.solver).__name__}
        if isinstance(self.solver, HierarchicalSolver):
            solver["levels"] = [{"type": type(m).__name__, **vars(m)}
                                for m in self.solver.methods]
        else:
            solver.update({k: v for k, v in vars(self.solver).items() if isinstance(v, float)})
        if self.vs_damping_choice is not None:
            solver["vs_damping_choice"] = vars(self.vs_damping_choice).copy()
        raised = self.raised_damping
        if raised is not None:
            solver["raised_damping"] = vars(raised).copy()
        if self.posture_damping is not None:
            chosen = self.posture_damping
            solver["posture_damping"] = {"factors": list(chosen.factors), "factor": chosen.factor,
                                         "settling_decay": list(chosen.settling_decay)}
        return {"type": type(self).__name__, "name": self.name,
                "base_acceleration": self.base_acceleration,
                "levels": [[t.describe() for t in level] for level in self.levels],
                "solver": solver}




def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
