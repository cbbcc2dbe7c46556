"""World directions: the selection matrices that tasks, planning and analysis share.

A low-level module (numpy and :mod:`flexctrl.errors` only), so that the tasks, the
planners and the analysis helpers import it without importing one another.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError

_AXES = {"x": 0, "y": 1, "z": 2}


def world_directions(directions: str | ArrayLike) -> np.ndarray:
    """Selection matrix S (m x 3) of world directions with orthonormal rows.

    Args:
        directions: a string of axes (``"xy"``, ``"y"``, ``"xyz"``) or a matrix whose
            rows are directions (each normalized; rows must be orthonormal).
    """
    if isinstance(directions, str):
        if not directions or any(c not in _AXES for c in directions) or \
                len(set(directions)) != len(directions):
            raise InputError(f"end-tip directions must be distinct letters of 'xyz', "
                             f"got {directions!r}")
        return np.eye(3)[[_AXES[c] for c in directions]]
    S = np.atleast_2d(np.array(directions, dtype=float))
    if S.ndim != 2 or S.shape[1] != 3 or not 1 <= S.shape[0] <= 3:
        raise InputError(f"end-tip directions must be an m x 3 matrix, got shape {S.shape}")
    if not np.all(np.isfinite(S)):
        raise InputError("end-tip directions must be finite")
    if not np.allclose(S @ S.T, np.eye(S.shape[0]), atol=1e-9):
        raise InputError("end-tip direction rows must be orthonormal")
    return S
