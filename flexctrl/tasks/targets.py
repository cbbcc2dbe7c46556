"""Desired end-tip motions: position, velocity and acceleration as functions of time."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks


class EndTipTarget(ABC):
    """A desired end-tip motion in the world frame.

    ``target(t)`` returns ``(x_des, v_des, a_des)``, each of shape (3,), in m, m/s and
    m/s^2.
    """

    @abstractmethod
    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration at time ``t`` (s)."""

    def describe(self) -> dict:
        """A JSON-serializable description, stored with results."""
        return {"type": type(self).__name__}


class HoldPosition(EndTipTarget):
    """Keep the end-tip at a fixed world point ``position`` (m)."""

    def __init__(self, position: ArrayLike) -> None:
        self.position = _checks.vector(position, 3, "end-tip target position")
        self.position.flags.writeable = False
        self._zero = np.zeros(3)
        self._zero.flags.writeable = False

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.position, self._zero, self._zero

    def describe(self) -> dict:
        """A JSON-serializable description."""
        return {"type": "HoldPosition", "position": self.position.tolist()}


class QuinticSegment(EndTipTarget):
    """A straight move from ``start`` to ``goal`` along a fifth-order polynomial in
    time, at rest (zero velocity and acceleration) at both ends; held outside
    ``[t_start, t_start + duration]``.

    .. math::

        x(t) = x_0 + (x_g - x_0)\\, s(\\tau),\\quad
        s = 10\\tau^3 - 15\\tau^4 + 6\\tau^5,\\quad
        \\tau = (t - t_0)/T.

    Args:
        start, goal: end-tip positions (3,), m.
        t_start: time the motion begins, s.
        duration: motion time T, s (> 0).
    """

    def __init__(self, start: ArrayLike, goal: ArrayLike, t_start: float,
                 duration: float) -> None:
        self.start = _checks.vector(start, 3, "quintic start")
        self.goal = _checks.vector(goal, 3, "quintic goal")
        self.t_start = float(t_start)
        self.duration = _checks.positive(duration, "spline duration")
        self._delta = self.goal - self.start

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration
        tau = min(max((t - self.t_start) / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        d = self._delta
        return self.start + s * d, ds * d, dds * d

    def describe(self) -> dict:
        """A JSON-serializable description."""
        return {"type": "QuinticSegment", "start": self.start.tolist(),
                "goal": self.goal.tolist(), "t_start": self.t_start,
                "duration": self.duration}
