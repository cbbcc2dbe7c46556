"""Computed torque of the arm, Eq. (12)."""

from __future__ import annotations

import numpy as np

from ..model.state import RobotState


def computed_torque(state: RobotState, qdd_ref: np.ndarray) -> np.ndarray:
    """Joint torque that realizes :math:`\\ddot q^{ref}` on the flexible base, Eq. (12):

    .. math::

        \\tau = H_m \\ddot q^{ref} + H_{bm}^T \\dot V_b + D_m \\dot q + c_m,

    with the base acceleration :math:`\\dot V_b` of ``state`` (m/s^2): the measured one,
    or the model's prediction for this :math:`\\ddot q^{ref}`
    (:meth:`RobotState.base_acceleration_of`), with which the arm and base rows of
    Eq. (1) hold together when the model is exact and no external force acts.
    The arm row of Eq. (1) then gives :math:`H_m (\\ddot q - \\ddot q^{ref}) =
    H_{bm}^T (\\dot V_b^{meas} - \\dot V_b)`: exact tracking when the measurement is
    exact, an error set by its delay otherwise.

    Args:
        state: the controller's view of the robot, with the measured base acceleration.
        qdd_ref: reference joint accelerations (n,), rad/s^2.

    Returns:
        Joint torque (n,), N m.
    """
    if state.base_acceleration_gain is None:  # measured: H_m qdd + the bias at qdd = 0
        return state.H_m @ qdd_ref + state.arm_bias_torque
    inertia = state.predicted_arm_inertia  # H_m + H_bm^T G, where the C++ kernel ran
    if inertia is not None:
        return inertia @ qdd_ref + state.arm_bias_torque
    robot = state.robot
    d = robot.D_m_diagonal
    damping = d * state.arm_velocity if d is not None else robot.D_m @ state.arm_velocity
    # [H_bm^T  H_m] are the arm rows of H: one product instead of two
    accel = np.concatenate((state.base_acceleration_of(qdd_ref), qdd_ref))
    return state.H[robot.k:] @ accel + damping + state.c_m
