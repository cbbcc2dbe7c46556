"""The path-following task of Eq. (15) that yields a little normal to its path
(:class:`~flexctrl.tasks.YieldingEndTipTask`'s yield, in the path's normal directions)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .imposed_force import ImposedForceTask
from .path_following import PathFollowingTask, normal_directions
from .targets import HoldPosition
from .yielding_end_tip import YieldingEndTipTask


class YieldingPathFollowingTask(YieldingEndTipTask, PathFollowingTask):
    """The path-following task of Eq. (15) (:class:`PathFollowingTask`: the end-tip held
    normal to a straight path, free along it) that yields by at most ``tolerance``
    normal to the path where the held normal directions block the imposed-force task
    from a base direction; the yield is :class:`YieldingEndTipTask`'s, in the path's
    normal directions.

    Args:
        imposed_force, tolerance: as for :class:`YieldingEndTipTask`.
        margin, independence, realized_share, realized_index: as for it.
        yield_gains, candidates, regularization, modal_fade, min_gain: as for it.
        point, tangent, K_p, K_v, plane, name: as for :class:`PathFollowingTask`.
    """

    def __init__(self, imposed_force: ImposedForceTask, tolerance: float,
                 point: ArrayLike | None, tangent: ArrayLike, K_p: ArrayLike, K_v: ArrayLike,
                 plane: str | ArrayLike = "xy", *, margin: float = 0.7,
                 independence: float = 0.05, realized_share: float = 0.5,
                 realized_index: float = 0.25, yield_gains: tuple[float, float] | None = None,
                 candidates: int = 2, regularization: float = 1e-3, modal_fade: float = 0.1,
                 min_gain: float = 1e-3, name: str = "path_following") -> None:
        t = np.asarray(tangent, dtype=float)
        self.tangent = t / np.linalg.norm(t)
        super().__init__(imposed_force, tolerance, None if point is None else
                         HoldPosition(point), K_p=K_p, K_v=K_v, margin=margin,
                         independence=independence, realized_share=realized_share,
                         realized_index=realized_index, yield_gains=yield_gains,
                         candidates=candidates, regularization=regularization,
                         modal_fade=modal_fade, min_gain=min_gain,
                         directions=normal_directions(tangent, plane), name=name)
