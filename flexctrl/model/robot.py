"""A manipulator on a flexible (compliant) base, as a Pinocchio model split in two.

The first ``k`` velocity coordinates of the model belong to the flexible base
(the spring-damper that holds it to the ground), the remaining ``n`` to the arm,
as in Eq. (1) of Hara, Sato and Kanamiya:

.. math::

    \\begin{bmatrix} H_b & H_{bm} \\\\ H_{bm}^T & H_m \\end{bmatrix}
    \\begin{bmatrix} \\dot V_b \\\\ \\ddot q \\end{bmatrix}
    + \\begin{bmatrix} C_b \\\\ c_m \\end{bmatrix}
    + \\begin{bmatrix} D_b V_b \\\\ D_m \\dot q \\end{bmatrix}
    + \\begin{bmatrix} K_b \\Delta X_b \\\\ 0 \\end{bmatrix}
    = \\begin{bmatrix} F_{ext} \\\\ \\tau \\end{bmatrix}.

Pinocchio supplies the inertia matrix and the nonlinear terms; URDF has no field
for the base spring and Pinocchio applies no damping, so :class:`FlexibleBaseRobot`
keeps ``K_b``, ``D_b`` and ``D_m`` and the simulator applies them. Building one from
a URDF is :mod:`flexctrl.model.loaders`, mounting a fixed-base arm on a compliant base
:mod:`flexctrl.model.mounting`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import ModelError
from .checks import check_body_inertias, check_joint_space_inertia, frame_id
from .coordinates import arm_configuration
from .state import RobotState
from .statics import (  # noqa: F401 - their old home
    RK4_SAFETY_FACTOR,
    RK4_STABILITY_LIMIT,
    FastestMode,
    fastest_mode,
    static_equilibrium,
)
from .workspace import Workspace


class FlexibleBaseRobot:
    """A Pinocchio model whose first ``k`` velocity coordinates are a compliant base.

    Build one with :func:`~flexctrl.paper.paper_robot`, :func:`load_robot` or
    :func:`mount_on_compliant_base`; this constructor takes a ready model.

    Args:
        model: Pinocchio model. The base joints must be the root of the kinematic
            tree (velocity indices ``0 .. k-1``) and have ``nq == nv``.
        base_joints: names of the base joints, root first.
        base_stiffness: ``K_b`` (k x k, or a scalar / k-vector for a diagonal),
            N/m or N m/rad. Positive semi-definite.
        base_damping: ``D_b`` (k x k), N s/m or N m s/rad. Defaults to the
            ``<dynamics damping>`` of the base joints (``model.damping``).
        joint_damping: ``D_m`` (n x n), N m s/rad (N s/m for prismatic arm joints).
            Defaults to the ``<dynamics damping>`` of the arm joints.
        base_rest: base position at which the spring is relaxed, k-vector, m or rad.
        end_tip_frame: name of the frame whose position the end-tip tasks control.
        visual_model: optional Pinocchio visual geometry model, for viewers.
        collision_model: optional Pinocchio collision geometry model.
        name: a human-readable name.
        source: where the model came from (a URDF path), for reports.
        spec: how to build this robot again (see :func:`flexctrl.loaders.robot_from_spec`),
            a JSON-serializable mapping; the loaders fill it in, and saved runs carry it
            so that viewers and plots rebuild the robot that was simulated.

    Attributes:
        model: the Pinocchio model (treat as read-only).
        data: the Pinocchio data that :meth:`state` computes into.
        k: number of base velocity coordinates.
        n: number of arm velocity coordinates.
        K_b, D_b, D_m: base stiffness, base damping and joint damping matrices.
        effort_limits: the arm's joint effort limits from the URDF (n,), N m (N for a
            prismatic arm joint); ``inf`` where the URDF gives none. Applied only when a
            simulation asks for it (``simulate(..., torque_limits="urdf")``).
        stiffness_matrix, damping_matrix: the same, as nv x nv block-diagonal matrices
            acting on the full velocity vector (base block first).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        base_joints: Sequence[str],
        base_stiffness: ArrayLike,
        end_tip_frame: str,
        base_damping: ArrayLike | None = None,
        joint_damping: ArrayLike | None = None,
        base_rest: ArrayLike | None = None,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        name: str | None = None,
        source: str | None = None,
        spec: dict | None = None,
    ) -> None:
        self.model = model
        #: the Pinocchio data the robot's states are computed in (see RobotState)
        self.workspace = Workspace(model)
        self._aux_data = model.createData()  # for occasional queries (statics)
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.name = name or model.name or "robot"
        self.source = source
        self.spec = dict(spec) if spec is not None else None

        base_joints = _checks.names(base_joints, "base_joints")
        if not base_joints:
            raise ModelError("a flexible-base robot needs at least one base joint")
        joint_names = list(model.names)
        ids = []
        for jn in base_joints:
            if jn not in joint_names:
                raise ModelError(f"base joint {jn!r} is not in the model; its joints are "
                                 f"{joint_names[1:]}")
            ids.append(joint_names.index(jn))
        k = 0
        for jid in ids:
            jm = model.joints[jid]
            if jm.idx_v != k:
                raise ModelError(
                    f"base joint {model.names[jid]!r} has velocity index {jm.idx_v}, expected {k}: "
                    "the base joints must be the root of the tree, listed root first")
            if jm.nq != jm.nv and not (jm.shortname() == "JointModelFreeFlyer"
                                       and len(base_joints) == 1):
                raise ModelError(
                    f"base joint {model.names[jid]!r} has nq={jm.nq} != nv={jm.nv}; a base "
                    "deflection must be a plain difference of coordinates (use prismatic or "
                    "revolute base joints, or a single free-flyer joint)")
            k += jm.nv
        if k >= model.nv:
            raise ModelError(f"the base takes all {model.nv} velocity coordinates: no arm is left")
        self.base_joint_ids: tuple[int, ...] = tuple(ids)
        self.base_joint_names: tuple[str, ...] = base_joints
        self.arm_joint_ids: tuple[int, ...] = tuple(
            j for j in range(1, model.njoints) if j not in ids)
        self.arm_joint_names: tuple[str, ...] = tuple(model.names[j] for j in self.arm_joint_ids)
        self.k: int = k
        #: whether the base is one Pinocchio JointModelFreeFlyer (nq = 7, nv = 6: the
        #: base pose as position and quaternion (x, y, z, w), its twist in the base
        #: frame); see :mod:`flexctrl.model.free_floating`
        self.free_flyer: bool = (len(ids) == 1
                                 and model.joints[ids[0]].shortname() == "JointModelFreeFlyer")
        #: number of base configuration coordinates (k, or 7 for a free-flyer base)
        self.base_nq: int = sum(model.joints[j].nq for j in ids)
        #: a name for each base velocity coordinate (k): the base joints' names, or for a
        #: free flyer its name with _x, _y, _z, _rx, _ry, _rz (base-frame twist)
        self.base_coordinate_names: tuple[str, ...] = (
            tuple(f"{base_joints[0]}_{c}" for c in ("x", "y", "z", "rx", "ry", "rz"))
            if self.free_flyer else base_joints)
        self.n: int = model.nv - k
        self.nq: int = model.nq
        self.nv: int = model.nv
        self.is_euclidean: bool = model.nq == model.nv

        if not isinstance(end_tip_frame, str) or not model.existFrame(end_tip_frame):
            frames = [f.name for f in model.frames]
            raise ModelError(f"end-tip frame {end_tip_frame!r} is not in the model; "
                             f"its frames are {frames}")
        self.end_tip_frame: str = end_tip_frame
        self.end_tip_frame_id: int = frame_id(model, end_tip_frame)
        if model.frames[self.end_tip_frame_id].parentJoint not in self.arm_joint_ids:
            arm_frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY
                          and f.parentJoint in self.arm_joint_ids]
            raise ModelError(f"end-tip frame {end_tip_frame!r} is not moved by an arm joint "
                             "(it is the world, or a frame of the base or of a link fixed to "
                             f"it); choose a frame of the arm: {arm_frames}")
        #: arm joints stored by Pinocchio as (cos, sin) (continuous joints: nq = 2, nv = 1)
        self.continuous_joint_names: tuple[str, ...] = tuple(
            model.names[j] for j in self.arm_joint_ids
            if model.joints[j].nq == 2 and model.joints[j].nv == 1)

        k, n = self.k, self.n
        self.K_b = _checks.positive_semidefinite(base_stiffness, k, "base stiffness K_b")
        self.D_b = _checks.positive_semidefinite(
            model.damping[:k] if base_damping is None else base_damping, k, "base damping D_b")
        self.D_m = _checks.positive_semidefinite(
            model.damping[k:] if joint_damping is None else joint_damping, n,
            "joint damping D_m")
        limits = np.asarray(model.effortLimit[k:], dtype=float).copy()
        limits[~(limits > 0.0)] = np.inf  # URDFs write 0 (or nothing) for "no limit"
        self.effort_limits: np.ndarray = limits
        self.base_rest = _checks.vector(
            np.zeros(k) if base_rest is None else base_rest, k, "base rest position")

        self.stiffness_matrix = np.zeros((self.nv, self.nv))
        self.stiffness_matrix[:k, :k] = self.K_b
        self.damping_matrix = np.zeros((self.nv, self.nv))
        self.damping_matrix[:k, :k] = self.D_b
        self.damping_matrix[k:, k:] = self.D_m
        #: D_m as a vector when it is diagonal (the usual case), else None
        self.D_m_diagonal = _checks.diagonal_or_none(self.D_m)
        #: configuration at which every spring is relaxed (arm at Pinocchio's neutral)
        self.q_rest = pin.neutral(model)
        if self.free_flyer:  # the rest pose: the identity moved by base_rest (base frame)
            self.q_rest = pin.integrate(model, self.q_rest,
                                        np.concatenate([self.base_rest, np.zeros(n)]))
        else:
            self.q_rest[:k] = self.base_rest
        #: whether the base is a free flyer with no spring and no damper (a space robot)
        self.free_floating: bool = (self.free_flyer and not self.K_b.any()
                                    and not self.D_b.any())

        # Arm = every body outside the base: the subtrees hanging from the base.
        self.arm_root_ids: tuple[int, ...] = tuple(
            j for j in self.arm_joint_ids if model.parents[j] in ids)
        data = self._aux_data
        check_body_inertias(model)
        pin.computeAllTerms(model, data, self.q_rest, np.zeros(self.nv))
        self.total_mass: float = float(data.mass[0])
        #: kg: what the arm's joints move
        self.arm_mass: float = float(sum(data.mass[j] for j in self.arm_root_ids))
        #: kg: what moves with the base coordinates alone - the base body and the arm's
        #: links fixed to it (its root link), so more than a mount's ``base_mass``
        self.base_mass: float = self.total_mass - self.arm_mass
        if self.arm_mass <= 0.0:
            raise ModelError("the arm has no mass: nothing to react against the base")
        check_joint_space_inertia(model, data.M, "the rest configuration")
        # A purely translational base (prismatic joints along fixed orthonormal world
        # directions E) makes H_bm q_dot integrable: the arm's moment relative to the
        # base, X = M_arm E (c_arm - p_base), with X_dot = H_bm q_dot.
        J = pin.getJointJacobian(model, data, ids[-1], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        E = J[:3, :k].T
        translational = (np.abs(J[3:, :k]).max() < 1e-12
                         and np.allclose(E @ E.T, np.eye(k), atol=1e-12)
                         and all(model.joints[j].shortname().startswith("JointModelP")
                                 for j in ids))
        #: world directions of a translational base (k x 3), else None
        self.base_axes: np.ndarray | None = E.copy() if translational else None
        #: for a translational base, the base frame's world position along the base
        #: axes minus the base coordinates, E p_b - q_b (k,), m: a constant; else None
        self.base_frame_offset: np.ndarray | None = (
            E @ data.oMi[ids[-1]].translation - self.base_rest if translational else None)

    @property
    def _q_name(self) -> str:
        """How errors name a configuration: its parts, so that a shape says what it is."""
        return (f"q (configuration: {self.base_nq} base + {self.nq - self.base_nq} arm "
                "coordinates)")

    @property
    def data(self) -> pin.Data:
        """The Pinocchio data of :attr:`workspace`: the terms of the last state computed
        by Pinocchio's Python calls (without the C++ core), or of the last occasional
        query (:attr:`RobotState.joint_positions`); a state's own arrays are its copies."""
        return self.workspace.data

    def state(self, q: ArrayLike, v: ArrayLike | None = None,
              base_acceleration: ArrayLike | str | None = None) -> RobotState:
        """The split dynamics and kinematics at ``(q, v)``, computed once.

        Args:
            q: configuration, shape (nq,): base coordinates first, then the arm (m, rad).
            v: generalized velocity, shape (nv,) (m/s, rad/s); zero if omitted.
            base_acceleration: the measured base acceleration :math:`\\dot V_b`,
                shape (k,) (m/s^2, rad/s^2), which controllers use in Eq. (6) and
                (12); zero if omitted; ``"predicted"`` for the model's prediction from
                the base row of Eq. (1) (see :attr:`RobotState.base_acceleration_gain`).

        Returns:
            A :class:`flexctrl.state.RobotState`.
        """
        q = _checks.vector(q, self.nq, self._q_name, copy=False)
        v = (np.zeros(self.nv) if v is None
             else _checks.vector(v, self.nv, "v (velocity)", copy=False))
        a: np.ndarray | str
        if isinstance(base_acceleration, str):
            a = base_acceleration  # "predicted": checked by RobotState
        else:
            a = (np.zeros(self.k) if base_acceleration is None
                 else _checks.vector(base_acceleration, self.k, "base_acceleration"))
        return RobotState(self, q, v, a)

    def check_configuration(self, q: ArrayLike) -> np.ndarray:
        """``q`` as a finite (nq,) array (a copy), or an :class:`InputError` naming
        the problem."""
        return _checks.vector(q, self.nq, self._q_name)

    def arm_configuration(self, arm: ArrayLike) -> np.ndarray:
        """The arm's Pinocchio coordinates (nq - k,) from its joint positions: one value
        per joint (n,; a continuous joint's angle in rad, converted to Pinocchio's
        ``(cos, sin)``) or Pinocchio's coordinates (nq - k,); see
        :func:`flexctrl.model.coordinates.arm_configuration`.

        Raises:
            InputError: another length (naming the continuous joints and both accepted
                lengths), a non-finite value, or a ``(cos, sin)`` pair off the unit circle.
        """
        return arm_configuration(self, arm)

    def configuration(self, arm: ArrayLike, base: ArrayLike | None = None) -> np.ndarray:
        """A full configuration from arm joint positions and a base deflection.

        Args:
            arm: arm joint positions, rad or m: one per joint, shape (n,) (a continuous
                joint's angle), or Pinocchio's coordinates, shape (nq - k,) (see
                :meth:`arm_configuration`).
            base: base deflection from its rest position, shape (k,), m or rad; zero
                if omitted.
        """
        arm = self.arm_configuration(arm)
        base = np.zeros(self.k) if base is None else _checks.vector(base, self.k, "base deflection")
        if self.free_flyer:  # the rest pose moved by the twist ``base`` (base frame)
            return np.concatenate([pin.integrate(self.model, self.q_rest,
                                                 np.concatenate([base, np.zeros(self.n)])
                                                 )[:self.base_nq], arm])
        return np.concatenate([self.base_rest + base, arm])

    def static_base_load(self, q: ArrayLike) -> np.ndarray:
        """The generalized gravity force on the base coordinates at rest,
        :math:`C_b(q, 0)` (k,), N or N m: the imposed force :math:`F_m` of Eq. (3)
        when the arm holds still at ``q``. Zero for the paper's horizontal robot."""
        q = self.check_configuration(q)
        return pin.computeGeneralizedGravity(self.model, self._aux_data, q)[: self.k].copy()

    def _base_unit(self, i: int, per: str = "m") -> str:
        """The unit of base coordinate ``i``'s stiffness (``per="m"``) or position."""
        prismatic = (i < 3 if self.free_flyer else  # a free flyer: linear, then angular
                     self.model.joints[self.base_joint_ids[i]].shortname().startswith(
                         "JointModelP"))
        if per == "m":
            return "N/m" if prismatic else "N m/rad"
        return "m" if prismatic else "rad"

    def size(self, q: ArrayLike | None = None) -> float:
        """The robot's size at ``q`` (its rest if omitted), m: the largest distance from
        the base body to the origin of any frame of the arm."""
        q = self.q_rest if q is None else self.check_configuration(q)
        data = self._aux_data
        pin.framesForwardKinematics(self.model, data, q)
        origin = data.oMi[self.base_joint_ids[-1]].translation
        arm = set(self.arm_joint_ids)
        return float(max([float(np.linalg.norm(data.oMf[i].translation - origin))
                          for i, f in enumerate(self.model.frames) if f.parentJoint in arm]
                         or [0.0]))

    def equilibrium(self, arm_q: ArrayLike, *, tolerance: float = 1e-12,
                    max_iterations: int = 50, allow_unstable: bool = False,
                    max_sag: float | None = None) -> np.ndarray:
        """The configuration at static equilibrium under gravity for the arm posture
        ``arm_q`` (n,) or (nq - k,), rad or m: the base deflected until its springs carry
        the static load, refused where they cannot hold it (unstable, beyond the base
        joints' limits, or sagging more than ``max_sag`` m). Returns (nq,), base first.
        See :func:`flexctrl.model.statics.static_equilibrium` for the method, its
        arguments and errors."""
        return static_equilibrium(self, arm_q, tolerance=tolerance,
                                  max_iterations=max_iterations,
                                  allow_unstable=allow_unstable, max_sag=max_sag)

    def fastest_mode(self, q: ArrayLike | None = None) -> FastestMode:
        """The fastest mode of the free dynamics linearized at rest at ``q`` (the
        springs' rest if omitted) and the RK4 step that resolves it, a
        :class:`~flexctrl.model.statics.FastestMode`; see
        :func:`flexctrl.model.statics.fastest_mode`."""
        return fastest_mode(self, q)

    def describe(self) -> str:
        """A human-readable summary: joints, masses, stiffness and damping."""
        m = self.model
        lines = [f"robot {self.name!r}" + (f" from {self.source}" if self.source else ""),
                 f"  k = {self.k} base coordinate(s), n = {self.n} arm joint(s), "
                 f"nq = {self.nq}, nv = {self.nv}",
                 f"  total mass {self.total_mass:.4f} kg: base {self.base_mass:.4f} kg "
                 "(the base body and the arm's links fixed to it, which move with it), "
                 f"arm {self.arm_mass:.4f} kg (what its joints move)",
                 "  joints:"]
        for jid in range(1, m.njoints):
            j = m.joints[jid]
            role = "base" if jid in self.base_joint_ids else "arm "
            lines.append(f"    [{role}] {m.names[jid]:<16s} {j.shortname():<22s} "
                         f"v index {j.idx_v}, body mass {m.inertias[jid].mass:.4f} kg")
        lines += [f"  base stiffness K_b = {np.array2string(self.K_b, precision=4)} (N/m, N m/rad)",
                  f"  base damping   D_b = {np.array2string(self.D_b, precision=4)} "
                  "(N s/m, N m s/rad)",
                  f"  joint damping  D_m = diag{np.array2string(np.diag(self.D_m), precision=4)} "
                  "(N m s/rad)",
                  f"  end-tip frame  {self.end_tip_frame!r}"]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"FlexibleBaseRobot({self.name!r}, k={self.k}, n={self.n})"
