"""Two-level task priority with the Singularity-Consistent method, Eq. (9)/(10),
in the paper's case Eq. (13) (reactionless VS) and Eq. (14) (pseudoinverse VS)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import _checks
from ..errors import InputError
from ..tasks.task import TaskRows
from . import small
from .beta import SignedClamp
from .linalg import det_adjugate, gram_determinant, min_norm_solution, null_space_basis
from .result import NAN, SolverResult
from .stack import stack


@dataclass(frozen=True)
class SingularityConsistentSolver:
    """Primary task exactly, secondary task through a null-space vector that stays
    well defined at a dynamic singularity.

    The first task is the primary task P (rows :math:`P`, right-hand side
    :math:`r_P`); the others stack into the secondary task S. With
    :math:`A = [P; S]` and :math:`r = [r_P; r_S]`:

    .. math::

        \\ddot q = P^+ r_P + \\beta\\, n, \\qquad
        n = \\operatorname{adj}(A)\\, r - \\det(A)\\, P^+ r_P .

    **Why n lies in ker P.** :math:`A \\operatorname{adj}(A) = \\det(A) I`, so the P
    rows give :math:`P \\operatorname{adj}(A) r = \\det(A)\\, r_P`; and
    :math:`P P^+ = I` for P of full row rank, so :math:`P n = 0` - also at
    :math:`\\det A = 0`, where n, a polynomial in the entries of A and r, stays
    finite. The primary task therefore holds exactly for every :math:`\\beta`.

    **Why beta = 1/det A recovers A^-1 r.** Then
    :math:`\\ddot q = P^+ r_P + A^{-1} r - P^+ r_P = A^{-1} r`: both tasks hold.
    Near a singularity :math:`\\beta` is held at :math:`\\pm\\beta_{max}`
    (:class:`SignedClamp`), which bounds :math:`\\ddot q` and gives up on the secondary
    task there, as the Singularity-Consistent method prescribes.

    **The same vector in the paper's notation.** For the 2 x 3 end-tip Jacobian as P
    (Eq. (14)), :math:`\\ker J_e` is spanned by the cofactor vector c of
    :math:`J_e`, and :math:`h_{bm} \\cdot c = \\det A` (Laplace expansion along the
    last row), so :math:`n = c\\,(f^{ref} - c_b - h_{bm} J_e^+ r_e)` up to sign:
    :math:`N_{J_e}(F_m^{ref})` of Eq. (10), a null vector that depends on the
    reference force. Symmetrically for :math:`h_{bm}` as P (Eq. (13)).

    **Stacks that are not square** (p + s < n, redundancy left over). With Z an
    orthonormal basis of :math:`\\ker P`, :math:`M = S Z`, :math:`e = r_S - S P^+ r_P`
    and :math:`G = M M^T`, we use

    .. math::

        n = \\det(P P^T)\\, Z M^T \\operatorname{adj}(G)\\, e,\\qquad
        \\delta = \\det(A A^T) = \\det(P P^T) \\det G,

    and :math:`\\beta = 1/\\delta` outside the vicinity: then
    :math:`\\beta n = Z M^+ e`, the classical task-priority solution, and n is again
    polynomial, in :math:`\\ker P`, and finite at the singularity. Note the units:
    :math:`\\delta` is a *squared* determinant (for a square stack it equals
    :math:`\\det(A)^2`), so ``beta_max`` must be chosen on that scale. Stacks with
    more rows than joints are refused.

    **What the result reports.** :attr:`SolverResult.beta_denominator` is the value
    :math:`\\beta = 1/\\cdot` uses: :math:`\\det A` for a square stack, :math:`\\delta`
    for a wide one; :attr:`SolverResult.det_A` is :math:`\\det A` (square stacks only)
    and :attr:`SolverResult.gram_root` is :math:`\\sqrt{\\det(A A^T)}`
    (:math:`|\\det A|`, or :math:`\\sqrt{\\delta}`).

    Args:
        beta_max: the clamp of :math:`|\\beta|` (> 0), in units of :math:`1/\\det A`;
            the paper's 1e4.
        sign_at_zero: sign of :math:`\\beta` where :math:`\\det A` is exactly 0.
        rank_threshold: Hadamard ratio below which P's rows count as dependent
            (a kinematic singularity of P), and :math:`P^+` falls back to its SVD.
        rcond: relative singular-value cut-off of that SVD, of the null-space basis,
            and of :attr:`SolverResult.rank`.
    """

    beta_max: float = 1.0e4
    sign_at_zero: float = 1.0
    rank_threshold: float = 1e-12
    rcond: float = 1e-10
    clamp: SignedClamp = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "clamp", SignedClamp(self.beta_max, self.sign_at_zero))
        _checks.nonnegative(self.rank_threshold, "rank_threshold")
        _checks.nonnegative(self.rcond, "rcond")

    def solve(self, tasks: Sequence[TaskRows]) -> SolverResult:
        """Solve with ``tasks[0]`` as the primary task and the rest as the secondary."""
        if len(tasks) < 2:
            raise InputError("the prioritized solver needs a primary and a secondary task")
        p, n = tasks[0].rows.shape
        m = p + tasks[1].rows.shape[0] if len(tasks) == 2 else sum(t.rows.shape[0] for t in tasks)
        if m > n:
            raise InputError(f"the stack has {m} rows for {n} joints: no null-space is left "
                             "for the secondary task; stack fewer tasks")
        if n == 3 and m == 3 and len(tasks) == 2 and tasks[1].rows.shape[1] == 3:
            result = self._solve_square3(tasks, p)
            if result is not None:
                return result
        return self.solve_general(tasks)

    def _solve_square3(self, tasks: Sequence[TaskRows], p: int) -> SolverResult | None:
        """The paper's size (3 joints, 3 rows) on Python floats; None if P is degenerate."""
        primary, secondary = tasks
        P = primary.rows.tolist()
        r_P = (primary.reference - primary.drift).tolist()
        x_P = small.pinv_apply(P, r_P, self.rank_threshold)
        if x_P is None:
            return None
        r = r_P + (secondary.reference - secondary.drift).tolist()
        det, adj_r = small.det_adj_apply3(P + secondary.rows.tolist(), r)
        (a0, a1, a2), (x0, x1, x2) = adj_r, x_P
        n0, n1, n2 = a0 - det * x0, a1 - det * x1, a2 - det * x2
        beta, clamped = self.clamp(det)
        qdd = np.array([x_P[0] + beta * n0, x_P[1] + beta * n1, x_P[2] + beta * n2])
        null = (n0, n1, n2)
        return SolverResult(qdd=qdd, det_A=det, gram_root=abs(det), beta_denominator=det,
                            beta=beta, clamped=clamped, tasks=tasks, rcond=self.rcond,
                            null_vector=np.array(null))

    def solve_general(self, tasks: Sequence[TaskRows]) -> SolverResult:
        """The same solution with numpy, for any sizes (the closed forms' reference)."""
        A, r = stack(tasks)
        p, n = tasks[0].rows.shape
        P, r_P = A[:p], r[:p]
        x_P, degenerate = min_norm_solution(P, r_P, damping=0.0,
                                            rank_threshold=self.rank_threshold, rcond=self.rcond)
        square = A.shape[0] == n
        if square:
            det, adj = det_adjugate(A)
            null = adj @ r - det * x_P
        else:
            Z = null_space_basis(P, self.rcond)
            M = A[p:] @ Z
            e = r[p:] - A[p:] @ x_P
            det_G, adj_G = det_adjugate(M @ M.T)
            det_PP = gram_determinant(P)
            det = det_PP * det_G
            null = det_PP * (Z @ (M.T @ (adj_G @ e)))
        beta, clamped = self.clamp(det)
        return SolverResult(qdd=x_P + beta * null, det_A=det if square else NAN,
                            gram_root=abs(det) if square else math.sqrt(max(det, 0.0)),
                            beta_denominator=det, beta=beta, clamped=clamped,
                            degenerate=degenerate, tasks=tasks, rcond=self.rcond,
                            null_vector=null)
