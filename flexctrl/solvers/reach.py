"""How far a level below others can still act: the directions of its task space that
the levels above leave it (the "reach" of a vibration-suppression level).

For a level with rows A (m x n) below rows P, the motions left to it are
:math:`Z = \\ker P`. With the level's metric W (the imposed-force task's
:math:`G_b^{-1/2}`) scaled so that the longest row of W A has unit length, the
singular values :math:`\\sigma_i` of :math:`W A Z` with left singular vectors
:math:`u_i` say how much task quantity (base force) per unit joint acceleration the
level can still produce along each direction :math:`W^{-1} u_i` of its task space.
The reach index :math:`\\rho_i = \\sigma_i / \\sigma_{max}(W A) \\in [0, 1]` is
scale-free and relative to the strongest direction the level has with nothing held: it
is low where the levels above take a direction away, and also where the level's own
rows are ill-conditioned (then with nothing above too); it is 0 at a singularity of the
stack (for the paper's [J_e; h_bm], a dynamic singularity: :math:`\\rho = 0` exactly
where det A = 0). A damped level (damping :math:`\\lambda`)
meets a direction by :math:`\\sigma^2/(\\sigma^2 + \\lambda^2)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReachDirection:
    """One direction of a level's task space and how well it can be reached.

    Attributes:
        direction: the direction in the task's own coordinates (m,), unit length
            (for the imposed-force task: over its base axes).
        index: the reach index :math:`\\rho` in [0, 1].
        singular_value: :math:`\\sigma` of the weighted, projected rows
            (dimensionless: the weighted rows are normalized).
        functional: the task-space functional (m,), unit length, that the motions left
            to the level move least: :math:`W^T u_i` for the left singular vector
            :math:`u_i` (``direction`` is :math:`W^{-1} u_i`); for the imposed-force task,
            the base-force component the levels above leave out of reach.
    """

    direction: np.ndarray
    index: float
    singular_value: float
    functional: np.ndarray

    @property
    def dominant(self) -> int:
        """Index of the task coordinate with the largest share of the direction."""
        return int(np.argmax(np.abs(self.direction)))


def level_reach(rows: np.ndarray, above: np.ndarray | None,
                metric: np.ndarray | None = None, rcond: float = 1e-10) -> tuple[ReachDirection,
                                                                                  ...]:
    """The reach of a level with ``rows`` (m x n) below the rows ``above`` (p x n, or
    None for none), in its ``metric`` (m x m, or None: rows of unit length), weakest
    direction first; see the module docstring.

    Args:
        rows: the level's rows A.
        above: the rows of every level above it, stacked (their null space is what is
            left to this level; singular values below ``rcond`` times the largest are
            taken as zero).
        metric: the level's residual weight L (None: each row scaled to unit length).
        rcond: relative cut-off of the rows above's rank.
    """
    A = np.asarray(rows, dtype=float)
    m, n = A.shape
    if metric is None:
        norms = np.linalg.norm(A, axis=1)
        norms[norms == 0.0] = 1.0
        W = np.diag(1.0 / norms)
    else:
        W = np.asarray(metric, dtype=float)
    WA = W @ A
    longest = float(np.linalg.norm(WA, axis=1).max())
    if longest > 0.0:
        W, WA = W / longest, WA / longest
    full = float(np.linalg.svd(WA, compute_uv=False)[0]) if WA.size else 0.0
    if above is None or above.shape[0] == 0:
        Z = np.eye(n)
    else:
        _, s, Vt = np.linalg.svd(np.asarray(above, dtype=float))
        rank = int(np.count_nonzero(s > rcond * s[0])) if s.size and s[0] > 0 else 0
        Z = Vt[rank:].T
    U, s, _ = np.linalg.svd(WA @ Z) if Z.shape[1] else (np.eye(m), np.zeros(0), None)
    sig = np.zeros(m)
    sig[:min(m, s.size)] = s[:m]
    Winv = np.linalg.inv(W)
    out = []
    for i in range(m):
        d = Winv @ U[:, i]
        d = d / np.linalg.norm(d)
        f = W.T @ U[:, i]
        f = f / np.linalg.norm(f)
        if d[np.argmax(np.abs(d))] < 0:
            d, f = -d, -f
        out.append(ReachDirection(direction=d, index=float(sig[i] / full) if full else 0.0,
                                  singular_value=float(sig[i]), functional=f))
    return tuple(sorted(out, key=lambda r: r.index))
