"""What a solver returns: the joint accelerations and what happened on the way."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, field

import numpy as np

from ..tasks.task import TaskRows
from .linalg import numerical_rank
from .stack import stack

NAN = float("nan")


@dataclass(slots=True)
class SolverResult:
    """The solution of a task stack, like qpsolvers' ``Solution``.

    The stack is :math:`A \\ddot q = r`, A the m x n matrix of the solved rows in stack
    order (:attr:`stack`). Each singularity measure has one meaning, and is NaN where
    the solver does not compute it; units are those of the product of A's rows (for the
    paper's :math:`A = [J_e; h_{bm}]`, m m kg m = kg m^3):

    * ``det_A`` - :math:`\\det A`, signed, square stacks only
      (:class:`~flexctrl.solvers.StackedPseudoinverse`,
      :class:`~flexctrl.solvers.SingularityConsistentSolver`).
    * ``gram_root`` - :math:`\\sqrt{\\det(A A^T)} = \\prod_i \\sigma_i(A) \\ge 0`, any
      shape (the same two solvers; :math:`|\\det A|` when square).
    * ``beta_denominator`` - :math:`\\delta` with :math:`\\beta = 1/\\delta` outside the
      vicinity of a singularity (:class:`~flexctrl.solvers.SingularityConsistentSolver`
      only): :math:`\\det A` for a square stack, :math:`\\det(A A^T)` - a *squared*
      determinant, units squared - for a wide one.
    * ``measures`` - per level the scale-free index :math:`\\mu_i \\in [0, 1]`,
      dimensionless (:class:`~flexctrl.solvers.HierarchicalSolver` only, which
      computes none of the three above).

    Attributes:
        qdd: reference joint accelerations :math:`\\ddot q^{ref}` (n,), rad/s^2.
        det_A: :math:`\\det A` of a square stack (signed; its sign depends on the
            row order: [J_e; h_bm] and [h_bm; J_e] differ by :math:`(-1)^{p s}`); NaN
            for a stack that is not square, or a solver that does not compute it.
        gram_root: :math:`\\sqrt{\\det(A A^T)}` (:math:`\\sqrt{\\det(A^T A)}` for a tall
            stack), the product of A's min(m, n) singular values, >= 0: for the
            paper's 2 x 3 :math:`B = [J_{ey}; h_{bm}]` of Eq. (15), kg m^2; NaN where not
            computed.
        beta_denominator: :math:`\\delta` of
            :class:`~flexctrl.solvers.SingularityConsistentSolver`, with
            :math:`\\beta = 1/\\delta` outside the vicinity of a singularity and
            :math:`\\pm\\beta_{max}` inside it (``clamped``): :math:`\\det A` for a
            square stack, :math:`\\det(A A^T) = \\det(P P^T)\\det(M M^T)` for a wide
            one (a squared determinant: ``beta_max`` is on that scale); NaN for solvers
            without a :math:`\\beta`.
        beta: the Singularity-Consistent scalar :math:`\\beta` (1/units of
            ``beta_denominator``; for :class:`~flexctrl.solvers.HierarchicalSolver` the
            first Singularity-Consistent level's scale :math:`\\min(1, (\\mu/\\mu_{min})^2)`,
            dimensionless; NaN for solvers that have none).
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

    Every field after ``qdd`` is keyword-only.
    """

    qdd: np.ndarray
    _: KW_ONLY
    det_A: float = NAN
    gram_root: float = NAN
    beta_denominator: float = NAN
    beta: float = NAN
    clamped: bool = False
    degenerate: bool = False
    tasks: Sequence[TaskRows] = field(default=(), repr=False)
    null_vector: np.ndarray | None = field(default=None, repr=False)
    rcond: float = 1e-10
    measures: tuple[float, ...] = ()
    scales: tuple[float, ...] = ()

    @property
    def determinant(self) -> float:
        """Deprecated: one name for several measures. What it returned before:
        the product :math:`\\prod_{i \\ge 2} \\mu_i` of the levels' indices for
        :class:`~flexctrl.solvers.HierarchicalSolver` (1 for one level),
        :attr:`beta_denominator` for the prioritized solver, :attr:`det_A` for another
        solver's square stack and :attr:`gram_root` otherwise. Use those fields."""
        warnings.warn("SolverResult.determinant is deprecated: it meant different measures "
                      "for different solvers; read det_A, gram_root, beta_denominator or "
                      "measures instead", DeprecationWarning, stacklevel=2)
        if self.measures:
            return math.prod(self.measures[1:]) if len(self.measures) > 1 else 1.0
        if not math.isnan(self.beta_denominator):
            return self.beta_denominator
        if not math.isnan(self.det_A):
            return self.det_A
        return self.gram_root

    # properties, not cached: the result has slots (cheap to create, once per step), and
    # these are read rarely
    @property
    def stack(self) -> tuple[np.ndarray, np.ndarray]:
        """The stacked matrix ``A`` and right-hand side ``r`` (built on each access)."""
        return stack(self.tasks)

    @property
    def rank(self) -> int:
        """Numerical rank of the stacked matrix (computed on each access, by SVD)."""
        A = self.stack[0]
        return numerical_rank(A, self.rcond) if A.size else 0

    @property
    def residual(self) -> np.ndarray:
        """:math:`A \\ddot q - r`: how far each stacked row is from being met."""
        A, r = self.stack
        return A @ self.qdd - r
