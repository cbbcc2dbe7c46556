"""The stacked pseudoinverse solution, Eq. (8) (and Eq. (15) for path following)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _checks
from ..tasks.task import TaskRows
from . import small
from .linalg import determinant, gram_root, min_norm_solution
from .result import NAN, SolverResult
from .stack import stack


@dataclass(frozen=True)
class StackedPseudoinverse:
    """All tasks at equal priority: :math:`\\ddot q = A^+ r`, Eq. (8) without
    :math:`n_A`.

    With the path-following and imposed-force tasks this is Eq. (15),
    :math:`B = [J_{ey}; h_{bm}]`. The result reports :attr:`SolverResult.gram_root`,
    :math:`\\sqrt{\\det(A A^T)}` (the product of the singular values; :math:`\\det B`
    of the paper), and for a square stack :attr:`SolverResult.det_A` (signed).

    Args:
        damping: damped-least-squares :math:`\\lambda` (same units as A's entries);
            0 gives the exact pseudoinverse.
        rank_threshold: Hadamard ratio :math:`\\det(AA^T)/\\prod (AA^T)_{ii}` below
            which the rows count as dependent and the SVD form is used.
        rcond: singular values below ``rcond`` times the largest are dropped in the
            SVD form, and define :attr:`SolverResult.rank`.
    """

    damping: float = 0.0
    rank_threshold: float = 1e-12
    rcond: float = 1e-10

    def __post_init__(self) -> None:
        _checks.nonnegative(self.damping, "damping")
        _checks.nonnegative(self.rank_threshold, "rank_threshold")
        _checks.nonnegative(self.rcond, "rcond")

    def solve(self, tasks: Sequence[TaskRows]) -> SolverResult:
        """Solve the stack of ``tasks`` (any number, all with n columns)."""
        if not self.damping and 0 < len(tasks) <= 2 and \
                tasks[0].rows.shape[1] == tasks[-1].rows.shape[1]:
            rows = [row for t in tasks for row in t.rows.tolist()]
            if len(rows) <= 2:
                r = [x for t in tasks for x in (t.reference - t.drift).tolist()]
                qdd, gram = small.pinv_apply_gram(rows, r, self.rank_threshold)
                if qdd is not None:
                    gram = math.sqrt(max(gram, 0.0))
                    det = NAN  # square only with one or two joints
                    if len(rows[0]) == len(rows):
                        det = rows[0][0] if len(rows) == 1 else \
                            rows[0][0] * rows[1][1] - rows[0][1] * rows[1][0]
                        # |det A|, not the root of det(A A^T), which loses half the
                        # digits where A is ill-conditioned (as solve_general does)
                        gram = abs(det)
                    return SolverResult(qdd=np.array(qdd), det_A=det, gram_root=gram,
                                        tasks=tasks, rcond=self.rcond)
        return self.solve_general(tasks)

    def solve_general(self, tasks: Sequence[TaskRows]) -> SolverResult:
        """The same solution with numpy, for any sizes (the closed forms' reference)."""
        A, r = stack(tasks)
        qdd, degenerate = min_norm_solution(A, r, damping=self.damping,
                                            rank_threshold=self.rank_threshold,
                                            rcond=self.rcond)
        m, n = A.shape
        det = determinant(A) if m == n else NAN
        return SolverResult(qdd=qdd, det_A=det, gram_root=abs(det) if m == n else gram_root(A),
                            degenerate=degenerate, tasks=tasks, rcond=self.rcond)
