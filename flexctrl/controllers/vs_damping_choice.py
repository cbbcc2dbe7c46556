"""The least-squares VS level's damping, chosen at a run's first state from the late base
energy the controller's own linearized loop leaves after an impulse along each base axis
(:func:`choose_vs_damping`).

**Why.** Where the VS rows outnumber the joints the levels above leave (PIVS on a 6-DOF
mount: 6 rows for the 3-4 joints the held hand leaves), the damped VS level
(:class:`~flexctrl.solvers.DampedLevel`, damping :math:`\\lambda`) realizes each base
direction in proportion to :math:`\\sigma^2/(\\sigma^2 + \\lambda^2)`, and the directions
it cannot reach are moved by what it does to the others. Which of the coupled base modes
is left ringing late then depends on :math:`\\lambda`: on the xArm7 (arms spec, posture 1,
a torque about z) the late base energy ends 1.6x below the no-VS stack's at the fixed 0.7,
with y, rx and rz ringing above it (the VS level damps the rz mode and spills into the y-rx
rocking mode), and 2400x below at 0.3; on the UR10 (posture 0, pushed along x) 2.5x at 0.7
and 9.0x at 0.3. The linear loop orders them the same way (the worst-axis scores below: 78,
9.0, 2.6, 0.84 for the xArm7 at 0.3, 0.4, 0.5, 0.7; 3.2, 3.0, 2.6, 2.1 for the UR10). So the
controller tries the ``dampings`` on its own loop, each with the hand's yield decided as it
would be, and keeps the one whose worst base axis - the smallest ratio, over impulses along
each base axis, of the no-VS stack's late energy to its own - is largest; a damping other
than the level's own only where that ratio gains ``min_gain``, and only where the level's
own leaves some axis less than ``threshold`` times below the no-VS stack (where it does not,
the push's saturated stroke, which the linear loop does not see, ranks the dampings:
:data:`~flexctrl.controllers.DEFAULT_VS_DAMPING_CHOICE_THRESHOLD`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..model.state import RobotState


@dataclass(frozen=True)
class VSDampingChoice:
    """What :func:`choose_vs_damping` chose for a run.

    Attributes:
        dampings: the VS level's dampings tried (dimensionless).
        worst_ratios: per damping, the smallest over the base axes of the reference's
            (``reference``) late base energy after an impulse along the axis over this loop's
            (:func:`late_impulse_energy`; dimensionless, above 1: VS ends below doing
            nothing on every axis; 0 for a loop that grows).
        damping: the damping kept.
        damping_before: the level's own damping, which the next run's reset restores.
        threshold: the own damping's ratio at or above which the others were not tried
            (dimensionless).
        reference: what the ratios compare with: ``"no_vs"`` (the stack without VS) or
            ``"rigid"`` (the arm held rigid).
    """

    dampings: tuple[float, ...]
    worst_ratios: tuple[float, ...]
    damping: float
    damping_before: float
    threshold: float = float("inf")
    reference: str = "no_vs"

    def message(self) -> str:
        """The choice in words (for ``print(controller)``)."""
        ratios = ", ".join(f"{d:g}: {r:.3g}" for d, r in zip(self.dampings, self.worst_ratios,
                                                             strict=True))
        kept = " (its own kept)" if self.damping == self.damping_before else ""
        if len(self.dampings) == 1 and self.worst_ratios[0] >= self.threshold:
            kept += f"; the others not tried, its score being at least {self.threshold:g}"
        over = "the rigid arm" if self.reference == "rigid" else "no VS"
        return (f"VS damping {self.damping:g}{kept} at the first step (the worst base "
                f"axis's late energy, {over} over VS, per damping: {ratios})")


def late_impulse_energy(A: np.ndarray, state: RobotState, after: float = 1.5,
                        until: float = 3.0, min_rate: float = 1e-6) -> np.ndarray:
    r"""The base's mean spring energy over [after, until] s after a unit impulse along each
    base axis, in the linear loop ``A`` (continuous time, over (tangent of q, v), as
    :func:`~flexctrl.controllers.first_step.model_loop` gives it): per axis i,
    :math:`\frac{1}{T}\int_{t_1}^{t_2} \tfrac12 \Delta X_b^T K_b \Delta X_b\, dt` from
    :math:`x_0 = (0, H^{-1} S_b^T e_i)`, J per (N s)^2 (per (N m s)^2 about a rotation
    axis), shape (k,). The window's integral is exact, :math:`x_1^T P x_1 - x_2^T P x_2`
    with P of the Lyapunov equation :math:`A^T P + P A = -Q` and :math:`x_1, x_2` the
    state at the window's ends, so fast modes are not aliased. Infinite for a loop whose
    slowest mode decays slower than ``min_rate`` (1/s; the Lyapunov solution's error
    grows as 1/rate: about 1e-6 relative at 1e-7 1/s), and at least 0 (round-off)."""
    robot = state.robot
    nv, k = robot.nv, robot.k
    z0 = np.vstack((np.zeros((nv, k)), np.linalg.inv(state.H)[:, :k]))
    return _window_energy(A, z0, robot.K_b, after, until, min_rate)


def rigid_loop(state: RobotState) -> np.ndarray:
    r"""The state matrix (2k x 2k, over the base's (X, V)) of the arm held rigid at
    ``state``: the base alone, the arm's links locked to it (inertia :math:`H_b`, the
    upper-left k x k block of H), on the mount's springs and dampers,
    :math:`H_b \ddot X + D_b \dot X + K_b X = 0` (the model's
    :class:`~flexctrl.controllers.RigidArm`, linearized)."""
    robot = state.robot
    k = robot.k
    inverse = np.linalg.inv(state.H[:k, :k])
    A = np.zeros((2 * k, 2 * k))
    A[:k, k:] = np.eye(k)
    A[k:, :k] = -inverse @ robot.K_b
    A[k:, k:] = -inverse @ robot.D_b
    return A


def rigid_late_energy(state: RobotState, after: float = 1.5, until: float = 3.0
                      ) -> np.ndarray:
    """:func:`late_impulse_energy` of :func:`rigid_loop`, shape (k,)."""
    k = state.robot.k
    z0 = np.vstack((np.zeros((k, k)), np.linalg.inv(state.H[:k, :k])))
    return _window_energy(rigid_loop(state), z0, state.robot.K_b, after, until, 1e-6)


def _window_energy(A: np.ndarray, z0: np.ndarray, K_b: np.ndarray, after: float,
                   until: float, min_rate: float) -> np.ndarray:
    """The mean of 1/2 x_b^T K_b x_b over [after, until] from each column of ``z0``
    (x_b: the state's first k entries), by the Lyapunov equation."""
    if not 0.0 <= after < until:
        raise ValueError(f"the window needs 0 <= after < until, got [{after}, {until}]")
    n, k = A.shape[0], z0.shape[1]
    if np.linalg.eigvals(A).real.max() > -min_rate:
        return np.full(k, np.inf)
    Q = np.zeros((n, n))
    Q[:k, :k] = 0.5 * K_b
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)  # int_0^inf e^{A^T s} Q e^{A s} ds
    x1 = scipy.linalg.expm(A * after) @ z0
    x2 = scipy.linalg.expm(A * (until - after)) @ x1
    energy = (np.einsum("ik,ij,jk->k", x1, P, x1)
              - np.einsum("ik,ij,jk->k", x2, P, x2)) / (until - after)
    return np.where(np.isfinite(energy), np.maximum(energy, 0.0), np.inf)


