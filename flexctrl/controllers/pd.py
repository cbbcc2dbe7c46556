"""A joint-space PD controller: the simplest way to hold the arm still."""

from __future__ import annotations

from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..model.state import RobotState
from .base import Controller, ControlOutput


class JointPD(Controller):
    """Hold the arm at ``q_des`` with :math:`\\tau = K_p (q_{des} - q) - K_d \\dot q`.

    It ignores the base: the base deflects freely under the arm's reaction.

    Args:
        robot: the controller's robot model.
        q_des: desired arm joint positions (n,), rad (arms with nq == nv only).
        K_p: proportional gain, N m/rad (scalar, n-vector or n x n, PSD).
        K_d: derivative gain, N m s/rad (scalar, n-vector or n x n, PSD).
    """

    def __init__(self, robot: FlexibleBaseRobot, q_des: ArrayLike, K_p: ArrayLike = 10.0,
                 K_d: ArrayLike = 0.5) -> None:
        super().__init__(robot)
        if robot.nq - robot.base_nq != robot.n:
            raise InputError("JointPD needs an arm whose joints have nq == nv")
        self.q_des = _checks.vector(q_des, robot.n, "q_des (desired arm joint positions)")
        self.K_p = _checks.positive_semidefinite(K_p, robot.n, "K_p")
        self.K_d = _checks.positive_semidefinite(K_d, robot.n, "K_d")

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        k = self.robot.base_nq  # the arm's first coordinate (k, or 7 for a free flyer)
        tau = self.K_p @ (self.q_des - state.q[k:]) - self.K_d @ state.arm_velocity
        return ControlOutput(tau)

    def describe(self) -> dict:
        return {"type": "JointPD", "q_des": self.q_des.tolist(),
                "K_p": self.K_p.tolist(), "K_d": self.K_d.tolist()}
