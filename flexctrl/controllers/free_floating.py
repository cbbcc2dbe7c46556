"""Controllers of free-floating robots (issue 17): end-tip motion through the
generalized Jacobian, reactionless manipulation, Singularity-Consistent path following
through a dynamic singularity of :math:`J^*`, and the fixed-base baseline.

All of them see the free-floating dynamics the way the base row of Eq. (1) predicts it
without external force (``base_acceleration="predicted"``): the base accelerates as
:math:`\\dot V_b = a_0 + G \\ddot q` with :math:`G = -H_b^{-1} H_{bm}` and
:math:`a_0 = -H_b^{-1} C_b` (:attr:`RobotState.base_acceleration_gain`,
:attr:`RobotState.base_acceleration`), so the end-tip accelerates as

.. math::

    \\dot v_e = J^* \\ddot q + \\dot J \\dot q + J_{eb} a_0, \\qquad
    J^* = J_e + J_{eb} G \\ \\text{(the generalized Jacobian)},

and the arm row of Eq. (1) gives the torque of a joint acceleration,

.. math::

    \\tau = H^* \\ddot q + H_{bm}^T a_0 + c_m + D_m \\dot q, \\qquad
    H^* = H_m - H_{bm}^T H_b^{-1} H_{bm}.

The end-tip follows a straight line (a quintic time law, :class:`StraightLine`) with a
PD reference :math:`\\dot v_e^{ref} = \\ddot x_d + K_v (\\dot x_d - v_e) + K_p (x_d - x_e)`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError, ModelError
from ..model.state import RobotState
from ..sim import signals
from ..solvers.beta import SignedClamp
from .base import Controller, ControlOutput

#: Logged signals (names in the trajectory; flexctrl.signals describes them).
ATTITUDE = signals.BASE_ATTITUDE_ERROR  # rotation vector of the base from its start, rad
TIP_ERROR = signals.END_TIP_ERROR      # x_d - x_e, m (3,)
SINGULARITY = signals.DYNAMIC_SINGULARITY_INDEX  # see each controller
BETA = signals.BETA                    # the SC scalar


class StraightLine:
    """A straight end-tip path from ``start`` by ``displacement`` (m) in ``duration`` (s)
    along a quintic time law (rest to rest); ``start=None``: the end-tip position when
    the controller first runs."""

    def __init__(self, displacement: ArrayLike, duration: float,
                 start: ArrayLike | None = None) -> None:
        self.displacement = _checks.vector(displacement, 3, "displacement")
        self.duration = _checks.positive(duration, "duration")
        self.start = None if start is None else _checks.vector(start, 3, "start")

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Position (m), velocity (m/s), acceleration (m/s^2) and path parameter s."""
        T = self.duration
        s = min(max(t / T, 0.0), 1.0)
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if s < 1.0 else 0.0
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if s < 1.0 else 0.0
        d = self.displacement
        if self.start is None:
            raise InputError("the straight line has no start yet: it is taken at the "
                             "controller's first state")
        return self.start + p * d, dp * d, ddp * d, p


