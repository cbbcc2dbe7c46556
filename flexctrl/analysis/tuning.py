"""Choosing the VS level's damping from the closed loop's own modes.

The damping :math:`\\lambda` of a :class:`~flexctrl.solvers.DampedLevel` VS level trades
how much of the base force the arm realizes (:math:`\\sigma^2/(\\sigma^2 + \\lambda^2)`
along each direction) against the posture level's authority over the self-motion (what
it keeps, :math:`\\lambda^2/(\\sigma^2 + \\lambda^2)`). Which trade is best depends on the
robot, its mount and its posture: the arms study found 0.3 better than 1.0 on some arms
and worse on others, and unstable on some 6-DOF mounts. :func:`tune_vs_damping` asks the
sampled closed loop itself (:func:`~flexctrl.analysis.closed_loop_modes`) at the
equilibrium where the run starts: of the candidates whose loop is stable (every mode
decays at least at ``min_decay``), the one whose slowest base mode decays fastest.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..solvers import DampedLevel
from .modes import closed_loop_modes

#: The damping values :func:`tune_vs_damping` tries by default (dimensionless).
DAMPING_CANDIDATES = (1.0, 0.5, 0.3, 0.2)


@dataclass(frozen=True)
class DampingChoice:
    """What :func:`tune_vs_damping` found.

    Attributes:
        damping: the chosen :math:`\\lambda`.
        candidates: every :math:`\\lambda` tried, in the order given.
        slowest_decay: per candidate, the decay rate :math:`\\sigma` of the closed loop's
            slowest mode, 1/s (negative: a growing mode, so that candidate is unstable).
        slowest_frequency: per candidate, that mode's natural frequency, rad/s.
        base_decay: per candidate, the decay rate of the slowest mode with a base share
            of at least ``base_share`` (:meth:`ClosedLoopModes.base_modes`), 1/s.
    """

    damping: float
    candidates: tuple[float, ...]
    slowest_decay: tuple[float, ...]
    slowest_frequency: tuple[float, ...]
    base_decay: tuple[float, ...] = ()

    @property
    def vs_method(self) -> DampedLevel:
        """The chosen level, for a controller's ``vs_method``."""
        return DampedLevel(self.damping)

    def table(self) -> str:
        """A Markdown table of the candidates."""
        rows = ["| damping | slowest mode [rad/s] | its decay [1/s] | slowest base mode's "
                "decay [1/s] |", "|---|---|---|---|"]
        for lam, w, s, b in zip(self.candidates, self.slowest_frequency, self.slowest_decay,
                                self.base_decay, strict=True):
            mark = " (chosen)" if lam == self.damping else ""
            rows.append(f"| {lam:g}{mark} | {w:.3g} | {s:.3g} | {b:.3g} |")
        return "\n".join(rows)


def tune_vs_damping(robot: FlexibleBaseRobot, make_controller: Callable[[DampedLevel], object],
                    q0: ArrayLike, candidates: Sequence[float] = DAMPING_CANDIDATES, *,
                    min_decay: float = 0.05, base_share: float = 0.05,
                    **modes) -> DampingChoice:
    """The VS level damping, of ``candidates``, whose sampled closed loop at ``q0`` is
    stable and has the fastest-decaying slowest base mode; ties go to the larger damping.

    Args:
        robot: the robot (its model is the plant linearized).
        make_controller: builds the controller for a VS level method, e.g.
            ``lambda m: fc.PIVS(robot, directions="xyz", vs_method=m)``.
        q0: the equilibrium the run starts from (:meth:`FlexibleBaseRobot.equilibrium`).
        candidates: the :math:`\\lambda` values to try (dimensionless, >= 0).
        min_decay: a loop counts as stable when its slowest mode decays at least this
            fast, 1/s (0.05: a mode slower than that takes over a minute to settle and
            is, for a 4-6 s run, neutral).
        base_share: a mode is a base mode when its base share of kinetic energy is at
            least this (0.05: where VS damps a base mode strongly its share falls well
            below the 0.2 of :meth:`ClosedLoopModes.base_modes`).
        **modes: passed to :func:`~flexctrl.analysis.closed_loop_modes`
            (``control_period``, ``integration_step``, ...).

    Returns:
        The :class:`DampingChoice`. Where no candidate is stable, the one whose slowest
        mode decays fastest (or grows slowest) is returned; check
        ``max(choice.slowest_decay) >= min_decay``.
    """
    lams = tuple(float(c) for c in candidates)
    if not lams or any(not np.isfinite(c) or c < 0 for c in lams):
        raise InputError(f"candidates must be finite damping values >= 0, got {candidates!r}")
    decay, freq, base = [], [], []
    for lam in lams:
        result = closed_loop_modes(robot, make_controller(DampedLevel(lam)), q0, **modes)
        if not result.modes:
            raise InputError("the closed loop has no modes to compare (a zero map)")
        slowest = result.modes[0]
        decay.append(float(slowest.decay_rate))
        freq.append(float(slowest.frequency))
        based = result.base_modes(base_share, oscillating=False)
        base.append(float(based[0].decay_rate) if based else float(slowest.decay_rate))
    stable = [i for i in range(len(lams)) if decay[i] >= min_decay]
    if stable:
        best = max(stable, key=lambda i: (round(base[i], 9), lams[i]))
    else:
        best = max(range(len(lams)), key=lambda i: (round(decay[i], 9), lams[i]))
    return DampingChoice(damping=lams[best], candidates=lams, slowest_decay=tuple(decay),
                         slowest_frequency=tuple(freq), base_decay=tuple(base))
