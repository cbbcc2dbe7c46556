"""Free-floating space robots: momentum, the generalized Jacobian, the reaction null
space and dynamic singularities .

A free-floating robot is an arm on a base joined to the world by Pinocchio's
``JointModelFreeFlyer`` (nq = 7: the base position and its quaternion (x, y, z, w);
nv = k = 6: the base twist :math:`V_b = (v_b, \\omega_b)` in the base frame, linear
first) with no spring and no damper: the compliant base of Eq. (1) with
:math:`K_b = D_b = 0` and, by default, no gravity. Build one with
:func:`free_floating_robot` (any arm, like :func:`flexctrl.mount_on_compliant_base`),
:func:`satellite_panda` or :func:`planar_benchmark`.

Without external force the base row of Eq. (1) is the system's momentum,

.. math::

    H_b V_b + H_{bm} \\dot q = p_b \\quad (\\text{constant in the world frame}),

so at zero momentum the base moves as :math:`V_b = G \\dot q`,
:math:`G = -H_b^{-1} H_{bm}`, and the end-tip as :math:`v_e = J^* \\dot q` with the
generalized Jacobian of Umetani and Yoshida (1989)

.. math::

    J^* = J_e + J_{eb} G = J_e - J_{eb} H_b^{-1} H_{bm}.

The functions here take a :class:`~flexctrl.state.RobotState` of such a robot. The
mass matrix of a free-flyer base does not depend on the base pose, so :math:`G`,
:math:`J^*` (over the arm, in base-aligned terms) and the reaction null space depend
on the arm's joints only.

The planar benchmark's base yaw at zero momentum is
:mod:`flexctrl.analysis.planar_yaw` (``python -m flexctrl.analysis.planar_yaw``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError, ModelError
from .robot import FlexibleBaseRobot
from .state import RobotState

#: The satellite of issue 17: 500 kg, inertia diag(400, 400, 300) kg m^2.
SATELLITE_MASS = 500.0
SATELLITE_INERTIA = (400.0, 400.0, 300.0)

#: The planar benchmark's URDF, in the repository's ``urdf/`` folder.
PLANAR_URDF_NAME = "free_floating_planar_4link.urdf"



# ----------------------------------------------------------------------- robots
def free_floating_robot(arm: str | Path | pin.Model, *, base_mass: float,
                        base_inertia: ArrayLike, mount: pin.SE3 | None = None,
                        base_stiffness: ArrayLike = 0.0, base_damping: ArrayLike = 0.0,
                        gravity: ArrayLike | None = None, **kwargs) -> FlexibleBaseRobot:
    """An arm on a free-flyer base (a spacecraft): :func:`flexctrl.mount_on_compliant_base`
    with ``axes=("free",)``.

    Args:
        arm: URDF path, example-robot-data short name (``"panda"``) or Pinocchio model.
        base_mass: the base body's mass, kg.
        base_inertia: its rotational inertia about its centre of mass (the base frame's
            origin), 3 x 3 or a 3-vector for a diagonal, kg m^2.
        mount: placement of the arm's root in the base frame (identity if omitted).
        base_stiffness, base_damping: a 6 x 6 spring and damper on the base twist from
            its rest pose (N/m, N m/rad; N s/m, N m s/rad), zero for a free-floating base.
        gravity: m/s^2; zero if omitted (said so: a space robot).
        **kwargs: the other arguments of :func:`flexctrl.mount_on_compliant_base`
            (``locked_joints``, ``end_tip_frame``, ``joint_damping``, ...).
    """
    from .mounting import mount_on_compliant_base

    inertia = np.asarray(base_inertia, dtype=float)
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    return mount_on_compliant_base(
        arm, axes=("free",), base_mass=base_mass, base_inertia=inertia, mount=mount,
        base_stiffness=base_stiffness, base_damping=base_damping,
        gravity=np.zeros(3) if gravity is None else gravity, **kwargs)


def satellite_panda(**kwargs) -> FlexibleBaseRobot:
    """The Franka Panda of example-robot-data (fingers locked) on a 500 kg satellite of
    inertia diag(400, 400, 300) kg m^2, mounted at the satellite's centre of mass; no
    gravity, no joint damping unless given. Keyword arguments go to
    :func:`free_floating_robot`."""
    args = {"base_mass": SATELLITE_MASS, "base_inertia": SATELLITE_INERTIA,
            "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"],
            "joint_damping": 0.0, **kwargs}
    return free_floating_robot("panda", **args)


def planar_benchmark() -> FlexibleBaseRobot:
    """The planar 4-link arm on a 300 kg free-floating base of
    ``urdf/free_floating_planar_4link.urdf`` (see that file)."""
    from .loaders import load_robot, urdf_directory

    return load_robot(urdf_directory() / PLANAR_URDF_NAME)


def _free(state: RobotState) -> FlexibleBaseRobot:
    robot = state.robot
    if not robot.free_flyer:
        raise ModelError(f"{robot.name!r} has no free-flyer base (its base joints are "
                         f"{list(robot.base_joint_names)}): the free-floating quantities "
                         "need one (axes=('free',))")
    return robot


# ---------------------------------------------------------------- momentum
def centroidal_map(state: RobotState) -> np.ndarray:
    """Pinocchio's centroidal momentum matrix :math:`A_G(q)` (6 x nv): the system's
    momentum about its centre of mass, world-aligned, is :math:`h_G = A_G v`
    (linear rows in kg m/s per unit of v, then angular)."""
    robot = state.robot
    return pin.computeCentroidalMap(robot.model, robot._aux_data, state.q).copy()


def momentum(state: RobotState) -> np.ndarray:
    """The system's momentum :math:`h_G = A_G(q) v` (6,): linear momentum
    :math:`P` (N s), then angular momentum :math:`L_G` about the centre of mass
    (N m s), world frame. Conserved by a free-floating robot under no external force
    (from Pinocchio's ``computeCentroidalMomentum``)."""
    robot = state.robot
    h = pin.computeCentroidalMomentum(robot.model, robot._aux_data, state.q, state.v)
    return np.concatenate([h.linear, h.angular])


def centre_of_mass(state: RobotState) -> np.ndarray:
    """The system's centre of mass (3,), world frame, m (fixed at zero linear momentum)."""
    robot = state.robot
    return pin.centerOfMass(robot.model, robot._aux_data, state.q, False).copy()


def angular_momentum(state: RobotState, about: ArrayLike | None = None) -> np.ndarray:
    """The system's angular momentum (3,), N m s, world frame, about the point ``about``
    (world, m; the world origin if omitted): :math:`L_O = L_G + c \\times P`."""
    h = momentum(state)
    point = np.zeros(3) if about is None else _checks.vector(about, 3, "about")
    return h[3:] + np.cross(centre_of_mass(state) - point, h[:3])


def base_momentum(state: RobotState) -> np.ndarray:
    """The momentum in the base's coordinates, :math:`p_b = H_b V_b + H_{bm} \\dot q`
    (6,), N s then N m s, in the base frame about its origin (the base row of Eq. (1)).
    For a free-flyer base it is the system's momentum seen from the base: constant
    in the world frame, not in the base frame while the base turns."""
    return state.H[: state.robot.k] @ state.v


# -------------------------------------------------------- generalized Jacobian
def base_motion_gain(state: RobotState) -> np.ndarray:
    """:math:`G = -H_b^{-1} H_{bm}` (6 x n): the base twist (base frame; m/s, rad/s)
    per arm joint speed (rad/s) at zero momentum, :math:`V_b = G \\dot q`."""
    _free(state)
    return -np.linalg.solve(state.H_b, state.H_bm)


def zero_momentum_velocity(robot: FlexibleBaseRobot, q: ArrayLike,
                           arm_velocity: ArrayLike) -> np.ndarray:
    """The velocity (nv,) with the arm at ``arm_velocity`` (n,), rad/s, and the base
    twist that makes the system's momentum zero, :math:`V_b = G \\dot q`."""
    state = robot.state(q)
    qd = _checks.vector(arm_velocity, robot.n, "arm_velocity")
    return np.concatenate([base_motion_gain(state) @ qd, qd])


_ROWS = {"linear": slice(0, 3), "angular": slice(3, 6), "full": slice(0, 6)}


def _rows(rows: str) -> slice:
    if rows not in _ROWS:
        raise InputError(f"rows must be one of {sorted(_ROWS)}, got {rows!r}")
    return _ROWS[rows]


def generalized_jacobian(state: RobotState, rows: str = "linear") -> np.ndarray:
    """The generalized Jacobian :math:`J^* = J_e - J_{eb} H_b^{-1} H_{bm}` (Umetani and
    Yoshida), world-aligned, over the arm joints: the end-tip velocity per arm joint
    speed when the base moves freely at zero momentum.

    Args:
        rows: ``"linear"`` (3 x n, m/rad), ``"angular"`` (3 x n, rad/rad) or ``"full"``
            (6 x n, linear first) rows of the end-tip frame's Jacobian.
    """
    k = _free(state).k
    J = state.end_tip_frame_jacobian[_rows(rows)]
    return J[:, k:] + J[:, :k] @ base_motion_gain(state)


def dynamic_singularity_index(state: RobotState, rows: str = "linear",
                              joints: Sequence[int] | None = None) -> float:
    """How far :math:`J^*` is from a dynamic singularity: :math:`\\det J^*` when it is
    square (signed: it changes sign through a singularity), else the dynamic
    manipulability :math:`\\sqrt{\\det(J^* J^{*T})}` (Umetani and Yoshida); units of
    the product of its singular values (m^3/rad^3 for three linear rows).

    Args:
        rows: the rows of :func:`generalized_jacobian`.
        joints: the arm joints (0-based columns) that the task uses, all if omitted.
    """
    J = generalized_jacobian(state, rows)
    if joints is not None:
        J = J[:, list(joints)]
    if J.shape[0] == J.shape[1]:
        return float(np.linalg.det(J))
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


# ------------------------------------------------------ reaction null space
def coupling_inertia(state: RobotState, part: str = "angular") -> np.ndarray:
    """The coupling inertia whose null space is the reaction null space.

    ``part="full"``: :math:`H_{bm}` (6 x n): arm motion in its null space leaves the
    whole base at rest. ``part="angular"``: the angular coupling with the linear
    momentum eliminated,

    .. math::

        \\tilde H_{\\omega m} = H_{\\omega m} - H_{\\omega v} H_{vv}^{-1} H_{vm}
        \\quad (3 \\times n,\\ \\text{kg m}^2),

    where :math:`H_b = [[H_{vv}, H_{v\\omega}], [H_{\\omega v}, H_{\\omega\\omega}]]`
    and :math:`H_{bm} = [H_{vm}; H_{\\omega m}]`: at zero momentum the base's angular
    velocity is :math:`\\omega_b = -\\tilde H_{\\omega\\omega}^{-1} \\tilde H_{\\omega m}
    \\dot q`, so arm motion in its null space leaves the base attitude unchanged (the
    base may translate: the centre of mass stays put).
    """
    _free(state)
    Hb, Hbm = state.H_b, state.H_bm
    if part == "full":
        return Hbm.copy()
    if part != "angular":
        raise InputError(f"part must be 'angular' or 'full', got {part!r}")
    return Hbm[3:] - Hb[3:, :3] @ np.linalg.solve(Hb[:3, :3], Hbm[:3])


def reaction_null_space(state: RobotState, part: str = "angular",
                        tolerance: float = 1e-10) -> np.ndarray:
    """An orthonormal basis (n x r) of the reaction null space: the arm joint speeds that
    disturb the base's attitude (``part="angular"``) or the whole base (``"full"``) not
    at all at zero momentum (the null space of :func:`coupling_inertia`), from its SVD;
    singular values below ``tolerance`` times the largest count as zero."""
    C = coupling_inertia(state, part)
    _, s, vt = np.linalg.svd(C)
    rank = int(np.sum(s > tolerance * s[0])) if s.size else 0
    return vt[rank:].T.copy()
