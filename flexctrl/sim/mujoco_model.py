"""The MuJoCo model of a flexctrl robot (:func:`mujoco_model`), built from the robot's
description independently of Pinocchio; :class:`~flexctrl.sim.mujoco_plant.MujocoPlant`
integrates it. Needs the ``[mujoco]`` extra.

The model (:func:`mujoco_model`) is built from the robot's *description*, independently
of Pinocchio: MuJoCo's own URDF importer (``mujoco.MjSpec.from_string``) reads the
original URDF file, Pinocchio's parser read it separately when the robot was loaded, and
nothing Pinocchio computed (masses, placements, matrices, dynamics) enters the MuJoCo
model. What it takes from flexctrl is declarative: ``robot.spec`` (the URDF's path or
the example-robot-data name, the mount's axes, base mass and inertia, mount placement,
locked joints, stiffness and damping as given), the URDF's ``<flexctrl>`` block
(the base springs and their rest positions, read as :func:`flexctrl.loaders.load_robot`
reads them) and the robot's gravity vector. The coefficients in the compiled model are
then checked against the robot's ``K_b``, ``D_b``, ``D_m`` and ``base_rest``: a robot
changed after it was built is refused rather than simulated differently.

Robots it can build: the paper robot (``robot.spec == {'kind': 'paper'}``), robots of
:func:`flexctrl.load_robot` (``kind`` ``'urdf'``) and of
:func:`flexctrl.mount_on_compliant_base` from a URDF or an example-robot-data name
(``kind`` ``'mount'``). Not: robots without a spec (a mount of a Pinocchio model, a
``FlexibleBaseRobot`` made by hand), robots with ``nq != nv`` (continuous joints; a
free-flyer base is built, as MuJoCo's free joint: see below), and
stiffness or damping matrices that are not diagonal (MuJoCo's springs and dampers act
per joint).

How the MuJoCo model is made to hold exactly the URDF's rigid bodies:

* ``<visual>`` and ``<collision>`` are stripped before import (no meshes needed; no geom
  can then contribute mass), and ``inertiafromgeom`` is off, so every body's mass and
  inertia is its URDF ``<inertial>`` (a body without one has none);
* ``fusestatic`` is off (MuJoCo's URDF importer turns it on): bodies welded by fixed
  joints stay separate bodies (fusing them would be exact too, up to round-off, but
  we keep the URDF's tree); massless fixed links (``panda_link8``, ``tool0``) are
  massless static bodies, which MuJoCo accepts;
* ``balanceinertia`` off, ``boundmass`` / ``boundinertia`` 0: no inertia is altered;
  a full URDF inertia tensor is diagonalized by the compiler (exact to round-off);
* every joint has ``armature`` 0, ``frictionloss`` 0 and no limits (so neither the
  passive force nor a constraint force differs from flexctrl's model); springs are
  joint ``stiffness`` with ``springref`` (the rest position), dampers joint ``damping``;
* contacts, limits and every other constraint are disabled (``disableflags``): with no
  constraint MuJoCo's ``qacc`` is :math:`H^{-1}` times the smooth forces, exact, and
  neither the constraint solver nor its warmstart plays a part.

The mounted robots' compliant base: one body ``flexible_base`` (mass, inertia about its
origin, which is its centre of mass) carrying the chain of slide / hinge joints named
``flex_<axis>``, root first, all at the body's origin. MuJoCo applies the joints of one
body serially, each about its axis in the frame the previous ones reached - the chain
flexctrl builds from one-DOF joints. The arm's top-level bodies are attached at the
mount placement (names prefixed ``arm/``); the locked joints are removed, their bodies
welded at the locked position (turned about or moved along the joint's axis).

A free-flyer base (``axes=("free",)``, or a URDF ``floating`` joint, which MuJoCo imports
as a free joint) is MuJoCo's free joint, without spring or damper. Its coordinates differ
from Pinocchio's and are mapped: qpos holds the quaternion w first (Pinocchio: x y z w),
and qvel the base's linear velocity in the world frame (Pinocchio: in the base frame; the
angular velocity is in the base frame in both), so :class:`MujocoPlant` turns the linear
velocity, its rate (dv_b/dt = R^T dv_w/dt - omega_b x v_b) and the
base force (MuJoCo's linear dofs take it in the world frame) between the two frames.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

try:
    import mujoco
except ImportError as exc:  # the optional extra is missing
    raise ImportError(f"flexctrl's MuJoCo plant needs the mujoco package: pip install "
                      f"'flexctrl[mujoco]' ({exc})") from exc

from .. import _checks
from ..errors import InputError
from ..model.loaders import (
    EXAMPLE_ROBOTS,
    PAPER_URDF_NAME,
    example_robot_urdf,
    read_flexctrl_block,
    urdf_directory,
)
from ..model.robot import FlexibleBaseRobot

#: Base axis name -> (MuJoCo joint type, axis in the body frame).
BASE_AXES = {
    "x": (mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
    "y": (mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 1.0, 0.0)),
    "z": (mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 0.0, 1.0)),
    "rx": (mujoco.mjtJoint.mjJNT_HINGE, (1.0, 0.0, 0.0)),
    "ry": (mujoco.mjtJoint.mjJNT_HINGE, (0.0, 1.0, 0.0)),
    "rz": (mujoco.mjtJoint.mjJNT_HINGE, (0.0, 0.0, 1.0)),
}

#: The name of a mounted free-flyer base's MuJoCo free joint (flexctrl's: ``free_flyer``).
FREE_JOINT_NAME = "free_flyer"

#: Prefix of the arm's names in a mounted robot's model (MuJoCo warns on an empty one).
ARM_PREFIX = "arm/"

#: MuJoCo's integrators by the name :class:`MujocoPlant` takes.
INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

_D = mujoco.mjtDisableBit
#: What the plant's models switch off: no contact, limit or other constraint (the
#: robot has none) and, where MuJoCo has the flag (4.0 has it), no automatic reset of a
#: diverging state (the loop's bounds see it instead).
DISABLED = {"contact": _D.mjDSBL_CONTACT, "limit": _D.mjDSBL_LIMIT,
            "equality": _D.mjDSBL_EQUALITY, "frictionloss": _D.mjDSBL_FRICTIONLOSS,
            "constraint": _D.mjDSBL_CONSTRAINT}
if hasattr(_D, "mjDSBL_AUTORESET"):
    DISABLED["autoreset"] = _D.mjDSBL_AUTORESET
_BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
              mujoco.mjtWarning.mjWARN_BADQACC)


# ------------------------------------------------------------------ the model


def strip_geometry(urdf_text: str) -> str:
    """The URDF without its ``<visual>`` and ``<collision>`` elements."""
    root = ET.fromstring(urdf_text)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    return ET.tostring(root, encoding="unicode")


def exact_compiler(compiler: mujoco.MjsCompiler) -> None:
    """Compiler settings under which MuJoCo keeps the URDF's inertias as written."""
    compiler.fusestatic = False
    compiler.discardvisual = False
    compiler.balanceinertia = False
    compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    compiler.boundmass = 0.0
    compiler.boundinertia = 0.0
    compiler.settotalmass = -1.0


