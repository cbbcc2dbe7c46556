"""The end-tip orientation task: with :class:`EndTipTask` on x, y, z, a 6-D hand task."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from .task import Task, TaskRows


class EndTipOrientationTask(Task):
    """Hold the end-tip frame's orientation :math:`R_e` at :math:`R^{des}`.

    .. math::

        \\dot\\omega_e = J_\\omega \\ddot q + J_{\\omega b} \\dot V_b
                        + \\dot J_\\omega \\dot q, \\qquad
        \\dot\\omega_e^{ref} = K_p\\, \\log(R^{des} R_e^T) - K_v\\, \\omega_e,

    with :math:`\\log(R^{des} R_e^T)` the rotation vector (world frame, rad) that
    takes :math:`R_e` to :math:`R^{des}`, and :math:`\\omega_e` the frame's angular
    velocity (rad/s, world frame). Rows: :math:`J_\\omega` (3 x n, rad/rad), plus
    :math:`J_{\\omega b} G` with a predicted base acceleration; drift (rad/s^2):
    :math:`\\dot J_\\omega \\dot q + J_{\\omega b} a_0`.

    Args:
        rotation: desired orientation :math:`R^{des}` (3 x 3 rotation matrix, world
            frame); ``None`` holds the orientation of the first state evaluated after
            :meth:`reset` (the start of a run).
        K_p: orientation gain, 1/s^2 (scalar, 3-vector or 3 x 3, PSD).
        K_v: angular velocity gain, 1/s.
        name: name used in logs.
    """

    dimension = 3

    def __init__(self, rotation: ArrayLike | None, K_p: ArrayLike, K_v: ArrayLike,
                 name: str = "end_tip_orientation") -> None:
        if rotation is not None:
            R = np.array(rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                raise InputError(f"end-tip orientation must be a finite 3 x 3 rotation "
                                 f"matrix, got shape {R.shape}")
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
                raise InputError("end-tip orientation must be a rotation matrix (R R^T = I, "
                                 "det R = +1)")
            rotation = R
        self._given = rotation
        self.rotation = rotation
        self.K_p = _checks.positive_semidefinite(K_p, 3, f"{name} gain K_p")
        self.K_v = _checks.positive_semidefinite(K_v, 3, f"{name} gain K_v")
        self.name = name

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget an orientation held from an earlier run; with ``state0``, hold its
        end-tip orientation."""
        self.rotation = self._given
        if state0 is not None and self.rotation is None:
            self.rotation = state0.end_tip_rotation.copy()

    def rows(self, state: RobotState) -> np.ndarray:
        k = state.robot.k
        J = state.end_tip_frame_jacobian[3:]
        gain = state.base_acceleration_gain
        return J[:, k:] if gain is None else J[:, k:] + J[:, :k] @ gain

    def drift(self, state: RobotState) -> np.ndarray:
        k = state.robot.k
        return (state.end_tip_angular_drift
                + state.end_tip_frame_jacobian[3:, :k] @ state.base_acceleration)

    def error(self, state: RobotState) -> np.ndarray:
        """:math:`\\log(R^{des} R_e^T)` (3,), rad, world frame."""
        if self.rotation is None:
            self.rotation = state.end_tip_rotation.copy()
        return pin.log3(self.rotation @ state.end_tip_rotation.T)

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        omega = state.end_tip_frame_jacobian[3:] @ state.v
        return self.K_p @ self.error(state) - self.K_v @ omega

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        err = self.error(state)
        omega = state.end_tip_frame_jacobian[3:] @ state.v
        return TaskRows(self.name, self.rows(state), self.drift(state),
                        self.K_p @ err - self.K_v @ omega, err)

    def describe(self) -> dict:
        return {"type": type(self).__name__, "name": self.name,
                "rotation": None if self.rotation is None else self.rotation.tolist(),
                "K_p": self.K_p.tolist(),
                "K_v": self.K_v.tolist()}
