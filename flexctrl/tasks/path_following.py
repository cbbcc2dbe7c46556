"""The path-following task of Eq. (15): end-tip control normal to a straight path."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.directions import world_directions
from .end_tip import EndTipTask
from .targets import HoldPosition


def normal_directions(tangent: ArrayLike, plane: str | ArrayLike = "xy") -> np.ndarray:
    """Orthonormal world directions within ``plane`` that are normal to ``tangent``.

    In a plane the single normal is the tangent turned by +90 deg (for a path along
    +x: +y). In 3-D the two normals come from an SVD, each signed so that its
    largest component is positive.

    Args:
        tangent: path direction (3,), any length > 0, lying in ``plane``.
        plane: world directions the end-tip task spans (``"xy"``, ``"xyz"``, or rows).

    Returns:
        S_n ((p - 1) x 3) for a p-dimensional ``plane``.
    """
    P = world_directions(plane)
    t = _checks.vector(tangent, 3, "path tangent")
    norm = np.linalg.norm(t)
    if norm == 0.0:
        raise InputError("path tangent must be non-zero")
    t = t / norm
    tp = P @ t
    if abs(np.linalg.norm(tp) - 1.0) > 1e-9:
        raise InputError(f"path tangent {t.tolist()} does not lie in the task's plane")
    if P.shape[0] == 1:
        raise InputError("a path needs at least a two-dimensional end-tip task")
    if P.shape[0] == 2:
        normals = np.array([[-tp[1], tp[0]]])
    else:
        _, _, vt = np.linalg.svd(tp.reshape(1, -1))
        normals = vt[1:]
        for row in normals:
            if row[np.argmax(np.abs(row))] < 0:
                row *= -1.0
    S = normals @ P
    S[np.abs(S) < 1e-15] = 0.0
    return S


class PathFollowingTask(EndTipTask):
    """End-tip task along the directions normal to a straight path, Eq. (15).

    The motion along the path is left free (the relaxed constraint of Sec. 3);
    normal to it the end-tip follows the path with the PD reference of Sec. 4:

    .. math::

        \\dot v_{en}^{ref} = k_v (0 - v_{en}) + k_p (x_{en}^{des} - x_{en}),

    where the subscript n is the normal component. For the paper's path along x this
    is the y row: rows :math:`J_{ey}` (1 x n), drift :math:`\\dot J_{ey} \\dot q`.

    Args:
        point: a point of the path (3,), m (e.g. the initial end-tip position); None
            for the end-tip position of the first state evaluated after :meth:`reset`.
        tangent: path direction (3,).
        K_p: normal position gain (scalar or (p-1) x (p-1)), 1/s^2.
        K_v: normal velocity gain, 1/s.
        plane: world directions the end-tip moves in (``"xy"`` for the paper).
        name: name used in logs.
    """

    def __init__(self, point: ArrayLike | None, tangent: ArrayLike, K_p: ArrayLike, K_v: ArrayLike,
                 plane: str | ArrayLike = "xy", name: str = "path_following") -> None:
        normals = normal_directions(tangent, plane)
        t = np.asarray(tangent, dtype=float)
        self.tangent = t / np.linalg.norm(t)
        super().__init__(None if point is None else HoldPosition(point), K_p, K_v,
                         directions=normals, name=name)

    def describe(self) -> dict:
        out = super().describe()
        out["tangent"] = self.tangent.tolist()
        return out