def _coefficient(joint: mujoco.MjsJoint, name: str, value: float) -> None:
    """Set a joint's linear spring / damper coefficient: MuJoCo 4 stores polynomial
    coefficients (the linear one first), MuJoCo 3 a scalar."""
    if np.ndim(getattr(joint, name)) == 0:
        setattr(joint, name, float(value))
    else:
        setattr(joint, name, [float(value), 0.0, 0.0])


def no_extras(joint: mujoco.MjsJoint, damping: float, stiffness: float = 0.0,
              springref: float = 0.0) -> None:
    """Linear spring and damper only: no armature, dry friction or limit."""
    _coefficient(joint, "stiffness", stiffness)
    _coefficient(joint, "damping", damping)
    joint.springref = float(springref)
    joint.armature = 0.0
    joint.frictionloss = 0.0
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _rotation(quat: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    return R.reshape(3, 3)


def _weld(joint: mujoco.MjsJoint, position: float) -> None:
    """Fold a one-DOF joint at ``position`` into its body's placement."""
    body = joint.parent
    axis = np.asarray(joint.axis, dtype=float)
    axis /= np.linalg.norm(axis)
    R = _rotation(body.quat)
    if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = np.asarray(body.pos) + R @ (axis * position)
    elif joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, position)
        anchor = np.asarray(joint.pos, dtype=float)
        body.pos = np.asarray(body.pos) + R @ (anchor - _rotation(turn) @ anchor)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.asarray(body.quat, dtype=float), turn)
        body.quat = quat
    else:
        raise InputError(f"cannot weld the locked joint {joint.name!r} of type {joint.type} "
                         "in the MuJoCo model (only hinge and slide joints)")


