"""Closed forms on Python floats for the smallest stacks (1-2 row tasks, 3 joints).

numpy's per-call cost (about 1 us) dominates for 3 x 3 systems; these few dozen
float operations do the same work exactly, several times faster. The solvers use
them when the sizes fit and fall back to the general numpy forms otherwise (and
whenever rows are nearly dependent); tests check that both agree.
"""

from __future__ import annotations

from collections.abc import Sequence


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    """Dot product of two float lists."""
    if len(a) == 3:
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return sum(x * y for x, y in zip(a, b, strict=True))


def pinv_apply(rows: list[list[float]], r: list[float],
               rank_threshold: float) -> list[float] | None:
    """:math:`P^+ r = P^T (P P^T)^{-1} r` for a P of one or two rows, or ``None``
    when the rows are (nearly) dependent: Hadamard ratio of :math:`P P^T` below
    ``rank_threshold``, or more than two rows."""
    return pinv_apply_gram(rows, r, rank_threshold)[0]


def pinv_apply_gram(rows: list[list[float]], r: list[float],
                    rank_threshold: float) -> tuple[list[float] | None, float]:
    """:func:`pinv_apply` and :math:`\\det(P P^T)` (:func:`gram_det`'s value, from the
    same dot products; NaN for more than two rows)."""
    if len(rows) == 1:
        h = rows[0]
        hh = dot(h, h)
        if not hh > 0.0:
            return None, hh
        c = r[0] / hh
        return [c * x for x in h], hh
    if len(rows) != 2:
        return None, float("nan")
    a, b = rows
    aa, ab, bb = dot(a, a), dot(a, b), dot(b, b)
    diag = aa * bb
    det = diag - ab * ab
    if not diag > 0.0 or det < rank_threshold * diag:
        return None, det
    y0 = (bb * r[0] - ab * r[1]) / det
    y1 = (aa * r[1] - ab * r[0]) / det
    if len(a) == 3:
        return [y0 * a[0] + y1 * b[0], y0 * a[1] + y1 * b[1], y0 * a[2] + y1 * b[2]], det
    return [y0 * x + y1 * z for x, z in zip(a, b, strict=True)], det


def gram_det(rows: list[list[float]]) -> float:
    """:math:`\\det(P P^T)` for one or two rows."""
    if len(rows) == 1:
        return dot(rows[0], rows[0])
    a, b = rows
    ab = dot(a, b)
    return dot(a, a) * dot(b, b) - ab * ab


def cross3(u: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """:math:`u \\times v` for two 3-vectors: the one place the 3 x 3 cofactors are
    written. :func:`adjugate3` (and through it :func:`det_adj_apply3` and
    :func:`~flexctrl.solvers.linalg.det_adjugate`) and
    :func:`~flexctrl.solvers.linalg.determinant` (:math:`a \\cdot (b \\times c)`) use it."""
    u0, u1, u2 = u
    v0, v1, v2 = v
    return (u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0)


def adjugate3(rows: list[list[float]]) -> tuple[float, tuple, tuple, tuple]:
    """:math:`\\det A` and the columns of :math:`\\operatorname{adj}(A)`, b x c, c x a and
    a x b, for a 3 x 3 A given by rows a, b, c (:math:`\\det A = a \\cdot (b \\times c)`)."""
    a, b, c = rows
    bc = cross3(b, c)
    return dot(a, bc), bc, cross3(c, a), cross3(a, b)


def det_adj_apply3(rows: list[list[float]], r: list[float]) -> tuple[float, list[float]]:
    """:math:`\\det A` and :math:`\\operatorname{adj}(A)\\, r` for a 3 x 3 A given by rows
    a, b, c (:func:`adjugate3`)."""
    det, (x0, x1, x2), (y0, y1, y2), (z0, z1, z2) = adjugate3(rows)
    r0, r1, r2 = r
    return det, [r0 * x0 + r1 * y0 + r2 * z0, r0 * x1 + r1 * y1 + r2 * z1,
                 r0 * x2 + r1 * y2 + r2 * z2]
