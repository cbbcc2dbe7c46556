"""Maps of the dynamic-singularity measure det A over many arm configurations.

:math:`\\det A = \\det [S J_e; H_{bm}]` (Sec. 3: the end-tip task rows stacked on the
inertia coupling) at arm joint positions with the base at its spring rest (also
``flexctrl.analysis.det_A`` / ``det_A_grid``): the signed determinant for a square
stack, :math:`\\sqrt{\\det(A A^T)}` for a wide one and :math:`\\sqrt{\\det(A^T A)}` for
a tall one (:func:`flexctrl.solvers.linalg.singularity_measure`).

A :class:`~flexctrl.state.RobotState` per configuration computes the whole split
dynamics; det A needs two blocks of it. Here one loop calls, per configuration, only
Pinocchio's CRBA in the world convention (:math:`H`, whose upper-right block is
:math:`H_{bm}`; its forward pass leaves the joint Jacobians in ``data.J``) and reads
the end-tip frame's world-aligned Jacobian from that pass, writing both into
preallocated arrays; the determinants then run in numpy over all configurations at
once, with the same formulas as ``singularity_measure`` (its closed forms up to
3 x 3, LAPACK above). ``computeAllTerms``, which a RobotState runs, fills ``H`` and
``data.J`` by the same world-convention passes, so the blocks agree bit for bit.
"""

from __future__ import annotations

import operator
import weakref

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.directions import world_directions

__all__ = ["det_A", "det_A_grid", "det_A_many"]

_WORLD = pin.Convention.WORLD
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: configurations per block of the batched loop (bounds the scratch memory: for a
#: 13-DOF model, 4096 x (13 x 13 + 6 x 13) doubles = 8 MB)
CHUNK = 4096

_scratch: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def scratch_data(robot) -> pin.Data:
    """A Pinocchio Data of ``robot.model`` kept for batched queries, so that they leave
    ``robot.data`` (the last RobotState's terms) alone; created on first use."""
    entry = _scratch.get(robot)
    if entry is None or entry[0] is not robot.model:
        entry = (robot.model, robot.model.createData())
        _scratch[robot] = entry
    return entry[1]


def arm_configurations(robot, arm_qs: ArrayLike, name: str = "arm configurations"
                       ) -> np.ndarray:
    """``arm_qs`` as a finite float array (N, nq - k), or an :class:`InputError`
    naming the problem."""
    size = robot.nq - robot.k
    arr = _checks.real_array(arm_qs, name, f"a numeric (N, {size}) array")
    if arr.ndim != 2 or arr.shape[1] != size:
        raise InputError(f"{name} must have shape (N, {size}) (one row of {size} arm joint "
                         f"positions per configuration), got shape {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name} must be finite: {int(bad.sum())} row(s) are not, the first "
                         f"is row {i}: {arr[i].tolist()}")
    return arr


def full_configurations(robot, arm_qs: np.ndarray) -> np.ndarray:
    """Configurations (N, nq) with the base at its spring rest
    (``robot.configuration(arm_q)`` for every row)."""
    Q = np.empty((arm_qs.shape[0], robot.nq))
    Q[:, : robot.k] = robot.base_rest + np.zeros(robot.k)
    Q[:, robot.k:] = arm_qs
    return Q


def stacks(robot, arm_qs: np.ndarray, S: np.ndarray) -> np.ndarray:
    """The stacks :math:`A = [S J_e; H_{bm}]` (N, m + k, n) at checked arm
    configurations (N, nq - k), base at rest."""
    model, data, fid = robot.model, scratch_data(robot), robot.end_tip_frame_id
    k, nv = robot.k, robot.nv
    m = S.shape[0]
    N = arm_qs.shape[0]
    A = np.empty((N, m + k, robot.n))
    crba, frame_jacobian = pin.crba, pin.getFrameJacobian
    M = np.empty((min(N, CHUNK), nv, nv))
    J = np.empty((min(N, CHUNK), 6, nv))
    for start in range(0, N, CHUNK):
        Q = full_configurations(robot, arm_qs[start:start + CHUNK])
        c = Q.shape[0]
        for q, M_i, J_i in zip(Q, M, J, strict=False):  # the last block can be shorter
            M_i[...] = crba(model, data, q, _WORLD)
            J_i[...] = frame_jacobian(model, data, fid, _LWA)
        A[start:start + c, :m] = np.matmul(S, J[:c, :3, k:])
        A[start:start + c, m:] = M[:c, :k, k:]
    return A


def measures(A: np.ndarray) -> np.ndarray:
    """:func:`flexctrl.solvers.linalg.singularity_measure` of every matrix of the
    stack ``A`` (N, r, c), by the same formulas, vectorized over N."""
    _, r, c = A.shape
    if r == c:
        return _determinants(A)
    G = A @ A.swapaxes(1, 2) if r < c else A.swapaxes(1, 2) @ A
    m = G.shape[1]
    if m == 1:
        g = G[:, 0, 0]
    elif m == 2:
        g = G[:, 0, 0] * G[:, 1, 1] - G[:, 0, 1] * G[:, 1, 0]
    else:
        g = np.linalg.det(G)
    return np.sqrt(np.maximum(g, 0.0))


def _determinants(A: np.ndarray) -> np.ndarray:
    n = A.shape[1]
    if n == 1:
        return A[:, 0, 0].copy()
    if n == 2:
        return A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    if n == 3:
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = (
            [A[:, i, j] for j in range(3)] for i in range(3))
        return (a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2)
                + a2 * (b0 * c1 - b1 * c0))
    return np.linalg.det(A)