def arm_urdf_path(arm: str) -> Path:
    """The URDF file a mount spec's ``arm`` names (an example-robot-data name or a path)."""
    return example_robot_urdf(arm)[0] if arm in EXAMPLE_ROBOTS else Path(arm)


def urdf_spec(urdf_text: str) -> mujoco.MjSpec:
    """MuJoCo's import of a URDF, geometry stripped, with :func:`exact_compiler`."""
    spec = mujoco.MjSpec.from_string(strip_geometry(urdf_text))
    exact_compiler(spec.compiler)
    return spec


def _read(path: Path, robot: FlexibleBaseRobot) -> str:
    try:
        return Path(path).read_text()
    except OSError as exc:
        raise InputError(f"MujocoPlant reads the URDF of {robot.name!r} again, and cannot: "
                         f"{exc}") from None


def _diagonal(value, size: int, name: str) -> np.ndarray:
    """A stiffness / damping given as a scalar, vector or matrix, as its diagonal (the
    robot's own matrices were checked diagonal before)."""
    return np.diag(_checks.square_matrix(value, size, name)).copy()


def _urdf_robot_spec(robot: FlexibleBaseRobot) -> mujoco.MjSpec:
    """The paper robot or a :func:`flexctrl.load_robot` robot: its URDF as MuJoCo imports
    it, the ``<flexctrl>`` block's springs, the URDF's ``<dynamics damping>`` (as MuJoCo
    reads it) unless the spec overrides them."""
    spec: dict = robot.spec or {}  # check_buildable refused a robot without one
    if spec["kind"] == "paper":
        path, spec = urdf_directory() / PAPER_URDF_NAME, {}
    else:
        path = Path(spec["urdf"])
    text = _read(path, robot)
    block = read_flexctrl_block(text, f"URDF file {str(path)!r}")
    springs = {j.name: j for j in block.compliant_joints}
    base = list(spec.get("base_joints") or [j.name for j in block.compliant_joints])
    k = len(base)
    model = urdf_spec(text)
    joints = {j.name: j for j in model.joints}
    missing = [name for name in base if name not in joints]
    if missing:
        raise InputError(f"MuJoCo's import of {str(path)!r} has no joint {missing}")
    stiffness: np.ndarray | list[float]
    if spec.get("base_stiffness") is None:
        stiffness = [springs[name].stiffness if name in springs else np.nan for name in base]
    else:
        stiffness = _diagonal(spec["base_stiffness"], k, "base_stiffness")
    rest = (spec["base_rest"] if spec.get("base_rest") is not None
            else [springs[name].rest_position if name in springs else 0.0 for name in base])
    rest = np.broadcast_to(np.asarray(rest, dtype=float), (k,))
    base_damping = (None if spec.get("base_damping") is None
                    else _diagonal(spec["base_damping"], k, "base_damping"))
    arm = [j for j in model.joints if j.name not in base]
    arm_damping = (None if spec.get("joint_damping") is None
                   else _diagonal(spec["joint_damping"], len(arm), "joint_damping"))
    for i, name in enumerate(base):
        joint = joints[name]
        d = float(np.ravel(joint.damping)[0]) if base_damping is None else base_damping[i]
        no_extras(joint, damping=d, stiffness=stiffness[i], springref=rest[i])
    for joint in arm:
        d = (float(np.ravel(joint.damping)[0]) if arm_damping is None
             else arm_damping[_arm_index(robot, joint.name)])
        no_extras(joint, damping=d)
    return model


