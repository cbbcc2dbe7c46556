"""One priority level of a generic controller's stack: its tasks and how it is solved."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from ..solvers import DampedLevel, ExactLevel, SingularityConsistentLevel
from ..tasks import Task

LevelMethod = ExactLevel | DampedLevel | SingularityConsistentLevel


@dataclass(frozen=True, init=False)
class Level:
    """A priority level: tasks whose rows are stacked, solved by ``method`` in what the
    levels above leave (:class:`~flexctrl.solvers.HierarchicalSolver`).

    Args:
        tasks: one task or several (their rows stacked into one level).
        method: :class:`~flexctrl.solvers.ExactLevel` (default),
            :class:`~flexctrl.solvers.DampedLevel` or
            :class:`~flexctrl.solvers.SingularityConsistentLevel`, with its thresholds.
    """

    tasks: tuple[Task, ...]
    method: LevelMethod = field(default=ExactLevel())

    def __init__(self, tasks: Task | Sequence[Task], method: LevelMethod | None = None) -> None:
        tasks = (tasks,) if isinstance(tasks, Task) else tuple(tasks)
        if not tasks or not all(isinstance(t, Task) for t in tasks):
            raise TypeError(f"a Level holds one or more tasks, got {tasks!r}")
        if method is None:
            method = ExactLevel()
        if not isinstance(method, ExactLevel | DampedLevel | SingularityConsistentLevel):
            raise TypeError("a Level's method is ExactLevel(), DampedLevel(damping) or "
                            f"SingularityConsistentLevel(mu_min), got {method!r}")
        object.__setattr__(self, "tasks", tasks)
        object.__setattr__(self, "method", method)

    @property
    def dimension(self) -> int:
        """Rows of the level (its tasks' rows stacked)."""
        return sum(task.dimension for task in self.tasks)

    @property
    def name(self) -> str:
        return "+".join(task.name for task in self.tasks)
