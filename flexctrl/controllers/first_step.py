"""What a VS controller decides at a run's first state, from its own loop (:func:`decide`):
where the VS level is solved in least squares, whether its damping must be raised so that
the loop decays not much slower than without VS (:func:`raise_vs_damping`); the end-tip's
yield (:func:`decide_end_tip_yield`: toward the blocked base directions, or for a base
mode); and where the VS rows fit below a damped level, the posture's damping
(:func:`~flexctrl.controllers.posture_damping.choose_posture_damping`).

Each decision linearizes the loop as the controller's model sees it: continuous time,
exact computed torque, the predicted base acceleration
(:func:`~flexctrl.controllers.blocked_modes.linearized_decay_rate`, within 5 % of the
sampled loop of :func:`flexctrl.analysis.closed_loop_modes` in a test). One
linearization costs about 4 nv evaluations of the stack (8-15 ms for the Panda); where the
VS rows fit in the joints the levels above leave, the end-tip finds nothing to yield toward
and no posture task is below (or ``posture_damping_factors`` is empty), none is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._warn import warn_outside
from ..model.state import RobotState
from ..solvers import DampedLevel, HierarchicalSolver, ReachDirection, level_reach
from ..tasks import PostureTask, TaskRows, YieldingEndTipTask
from . import vs_damping_choice as choice_of
from .blocked_modes import (
    base_impulse_energy,
    base_mode_reach,
    clean_yield_direction,
    linearized_loop,
)
from .posture_damping import choose_posture_damping
from .reach_warnings import (
    EndTipReachWarning,
    VSReachWarning,
    end_tip_reach_message,
    vs_reach_message,
)

if TYPE_CHECKING:
    from .vs import VSController


class VSDampingWarning(RuntimeWarning):
    """At a run's first state, the loop of a least-squares VS level: its damping was
    raised (with its own the loop would decay slower than without VS), or the loop
    with the end-tip held exactly grows even so."""


def model_decay_rate(controller: VSController, state: RobotState, t: float,
                     solver: HierarchicalSolver | None = None,
                     without_level: int | None = None) -> float:
    """The slowest decay rate (1/s; negative: a growing mode) of ``controller``'s loop at
    ``state`` as its model predicts it, with ``solver`` in place of its own (its levels'
    methods), or without its level ``without_level`` (the same stack without VS, for the
    VS level). The step's rows are kept."""
    return slowest_rate(model_loop(controller, state, t, solver, without_level))


def slowest_rate(A: np.ndarray) -> float:
    """The slowest decay rate (1/s; negative: growing) of the state matrix ``A``."""
    return float(-np.linalg.eigvals(A).real.max())