def _arm_index(robot: FlexibleBaseRobot, name: str) -> int:
    """Where the arm joint ``name`` is in flexctrl's arm coordinates (a spec's per-joint
    damping is in that order, which MuJoCo's need not be)."""
    try:
        return robot.arm_joint_names.index(name)
    except ValueError:
        raise InputError(f"MuJoCo's model has the joint {name!r}, which is not an arm joint "
                         f"of {robot.name!r} ({list(robot.arm_joint_names)})") from None


def _mounted_robot_spec(robot: FlexibleBaseRobot) -> mujoco.MjSpec:
    """A :func:`flexctrl.mount_on_compliant_base` robot: the arm's URDF as MuJoCo
    imports it, attached to the base body on its joint chain, as ``robot.spec`` says."""
    spec: dict = robot.spec or {}  # check_buildable refused a robot without one
    axes = list(spec["axes"])
    k = robot.k
    arm = urdf_spec(_read(arm_urdf_path(spec["arm"]), robot))
    for name, position in spec["locked_joints"].items():
        joint = arm.joint(name)
        if position is None:
            raise InputError(f"the locked joint {name!r} has no position (nq != 1): "
                             "MujocoPlant welds one-DOF joints only")
        _weld(joint, float(position))
        arm.delete(joint)
    arm_joints = list(arm.joints)
    damping = _diagonal(spec["joint_damping"], len(arm_joints), "joint_damping")
    for joint in arm_joints:
        no_extras(joint, damping=damping[_arm_index(robot, joint.name)])

    top = mujoco.MjSpec()
    exact_compiler(top.compiler)
    inertia = np.asarray(spec["base_inertia"], dtype=float)
    base = top.worldbody.add_body(
        name="flexible_base", mass=float(spec["base_mass"]), ipos=[0.0, 0.0, 0.0],
        fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                     inertia[0, 1], inertia[0, 2], inertia[1, 2]],
        explicitinertial=True)
    if axes == ["free"]:  # a free-flyer base: MuJoCo's free joint, no spring, no damper
        if np.any(robot.K_b) or np.any(robot.D_b):
            raise InputError(f"MujocoPlant builds a free-flyer base without spring or damper "
                             f"only; {robot.name!r} has K_b or D_b != 0")
        base.add_freejoint(name=FREE_JOINT_NAME)
        axes = []
    stiffness = _diagonal(spec["base_stiffness"], k, "base_stiffness")
    base_damping = _diagonal(spec["base_damping"], k, "base_damping")
    for axis, K, D in zip(axes, stiffness[:len(axes)], base_damping[:len(axes)], strict=True):
        joint_type, direction = BASE_AXES[axis]
        joint = base.add_joint(name=f"flex_{axis}", type=joint_type, axis=direction)
        no_extras(joint, damping=D, stiffness=K, springref=0.0)

    mount = np.asarray(spec["mount"], dtype=float)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mount[:3, :3].ravel())
    frame = base.add_frame(pos=mount[:3, 3], quat=quat)
    for body in list(arm.worldbody.bodies):
        frame.attach_body(body, ARM_PREFIX, "")
    return top


