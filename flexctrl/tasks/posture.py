"""The posture task: a spring and a damper on every arm joint, toward a nominal posture.

At the lowest priority it settles the self-motion that a redundant arm has left
after its other tasks: acceleration-level resolution alone leaves that motion
undamped, and it drifts.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from .task import Task, TaskRows, identity_rows, same_arithmetic


class PostureTask(Task):
    """:math:`\\ddot q = K_p (q^{nom} \\ominus q) - K_v \\dot q` on the arm joints.

    Rows: the identity (n x n); drift: 0; reference (rad/s^2):
    :math:`K_p (q^{nom} \\ominus q) - K_v \\dot q`, with :math:`\\ominus` Pinocchio's
    ``difference`` (plain subtraction for revolute and prismatic joints).

    Args:
        n: number of arm joints.
        K_p: joint stiffness per unit inertia, 1/s^2 (scalar or n-vector, >= 0).
        K_v: joint damping per unit inertia, 1/s (scalar or n-vector, >= 0).
        nominal: the nominal arm configuration (nq - k,), rad or m; ``None`` holds the
            posture of the first state evaluated after :meth:`reset` (the start of a run).
        name: name used in logs.
    """

    def __init__(self, n: int, K_p: ArrayLike = 0.0, K_v: ArrayLike = 0.0,
                 nominal: ArrayLike | None = None, name: str = "posture") -> None:
        self.dimension = int(n)
        self.K_p = np.diag(_checks.positive_semidefinite(K_p, self.dimension,
                                                         f"{name} gain K_p")).copy()
        self.K_v = np.diag(_checks.positive_semidefinite(K_v, self.dimension,
                                                         f"{name} gain K_v")).copy()
        self._given = None if nominal is None else np.array(nominal, dtype=float)
        self.nominal = self._given
        self.name = name
        self._eye = identity_rows(self.dimension)

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget a posture held from an earlier run; with ``state0``, hold its posture."""
        self.nominal = self._given
        if state0 is not None and self.nominal is None:
            self.nominal = state0.q[state0.robot.base_nq:].copy()

    def rows(self, state: RobotState) -> np.ndarray:
        return self._eye

    def drift(self, state: RobotState) -> np.ndarray:
        return np.zeros(self.dimension)

    def error(self, state: RobotState) -> np.ndarray:
        """:math:`q^{nom} \\ominus q` (n,), rad or m."""
        robot = state.robot
        k = robot.base_nq  # the arm's first coordinate (k, or 7 for a free flyer)
        if self.nominal is None:
            self.nominal = state.q[k:].copy()
        elif self.nominal.shape != (robot.nq - k,):
            raise InputError(f"{self.name}: nominal posture has shape "
                                     f"{self.nominal.shape}, the arm has {robot.nq - k} "
                                     "coordinates")
        if robot.is_euclidean:
            return self.nominal - state.q[k:]
        target = state.q.copy()
        target[k:] = self.nominal
        return pin.difference(robot.model, state.q, target)[robot.k:]

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        return self.K_p * self.error(state) - self.K_v * state.arm_velocity

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        err = self.error(state)
        return TaskRows(self.name, self._eye, np.zeros(self.dimension),
                        self.K_p * err - self.K_v * state.arm_velocity, err)

    def compiled_spec(self) -> dict | None:
        """``{"kind": "posture", nominal, K_p, K_v}`` once the posture is known
        (``nominal``: the arm's coordinates, nq - k; the compiled step takes the
        difference along the joints' group where they are not Euclidean)."""
        if not same_arithmetic(self, PostureTask, ("rows", "drift", "error", "reference",
                                                    "evaluate")):
            return None  # a subclass with its own arithmetic
        if self.nominal is None or self.nominal.ndim != 1:
            return None
        return {"kind": "posture", "nominal": self.nominal, "K_p": self.K_p, "K_v": self.K_v}

    def describe(self) -> dict:
        return {"type": type(self).__name__, "name": self.name, "K_p": self.K_p.tolist(),
                "K_v": self.K_v.tolist(),
                "nominal": None if self.nominal is None else self.nominal.tolist()}
