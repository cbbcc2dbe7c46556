"""What a VS controller's first step says about reach (:func:`vs_reach_message`,
:func:`end_tip_reach_message`): the base directions the VS level can hardly act on
(:class:`VSReachWarning`), and, where the end-tip task sits below the VS level (RLVS), the
end-tip directions the motion VS leaves can hardly move (:class:`EndTipReachWarning`).
Both read the reach index of :func:`~flexctrl.solvers.level_reach` against the
controller's ``reach_threshold``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..solvers import ExactLevel, HierarchicalSolver, ReachDirection, level_reach

if TYPE_CHECKING:
    from .vs import VSController


class VSReachWarning(RuntimeWarning):
    """Vibration suppression can hardly act on a base direction at this state."""


class EndTipReachWarning(RuntimeWarning):
    """Below a VS level that comes first (RLVS), the end-tip task held exactly can hardly
    be reached along a direction at this state."""


def vs_reach_message(weak: list[ReachDirection], axes: list[str], held: str, threshold: float,
                     modal: str) -> str:
    """The :class:`VSReachWarning`'s text for the ``weak`` VS directions (over the base
    ``axes``), with the tasks ``held`` above VS (names joined by +; empty: none) and what
    the end-tip's ``modal`` yield does (a sentence, or empty)."""
    text = "; ".join(
        " ".join(f"{c:+.2f} {a}" for c, a in zip(r.direction, axes, strict=True)
                 if abs(c) >= 0.05) + f" (mostly {axes[r.dominant]}): reach index "
        f"{r.index:.3g}" for r in weak)
    why = (f"with {held} held, the arm cannot push the base along it without moving what "
           "is held" if held else "the arm's own inertia coupling hardly reaches it")
    return (f"vibration suppression can hardly act on base direction(s) {text}, below "
            f"reach_threshold = {threshold:g}: {why}, so that base mode keeps about the "
            f"mount's own damping.{modal} Choose another posture, fewer held directions, "
            "or vs_axes without it.")


def end_tip_reach(controller: VSController) -> tuple[ReachDirection, ...]:
    """The reach of ``controller``'s end-tip task (its rows of the step just evaluated)
    below every level above its own, where that level is below the VS level and solved
    exactly (:class:`~flexctrl.solvers.ExactLevel` of a
    :class:`~flexctrl.solvers.HierarchicalSolver`: the generic RLVS); empty elsewhere."""
    hand, vs, solver = controller.end_tip, controller.imposed_force, controller.solver
    if vs is None or not isinstance(solver, HierarchicalSolver):
        return ()
    levels = controller.levels
    at = next((i for i, lv in enumerate(levels) if hand in lv), None)
    vs_at = next(i for i, lv in enumerate(levels) if vs in lv)
    if at is None or at <= vs_at or not isinstance(solver.methods[at], ExactLevel):
        return ()
    done, slot = controller._done, controller._slot
    above = np.concatenate([done[slot[t]].rows for lv in levels[:at] for t in lv])
    return level_reach(done[slot[hand]].rows, above)


def end_tip_reach_message(controller: VSController) -> str | None:
    """The :class:`EndTipReachWarning`'s text where an end-tip direction of
    :func:`end_tip_reach` is below ``controller.reach_threshold``; else None. Why it
    matters: the exact level's correction grows as 1/index there, so holding the end-tip
    asks ever larger joint accelerations of the motion VS leaves, and after a push on the
    base that motion grows (the arms spec's 50 N push diverges RLVS's runs on the Panda,
    the UR10, the xArm7 and the Kinova Jaco2, reach indices 0-0.006 on the x-y-z mounts;
    the paper robot's generic RLVS starts at index 2e-16)."""
    weak = [r for r in end_tip_reach(controller) if r.index < controller.reach_threshold]
    if not weak:
        return None
    S = controller.end_tip.selection  # rows x 3: the end-tip's world directions
    text = "; ".join(
        " ".join(f"{c:+.2f} {a}" for c, a in zip(S.T @ r.direction, "xyz", strict=True)
                 if abs(c) >= 0.05) + f": reach index {r.index:.3g}" for r in weak)
    return (f"below the VS level, the end-tip held exactly can hardly be moved along "
            f"(world) {text}, below reach_threshold = {controller.reach_threshold:g}: in "
            "what the VS level leaves, the arm's motion hardly reaches it, so holding the "
            "end-tip there asks accelerations that grow as 1/index, and after a push on "
            "the base the arm's motion can grow until the run diverges. The end-tip first "
            "(PIVS, PFVS) avoids it; or choose another posture.")
