"""How a linear system's response to an initial state splits over its modes, over a
window of time: the arithmetic behind
:meth:`flexctrl.analysis.ClosedLoopModes.impulse_shares` (the sampled loop) and a VS
controller's first-step choice of the posture damping (its model's loop).

With eigenvalues :math:`s_l` (continuous time, 1/s) and eigenvectors :math:`v_l`, the
response from :math:`z_0 = \\sum_l c_l v_l` is :math:`z(t) = \\sum_l c_l e^{s_l t} v_l`;
coordinate j moves with :math:`c_l v_{l,j} e^{s_l t}` per eigenvalue, whose RMS over
:math:`[t_1, t_2]` is :math:`|c_l v_{l,j}|` times the RMS of :math:`e^{\\mathrm{Re}(s_l) t}`.
A complex pair's two members ring as one real oscillation of RMS :math:`\\sqrt2\\,|c v|`
times that envelope, so each member is given :math:`1/\\sqrt2` of it (the pair sums to
the oscillation's RMS); a real eigenvalue keeps :math:`|c v|`.
"""

from __future__ import annotations

import math

import numpy as np


def envelope_rms(decay_rate: float, after: float, until: float) -> float:
    """RMS of :math:`e^{-\\sigma t}` over [after, until] s (until > after) for the decay
    rate :math:`\\sigma` (1/s; negative: growing; +inf: gone at once, 0)."""
    if decay_rate == math.inf:
        return 0.0
    span = until - after
    two = 2.0 * decay_rate
    if abs(two) * span < 1e-12:
        return math.exp(-decay_rate * after)
    mean_square = (math.exp(-two * after) - math.exp(-two * until)) / (two * span)
    return math.sqrt(mean_square)


def mode_shares(values: np.ndarray, vectors: np.ndarray, z0: np.ndarray, row: int,
                after: float, until: float, pairs: np.ndarray | None = None) -> np.ndarray:
    """Each eigenvalue's RMS contribution to coordinate ``row`` of the response from
    ``z0`` over [after, until] s, relative to their sum (the module docstring).

    Args:
        values: the continuous-time eigenvalues s (1/s), shape (m,); -inf for one
            without dynamics (a sampled map's eigenvalue 0), which contributes nothing.
        vectors: the eigenvectors as columns, shape (size, m).
        z0: the initial state (size,).
        row: the coordinate watched.
        after, until: the window, s after the start (0 <= after < until).
        pairs: per eigenvalue, whether it is a member of a complex-conjugate pair (by
            default where s is not real; a sampled map's real negative eigenvalue has
            Im s = pi/T and no twin: pass its map's own test).

    Returns:
        The shares, shape (m,), summing to 1 (all 0 where nothing moves ``row``).
    """
    coeff = np.linalg.lstsq(vectors, z0.astype(complex), rcond=None)[0]
    paired = np.abs(values.imag) > 1e-12 if pairs is None else np.asarray(pairs, dtype=bool)
    out = np.zeros(values.size)
    for i, (s, c) in enumerate(zip(values, coeff, strict=True)):
        if s.real == -math.inf:
            continue
        pair = 1.0 / math.sqrt(2.0) if paired[i] else 1.0
        out[i] = pair * abs(c * vectors[row, i]) * envelope_rms(-s.real, after, until)
    total = out.sum()
    return out / total if total > 0.0 else out
