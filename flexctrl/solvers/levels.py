"""The methods a level of :class:`~flexctrl.solvers.HierarchicalSolver` is solved by:
exactly (minimum norm), by the Singularity-Consistent method on the scale-free index, or by
damped least squares in the level's metric. Each gives the level's correction from the
SVD of its projected rows and the fraction of it applied."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _checks
from ..errors import InputError


def _rank(s: np.ndarray, rcond: float) -> int:
    """Number of singular values (sorted, largest first) above ``rcond`` times the
    largest."""
    values = s.tolist()
    if not values or values[0] <= 0.0:
        return 0
    cut = rcond * values[0]
    rank = len(values)
    while values[rank - 1] <= cut:
        rank -= 1
    return rank



@dataclass(frozen=True)
class ExactLevel:
    """Meet the level exactly (minimum norm) where it can be met, by least squares
    where it cannot (more rows than coordinates left, or dependent rows: singular
    values below ``rcond`` times the largest are dropped).

    Args:
        rcond: relative singular-value cut-off.
    """

    rcond: float = 1e-10
    gives_up = False
    weighted = False

    def __post_init__(self) -> None:
        _checks.nonnegative(self.rcond, "rcond")

    def scale(self, s: np.ndarray, m: int, r: int, mu: float) -> float:
        """The fraction of the level applied: 1."""
        return 1.0

    def correction(self, U: np.ndarray, s: np.ndarray, Vt: np.ndarray, e: np.ndarray,
                   mu: float) -> tuple[np.ndarray, float]:
        """``(dy, scale)`` from the SVD ``U, s, Vt`` of the level's projected rows M:
        the minimum-norm least-squares correction of ``M dy = e``, and the fraction of
        it applied (1)."""
        r = _rank(s, self.rcond)
        return Vt[:r].T @ ((U[:, :r].T @ e) / s[:r]), 1.0


@dataclass(frozen=True)
class SingularityConsistentLevel:
    """The Singularity-Consistent method on a scale-free index: the classical
    correction :math:`M^+ e` outside the vicinity of a singularity, scaled by
    :math:`\\hat\\beta = (\\mu/\\mu_{min})^2` inside it (:math:`\\mu < \\mu_{min}`).

    This is the paper's :math:`\\ddot q = P^+ r_P + \\beta n` with
    :math:`\\beta = 1/\\delta` outside the vicinity and the clamp
    :math:`\\beta_{max} = 1/(\\mu_{min}^2 \\det(P P^T) \\det(S S^T))` (see
    :class:`~flexctrl.solvers.SingularityConsistentSolver`'s wide form): the same
    null-space vector, finite at the singularity (:math:`\\hat\\beta M^+ e =
    M^T \\operatorname{adj}(M M^T) e / (\\mu_{min}^2 \\det(S S^T))`), with a
    vicinity that does not depend on the robot's size or units. What the level gives
    up there (the share :math:`1 - \\hat\\beta`) goes to the levels below.

    Args:
        mu_min: the vicinity's edge on the index :math:`\\mu` (0 < mu_min <= 1).
    """

    mu_min: float = 0.05
    gives_up = True
    weighted = False

    def __post_init__(self) -> None:
        mu = _checks.positive(self.mu_min, "mu_min")
        if mu > 1.0:
            raise InputError(f"mu_min is a sine-like index in (0, 1], got {mu}")

    def scale(self, s: np.ndarray, m: int, r: int, mu: float) -> float:
        """:math:`\\min(1, (\\mu/\\mu_{min})^2)`."""
        return min(1.0, (mu / self.mu_min) ** 2)

    def correction(self, U: np.ndarray, s: np.ndarray, Vt: np.ndarray, e: np.ndarray,
                   mu: float) -> tuple[np.ndarray, float]:
        """``(dy, scale)``; refuses levels with more rows than coordinates left."""
        m, r = U.shape[0], Vt.shape[0]
        if m > r:
            raise InputError(f"a Singularity-Consistent level needs at most as many rows as "
                             f"coordinates left to it: {m} rows, {r} left")
        scale = min(1.0, (mu / self.mu_min) ** 2)
        if scale == 0.0:
            return np.zeros(r), 0.0
        return scale * (Vt[:m].T @ ((U.T @ e) / s)), scale


@dataclass(frozen=True)
class DampedLevel:
    """Damped least squares on the level's rows in the level's metric:

    .. math::

        dy = \\hat M^T (\\hat M \\hat M^T + \\lambda^2 I)^{-1} \\hat e, \\qquad
        \\hat M = W M,\\ \\hat e = W e,

    with :math:`W = \\alpha L`, L the task's metric (:attr:`TaskRows.metric`; the
    imposed-force task's is :math:`G_b^{-1/2}`) or :math:`\\operatorname{diag}(1/\\lVert
    a_j \\rVert)` (rows of unit length) where it has none, and :math:`\\alpha` the
    scalar that gives the longest row of :math:`L A` unit length (:math:`a_j` the
    level's rows before projection). Along a direction where the weighted projected
    rows keep a length :math:`\\sigma` the level is met by
    :math:`\\sigma^2/(\\sigma^2 + \\lambda^2)`: fully far from a singularity, and with a
    bounded acceleration at it. Normalizing makes :math:`\\lambda` dimensionless, so
    one value fits robots of any size. More rows than coordinates left are allowed
    (least squares).

    Args:
        damping: :math:`\\lambda` (dimensionless, >= 0).
    """

    damping: float = 1.0
    gives_up = True
    weighted = True

    def __post_init__(self) -> None:
        _checks.nonnegative(self.damping, "damping")

    def scale(self, s: np.ndarray, m: int, r: int, mu: float) -> float:
        """The smallest fraction met, σ²/(σ² + λ²) (0 with more rows than
        coordinates left, 1 without damping)."""
        lam2 = self.damping**2
        if not lam2:
            return 1.0
        smin = float(s[-1]) if s.size and m <= r else 0.0
        return smin * smin / (smin * smin + lam2)

    def correction(self, U: np.ndarray, s: np.ndarray, Vt: np.ndarray, e: np.ndarray,
                   mu: float) -> tuple[np.ndarray, float]:
        """``(dy, scale)`` from the SVD of the weighted rows and the weighted residual;
        scale is the smallest fraction met, σ²/(σ² + λ²) (0 with more rows than
        coordinates left)."""
        lam2 = self.damping**2
        k = s.size
        if lam2:
            gain = s / (s**2 + lam2)
        else:
            gain = np.zeros(k)
            gain[s > 0.0] = 1.0 / s[s > 0.0]
        dy = Vt[:k].T @ (gain * (U[:, :k].T @ e))
        smin = s[-1] if k and U.shape[0] <= Vt.shape[0] else 0.0
        scale = smin**2 / (smin**2 + lam2) if lam2 else 1.0
        return dy, float(scale)


LevelMethod = ExactLevel | SingularityConsistentLevel | DampedLevel
