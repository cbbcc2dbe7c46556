"""Stacking task rows into one system ``A qdd = r``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..tasks.task import TaskRows


def stack(tasks: Sequence[TaskRows], n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (sum of task dimensions x n) and ``r = reference - drift``, tasks in order.

    Raises:
        InputError: no task, or tasks whose rows disagree on n.
    """
    if not tasks:
        raise InputError("a solver needs at least one task")
    cols = {t.rows.shape[1] if t.rows.ndim == 2 else None for t in tasks}
    if len(cols) != 1 or None in cols or (n is not None and cols != {n}) or any(
            t.drift.shape != (t.rows.shape[0],) or t.reference.shape != (t.rows.shape[0],)
            for t in tasks):
        shapes = [(t.name, t.rows.shape, t.drift.shape, t.reference.shape) for t in tasks]
        raise InputError(f"task rows do not stack into one m x n system "
                         f"(name, rows, drift, reference shapes): {shapes}")
    if len(tasks) == 1:
        t = tasks[0]
        return t.rows, t.reference - t.drift
    return (np.concatenate([t.rows for t in tasks]),
            np.concatenate([t.reference - t.drift for t in tasks]))
