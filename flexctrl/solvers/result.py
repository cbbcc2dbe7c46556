"""What a solver returns: the joint accelerations and what happened on the way."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..tasks.task import TaskRows
from .linalg import numerical_rank
from .stack import stack


@dataclass
class SolverResult:
    """The solution of a task stack, like qpsolvers' ``Solution``.

    Attributes:
        qdd: reference joint accelerations :math:`\\ddot q^{ref}` (n,), rad/s^2.
        determinant: the singularity measure of the stack ``A``: :math:`\\det A`
            (signed) for a square stack, :math:`\\sqrt{\\det(A A^T)}` for a wide one
            (for the prioritized solver, the quantity whose reciprocal is
            :math:`\\beta`).
        beta: the Singularity-Consistent scalar :math:`\\beta` (NaN for solvers that
            have none).
        clamped: whether :math:`\\beta` was held at :math:`\\pm\\beta_{max}` (the state is
            in the vicinity of a singularity).
        degenerate: whether a pseudoinverse met (nearly) dependent rows and fell
            back to its SVD form.
        tasks: the task rows that were solved, in stack order.
        null_vector: the Singularity-Consistent null-space vector n (prioritized
            solver only), so that ``qdd = P^+ r_P + beta * n``.
        rcond: relative singular-value threshold used by :attr:`rank`.
        measures: per priority level, the scale-free singularity index
            :math:`\\mu_i \\in [0, 1]` (:class:`~flexctrl.solvers.HierarchicalSolver`
            only; 1 for the first level).
        scales: per level, the fraction of the level's residual that its correction
            removed, :math:`1 - \\lVert W(M\\,dy - e)\\rVert / \\lVert W e \\rVert`
            (1: met; below 1: given up in part near a singularity, or a least-squares
            level with more rows than joints left); for a level the levels above leave no
            joint, how far the final solution meets it (it still acts through the damped
            level above it, see :mod:`flexctrl.solvers.hierarchy`).
    """

    qdd: np.ndarray
    determinant: float
    beta: float = float("nan")
    clamped: bool = False
    degenerate: bool = False
    tasks: Sequence[TaskRows] = field(default=(), repr=False)
    null_vector: np.ndarray | None = field(default=None, repr=False)
    rcond: float = 1e-10
    measures: tuple[float, ...] = ()
    scales: tuple[float, ...] = ()

    @cached_property
    def stack(self) -> tuple[np.ndarray, np.ndarray]:
        """The stacked matrix ``A`` and right-hand side ``r`` (built on first access)."""
        return stack(self.tasks)

    @cached_property
    def rank(self) -> int:
        """Numerical rank of the stacked matrix (computed on first access, by SVD)."""
        A = self.stack[0]
        return numerical_rank(A, self.rcond) if A.size else 0

    @property
    def residual(self) -> np.ndarray:
        """:math:`A \\ddot q - r`: how far each stacked row is from being met."""
        A, r = self.stack
        return A @ self.qdd - r