def check_buildable(robot: FlexibleBaseRobot) -> None:
    """Raise :class:`InputError` naming why :func:`mujoco_model` cannot build ``robot``."""
    spec = robot.spec
    if spec is None:
        raise InputError(f"MujocoPlant cannot build {robot.name!r}: the robot has no spec "
                         "(robot.spec is None: it was mounted from a Pinocchio model or made "
                         "by FlexibleBaseRobot(...) directly), and MuJoCo's model is built "
                         "from the URDF; load it with fc.paper_robot(), fc.load_robot(urdf) "
                         "or fc.mount_on_compliant_base(urdf or name)")
    kind = spec.get("kind")
    if kind not in ("paper", "urdf", "mount"):
        raise InputError(f"MujocoPlant cannot build a robot of kind {kind!r} (it builds "
                         "'paper', 'urdf' and 'mount' robots)")
    if robot.nq - robot.base_nq != robot.n or (robot.base_nq != robot.k
                                               and not robot.free_flyer):
        raise InputError(f"MujocoPlant needs nq == nv (one-DOF joints only, or a free-flyer "
                         f"base); {robot.name!r} "
                         f"has nq = {robot.nq}, nv = {robot.nv} (a continuous, free or "
                         "spherical joint): MuJoCo's coordinates would differ from flexctrl's")
    for matrix, what in ((robot.K_b, "base stiffness K_b"), (robot.D_b, "base damping D_b"),
                         (robot.D_m, "joint damping D_m")):
        if _checks.diagonal_or_none(matrix) is None:
            raise InputError(f"MujocoPlant cannot represent the non-diagonal {what} = "
                             f"{matrix.tolist()}: MuJoCo's springs and dampers are per joint "
                             "(joint stiffness / damping), so a coupling between joints has "
                             "no place in its model")


def mujoco_model(robot: FlexibleBaseRobot, *, timestep: float = 1e-4,
                 integrator: str = "RK4") -> mujoco.MjModel:
    """The MuJoCo model of ``robot`` (see the module docstring for how it is built).

    Args:
        robot: a paper, :func:`flexctrl.load_robot` or
            :func:`flexctrl.mount_on_compliant_base` robot.
        timestep: MuJoCo's ``opt.timestep``, s.
        integrator: a name of :data:`INTEGRATORS`.

    qpos = qvel order: a mounted robot's base joints ``flex_<axis>`` root first, then the
    arm's joints (names prefixed ``arm/``) in the URDF's depth-first order; a URDF robot's
    joints in the URDF's order. :func:`coordinate_map` matches them to flexctrl's.

    Raises:
        InputError: the robot cannot be built (:func:`check_buildable`), or an unknown
            integrator.
    """
    check_buildable(robot)
    if integrator not in INTEGRATORS:
        raise InputError(f"integrator must be one of {sorted(INTEGRATORS)}, got "
                         f"{integrator!r}")
    timestep = _checks.positive(timestep, "timestep")
    kind = (robot.spec or {}).get("kind")
    spec = _mounted_robot_spec(robot) if kind == "mount" else _urdf_robot_spec(robot)
    spec.option.gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[integrator]
    flags = 0
    for bit in DISABLED.values():
        flags |= int(bit)
    spec.option.disableflags = flags
    try:
        return spec.compile()
    except ValueError as exc:  # e.g. a massless link between two joints, which MuJoCo
        # refuses ("mass and inertia of moving bodies must be larger than mjMINVAL")
        # while Pinocchio accepts it
        message = " ".join(str(exc).split())
        raise InputError(f"MuJoCo cannot compile the model of {robot.name!r}: "
                         f"{message}") from None


def mounted_robot_model(robot: FlexibleBaseRobot, *, timestep: float = 1e-4
                        ) -> mujoco.MjModel:
    """:func:`mujoco_model` of a ``fc.mount_on_compliant_base`` robot (RK4)."""
    if robot.spec is None or robot.spec.get("kind") != "mount":
        raise InputError(f"{robot.name!r} is not a mounted robot (spec {robot.spec!r})")
    return mujoco_model(robot, timestep=timestep)