def worst_ratio(energy: np.ndarray, reference: np.ndarray) -> float:
    """The smallest over the base axes of ``reference / energy`` (late energies >= 0, per
    axis): 0 where an energy is infinite; an axis where both are 0 is left out, one where
    only the energy is 0 counts as infinite."""
    if not np.all(np.isfinite(energy)):
        return 0.0
    kept = (energy > 0.0) | (reference > 0.0)
    if not np.any(kept):
        return float("inf")
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(energy > 0.0, reference / energy, np.inf)
    return float(np.min(ratios[kept]))


def choose_vs_damping(dampings: Sequence[float], before: float, min_gain: float,
                      state: RobotState, loop_at: Callable[[float], np.ndarray | None],
                      reference: np.ndarray, threshold: float = 10.0, after: float = 1.5,
                      until: float = 3.0, reference_name: str = "no_vs") -> VSDampingChoice:
    """Of the VS level's ``dampings`` (and its own, ``before``), the one whose loop
    ``loop_at(damping)`` leaves the largest worst-axis ratio of the no-VS stack's late
    energy (``reference``, :func:`late_impulse_energy` of its loop) to its own; another
    than ``before`` only where that ratio exceeds ``before``'s by the share
    ``min_gain``; the others are not tried where ``before``'s ratio is at least
    ``threshold``. ``loop_at`` gives the loop's state matrix with the hand's yield
    decided at that damping, or None for a damping the caller rules out (ratio 0). The
    caller sets the damping kept."""
    def score(damping: float) -> float:
        A = loop_at(damping)
        return 0.0 if A is None else worst_ratio(late_impulse_energy(A, state, after, until),
                                                  reference)

    before = float(before)
    own = score(before)
    if own >= threshold:
        return VSDampingChoice((before,), (own,), before, before, threshold, reference_name)
    tried = tuple(sorted({*map(float, dampings), before}))
    ratios = tuple(own if d == before else score(d) for d in tried)
    best = int(np.argmax(ratios))
    kept = tried[best] if ratios[best] > (1.0 + min_gain) * own else before
    return VSDampingChoice(tried, ratios, kept, before, threshold, reference_name)
