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
from ..tasks import EndTipOrientationTask, EndTipTask

if TYPE_CHECKING:
    from .vs import VSController


class VSReachWarning(RuntimeWarning):
    """Vibration suppression can hardly act on a base direction at this state."""


class EndTipReachWarning(RuntimeWarning):
    """Below the VS level (RLVS), a level that holds the end-tip exactly can hardly be
    reached along a direction at this state."""


#: a direction's components below this share are left out of a warning's text
#: (dimensionless; the direction has unit length)
PRINTED_SHARE = 0.05


def vs_reach_message(weak: list[ReachDirection], axes: list[str], held: str, threshold: float,
                     modal: str) -> str:
    """The :class:`VSReachWarning`'s text for the ``weak`` VS directions (over the base
    ``axes``), with the tasks ``held`` above VS (names joined by +; empty: none) and what
    the end-tip's ``modal`` yield does (a sentence, or empty)."""
    text = "; ".join(
        " ".join(f"{c:+.2f} {a}" for c, a in zip(r.direction, axes, strict=True)
                 if abs(c) >= PRINTED_SHARE) + f" (mostly {axes[r.dominant]}): reach index "
        f"{r.index:.3g}" for r in weak)
    why = (f"with {held} held, the arm cannot push the base along it without moving what "
           "is held" if held else "the arm's own inertia coupling hardly reaches it")
    return (f"vibration suppression can hardly act on base direction(s) {text}, below "
            f"reach_threshold = {threshold:g}: {why}, so that base mode keeps about the "
            f"mount's own damping.{modal} Choose another posture, fewer held directions, "
            "or vs_axes without it.")


def end_tip_level(controller: VSController) -> int | None:
    """The index of the highest level below the VS level that holds an end-tip task
    (:class:`~flexctrl.tasks.EndTipTask`, a path's included) exactly
    (:class:`~flexctrl.solvers.ExactLevel` of a :class:`~flexctrl.solvers.HierarchicalSolver`:
    the generic RLVS's hand level), or None."""
    vs, solver = controller.imposed_force, controller.solver
    if vs is None or not isinstance(solver, HierarchicalSolver):
        return None
    levels = controller.levels
    vs_at = next(i for i, lv in enumerate(levels) if vs in lv)
    return next((i for i in range(vs_at + 1, len(levels))
                 if isinstance(solver.methods[i], ExactLevel)
                 and any(isinstance(t, EndTipTask) for t in levels[i])), None)


def end_tip_reach(controller: VSController) -> tuple[ReachDirection, ...]:
    """The reach (weakest first) of the level of :func:`end_tip_level` - all its rows
    stacked, an orientation task's with the end-tip's - below every level above it, from
    the rows of the step just evaluated; empty where there is no such level or before a
    run's first step."""
    at = end_tip_level(controller)
    done, slot, levels = controller._done, controller._slot, controller.levels
    if at is None or not done:
        return ()
    above = np.concatenate([done[slot[t]].rows for lv in levels[:at] for t in lv])
    return level_reach(np.concatenate([done[slot[t]].rows for t in levels[at]]), above)


def _world_components(controller: VSController, at: int,
                      direction: np.ndarray) -> list[tuple[str, float]]:
    """``direction`` over level ``at``'s stacked rows, named for the warning: an end-tip
    task's part as world x, y, z (:math:`S^T d`, through its ``selection``, m x 3), an
    orientation task's as world rx, ry, rz, any other's as ``name[i]``."""
    out: list[tuple[str, float]] = []
    start = 0
    for task in controller.levels[at]:
        part = direction[start:start + task.dimension]
        start += task.dimension
        if isinstance(task, EndTipTask):
            out += zip((f"world {v}" for v in "xyz"), task.selection.T @ part, strict=True)
        elif isinstance(task, EndTipOrientationTask):
            out += zip(("world rx", "world ry", "world rz"), part, strict=True)
        else:
            out += zip((f"{task.name}[{k}]" for k in range(task.dimension)), part,
                       strict=True)
    return out


def end_tip_reach_message(controller: VSController) -> str | None:
    """The :class:`EndTipReachWarning`'s text where a direction of :func:`end_tip_reach`
    is below ``controller.reach_threshold``; else None. Why it matters: the exact level's
    correction grows as 1/index there (at 0 its rows outnumber what the levels above
    leave), so holding the end-tip asks ever larger joint accelerations of the motion the
    levels above leave, and after a push on the base that motion grows: at the arms
    spec's documented postures the generic RLVS warns on the Panda, the UR10, the xArm7
    and the Kinova Jaco2 on both mounts (indices 0-0.006 on x-y-z), and each of those
    runs pushed along x diverges; the paper robot's generic RLVS starts at index 0 (2e-16
    of round-off, printed as 0)."""
    weak = [r for r in end_tip_reach(controller) if r.index < controller.reach_threshold]
    if not weak:
        return None
    at = end_tip_level(controller)
    assert at is not None
    text = "; ".join(
        " ".join(f"{c:+.2f} {a}" for a, c in _world_components(controller, at, r.direction)
                 if abs(c) >= PRINTED_SHARE)
        + f": reach index {r.index if r.index > 1e-12 else 0.0:.3g}" for r in weak)
    held = "+".join(t.name for t in controller.levels[at])
    return (f"below the VS level, {held} held exactly can hardly be moved along {text}, "
            f"below reach_threshold = {controller.reach_threshold:g}: in what the levels "
            "above leave, the arm's motion hardly reaches it, so holding it there asks "
            "accelerations that grow as 1/index, and after a push on the base the arm's "
            "motion can grow until the run diverges. The end-tip first (PIVS, PFVS) "
            "avoids it; or choose another posture, or fewer vs_axes.")
