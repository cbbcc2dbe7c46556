"""The posture level's damping, chosen at a run's first state for the mode the base
settles with (:func:`choose_posture_damping`).

**Why.** Below a damped VS level (:class:`~flexctrl.solvers.DampedLevel`, damping
:math:`\\lambda`) the posture task keeps only :math:`s = \\lambda^2/(\\sigma^2 +
\\lambda^2)` of its command along each direction the VS level takes (normalized singular
value :math:`\\sigma`): its stiffness and its damping both scaled by s. The arm's return
to its posture along those directions is then a spring of :math:`s K_p` with damping
:math:`s K_v`, underdamped: in a one-joint picture its damping ratio is
:math:`\\zeta \\sqrt s`, 0.3 for the critically damped default posture at s = 0.08
(:math:`\\lambda = 0.3`, :math:`\\sigma = 1`). Once VS has damped the base modes (zeta
0.4-1, gone within a fraction of a second), that slow, underdamped return is what the
base settles with (:meth:`flexctrl.analysis.ClosedLoopModes.settling_mode`; on the
Panda's x-y-z mount at the documented posture under PFVS, 3.6 rad/s at zeta 0.26). A posture damping
of :math:`K_v/\\sqrt s` would make it critical; s differs per direction, and the loop
has other modes, so the controller asks its own linearized loop instead: of the posture
damping ``factors`` (each times the posture's K_v), it keeps the one whose settling
modes decay fastest (:func:`settling_decay`), and a larger factor only where it gains
``min_gain`` over the best before it. On the arms spec's 24 x-y-z starts a doubled K_v
made the settling modes decay 1.3-3.6x faster on 17; where the base settles with another
mode (the UR10 and the xArm7 under PIVS: 4.3-6.1 1/s at the factor 1, as fast or slower at
2 and 3) the posture keeps its damping.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _impulse
from ..model.state import RobotState
from ..tasks import PostureTask


@dataclass(frozen=True)
class PostureDamping:
    """What :func:`choose_posture_damping` chose for a run.

    Attributes:
        factors: the factors tried (dimensionless; each times the posture's K_v).
        settling_decay: per factor, :func:`settling_decay` of the loop, 1/s.
        factor: the factor kept.
        K_v_before: the posture task's K_v before the choice (per joint, 1/s), which
            the next run's reset restores.
    """

    factors: tuple[float, ...]
    settling_decay: tuple[float, ...]
    factor: float
    K_v_before: np.ndarray

    def message(self) -> str:
        """The choice in words (for ``print(controller)``)."""
        rates = ", ".join(f"{f:g}: {d:.3g}" for f, d in zip(self.factors, self.settling_decay,
                                                            strict=True))
        kept = " (its own kept)" if self.factor == 1.0 else ""
        return (f"posture damping x{self.factor:g}{kept} at the first step (the base's "
                f"settling modes decay at {rates} 1/s per factor)")


def settling_decay(A: np.ndarray, state: RobotState, after: float = 1.5,
                   until: float = 3.0) -> float:
    """How fast the base's late motion decays in the linear loop ``A`` (continuous time,
    over (tangent of q, v), as :func:`~flexctrl.controllers.first_step.model_loop` gives
    it), 1/s:
    per base axis, the decay rate of the mode that carries most of that axis's motion over
    [after, until] s after an impulse along it (:func:`flexctrl._impulse.mode_shares`),
    and the slowest of these over the axes. A loop that does not decay gives its slowest
    rate (<= 0)."""
    values, vectors = np.linalg.eig(A)
    slowest = -float(values.real.max())
    if slowest <= 0.0:
        return slowest
    robot = state.robot
    nv = robot.nv
    inverse = np.linalg.inv(state.H)
    rates = []
    for j in range(robot.k):
        z0 = np.concatenate((np.zeros(nv), inverse[:, j]))
        shares = _impulse.mode_shares(values, vectors, z0, j, after, until)
        rates.append(-float(values[int(np.argmax(shares))].real))
    return min(rates)


def choose_posture_damping(posture: PostureTask, factors: Sequence[float], min_gain: float,
                           state: RobotState, loop: Callable[[], np.ndarray]
                           ) -> PostureDamping:
    """Scale ``posture``'s K_v by the factor of ``factors`` (the first is the start)
    whose loop (``loop()``: its state matrix at ``state`` with the posture as it is then,
    :func:`~flexctrl.controllers.first_step.model_loop` with the decisions already made)
    has the fastest :func:`settling_decay`; a later factor replaces the best so far only
    where it decays faster by more than ``min_gain`` (dimensionless). Returns what it
    tried and kept (``factor`` 1, and K_v as it was, where the first factor is kept)."""
    before = posture.K_v.copy()
    decays = []
    best = 0
    try:
        for i, factor in enumerate(factors):
            posture.K_v = before * factor
            decays.append(settling_decay(loop(), state))
            if decays[i] > decays[best] + min_gain * abs(decays[best]):
                best = i
    except BaseException:  # nothing chosen: the posture as it was
        posture.K_v = before
        raise
    posture.K_v = before.copy() if best == 0 else before * factors[best]
    return PostureDamping(tuple(float(f) for f in factors), tuple(decays),
                          float(factors[best]), before)