def model_loop(controller: VSController, state: RobotState, t: float,
               solver: HierarchicalSolver | None = None,
               without_level: int | None = None) -> np.ndarray:
    """The state matrix of ``controller``'s loop at ``state`` as its model predicts it
    (:func:`~flexctrl.controllers.blocked_modes.linearized_loop`), with the arguments of
    :func:`model_decay_rate`. The step's rows are kept."""
    saved = controller._done
    robot = controller.robot
    solver = controller.solver if solver is None else solver
    if without_level is not None:
        methods = tuple(m for i, m in enumerate(solver.methods) if i != without_level)
        solver = HierarchicalSolver(methods, solver.rcond)

    def accelerations(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        s = RobotState(robot, q, v, "predicted")
        rows = controller._evaluate(s, t)
        if without_level is not None:
            rows = [r for i, r in enumerate(rows) if i != without_level]
        qdd = solver.solve(rows).qdd
        return np.concatenate((s.base_acceleration + s.base_acceleration_gain @ qdd, qdd))

    try:
        return linearized_loop(robot, accelerations, state.q, state.v)
    finally:
        controller._done = saved


@dataclass(frozen=True)
class RaisedDamping:
    """The VS level's damping as :func:`raise_vs_damping` raised it for a run.

    Attributes:
        damping_before: the level's own damping (dimensionless, as
            :class:`~flexctrl.solvers.DampedLevel`'s).
        damping: the damping the run uses.
        decay_before: the slowest decay rate (1/s; negative: growing) of the loop with
            the end-tip held exactly at ``damping_before``.
        decay: the same at ``damping``.
        decay_without_vs: the same stack without its VS level.
        share: the share of ``decay_without_vs`` asked for.
    """

    damping_before: float
    damping: float
    decay_before: float
    decay: float
    decay_without_vs: float

    share: float = 0.5

    @property
    def reached(self) -> bool:
        """Whether the loop at ``damping`` decays as :func:`raise_vs_damping` asks: at
        least ``share`` of the rate without VS (:func:`slowest_allowed`)."""
        return self.decay >= slowest_allowed(self.decay_without_vs, self.share)


    def message(self) -> str:
        """What was raised and why, in words (the :class:`VSDampingWarning`'s)."""
        outcome = (f"it decays at {self.decay:.3g} 1/s" if self.reached else
                   f"its slowest rate, {self.decay:.3g} 1/s, is still below that: VS here "
                   "does worse than the stack without it")
        return (f"with the VS level's damping {self.damping_before:g} the loop (the "
                f"end-tip held exactly) decays at {self.decay_before:.3g} 1/s (negative: "
                f"grows), against {self.decay_without_vs:.3g} 1/s without VS "
                f"(stabilizing_share = {self.share:g} of it asked): at this posture the "
                "least-squares VS level pumps a mode it cannot reach. Its damping is raised "
                f"to {self.damping:g} for this run ({outcome}; stabilizing_dampings). "
                "Choose another posture or fewer vs_axes.")


#: the old name of :func:`~flexctrl.controllers.reach_warnings.vs_reach_message` (one release)
reach_warning = vs_reach_message


def growing_loop_message(rate: float, raised: RaisedDamping | None) -> str:
    """Why a loop that grows at the first state (its slowest decay ``rate`` < 0, 1/s,
    with the end-tip held exactly, after any raise) is a warning, in words."""
    without = ("" if raised is None else
               f"; {raised.decay_without_vs:.3g} 1/s without VS")
    return (f"with the end-tip held exactly the loop grows at this start (slowest decay "
            f"rate {rate:.3g} 1/s, by the controller's linearized model{without}): holding "
            "the end-tip in the world destabilizes the base here (near a singular arm, a "
            "straight elbow); a yield holds it only while its stroke lasts. Expect the run "
            "to diverge under a push; choose another posture, or compare with RigidArm.")


def slowest_allowed(without: float, share: float) -> float:
    """The slowest decay rate (1/s) :func:`raise_vs_damping` accepts beside the rate
    ``without`` of the stack without VS: ``share`` of it where it decays, and
    ``(1 - share) |without|`` below it in general (where it grows too)."""
    return without - (1.0 - share) * abs(without)


def raise_vs_damping(controller: VSController, state: RobotState, t: float, level: int,
                     dampings: tuple[float, ...], share: float = 0.5,
                     known: tuple[np.ndarray, float] | None = None
                     ) -> tuple[np.ndarray | None, RaisedDamping | None]:
    """Where the least-squares VS level (level ``level``, a
    :class:`~flexctrl.solvers.DampedLevel`) makes the loop decay slower than ``share`` of
    the rate of the same stack without VS (with the end-tip held exactly: what a yield
    meets once its stroke is spent; :func:`slowest_allowed`), raise its damping through
    ``dampings`` (those above its own, in order) to the first at which it does not;
    where none does, to the one whose loop decays fastest. A larger damping asks less of
    the VS level, and in the limit the loop is the stack without VS, so the loop can
    always be brought near its rate. A share below 1 leaves alone a VS level that
    slows the slowest mode a little while it damps the others.

    Returns the loop's state matrix with the end-tip held exactly at the damping kept
    (:func:`model_loop`; None, and no linearization, where ``dampings`` is empty), and
    what was raised (None where nothing was). ``controller.solver`` is set to the solver
    of the damping kept. ``known``: the held loop at the level's damping and the rate
    without VS, where the caller has them (:func:`choose_least_squares_damping`)."""
    solver = controller.solver
    assert isinstance(solver, HierarchicalSolver), "a least-squares VS level is hierarchical"
    method = solver.methods[level]
    assert isinstance(method, DampedLevel), "a least-squares VS level is damped"
    if not dampings:
        return None, None
    held_loop, without = known if known is not None else (
        model_loop(controller, state, t),
        model_decay_rate(controller, state, t, without_level=level))
    held = slowest_rate(held_loop)
    floor = slowest_allowed(without, share)
    if held >= floor:
        return held_loop, None
    best = (held, method.damping, solver, held_loop)
    for damping in (d for d in dampings if d > method.damping):
        methods = list(solver.methods)
        methods[level] = DampedLevel(damping)
        trial = HierarchicalSolver(tuple(methods), solver.rcond)
        loop = model_loop(controller, state, t, solver=trial)
        rate = slowest_rate(loop)
        if rate > best[0]:
            best = (rate, damping, trial, loop)
        if rate >= floor:
            break
    rate, damping, kept, kept_loop = best
    if kept is solver:
        return held_loop, None
    controller.solver = kept
    return kept_loop, RaisedDamping(method.damping, damping, held, rate, without, share)


def decide_end_tip_yield(controller: VSController, state: RobotState, t: float,
                         hand: YieldingEndTipTask, force: TaskRows, damping: float,
                         held_loop: np.ndarray | None
                         ) -> tuple[list[ReachDirection], np.ndarray | None]:
    """Decide the yield of the end-tip task ``hand`` (the level above VS) at the first
    state; returns the weak reach directions (of ``controller.vs_reach``) it yields
    toward, and the loop's state matrix with the yield kept (None where it holds).

    * Where the VS rows fit in the joints the end-tip leaves: toward the directions
      below ``reach_threshold`` or that the damped level (``damping``) realizes too
      little of (:meth:`~flexctrl.tasks.YieldingEndTipTask.yield_toward`), kept
      unless the loop's base then responds more to impulses than with the end-tip held
      exactly (by more than ``hand.min_gain``; :func:`_no_worse`); else the end-tip is
      held exactly.
    * Where they exceed them by one (a five-joint arm under PIVS on an x-y-z mount, a
      7-joint arm under PFVS on a 6-DOF mount): one blocked direction, unique; the
      same yield is tried first, on the same condition, else the modal yield below.
    * By two or more (their blocked directions are degenerate: reach 0 in any basis of
      their span): for a base mode (:func:`yield_to_mode`).

    ``held_loop`` is the held loop's state matrix where the caller has it
    (:func:`raise_vs_damping`'s; None: computed where needed)."""
    excess = force.rows.shape[0] - (controller.robot.n - hand.dimension)
    blocked = [r for r in controller.vs_reach if r.index < controller.reach_threshold
               or hand.reaches_too_little(r.singular_value, r.index, damping)]
    if excess <= 1:
        if blocked and held_loop is None:
            held_loop = model_loop(controller, state, t)
        chosen = hand.yield_toward(state, [r.functional for r in blocked],
                                   [r.index for r in blocked]) if blocked else None
        if chosen is not None and held_loop is not None:
            loop = model_loop(controller, state, t)
            if _no_worse(loop, held_loop, state, hand.min_gain):
                return [blocked[i] for i in chosen.taken], loop
            hand.stop_yielding()
        if excess <= 0:
            return [], None
    held = None if held_loop is None else slowest_rate(held_loop)
    return [], yield_to_mode(controller, state, t, hand, force, damping, held)


def _no_worse(loop: np.ndarray, held: np.ndarray, state: RobotState, gain: float) -> bool:
    """Whether a yield toward blocked directions leaves the loop no worse than the
    end-tip held exactly: its base response to impulses
    (:func:`~flexctrl.controllers.blocked_modes.base_impulse_energy`, infinite for a loop
    that does not decay) no larger, within ``gain``. Not the slowest decay rate: that is
    often a mode the base hardly shares (on the Panda's x-y-z mount under PFVS the yield
    slows it by 0.1 % and takes 63 % of the base's response away), while a yield can
    leave it as it is and let the base share a slow mode (PFVS on the UR5 on a mount of
    rx, ry, rz)."""
    return base_impulse_energy(loop, state) <= (1.0 + gain) * base_impulse_energy(held, state)


def yield_to_mode(controller: VSController, state: RobotState, t: float,
                  hand: YieldingEndTipTask, force: TaskRows, damping: float,
                  held: float | None = None) -> np.ndarray | None:
    """The end-tip yields for a base mode that the damped VS level realizes less than
    ``hand.realized_share`` of (:mod:`~flexctrl.controllers.blocked_modes`), the slowest
    predicted first, along the end-tip motion that pushes the other modes least; it
    keeps the first whose loop decays faster than with the end-tip held exactly (its
    rate ``held``, 1/s, computed where None) by ``hand.min_gain``, trying at most
    ``hand.candidates`` modes; none if no mode passes. The linearization is of the
    predicted-acceleration loop, also for a controller that reads the measured base
    acceleration (with an exact model the two agree in continuous time). Returns the
    loop's state matrix with the yield kept, or None."""
    vs = controller.imposed_force
    assert vs is not None
    metric = force.metric
    if metric is None or not hand.may_yield(state):
        return None
    k = np.arange(controller.robot.k)
    axes = k if vs.axes is None else k[vs.axes]
    modes = base_mode_reach(state, axes, vs.G_b, metric, controller.vs_reach, damping)
    J = controller._done[controller._slot[hand]].rows
    weak = [i for i, mode in enumerate(modes) if mode.realized_share < hand.realized_share]
    if not weak:
        return None
    held = model_decay_rate(controller, state, t) if held is None else held
    for i in weak[:hand.candidates]:
        mode = modes[i]
        a, _ = clean_yield_direction(J, force.rows, modes, i, hand.regularization)
        if not np.all(np.isfinite(a)):  # the hand cannot push this mode at all
            continue
        hand.yield_to_mode(state, mode.shape, mode.frequency, a, mode.realized_share)
        loop = model_loop(controller, state, t)
        if slowest_rate(loop) > held + hand.min_gain * abs(held):
            return loop
        hand.stop_yielding()
    return None


def choose_least_squares_damping(controller: VSController, state: RobotState, t: float,
                                 level: int, force: TaskRows,
                                 hand: YieldingEndTipTask | None
                                 ) -> tuple[choice_of.VSDampingChoice,
                                            tuple[np.ndarray, float] | None]:
    """The least-squares VS level's damping (level ``level``) chosen of
    ``controller.vs_damping_choices`` by the late base energy its loop leaves against the
    same stack without VS, each with the end-tip's yield decided at it
    (:func:`~flexctrl.controllers.vs_damping_choice.choose_vs_damping`), among those
    whose loop with the end-tip held exactly passes :func:`raise_vs_damping`'s test (it
    decays at least ``stabilizing_share`` of the rate without VS: what the loop meets
    once the yield's stroke is spent);
    ``controller.solver`` is set to the solver of the damping kept, and the end-tip left
    held exactly (its yield is decided after). The scores are against the stack without
    VS, or, with ``controller.vs_damping_reference == "rigid"``, against the arm held
    rigid (:func:`~flexctrl.controllers.vs_damping_choice.rigid_loop`; the test's rate
    too). Returns the choice, and the held loop at the damping kept with the rate without
    VS (for :func:`raise_vs_damping`; None against the rigid arm)."""
    solver = controller.solver
    assert isinstance(solver, HierarchicalSolver), "a least-squares VS level is hierarchical"
    before = solver.methods[level]
    assert isinstance(before, DampedLevel), "a least-squares VS level is damped"

    def with_damping(damping: float) -> HierarchicalSolver:
        methods = list(solver.methods)
        methods[level] = DampedLevel(damping)
        return HierarchicalSolver(tuple(methods), solver.rcond)

    rigid = controller.vs_damping_reference == "rigid"
    without = None if rigid else model_loop(controller, state, t, without_level=level)
    reference = (choice_of.rigid_late_energy(state) if without is None
                 else choice_of.late_impulse_energy(without, state))
    reference_rate = slowest_rate(choice_of.rigid_loop(state) if without is None else without)
    floor = slowest_allowed(reference_rate, controller.stabilizing_share)
    held_loops: dict[float, np.ndarray] = {}

    def loop_at(damping: float) -> np.ndarray | None:
        controller.solver = with_damping(damping)
        try:
            held = held_loops[damping] = model_loop(controller, state, t)
            if slowest_rate(held) < floor:  # raise_vs_damping's test: what a spent stroke meets
                return None
            if hand is None:
                return held
            loop = decide_end_tip_yield(controller, state, t, hand, force, damping, held)[1]
            return held if loop is None else loop
        finally:
            if hand is not None:
                hand.stop_yielding()
            controller.solver = solver

    choice = choice_of.choose_vs_damping(controller.vs_damping_choices, before.damping,
                               controller.vs_damping_choice_gain, state, loop_at, reference,
                               controller.vs_damping_choice_threshold,
                               reference_name=controller.vs_damping_reference)
    if choice.damping != before.damping:
        controller.solver = with_damping(choice.damping)
    return choice, None if rigid else (held_loops[choice.damping], reference_rate)


def decide(controller: VSController, state: RobotState, t: float) -> None:
    """A VS controller's decisions at a run's first state (``controller``: the controller, its
    step's rows evaluated): the VS task's reach with the levels above it held, and a
    :class:`VSReachWarning` for directions below ``reach_threshold``; where the VS level
    is least squares, its damping raised if the loop needs it (:func:`raise_vs_damping`);
    where the level above is a :class:`~flexctrl.tasks.YieldingEndTipTask`, its yield
    (:func:`decide_end_tip_yield`); where the VS rows fit and a posture task is below,
    its damping (:func:`~flexctrl.controllers.posture_damping.choose_posture_damping`);
    where the end-tip is held exactly below the VS level (RLVS), an
    :class:`~flexctrl.controllers.reach_warnings.EndTipReachWarning` for its directions
    below ``reach_threshold``."""
    done, slot, vs = controller._done, controller._slot, controller.imposed_force
    assert vs is not None and controller._force_slot is not None, "a VS stack checks its reach"
    level = next(i for i, lv in enumerate(controller.levels) if vs in lv)
    above = [done[slot[t]].rows for lv in controller.levels[:level] for t in lv]
    force = done[controller._force_slot]
    controller.vs_reach = level_reach(force.rows, np.concatenate(above) if above else None,
                                force.metric)
    axes = [controller.robot.base_coordinate_names[i].removeprefix("flex_") for i in
            (range(controller.robot.k) if vs.axes is None else vs.axes)]
    weak = [r for r in controller.vs_reach if r.index < controller.reach_threshold]
    above_tasks = [t for lv in controller.levels[:level] for t in lv]
    held_loop = None
    method = controller.solver.methods[level] if isinstance(controller.solver,
                                                      HierarchicalSolver) else None
    rows_above = sum(r.shape[0] for r in above)
    least_squares = force.rows.shape[0] > controller.robot.n - rows_above
    hand = (above_tasks[0] if len(above_tasks) == 1
            and isinstance(above_tasks[0], YieldingEndTipTask) else None)
    known = None
    if isinstance(method, DampedLevel) and least_squares and controller.vs_damping_choices:
        # least squares: which base mode is left ringing late depends on lambda
        controller.vs_damping_choice, known = choose_least_squares_damping(
            controller, state, t, level, force, hand)
        method = controller.solver.methods[level]
    if isinstance(method, DampedLevel) and least_squares:
        # least squares: the loop may decay slower than without VS; raise lambda
        held_loop, controller.raised_damping = raise_vs_damping(
            controller, state, t, level, controller.stabilizing_dampings,
            controller.stabilizing_share, known)
        method = controller.solver.methods[level]
    modal = ""
    if hand is not None:
        # the end-tip task above VS yields toward what VS reaches too little
        hand.decided = True
        damping = method.damping if isinstance(method, DampedLevel) else 0.0
        taken = decide_end_tip_yield(controller, state, t, hand, force, damping, held_loop)[0]
        weak = [r for r in weak if not any(r is x for x in taken)]
        y = hand.hand_yield
        if y is not None and y.modal:
            shape = y.base_directions[:, 0]
            modal = (f" The end-tip yields (up to {1e3 * hand.tolerance:g} mm) for "
                     f"the base mode at {y.frequencies[0]:.3g} rad/s (mostly "
                     f"{axes[int(np.argmax(np.abs(shape)))]}), which VS realizes "
                     f"{y.reach_indices[0]:.2g} of the damping of; the other modes "
                     "keep what the VS level and the mount give them.")
    posture = next((t for lv in controller.levels[level + 1:] for t in lv
                    if isinstance(t, PostureTask)), None)
    if (controller.posture_damping_factors and posture is not None
            and isinstance(method, DampedLevel) and not least_squares):
        # below a damped VS level whose rows fit, the posture's return rings
        controller.posture_damping = choose_posture_damping(
            posture, controller.posture_damping_factors, controller.posture_damping_gain, state,
            lambda: model_loop(controller, state, t))
        controller._damped_posture = posture
    if controller.raised_damping is not None:
        warn_outside(f"{controller.name} on {controller.robot.name!r}: "
                     f"{controller.raised_damping.message()}", VSDampingWarning)
    held_rate = None if held_loop is None else slowest_rate(held_loop)
    if controller.stabilizing_dampings and held_rate is not None and held_rate < 0.0:
        warn_outside(f"{controller.name} on {controller.robot.name!r}: "
                     f"{growing_loop_message(held_rate, controller.raised_damping)}",
                     VSDampingWarning)
    if weak:
        held = "+".join(t.name for lv in controller.levels[:level] for t in lv)
        warn_outside(f"{controller.name} on {controller.robot.name!r}: "
                     f"{vs_reach_message(weak, axes, held, controller.reach_threshold, modal)}",
                     VSReachWarning)

    hand_reach = end_tip_reach_message(controller)
    if hand_reach is not None:
        warn_outside(f"{controller.name} on {controller.robot.name!r}: {hand_reach}",
                     EndTipReachWarning)
