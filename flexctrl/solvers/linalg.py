"""Small dense linear algebra for the solvers: determinants, adjugates and
minimum-norm solutions, with exact closed forms for sizes up to 3 (the paper's
case, and most planar and spatial stacks) and SVD-based general forms above.

Closed forms run on Python floats: for 3 x 3 matrices they are several times
faster than numpy's LAPACK calls and exact to round-off. Tests check them against
the general forms.
"""

from __future__ import annotations

import math

import numpy as np

from . import small

# --------------------------------------------------------------- square matrices


def det_adjugate(A: np.ndarray) -> tuple[float, np.ndarray]:
    """Determinant and adjugate :math:`\\operatorname{adj}(A)` of a square matrix.

    :math:`A \\operatorname{adj}(A) = \\det(A) I`; the adjugate is a polynomial in the
    entries of A, hence finite and continuous at a singularity, where
    :math:`A^{-1} = \\operatorname{adj}(A)/\\det A` is not.
    """
    n = A.shape[0]
    if n == 1:
        return float(A[0, 0]), np.ones((1, 1))
    if n == 2:
        (a, b), (c, d) = A.tolist()
        return a * d - b * c, np.array([[d, -b], [-c, a]])
    if n == 3:
        det, bc, ca, ab = small.adjugate3(A.tolist())  # columns of adj(A)
        return det, np.array([bc, ca, ab]).T
    return det_adjugate_svd(A)


def determinant(A: np.ndarray) -> float:
    """:math:`\\det A` of a square matrix (closed forms up to 3 x 3)."""
    n = A.shape[0]
    if n == 3:  # a . (b x c), as small.adjugate3 (one call fewer: the controller's path)
        a, b, c = A.tolist()
        x0, x1, x2 = small.cross3(b, c)
        return a[0] * x0 + a[1] * x1 + a[2] * x2
    if n <= 2:
        return det_adjugate(A)[0]
    return float(np.linalg.det(A))


def det_adjugate_svd(A: np.ndarray) -> tuple[float, np.ndarray]:
    """Determinant and adjugate of any square matrix through its SVD.

    With :math:`A = U \\Sigma V^T`, :math:`\\operatorname{adj}(A) = \\det U \\det V\\,
    V \\operatorname{adj}(\\Sigma) U^T` and :math:`\\operatorname{adj}(\\Sigma)_{ii} =
    \\prod_{j \\ne i} \\sigma_j`, which stays exact when some :math:`\\sigma_j = 0`.
    """
    U, s, Vt = np.linalg.svd(A)
    sign = np.linalg.det(U) * np.linalg.det(Vt)
    n = s.size
    cof = np.array([np.prod(np.delete(s, i)) for i in range(n)]) if n > 1 else np.ones(1)
    return float(sign * np.prod(s)), sign * (Vt.T * cof) @ U.T


# ------------------------------------------------------------ wide matrices


def gram_determinant(A: np.ndarray) -> float:
    """:math:`\\det(A A^T)` of a matrix with at most as many rows as columns."""
    m = A.shape[0]
    if m <= 3:
        G = (A @ A.T).tolist()
        if m == 1:
            return G[0][0]
        if m == 2:
            return G[0][0] * G[1][1] - G[0][1] * G[1][0]
    return float(np.linalg.det(A @ A.T))


def gram_root(A: np.ndarray) -> float:
    """:math:`\\sqrt{\\det(A A^T)}` (:math:`\\sqrt{\\det(A^T A)}` for a tall A): the
    product of A's min(m, n) singular values, >= 0, such as :math:`\\det B` of
    Eq. (15) for the 2 x 3 :math:`B`; :math:`|\\det A|` for a square A."""
    m, n = A.shape
    if m == n:
        return abs(determinant(A))
    return math.sqrt(max(gram_determinant(A if m < n else A.T), 0.0))


def singularity_measure(A: np.ndarray) -> float:
    """The paper's :math:`\\det A` for a square stack (signed), and :func:`gram_root`
    (:math:`\\sqrt{\\det(A A^T)}`, >= 0) for a wide one such as the 2 x 3 :math:`B`
    of Eq. (15) (:math:`\\sqrt{\\det(A^T A)}` for a tall one)."""
    m, n = A.shape
    return determinant(A) if m == n else gram_root(A)


def hadamard_ratio(G: np.ndarray) -> float:
    """:math:`\\det G / \\prod_i G_{ii}` for a Gram matrix :math:`G = A A^T`: 1 when the
    rows of A are orthogonal, 0 when they are dependent (or a row is zero).
    Scale-free, so it can decide rank deficiency with one documented threshold."""
    d = np.diag(G)
    prod = float(np.prod(d))
    if prod <= 0.0:
        return 0.0
    m = G.shape[0]
    if m == 1:
        return 1.0
    if m == 2:
        g = G.tolist()
        return (g[0][0] * g[1][1] - g[0][1] * g[1][0]) / prod
    return float(np.linalg.det(G)) / prod


def solve_small(G: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve the symmetric system :math:`G y = r` (closed forms for sizes 1 and 2)."""
    m = G.shape[0]
    if m == 1:
        return r / G[0, 0]
    if m == 2:
        (a, b), (_, d) = G.tolist()
        r0, r1 = r.tolist()
        det = a * d - b * b
        return np.array([(d * r0 - b * r1) / det, (a * r1 - b * r0) / det])
    return np.linalg.solve(G, r)


def min_norm_solution(A: np.ndarray, r: np.ndarray, *, damping: float,
                      rank_threshold: float, rcond: float) -> tuple[np.ndarray, bool]:
    """:math:`A^+ r`, and whether the rows were dependent (or more than n).

    Full row rank: :math:`A^T (A A^T + \\lambda^2 I)^{-1} r` (:math:`\\lambda` =
    ``damping``; 0 gives the exact pseudoinverse). When the rows are (nearly)
    dependent - the Hadamard ratio of :math:`A A^T` below ``rank_threshold`` - the
    SVD pseudoinverse is used instead, singular values below ``rcond`` times the
    largest dropped (and damped the same way). A tall A (m > n) always takes the SVD
    form: its least-squares solution.
    """
    if A.shape[0] <= A.shape[1]:
        G = A @ A.T
        if damping:
            G = G + damping**2 * np.eye(G.shape[0])
        if hadamard_ratio(G) >= rank_threshold:
            return A.T @ solve_small(G, r), False
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > rcond * (s[0] if s.size else 0.0)
    inv = np.zeros_like(s)
    inv[keep] = 1.0 / s[keep] if not damping else s[keep] / (s[keep] ** 2 + damping**2)
    return Vt.T @ (inv * (U.T @ r)), True


def null_space_basis(A: np.ndarray, rcond: float) -> np.ndarray:
    """Orthonormal basis Z (n x (n - rank)) of :math:`\\ker A`, from the SVD."""
    _, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > rcond * (s[0] if s.size else 0.0)))
    return Vt[rank:].T


def numerical_rank(A: np.ndarray, rcond: float) -> int:
    """Number of singular values above ``rcond`` times the largest."""
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
