"""The Singularity-Consistent scalar beta and its clamp near a singularity."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import _checks
from ..errors import InputError


@dataclass(frozen=True)
class SignedClamp:
    """:math:`\\beta = 1/\\det A` outside the vicinity of a singularity, and
    :math:`\\beta = \\operatorname{sign}(\\det A)\\,\\beta_{max}` inside it, the vicinity
    being where :math:`|1/\\det A| > \\beta_{max}` (Sec. 4 and 5.1).

    The paper writes :math:`\\beta = |1/\\det A|`. With the null-space vector of
    :class:`~flexctrl.solvers.SingularityConsistentSolver`, only the signed value
    reproduces :math:`A^{-1} r` away from the singularity (with the absolute value the
    secondary task would be driven backwards wherever :math:`\\det A < 0`), and the
    paper's Fig. 4 shows :math:`\\beta` "switching between the maximum and minimum
    values", i.e. :math:`\\pm\\beta_{max}`. So the clamp is signed.

    Args:
        beta_max: the largest :math:`|\\beta|` (> 0); the paper uses 1e4. Its units
            are those of :math:`1/\\det A` (for the paper's A, 1/(kg m^3)).
        sign_at_zero: the sign used when :math:`\\det A` is exactly 0 (+1: the paper
            reports :math:`\\beta = +\\beta_{max}` at its singular start).
    """

    beta_max: float
    sign_at_zero: float = 1.0

    def __post_init__(self) -> None:
        _checks.positive(self.beta_max, "beta_max")
        if self.sign_at_zero not in (1.0, -1.0):
            raise InputError("sign_at_zero must be +1 or -1")

    def __call__(self, det: float) -> tuple[float, bool]:
        """:math:`(\\beta, \\text{clamped})` for a determinant ``det``."""
        if abs(det) * self.beta_max > 1.0:
            return 1.0 / det, False
        sign = math.copysign(1.0, det) if det != 0.0 else self.sign_at_zero
        return sign * self.beta_max, True