def det_A_many(robot, arm_qs: ArrayLike, directions: str | ArrayLike = "xy") -> np.ndarray:
    """det A (N,) at each row of ``arm_qs`` (N, nq - k), rad (m for a prismatic arm
    joint), the base at rest; kg m^3 for the paper robot.

    Args:
        robot: a :class:`~flexctrl.robot.FlexibleBaseRobot`.
        arm_qs: arm joint positions, one configuration per row.
        directions: end-tip task directions S (``"xy"``, ``"xyz"`` or an m x 3 matrix
            of orthonormal rows).

    Raises:
        InputError: ``arm_qs`` is not a finite (N, nq - k) array, or bad directions.
    """
    S = world_directions(directions)
    arm_qs = arm_configurations(robot, arm_qs)
    if arm_qs.shape[0] == 0:
        return np.zeros(0)
    return measures(stacks(robot, arm_qs, S))


def det_A(robot, arm_q: ArrayLike, directions: str | ArrayLike = "xy") -> float:
    """The dynamic-singularity measure :math:`\\det [S J_e; H_{bm}]` at arm joint
    positions ``arm_q`` (nq - k,) (base at rest), for the end-tip ``directions`` (square
    stacks: signed determinant; otherwise :math:`\\sqrt{\\det(A A^T)}`), kg m^3 for the
    paper robot."""
    q = _checks.vector(arm_q, robot.nq - robot.k, "arm configuration")
    return float(det_A_many(robot, q.reshape(1, -1), directions)[0])


def grid_configurations(robot, arm_q: ArrayLike, sweep: tuple[int, int],
                        values: tuple) -> tuple[np.ndarray, tuple[int, int]]:
    """The arm configurations of a two-joint grid, (len(values[0]) * len(values[1]),
    nq - k) in row-major order, and the grid's shape. Checks every argument."""
    size = robot.nq - robot.k
    base = _checks.vector(arm_q, size, "arm configuration")
    try:
        pair = tuple(sweep)
    except TypeError:
        raise InputError(f"sweep must be two arm joint indices, got {sweep!r}") from None
    if len(pair) != 2:
        raise InputError(f"sweep must be two arm joint indices, got {sweep!r}")
    idx = []
    for s in pair:
        if isinstance(s, bool | np.bool_):
            raise InputError(f"sweep indices must be integers, got {sweep!r}")
        try:
            i = operator.index(s)
        except TypeError:
            raise InputError(f"sweep indices must be integers, got {sweep!r}") from None
        if not -size <= i < size:
            raise InputError(f"sweep index {i} is out of range: the arm has {size} joint "
                             f"coordinates (indices 0 to {size - 1})")
        idx.append(i % size)
    if idx[0] == idx[1]:
        raise InputError(f"sweep must name two different arm joints, got {sweep!r}")
    try:
        if len(values) != 2:
            raise TypeError
        a, b = values
    except TypeError:
        raise InputError("values must be two sequences, the positions of the two swept "
                         "joints") from None
    axes = []
    for which, v in zip(("values[0]", "values[1]"), (a, b), strict=True):
        arr = _checks.real_array(v, which, "a numeric sequence")
        if arr.ndim != 1:
            raise InputError(f"{which} must be one-dimensional, got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise InputError(f"{which} must be finite, got {arr.tolist()}")
        axes.append(arr)
    shape = (axes[0].size, axes[1].size)
    Q = np.tile(base, (shape[0] * shape[1], 1))
    Q[:, idx[0]] = np.repeat(axes[0], shape[1])
    Q[:, idx[1]] = np.tile(axes[1], shape[0])
    return Q, shape


def det_A_grid(robot, arm_q: ArrayLike, sweep: tuple[int, int], values: tuple,
               directions: str | ArrayLike = "xy") -> np.ndarray:
    """det A over a grid of two arm joints (indices ``sweep``, values ``values``), the
    other joints held at ``arm_q``. Returns an array of shape
    ``(len(values[0]), len(values[1]))``: entry (i, j) has joint ``sweep[0]`` at
    ``values[0][i]`` and joint ``sweep[1]`` at ``values[1][j]``."""
    S = world_directions(directions)
    Q, shape = grid_configurations(robot, arm_q, sweep, values)
    if Q.shape[0] == 0:
        return np.zeros(shape)
    return measures(stacks(robot, Q, S)).reshape(shape)
