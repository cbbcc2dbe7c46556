"""MuJoCo models of flexctrl's mounted robots, built independently of Pinocchio.

:func:`mounted_robot_model` reads only the arm's original URDF (through MuJoCo's own
URDF importer, ``mujoco.MjSpec.from_string``) and the mount parameters a
:class:`flexctrl.FlexibleBaseRobot` records in ``robot.spec``; nothing Pinocchio
computed (masses, placements, matrices) enters the MuJoCo model. The tests compare the
two engines' dynamics.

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
  passive force nor a constraint force differs from flexctrl's model); the arm joints
  get flexctrl's joint damping ``D_m`` and no spring.

The compliant base: one body ``flexible_base`` (mass, inertia about its origin, which is
its centre of mass) carrying the chain of slide / hinge joints named ``flex_<axis>``,
root first, all at the body's origin. MuJoCo applies the joints of one body serially,
each about its axis in the frame the previous ones reached - the chain flexctrl builds
from one-DOF joints. Springs are joint ``stiffness`` with ``springref`` (the rest
position, 0), dampers joint ``damping``. The arm's top-level bodies are attached at the
mount placement; the locked joints are removed, their bodies welded at the locked
position (turned about or moved along the joint's axis).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

import flexctrl as fc
from flexctrl.loaders import EXAMPLE_ROBOTS

#: Base axis name -> (MuJoCo joint type, axis in the body frame).
BASE_AXES = {
    "x": (mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
    "y": (mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 1.0, 0.0)),
    "z": (mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 0.0, 1.0)),
    "rx": (mujoco.mjtJoint.mjJNT_HINGE, (1.0, 0.0, 0.0)),
    "ry": (mujoco.mjtJoint.mjJNT_HINGE, (0.0, 1.0, 0.0)),
    "rz": (mujoco.mjtJoint.mjJNT_HINGE, (0.0, 0.0, 1.0)),
}

#: Prefix of the arm's names in the combined model (MuJoCo warns on an empty one).
ARM_PREFIX = "arm/"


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


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The dense joint-space inertia matrix of ``data`` (after ``mj_forward``)."""
    M = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, M, data.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, M)
    return M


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
        raise ValueError(f"cannot weld joint {joint.name!r} of type {joint.type}")


def arm_urdf_path(arm: str) -> Path:
    """The URDF file a mount spec's ``arm`` names (an example-robot-data name or a path)."""
    return fc.example_robot_urdf(arm)[0] if arm in EXAMPLE_ROBOTS else Path(arm)


def urdf_spec(urdf_text: str) -> mujoco.MjSpec:
    """MuJoCo's import of a URDF, geometry stripped, with :func:`exact_compiler`."""
    spec = mujoco.MjSpec.from_string(strip_geometry(urdf_text))
    exact_compiler(spec.compiler)
    return spec


def mounted_robot_model(robot: fc.FlexibleBaseRobot, *, timestep: float = 1e-4
                        ) -> mujoco.MjModel:
    """The MuJoCo model of a robot built by ``fc.mount_on_compliant_base`` from a URDF.

    Reads ``robot.spec`` (kind ``"mount"``: arm, axes, base mass / inertia / stiffness /
    damping, joint damping, mount placement, locked joints, gravity) and the arm's URDF;
    RK4 integrator with the given ``timestep`` (s). qpos = qvel order: the base joints
    ``flex_<axis>`` root first, then the arm's joints in the URDF's depth-first order.
    """
    spec = robot.spec
    assert spec is not None and spec["kind"] == "mount", spec
    axes = list(spec["axes"])
    k = len(axes)
    arm = urdf_spec(arm_urdf_path(spec["arm"]).read_text())
    for name, position in spec["locked_joints"].items():
        joint = arm.joint(name)
        _weld(joint, float(position))
        arm.delete(joint)
    arm_joints = list(arm.joints)
    damping = np.broadcast_to(np.asarray(spec["joint_damping"], dtype=float),
                              (len(arm_joints),))
    for joint, d in zip(arm_joints, damping, strict=True):
        no_extras(joint, damping=d)

    top = mujoco.MjSpec()
    exact_compiler(top.compiler)
    top.option.gravity = np.asarray(spec["gravity"], dtype=float)
    top.option.timestep = timestep
    top.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    inertia = np.asarray(spec["base_inertia"], dtype=float)
    base = top.worldbody.add_body(
        name="flexible_base", mass=float(spec["base_mass"]), ipos=[0.0, 0.0, 0.0],
        fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                     inertia[0, 1], inertia[0, 2], inertia[1, 2]],
        explicitinertial=True)
    stiffness = np.broadcast_to(np.asarray(spec["base_stiffness"], dtype=float), (k,))
    base_damping = np.broadcast_to(np.asarray(spec["base_damping"], dtype=float), (k,))
    for axis, K, D in zip(axes, stiffness, base_damping, strict=True):
        joint_type, direction = BASE_AXES[axis]
        joint = base.add_joint(name=f"flex_{axis}", type=joint_type, axis=direction)
        no_extras(joint, damping=D, stiffness=K, springref=0.0)

    mount = np.asarray(spec["mount"], dtype=float)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mount[:3, :3].ravel())
    frame = base.add_frame(pos=mount[:3, 3], quat=quat)
    for body in list(arm.worldbody.bodies):
        frame.attach_body(body, ARM_PREFIX, "")
    return top.compile()


def joint_names(model: mujoco.MjModel) -> list[str]:
    """The model's joint names in qpos order, the arm prefix removed."""
    return [model.joint(j).name.removeprefix(ARM_PREFIX) for j in range(model.njnt)]