class FreeFloatingController(Controller):
    """Shared parts: the free-floating model of the base, the torque of a joint
    acceleration, the straight-line reference, the base attitude and a joint posture
    held in the task's null space.

    Args:
        robot: a robot with a free-flyer base (:mod:`flexctrl.model.free_floating`).
        displacement: the end-tip's straight path, m (3,), world frame.
        duration: its time, s.
        K_p, K_v: end-tip PD gains, 1/s^2 and 1/s.
        posture_gains: (K_p, K_v) of the joint posture (the start's) in the null space
            of the tasks, 1/s^2 and 1/s.
    """

    def __init__(self, robot, displacement: ArrayLike = (0.0, 0.3, 0.0),
                 duration: float = 5.0, *, K_p: float = 100.0, K_v: float = 20.0,
                 posture_gains: tuple[float, float] = (4.0, 4.0)) -> None:
        super().__init__(robot, base_acceleration="predicted")
        if not robot.free_flyer:
            raise ModelError(f"{type(self).__name__} needs a free-flyer base; "
                             f"{robot.name!r} has {list(robot.base_joint_names)}")
        self.path = StraightLine(displacement, duration)
        self.K_p = _checks.nonnegative(K_p, "K_p")
        self.K_v = _checks.nonnegative(K_v, "K_v")
        self.posture_gains = tuple(_checks.nonnegative(g, "posture gain")
                                   for g in posture_gains)
        self._start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget the last run; with ``state0``, take the start (the end-tip, the base
        attitude and the posture to hold) from it now."""
        super().reset(state0)
        self._start = None
        if state0 is not None:
            self._begin(state0)

    # --------------------------------------------------------------- pieces
    def _begin(self, state: RobotState) -> None:
        if self._start is None:
            r = self.robot
            self._start = (state.end_tip_position.copy(), _base_rotation(state.q).copy(),
                           state.q[r.base_nq:].copy())
            if self.path.start is None:
                self.path = StraightLine(self.path.displacement, self.path.duration,
                                         state.end_tip_position)

    @property
    def origin(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the run holds from its start: the end-tip position (m), the base
        rotation and the arm's joints (rad)."""
        if self._start is None:
            raise InputError(f"{type(self).__name__} has not started: reset(state0) or "
                             "step it first")
        return self._start

    def attitude_error(self, state: RobotState) -> np.ndarray:
        """The base's rotation since the start, as a rotation vector in the base frame
        (rad): :math:`\\log(R_0^T R_b)`."""
        return pin.log3(self.origin[1].T @ _base_rotation(state.q))

    def tip_reference(self, t: float, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """The end-tip acceleration reference (3,), m/s^2, and the position error, m."""
        x_d, v_d, a_d, _ = self.path.at(t)
        err = x_d - state.end_tip_position
        return a_d + self.K_v * (v_d - state.end_tip_velocity) + self.K_p * err, err

    def posture(self, state: RobotState) -> np.ndarray:
        """The posture's joint acceleration, rad/s^2: PD to the start's joints."""
        kp, kv = self.posture_gains
        r = self.robot
        return kp * (self.origin[2] - state.q[r.base_nq:]) - kv * state.arm_velocity

    def torque(self, state: RobotState, qdd: np.ndarray) -> np.ndarray:
        """:math:`\\tau = H^* \\ddot q + H_{bm}^T a_0 + c_m + D_m \\dot q`, N m."""
        G = state.base_acceleration_gain
        return ((state.H_m + state.H_bm.T @ G) @ qdd + state.H_bm.T @ state.base_acceleration
                + state.c_m + self.robot.D_m @ state.arm_velocity)

    @staticmethod
    def generalized_jacobian(state: RobotState) -> np.ndarray:
        """:math:`J^* = J_e + J_{eb} G` (3 x n), m/rad."""
        return state.end_tip_jacobian + state.end_tip_base_jacobian @ state.base_acceleration_gain

    def describe(self) -> dict:
        return {**super().describe(), "displacement": self.path.displacement.tolist(),
                "duration": self.path.duration, "K_p": self.K_p, "K_v": self.K_v,
                "posture_gains": list(self.posture_gains)}


def _base_rotation(q: np.ndarray) -> np.ndarray:
    """The base's rotation matrix from a free-flyer configuration (quaternion x y z w)."""
    return pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()


def _pinv_solve(A: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm solution of ``A x = r`` and the projector onto null(A)."""
    P = np.linalg.pinv(A)
    return P @ r, np.eye(A.shape[1]) - P @ A


class GeneralizedJacobianControl(FreeFloatingController):
    """End-tip motion control of a free-floating robot through the generalized Jacobian
    (the base left free): :math:`\\ddot q = J^{*+}(\\dot v_e^{ref} - \\dot J\\dot q -
    J_{eb} a_0) + (I - J^{*+} J^*)\\,\\ddot q_{posture}`.

    Logs the end-tip error, the base attitude change and the dynamic manipulability
    :math:`\\sqrt{\\det J^* J^{*T}}`.
    """

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        self._begin(state)
        J = self.generalized_jacobian(state)
        ref, err = self.tip_reference(t, state)
        qdd, N = _pinv_solve(J, ref - state.end_tip_bias_acceleration)
        qdd = qdd + N @ self.posture(state)
        return ControlOutput(self.torque(state, qdd), {
            TIP_ERROR: err, ATTITUDE: self.attitude_error(state),
            SINGULARITY: float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))})


class FixedBaseJacobianControl(FreeFloatingController):
    """The baseline that ignores the base: the fixed-base Jacobian :math:`J_e` and the
    fixed-base arm dynamics, :math:`\\ddot q = J_e^+(\\dot v_e^{ref} - \\dot J \\dot q) +
    (I - J_e^+ J_e)\\,\\ddot q_{posture}`, :math:`\\tau = H_m \\ddot q + c_m + D_m \\dot q`,
    with the end-tip measured in the world (the base's motion is a disturbance to it)."""

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        self._begin(state)
        J = state.end_tip_jacobian
        ref, err = self.tip_reference(t, state)
        qdd, N = _pinv_solve(J, ref - state.end_tip_drift)
        qdd = qdd + N @ self.posture(state)
        tau = state.H_m @ qdd + state.c_m + self.robot.D_m @ state.arm_velocity
        return ControlOutput(tau, {TIP_ERROR: err, ATTITUDE: self.attitude_error(state)})


class ReactionlessControl(FreeFloatingController):
    """Reactionless manipulation of a free-floating robot (the free-floating RLVS): the
    end-tip task in the reaction null space of the base's angular momentum, so that the
    base attitude is not disturbed.

    Priority 1, the base's angular acceleration (the angular rows of
    :math:`\\dot V_b = a_0 + G \\ddot q`) held at
    :math:`\\dot\\omega_b^{ref} = -K_\\omega \\omega_b - K_\\theta \\theta_b` (the base's
    rotation vector since the start: at zero momentum :math:`\\omega_b = G_\\omega \\dot q`,
    so arm motion in :math:`\\ker G_\\omega` - the reaction null space
    :func:`flexctrl.model.free_floating.reaction_null_space` - leaves the attitude alone, and
    the small PD removes what the held torque of a period lets through); priority 2 the
    end-tip rows :math:`J^*` in its null space; priority 3 the posture.

    Args:
        attitude_gains: :math:`(K_\\theta, K_\\omega)`, 1/s^2 and 1/s.
        robot, displacement, duration, kwargs: as for :class:`FreeFloatingController`.
    """

    def __init__(self, robot, displacement: ArrayLike = (0.0, 0.3, 0.0),
                 duration: float = 5.0, *, attitude_gains: tuple[float, float] = (100.0, 20.0),
                 **kwargs) -> None:
        super().__init__(robot, displacement, duration, **kwargs)
        self.attitude_gains = tuple(_checks.nonnegative(g, "attitude gain")
                                    for g in attitude_gains)

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        self._begin(state)
        G = state.base_acceleration_gain
        theta = self.attitude_error(state)
        k_theta, k_omega = self.attitude_gains
        omega_ref = -k_omega * state.base_velocity[3:] - k_theta * theta
        A1 = G[3:]
        qdd, N1 = _pinv_solve(A1, omega_ref - state.base_acceleration[3:])
        J = self.generalized_jacobian(state)
        ref, err = self.tip_reference(t, state)
        JN = J @ N1
        P = np.linalg.pinv(JN)
        qdd = qdd + P @ (ref - state.end_tip_bias_acceleration - J @ qdd)
        N2 = N1 @ (np.eye(self.robot.n) - P @ JN)
        qdd = qdd + N2 @ self.posture(state)
        return ControlOutput(self.torque(state, qdd), {
            TIP_ERROR: err, ATTITUDE: theta,
            SINGULARITY: float(np.sqrt(max(np.linalg.det(JN @ JN.T), 0.0)))})

    def describe(self) -> dict:
        return {**super().describe(), "attitude_gains": list(self.attitude_gains)}


class SingularityConsistentPathControl(FreeFloatingController):
    """Path following through a dynamic singularity of :math:`J^*` with the
    Singularity-Consistent method, as the paper does for its compliant base.

    The end-tip position task uses three arm joints (``joints``), the others hold their
    start (:math:`\\ddot q_h = K_p^h (q_h^0 - q_h) - K_v^h \\dot q_h`). With the square
    :math:`A = J^*_{active}` and :math:`r = \\dot v_e^{ref} - \\dot J\\dot q - J_{eb} a_0 -
    J^*_{held} \\ddot q_h`:

    * ``method="sc"``: :math:`\\ddot q_{active} = \\beta\\, \\mathrm{adj}(A)\\, r` with the
      signed clamp :math:`\\beta = 1/\\det A` away from the singularity and
      :math:`\\pm\\beta_{max}` near it (:class:`~flexctrl.solvers.SignedClamp`): the joint
      accelerations stay bounded; near the singularity the end-tip's reference is scaled
      by :math:`\\beta \\det A \\in [0, 1]`, so the motion along the path slows and the
      time law is caught up after it;
    * ``method="exact"``: :math:`\\ddot q_{active} = A^{-1} r`, which diverges there.

    Logs :math:`\\det J^*_{active}` (m^3/rad^3), :math:`\\beta` and the errors.

    Args:
        joints: the three active arm joints (0-based).
        beta_max: the SC clamp, in units of 1/det A (rad^3/m^3).
        hold_gains: (K_p, K_v) of the held joints, 1/s^2 and 1/s.
    """

    def __init__(self, robot, displacement: ArrayLike, duration: float, *,
                 joints: tuple[int, int, int] = (0, 1, 3), method: str = "sc",
                 beta_max: float = 1e3, hold_gains: tuple[float, float] = (400.0, 40.0),
                 **kwargs) -> None:
        super().__init__(robot, displacement, duration, **kwargs)
        chosen = tuple(int(j) for j in joints)
        if len(chosen) != 3 or len(set(chosen)) != 3 or not all(
                0 <= j < robot.n for j in chosen):
            raise InputError(f"joints must be three distinct arm joints in 0..{robot.n - 1}, "
                             f"got {chosen}")
        if method not in ("sc", "exact"):
            raise InputError(f"method must be 'sc' or 'exact', got {method!r}")
        self.joints = chosen
        self.held = tuple(j for j in range(robot.n) if j not in chosen)
        self.method = method
        self.clamp = SignedClamp(beta_max)
        self.hold_gains = tuple(_checks.nonnegative(g, "hold gain") for g in hold_gains)

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        self._begin(state)
        r = self.robot
        act, held = list(self.joints), list(self.held)
        kp, kv = self.hold_gains
        q = state.q[r.base_nq:]
        qdd = np.zeros(r.n)
        qdd[held] = kp * (self.origin[2][held] - q[held]) - kv * state.arm_velocity[held]
        J = self.generalized_jacobian(state)
        ref, err = self.tip_reference(t, state)
        rhs = ref - state.end_tip_bias_acceleration - J[:, held] @ qdd[held]
        A = J[:, act]
        det = float(np.linalg.det(A))
        if self.method == "sc":
            beta, _ = self.clamp(det)
            qdd[act] = beta * (_adjugate3(A) @ rhs)
        else:
            beta = 1.0 / det if det != 0.0 else np.inf
            qdd[act] = np.linalg.solve(A, rhs)
        return ControlOutput(self.torque(state, qdd), {
            TIP_ERROR: err, ATTITUDE: self.attitude_error(state), SINGULARITY: det,
            BETA: float(beta)})

    def describe(self) -> dict:
        return {**super().describe(), "joints": list(self.joints), "method": self.method,
                "beta_max": self.clamp.beta_max, "hold_gains": list(self.hold_gains)}


def _adjugate3(A: np.ndarray) -> np.ndarray:
    """The adjugate of a 3 x 3 matrix, adj(A) = det(A) A^-1, from cross products."""
    a, b, c = A[:, 0], A[:, 1], A[:, 2]
    return np.array([np.cross(b, c), np.cross(c, a), np.cross(a, b)])
