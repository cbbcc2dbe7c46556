"""The robot at one state (q, v): every quantity the tasks and controllers read.

A :class:`RobotState` runs Pinocchio once (``computeAllTerms`` and the end-tip
frame queries) on its robot's :class:`Workspace` and copies what the controllers need
into its own arrays, so two states of the same robot never interfere and a task reads,
never recomputes. The centre-of-mass terms, which controllers rarely need, are copied
on first use; if another state has been computed in the workspace since, they are
recomputed for this q.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..errors import ModelError

if TYPE_CHECKING:
    from .robot import FlexibleBaseRobot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotState:
    """Split dynamics (Eq. (1)/(11)) and end-tip kinematics at ``(q, v)``.

    Create with :meth:`FlexibleBaseRobot.state`. Units are SI: m, rad, kg, s.
    Block names follow the paper (k base coordinates first, then n arm joints).
    ``q`` and ``v`` are copied, unless ``copy=False`` and both are read-only arrays
    that their owner promises never to change (the simulator's are: each step makes
    new ones); the state keeps them as they are then.

    Attributes:
        q: configuration (nq,), read-only.
        v: generalized velocity (nv,), read-only: ``[V_b, q_dot]``.
        base_acceleration: the base acceleration :math:`\\dot V_b` (k,), m/s^2 or
            rad/s^2, that the tasks and Eq. (12) use: the measured one as given to
            :meth:`FlexibleBaseRobot.state`, or, when that is ``"predicted"``, the part
            :math:`a_0` of the model's prediction
            :math:`\\dot V_b = a_0 + G \\ddot q` that does not depend on the arm's
            acceleration (the base row of Eq. (1) without the unknown external force:
            :math:`a_0 = -H_b^{-1}(C_b + D_b V_b + K_b \\Delta X_b)`).
        base_acceleration_gain: :math:`G = -H_b^{-1} H_{bm}` (k x n, 1/s^2 per rad/s^2)
            for a predicted base acceleration, else None: tasks that see the base
            acceleration add :math:`J_{eb} G` to their rows (the generalized Jacobian
            of a free-floating base).
        H: joint-space inertia matrix (nv x nv), from Pinocchio's CRBA.
        H_b: base inertia :math:`H_b` (k x k), kg or kg m^2.
        H_bm: inertia coupling matrix :math:`H_{bm}` (k x n), Eq. (1); for a
            prismatic base it is the arm mass times its centre-of-mass Jacobian.
        H_m: arm inertia :math:`H_m` (n x n), kg m^2.
        c: nonlinear (Coriolis, centrifugal, gravity) generalized forces (nv,), RNEA.
        c_b: :math:`C_b` (k,), N or N m: base part of ``c``.
        c_m: :math:`c_m` (n,), N m: arm part of ``c``.
        base_deflection: :math:`\\Delta X_b` (k,), m or rad, from the spring's rest.
        base_velocity: :math:`V_b` (k,), m/s or rad/s.
        arm_velocity: :math:`\\dot q` (n,), rad/s.
        end_tip_position: :math:`x_e` (3,), world frame, m.
        end_tip_velocity: :math:`v_e = J_e \\dot q + J_{eb} V_b` (3,), world frame, m/s.
        end_tip_jacobian: :math:`J_e` (3 x n), world-aligned linear Jacobian over the
            arm joints, m/rad: :math:`v_e = J_e \\dot q + J_{eb} V_b`.
        end_tip_base_jacobian: :math:`J_{eb}` (3 x k), the same over the base
            coordinates (the base's velocity seen at the end-tip).
        end_tip_frame_jacobian: the end-tip frame's full Jacobian (6 x nv), linear rows
            (m/rad, m/m) then angular rows (rad/rad), world-aligned, base columns first.
        end_tip_rotation: the end-tip frame's orientation :math:`R_e` (3 x 3), world frame.
        end_tip_angular_drift: :math:`\\dot J_\\omega \\dot q` (3,), rad/s^2: the frame's
            angular acceleration at zero joint acceleration.
        end_tip_drift: :math:`\\dot J \\dot q` (3,), m/s^2: the end-tip's classical
            (not spatial) acceleration when every joint acceleration is zero, so that
            :math:`\\dot v_e = J_e \\ddot q + J_{eb} \\dot V_b + \\dot J \\dot q`.
        arm_com, arm_com_jacobian: the arm's centre of mass (m) and its Jacobian over
            the arm joints (m/rad), read on first use.
    """

    def __init__(self, robot: FlexibleBaseRobot, q: np.ndarray, v: np.ndarray,
                 base_acceleration: np.ndarray | str, *, copy: bool = True) -> None:
        workspace = robot.workspace
        model, data = workspace.model, workspace.data
        k = robot.k
        fid = robot.end_tip_frame_id
        if copy or q.flags.writeable or v.flags.writeable:
            q = q.copy()
            v = v.copy()
            q.flags.writeable = False
            v.flags.writeable = False
        self.robot = robot
        self.q = q
        self.v = v

        predicted = False  # the kernel computed the predicted base acceleration
        kernel = workspace._kernel
        if kernel is False:
            kernel = workspace.kernel(robot)
        if kernel is not None:
            # one C++ call: the same Pinocchio algorithms as below, packed in one vector
            measured = not isinstance(base_acceleration, str)
            # the kernel's prediction uses K_b (q_b - rest); a free flyer's spring is the
            # gradient of its pin.difference (spring_force): predicted in Python below
            predicted = (not measured and base_acceleration == "predicted"
                         and not robot.free_flyer)
            self._packed = packed = kernel.compute_predicted(q, v) if predicted else \
                kernel.compute(q, v, base_acceleration if measured else np.zeros(k))
            s_H, s_c, s_J, s_x, s_velocity, s_drift, s_tip, s_arm = workspace._eager
            nv = robot.nv
            H = packed[s_H].reshape(nv, nv)
            c = packed[s_c]
            J = packed[s_J].reshape(3, nv)  # the linear rows of the frame Jacobian
            self.end_tip_position = packed[s_x]
            self.end_tip_velocity = packed[s_velocity]
            self.end_tip_drift = packed[s_drift]
            if measured or predicted:  # the two bias terms, at the base acceleration used
                self.end_tip_bias_acceleration = packed[s_tip]
                self.arm_bias_torque = packed[s_arm]
        else:
            self._packed = None
            pin.computeAllTerms(model, data, q, v)
            H = data.M.copy()
            c = data.nle.copy()
            workspace.holder = self  # data holds this state's terms until the next state
            J6 = pin.getFrameJacobian(model, data, fid, _LWA)
            self.end_tip_frame_jacobian = J6
            J = J6[:3]
            self.end_tip_velocity = J @ v
            # one frame placement (a copy): half the cost of reading data.oMf from Python
            placement = pin.updateFramePlacement(model, data, fid)
            self.end_tip_position = placement.translation
            self.end_tip_rotation = placement.rotation
            # computeAllTerms runs RNEA with zero joint acceleration, which leaves in
            # data.a the bias accelerations (gravity is kept apart in data.a_gf). The
            # classical (not spatial) frame acceleration is then exactly the drift
            # J_dot q_dot (pinocchio issues 2141 and 2168); tests check it against
            # finite differences.
            drift = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
            self.end_tip_drift = drift.linear
            self.end_tip_angular_drift = drift.angular
        self.H = H
        self.H_bm = H[:k, k:]
        self.H_m = H[k:, k:]
        self.c = c
        self.c_b = c[:k]
        self.c_m = c[k:]
        self.end_tip_jacobian = J[:, k:]
        self.end_tip_base_jacobian = J[:, :k]

        self.base_velocity = v[:k]
        self.arm_velocity = v[k:]
        if isinstance(base_acceleration, str):
            if base_acceleration != "predicted":
                raise ModelError(f"base_acceleration must be an array (measured) or "
                                 f"'predicted', got {base_acceleration!r}")
            if kernel is not None and predicted:  # the prediction below, by the kernel
                at, n = workspace._layout, robot.n
                self.base_acceleration, self.base_acceleration_gain = packed[at["a0"]], \
                    packed[at["G"]].reshape(k, n)
                self.end_tip_generalized_jacobian = packed[at["J_gen"]].reshape(3, n)
                self.predicted_arm_inertia = packed[at["H_gen"]].reshape(n, n)
                return
            # the base row of Eq. (1) with the external force, which the controller
            # cannot know, left out: V_b_dot = a0 + G q_ddot
            load = self.c_b + robot.D_b @ self.base_velocity + (
                self.spring_force if robot.free_flyer
                else robot.K_b @ (q[:k] - robot.base_rest))
            # one Cholesky solve for both, -H_b^-1 [load, H_bm] (LAPACK's dposv, called
            # directly: numpy's solve costs three times as much at this size)
            rhs = np.empty((k, robot.n + 1))
            rhs[:, 0] = load
            rhs[:, 1:] = self.H_bm
            _, sol, info = lapack.dposv(self.H_b, rhs)
            if info != 0:
                sol = np.linalg.solve(self.H_b, rhs)
            self.base_acceleration = -sol[:, 0]
            self.base_acceleration_gain = -sol[:, 1:]
        else:
            assert not isinstance(base_acceleration, str), "a mode string was handled above"
            measured_now: np.ndarray = base_acceleration
            if measured_now.flags.writeable:  # the caller's buffer may change later
                measured_now = measured_now.copy()
                measured_now.flags.writeable = False
            self.base_acceleration = measured_now
            self.base_acceleration_gain = None

    #: C++ kernel, predicted base acceleration (else None): J_e + J_eb G, H_m + H_bm^T G.
    end_tip_generalized_jacobian: np.ndarray | None = None
    predicted_arm_inertia: np.ndarray | None = None

    def base_acceleration_of(self, qdd: np.ndarray) -> np.ndarray:
        """The base acceleration :math:`\\dot V_b` (k,) that the controller assumes when
        the arm accelerates at ``qdd`` (rad/s^2): the measured one, or the model's
        prediction :math:`a_0 + G \\ddot q`."""
        gain = self.base_acceleration_gain
        return self.base_acceleration if gain is None else self.base_acceleration + gain @ qdd

    @cached_property
    def base_acceleration_feedthrough(self) -> float:
        """How strongly a measured base acceleration one control period old feeds
        back on itself through Eq. (12): the spectral radius of
        :math:`(H_b - L)^{-1} L`, :math:`L = H_{bm} H_m^{-1} H_{bm}^T` (dimensionless).

        With :math:`\\tau` from Eq. (12) and the measurement of the previous period,
        the arm row of Eq. (1) gives :math:`\\ddot q = \\ddot q^{ref} + H_m^{-1}
        H_{bm}^T (\\dot V_b^{meas} - \\dot V_b)`, and the base row then
        :math:`(H_b - L)\\dot V_b = -L \\dot V_b^{meas} + \\dots`: the sampled
        recursion diverges when this exceeds 1 (the arm's inertia about the mount
        outweighs the mount's own). 0.22 for the paper robot. An indicator, not an exact
        stability test: it models the torque path of Eq. (12) only, and the measured
        acceleration also enters the end-tip task's drift. (Measured: the Panda on a
        6-DOF mount, 2.49, diverges 14 ms into a run; on x-y-z, 0.39, it completes.)
        """
        L = self.H_bm @ np.linalg.solve(self.H_m, self.H_bm.T)
        return float(np.abs(np.linalg.eigvals(np.linalg.solve(self.H_b - L, L))).max())

    @cached_property
    def end_tip_bias_acceleration(self) -> np.ndarray:
        """:math:`\\dot J \\dot q + J_{eb} \\dot V_b` (3,), m/s^2: the end-tip's
        acceleration when the arm joints do not accelerate, with the base accelerating at
        :attr:`base_acceleration`."""
        return self.end_tip_drift + self.end_tip_base_jacobian @ self.base_acceleration

    @cached_property
    def arm_bias_torque(self) -> np.ndarray:
        """:math:`H_{bm}^T \\dot V_b + D_m \\dot q + c_m` (n,), N m: the torque of
        Eq. (12) at zero arm acceleration, with the base accelerating at
        :attr:`base_acceleration` (Eq. (12) is then
        :math:`\\tau = H_m \\ddot q^{ref} +` this, for a measured base acceleration)."""
        robot = self.robot
        return (self.H_bm.T @ self.base_acceleration + robot.D_m @ self.arm_velocity
                + self.c_m)

    # Blocks most steps do not read: views made on first use.
    @cached_property
    def H_b(self) -> np.ndarray:
        """Base inertia :math:`H_b` (k x k), kg or kg m^2."""
        k = self.robot.k
        return self.H[:k, :k]

    # Set in __init__ on the Python path; read from the C++ kernel's vector otherwise.
    @cached_property
    def end_tip_frame_jacobian(self) -> np.ndarray:
        """The end-tip frame's full Jacobian (6 x nv), world-aligned."""
        return self._packed[self.robot.workspace._layout["J6"]].reshape(6, self.robot.nv)

    @cached_property
    def end_tip_rotation(self) -> np.ndarray:
        """The end-tip frame's orientation :math:`R_e` (3 x 3), world frame."""
        return self._packed[self.robot.workspace._layout["R"]].reshape(3, 3)

    @cached_property
    def end_tip_angular_drift(self) -> np.ndarray:
        """:math:`\\dot J_\\omega \\dot q` (3,), rad/s^2."""
        return self._packed[self.robot.workspace._layout["angular_drift"]]

    @cached_property
    def _com_terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Total centre of mass, arm centre of mass, total CoM Jacobian - read on
        first use (controllers rarely need them): from the C++ kernel's vector, or from
        robot.data if it still holds this state, else recomputed by Pinocchio for q."""
        robot = self.robot
        if self._packed is not None:
            at, nv = robot.workspace._layout, robot.nv
            return (self._packed[at["com"]], self._packed[at["arm_com"]],
                    self._packed[at["Jcom"]].reshape(3, nv))
        workspace = robot.workspace
        model, data = workspace.model, workspace.data
        if workspace.holder is not self:
            pin.jacobianCenterOfMass(model, data, self.q, False)
            workspace.holder = None
        # Pinocchio's subtree centres data.com[j > 0] are expressed in different frames
        # by different algorithms; the total one, data.com[0], is always in the world.
        # So: arm = total minus the base bodies.
        total = data.com[0].copy()
        moment = robot.total_mass * total
        for j in robot.base_joint_ids:
            body = model.inertias[j]
            moment -= body.mass * data.oMi[j].act(body.lever)
        return total, moment / robot.arm_mass, data.Jcom.copy()

    @cached_property
    def joint_positions(self) -> np.ndarray:
        """World positions of the joint origins, base joints first (njoints - 1, 3), m;
        read on first use (recomputed by forward kinematics if another state has been
        computed since)."""
        workspace = self.robot.workspace
        model, data = workspace.model, workspace.data
        if workspace.holder is not self:
            pin.forwardKinematics(model, data, self.q)
            workspace.holder = None
        return np.array([data.oMi[j].translation for j in range(1, model.njoints)])

    @cached_property
    def arm_moment(self) -> np.ndarray:
        """The arm's moment relative to the base along the base directions,
        :math:`X = M_{arm} E (c_{arm} - p_b)` (k,), kg m, for a translational base.

        It obeys :math:`\\ddot X = F_m` (the imposed force, Eq. (3)): reactionless
        motion (:math:`F_m = 0`) from rest keeps it constant.
        """
        r = self.robot
        if r.base_axes is None:
            raise ModelError("the arm's moment needs a translational (prismatic) base")
        return r.arm_mass * (r.base_axes @ self.arm_com - self.q[: r.k] - r.base_frame_offset)

    @property
    def arm_moment_rate(self) -> np.ndarray:
        """:math:`\\dot X = H_{bm} \\dot q` (k,), kg m/s: the arm's momentum relative to
        the base, which reactionless motion cannot change."""
        if self.robot.base_axes is None:
            raise ModelError("the arm's moment needs a translational (prismatic) base")
        return self.H_bm @ self.arm_velocity

    @property
    def arm_com(self) -> np.ndarray:
        """Centre of mass of the arm (every body outside the base), world frame, m."""
        return self._com_terms[1]

    # Pure numpy on the copies above: computed on first use, then kept.
    @cached_property
    def arm_com_jacobian(self) -> np.ndarray:
        """Jacobian of the arm's centre of mass over the arm joints (3 x n), m/rad.

        Base bodies do not move with the arm joints, so over those columns
        :math:`M J_{com} = M_{arm} J_{com,arm}` (M: total mass, from Pinocchio).
        """
        r = self.robot
        return self._com_terms[2][:, r.k:] * (r.total_mass / r.arm_mass)

    @cached_property
    def inertia_coupling(self) -> np.ndarray:
        """The inertia coupling matrix :math:`H_{bm}` (k x n), Eq. (1); alias of ``H_bm``."""
        return self.H_bm

    @cached_property
    def base_deflection(self) -> np.ndarray:
        """:math:`\\Delta X_b` (k,), m or rad: base position minus the spring's rest (for a
        free-flyer base, the twist in the base frame that moves the rest pose to the
        base's pose, ``pin.difference``: m, then rad)."""
        r = self.robot
        if r.free_flyer:
            return pin.difference(r.model, r.q_rest, self.q)[: r.k]
        return self.q[: r.k] - r.base_rest

    @cached_property
    def spring_force(self) -> np.ndarray:
        """:math:`K_b \\Delta X_b` (k,), N or N m: the base spring's generalized force (for
        a free-flyer base the gradient of :math:`\\tfrac12 \\Delta X_b^T K_b \\Delta X_b`,
        :math:`J_d^T K_b \\Delta X_b` with :math:`J_d` = ``pin.dDifference``, as the plant
        applies it)."""
        r = self.robot
        if r.free_flyer and not r.K_b.any():
            return np.zeros(r.k)
        if r.free_flyer:
            J = pin.dDifference(r.model, r.q_rest, self.q, pin.ArgumentPosition.ARG1)
            return J[: r.k, : r.k].T @ (r.K_b @ self.base_deflection)
        return r.K_b @ self.base_deflection

    @cached_property
    def base_damping_force(self) -> np.ndarray:
        """:math:`D_b V_b` (k,), N or N m."""
        return self.robot.D_b @ self.base_velocity

    @cached_property
    def joint_damping_torque(self) -> np.ndarray:
        """:math:`D_m \\dot q` (n,), N m."""
        return self.robot.D_m @ self.arm_velocity

    @cached_property
    def kinetic_energy(self) -> float:
        """:math:`\\tfrac12 v^T H v`, J."""
        return 0.5 * float(self.v @ self.H @ self.v)

    @cached_property
    def potential_energy(self) -> float:
        """Gravity potential energy :math:`-M g^T c`, J (zero reference at the origin)."""
        r = self.robot
        return -r.total_mass * float(r.model.gravity.linear @ self._com_terms[0])

    @cached_property
    def spring_energy(self) -> float:
        """:math:`\\tfrac12 \\Delta X_b^T K_b \\Delta X_b`, J."""
        d = self.base_deflection
        return 0.5 * float(d @ self.robot.K_b @ d)

    @cached_property
    def total_energy(self) -> float:
        """Kinetic + spring + gravity potential energy, J."""
        return self.kinetic_energy + self.spring_energy + self.potential_energy

    @cached_property
    def base_momentum(self) -> np.ndarray:
        """Generalized momentum of the base coordinates :math:`H_b V_b + H_{bm}\\dot q`
        (k,), N s or N m s. Conserved when no spring, damper or force acts on the base."""
        return self.H[: self.robot.k] @ self.v

    def __repr__(self) -> str:
        return (f"RobotState(q={np.array2string(self.q, precision=4)}, "
                f"v={np.array2string(self.v, precision=4)})")
