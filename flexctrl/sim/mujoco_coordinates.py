"""How a flexctrl robot's coordinates sit in its MuJoCo model
(:mod:`flexctrl.sim.mujoco_model`):
joints matched by name, a free flyer's quaternion and velocity frames, and the model's
coefficients checked against the robot's."""

from __future__ import annotations

import numpy as np

try:
    import mujoco
except ImportError as exc:  # the optional extra is missing
    raise ImportError(f"flexctrl's MuJoCo plant needs the mujoco package: pip install "
                      f"'flexctrl[mujoco]' ({exc})") from exc

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from .mujoco_model import ARM_PREFIX, _rotation


def _base_rotation(q: np.ndarray) -> np.ndarray:
    """A free-flyer base's rotation from flexctrl's q (quaternion x y z w at 3:7)."""
    return _rotation(np.array([q[6], q[3], q[4], q[5]]))


def joint_names(model: mujoco.MjModel) -> list[str]:
    """The model's joint names in qpos order, the arm prefix removed."""
    return [model.joint(j).name.removeprefix(ARM_PREFIX) for j in range(model.njnt)]


def coordinate_map(robot: FlexibleBaseRobot, model: mujoco.MjModel
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Where each of flexctrl's coordinates is in MuJoCo's, matched by joint name:
    ``qpos[qpos_index] == q`` and ``qvel[dof_index] == v``.

    Checks that both models have the same one-DOF joints, each a slide where flexctrl's
    is prismatic and a hinge where it is revolute, and nothing else that moves.

    Raises:
        InputError: a joint missing on either side, of another type, or ``nq != nv``.
    """
    pin_model = robot.model
    if model.nq - model.nv != robot.nq - robot.nv:
        raise InputError(f"the MuJoCo model has nq = {model.nq} != nv = {model.nv} (a free "
                         "or ball joint); MujocoPlant needs one-DOF joints only")
    names = joint_names(model)
    theirs = list(pin_model.names)[1:]
    if sorted(names) != sorted(theirs) or model.nv != robot.nv:
        raise InputError(f"MuJoCo's model has the joints {names}, flexctrl's {theirs}")
    qpos_index = np.empty(robot.nq, dtype=int)
    dof_index = np.empty(robot.nv, dtype=int)
    for jid in range(1, pin_model.njoints):
        name, joint = pin_model.names[jid], pin_model.joints[jid]
        j = names.index(name)
        kind = joint.shortname()
        if kind == "JointModelFreeFlyer" and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            # MuJoCo: position, quaternion w x y z; Pinocchio: position, quaternion x y z w
            adr = model.jnt_qposadr[j]
            qpos_index[joint.idx_q:joint.idx_q + 7] = adr + np.array([0, 1, 2, 4, 5, 6, 3])
            dof_index[joint.idx_v:joint.idx_v + 6] = model.jnt_dofadr[j] + np.arange(6)
            continue
        expected = (mujoco.mjtJoint.mjJNT_SLIDE if kind.startswith("JointModelP")
                    else mujoco.mjtJoint.mjJNT_HINGE if kind.startswith("JointModelR")
                    else None)
        if joint.nq != 1 or joint.nv != 1 or expected is None \
                or model.jnt_type[j] != expected:
            raise InputError(f"joint {name!r} is {kind} in flexctrl's model and "
                             f"{mujoco.mjtJoint(model.jnt_type[j]).name} in MuJoCo's; "
                             "MujocoPlant maps one-DOF prismatic / revolute joints only")
        qpos_index[joint.idx_q] = model.jnt_qposadr[j]
        dof_index[joint.idx_v] = model.jnt_dofadr[j]
    return qpos_index, dof_index


def _check_coefficients(robot: FlexibleBaseRobot, model: mujoco.MjModel,
                        qpos_index: np.ndarray, dof_index: np.ndarray) -> None:
    """The compiled springs, rest positions and dampers are the robot's ``K_b``,
    ``base_rest``, ``D_b`` and ``D_m`` (coordinate by coordinate)."""
    k = robot.k
    joint_of_dof = model.dof_jntid[dof_index]
    stiffness = np.asarray(model.jnt_stiffness, dtype=float).reshape(model.njnt, -1)[:, 0]
    damping = np.asarray(model.dof_damping, dtype=float).reshape(model.nv, -1)[:, 0]
    got = {"base stiffness": stiffness[joint_of_dof[:k]],
           "base rest position": (robot.base_rest if robot.free_flyer  # no spring: no rest
                                  else model.qpos_spring[qpos_index[:k]]),
           "base damping": damping[dof_index[:k]],
           "joint damping": damping[dof_index[k:]],
           "arm joint stiffness": stiffness[joint_of_dof[k:]]}
    want = {"base stiffness": np.diag(robot.K_b), "base rest position": robot.base_rest,
            "base damping": np.diag(robot.D_b), "joint damping": np.diag(robot.D_m),
            "arm joint stiffness": np.zeros(robot.n)}
    for what, value in got.items():
        if not np.allclose(value, want[what], rtol=1e-12, atol=0.0):
            raise InputError(f"the MuJoCo model built from the description of {robot.name!r} has "
                             f"{what} {value.tolist()}, the robot {want[what].tolist()}: the "
                             "robot was changed after it was built (MujocoPlant builds from "
                             "robot.spec and the URDF); build it again with the values wanted")


# ------------------------------------------------------------------ the plant
