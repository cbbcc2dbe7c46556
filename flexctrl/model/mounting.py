"""Mounting any fixed-base arm on a compliant base of up to six axes
(:func:`mount_on_compliant_base`), with locked joints, and building a robot again from
the spec a saved run carries (:func:`robot_from_spec`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import ModelError
from .loaders import (
    EXAMPLE_END_TIP_FRAMES,
    EXAMPLE_ROBOTS,
    PAPER_URDF_NAME,
    _as_list,
    _build_pinocchio_models,
    example_robot_urdf,
    load_robot,
    urdf_directory,
)
from .robot import FlexibleBaseRobot
from .urdf import INERTIA_TOLERANCE, _parse, _read_urdf, check_mimic_joints, check_urdf_bodies

_AXES = {
    "x": (pin.JointModelPX, "flex_x"), "y": (pin.JointModelPY, "flex_y"),
    "z": (pin.JointModelPZ, "flex_z"), "rx": (pin.JointModelRX, "flex_rx"),
    "ry": (pin.JointModelRY, "flex_ry"), "rz": (pin.JointModelRZ, "flex_rz"),
    # a free-flyer base (nq = 7, nv = 6): alone, see flexctrl.model.free_floating
    "free": (pin.JointModelFreeFlyer, "free_flyer"),
}

#: Names the mount adds to the model: one joint per axis and the base body's frame.
MOUNT_JOINT_NAMES = {axis: name for axis, (_, name) in _AXES.items()}
MOUNT_BODY_NAME = "flexible_base"


#: What a link's body frame is called while Pinocchio rebuilds a tree (see
#: :func:`_distinct_frame_names`).
_LINK_SUFFIX = "@flexctrl_link"


def _distinct_frame_names(model: pin.Model) -> list[int]:
    """Rename in place the body frames (links) whose name another frame of ``model`` also
    has (a link and a joint of the same name, common in CAD exports: URDF keeps links and
    joints apart, Pinocchio's frames carry a type), so that Pinocchio's model surgery,
    which looks frames up by name alone, finds one; returns their ids. Undo it with
    :func:`_restore_frame_names`."""
    counts: dict[str, int] = {}
    for f in model.frames:
        counts[f.name] = counts.get(f.name, 0) + 1
    renamed = []
    for i, f in enumerate(model.frames):
        if counts[f.name] > 1 and f.type == pin.FrameType.BODY:
            model.frames[i].name = f.name + _LINK_SUFFIX
            renamed.append(i)
    return renamed


def _restore_frame_names(*models: pin.Model) -> None:
    """The names :func:`_distinct_frame_names` changed, back to the URDF's."""
    for model in models:
        for f in model.frames:
            if f.name.endswith(_LINK_SUFFIX):
                f.name = f.name[:-len(_LINK_SUFFIX)]


def _lock_joints(model: pin.Model, geometries: list, locked: Mapping[str, float] | Sequence[str]):
    """The arm with ``locked`` joints welded at the given positions (Pinocchio's
    ``buildReducedModel``), and its geometry models re-attached to the reduced tree.

    Raises:
        ModelError: a joint that is not in the arm, or a position outside the joint's
            limits (naming the joint, the value and the limits).
    """
    positions = dict(locked) if isinstance(locked, Mapping) else dict.fromkeys(locked)
    q_ref = pin.neutral(model)
    ids = []
    for name, value in positions.items():
        if not isinstance(name, str) or not model.existJointName(name):
            raise ModelError(f"locked joint {name!r} is not in the arm; its joints are "
                             f"{list(model.names)[1:]}")
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if value is not None:
            if joint.nq != 1:
                raise ModelError(f"locked joint {name!r} has nq = {joint.nq}: give no "
                                 "position for it (it is locked at Pinocchio's neutral)")
            x = _checks.vector(value, 1, f"position of locked joint {name!r}")[0]
            lo = float(model.lowerPositionLimit[joint.idx_q])
            hi = float(model.upperPositionLimit[joint.idx_q])
            if not lo <= x <= hi:
                raise ModelError(f"locked joint {name!r} at {x:g} is outside its limits "
                                 f"[{lo:g}, {hi:g}] (rad or m)")
            q_ref[joint.idx_q] = x
        ids.append(jid)
    present = [g for g in geometries if g is not None]
    renamed = _distinct_frame_names(model)
    try:
        if present:
            reduced, reduced_geoms = pin.buildReducedModel(model, present, ids, q_ref)
            it = iter(reduced_geoms)
            geoms = [next(it) if g is not None else None for g in geometries]
        else:
            reduced, geoms = pin.buildReducedModel(model, ids, q_ref), list(geometries)
    except ValueError as exc:
        raise ModelError(f"cannot lock the joints {list(positions)}: Pinocchio's "
                         f"buildReducedModel refused them: {exc}") from None
    finally:
        if renamed:
            _restore_frame_names(model)
    _restore_frame_names(reduced)
    reduced.name = model.name
    # every locked joint is recorded (those with nq != 1 at Pinocchio's neutral: None)
    return reduced, geoms, {n: (float(q_ref[model.joints[model.getJointId(n)].idx_q])
                                if model.joints[model.getJointId(n)].nq == 1 else None)
                            for n in positions}


def _unused(name: str, taken: set[str]) -> str:
    """``name``, or ``name_2``, ``name_3``, ... : the first that ``taken`` lacks."""
    candidate, i = name, 1
    while candidate in taken:
        i += 1
        candidate = f"{name}_{i}"
    return candidate


def default_end_tip_frame(model: pin.Model, arm_joints: Sequence[int] | None = None) -> str:
    """The end-tip frame chosen when none is given: the arm's last body frame (the tip of
    its kinematic chain as the URDF lists it) that an arm joint moves.

    Args:
        model: the model.
        arm_joints: ids of the joints that count as the arm's (every joint but the
            universe if omitted).

    Raises:
        ModelError: no body frame is moved by an arm joint.
    """
    arm = set(range(1, model.njoints) if arm_joints is None else arm_joints)
    bodies = [f.name for f in model.frames
              if f.type == pin.FrameType.BODY and f.parentJoint in arm]
    if not bodies:
        raise ModelError("no body frame of the model is moved by an arm joint: pass "
                         "end_tip_frame")
    return bodies[-1]


def _base_inertia(value: ArrayLike) -> np.ndarray:
    """``base_inertia`` as a symmetric positive definite 3 x 3 matrix, or a ModelError."""
    inertia = _checks.square_matrix(value, 3, "base_inertia")
    if not np.allclose(inertia, inertia.T, rtol=0.0,
                       atol=1e-12 * max(1.0, float(np.abs(inertia).max()))):
        raise ModelError(f"base_inertia must be a symmetric positive definite 3x3 matrix, "
                         f"kg m^2; got the non-symmetric {inertia.tolist()}")
    smallest = float(np.linalg.eigvalsh(inertia)[0])
    if smallest <= 0.0:
        raise ModelError(f"base_inertia must be a symmetric positive definite 3x3 matrix, "
                         f"kg m^2 (the base body's rotational inertia about its centre); its "
                         f"smallest eigenvalue is {smallest:g}")
    return inertia


def mount_on_compliant_base(
    arm: str | Path | pin.Model,
    *,
    axes: Sequence[str] = ("x",),
    base_mass: float,
    base_stiffness: ArrayLike,
    end_tip_frame: str | None = None,
    base_damping: ArrayLike = 0.0,
    joint_damping: ArrayLike | None = None,
    base_inertia: ArrayLike | None = None,
    mount: pin.SE3 | None = None,
    locked_joints: Mapping[str, float] | Sequence[str] | None = None,
    visual_model: pin.GeometryModel | None = None,
    collision_model: pin.GeometryModel | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    gravity: ArrayLike | None = None,
    inertia_tolerance: float = INERTIA_TOLERANCE,
) -> FlexibleBaseRobot:
    """Put any fixed-base arm (a URDF, an example-robot-data name, or a Pinocchio
    model) on a compliant base.

    The base is a serial chain of one-DOF joints, one per entry of ``axes``, root
    first, carrying one rigid body of mass ``base_mass`` to which the arm's root is
    fixed at ``mount``. ``"x"``, ``"y"``, ``"z"`` are prismatic joints and ``"rx"``,
    ``"ry"``, ``"rz"`` revolute joints about the x, y, z axes *of the frame the chain
    has reached so far*. At rest (every base coordinate 0) those are the world axes
    through the mount point; away from rest they are not: in the chain
    ``("x", "y", "z", "rx", "ry", "rz")`` the ry axis turns with rx and the rz axis
    with both, so the three angles are intrinsic x-y-z (roll-pitch-yaw, R = Rx Ry Rz)
    Euler angles of the base, and its translations are along world axes because they
    come first. ``axes=("free",)`` makes the base one Pinocchio ``JointModelFreeFlyer``
    (k = 6: the base twist in the base frame, linear then angular; nq = 7, the pose as
    position and quaternion): a free-floating base with ``base_stiffness=0`` (a
    spacecraft; gravity off unless given), see :mod:`flexctrl.model.free_floating`. Links
    welded to the arm's root (its fixed base) ride on the compliant base and add to its
    mass.

    The base's joints are called ``flex_x``, ..., ``flex_rz`` and its body
    ``flexible_base`` (:data:`MOUNT_JOINT_NAMES`, :data:`MOUNT_BODY_NAME`), with a
    suffix ``_2``, ``_3``, ... where the arm already uses the name. A link and a joint
    of the arm may share a name (URDF keeps them apart; Pinocchio's frames carry a
    type): the end-tip frame is then the link's body frame.

    Args:
        arm: URDF path, a short name of :data:`EXAMPLE_ROBOTS` (``"panda"``), or a
            Pinocchio model of a fixed-base arm. A robot mounted from a model has no
            :attr:`~flexctrl.robot.FlexibleBaseRobot.spec` (a model cannot be
            written down): pass the robot itself to the viewers of its runs.
        axes: base directions, root first; k = len(axes).
        base_mass: mass of the base body, kg (> 0).
        base_stiffness: ``K_b`` (scalar, k-vector or k x k), N/m or N m/rad.
        end_tip_frame: frame of the arm that the end-tip tasks control; it must be
            moved by an arm joint (not ``"universe"``, a base frame or a link welded to
            the arm's root). Default: :data:`EXAMPLE_END_TIP_FRAMES` for a short name
            listed there, else the arm's last body frame (:func:`default_end_tip_frame`:
            ``panda_hand_tcp`` with the Panda's fingers locked, ``tool0`` for the URs,
            ``link_eef`` for the xArm7, ``gripperMover`` for the Z1, ``jaw`` for the
            SO-100, ``gripper_frame_link`` for the SO-101); the robot's
            ``end_tip_frame`` says which.
        base_damping: ``D_b``, N s/m or N m s/rad.
        joint_damping: ``D_m``; defaults to the arm's ``<dynamics damping>``.
        base_inertia: rotational inertia of the base body about its centre, 3 x 3,
            kg m^2 (needed when ``axes`` has rotations; a solid sphere of radius
            5 cm by default).
        mount: placement of the arm's root in the base frame (identity by default).
        locked_joints: arm joints to weld, by name (at Pinocchio's neutral) or as a
            mapping name -> position (rad or m, within the joint's limits), e.g. the
            Panda's fingers ``{"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}``.
        visual_model, collision_model: the arm's geometry when ``arm`` is a model.
        package_dirs: extra folders in which to look for meshes.
        gravity: gravity vector, m/s^2 (Pinocchio's default ``[0, 0, -9.81]`` if
            omitted; zero for a free-flyer base, ``axes=("free",)``).
        inertia_tolerance: the largest negative principal inertia of a link accepted as
            round-off (clipped to 0, with a warning), as a fraction of the arm's largest
            principal link inertia (see :func:`check_urdf_bodies`; URDF arms only).

    Raises:
        ModelError: an unknown axis, a file that cannot be loaded, a locked joint that
            is not there or is locked outside its limits, an unusable end-tip frame, a
            link inertia that is not positive semi-definite beyond
            ``inertia_tolerance``, or a ``<mimic>`` joint left free.
    """
    axes = tuple(axes)
    bad = [a for a in axes if a not in _AXES]
    if bad or not axes:
        raise ModelError(f"unknown base axes {bad or axes}; choose among {sorted(_AXES)}")
    if len(set(axes)) != len(axes):
        raise ModelError(f"base axes repeat: {axes}")
    if "free" in axes and axes != ("free",):
        raise ModelError(f"the free-flyer base axis 'free' stands alone (it has all six "
                         f"DOF), got {axes}")
    if axes == ("free",) and gravity is None:
        gravity = np.zeros(3)  # a free-flyer base: a spacecraft, gravity off unless given
    base_mass = _checks.positive(base_mass, "base_mass")
    inertia_tolerance = _checks.nonnegative(inertia_tolerance, "inertia_tolerance")
    inertia = (np.eye(3) * 0.4 * base_mass * 0.05**2 if base_inertia is None
               else _base_inertia(base_inertia))
    if end_tip_frame is not None and not isinstance(end_tip_frame, str):
        raise ModelError(f"end_tip_frame must be a frame name, got {end_tip_frame!r}")
    source = None
    example = None
    if isinstance(arm, pin.Model):
        arm_model, arm_collision, arm_visual = arm, collision_model, visual_model
    else:
        if isinstance(arm, str) and arm in EXAMPLE_ROBOTS:
            example = arm
            if end_tip_frame is None:
                end_tip_frame = EXAMPLE_END_TIP_FRAMES.get(arm)
            arm, package = example_robot_urdf(arm)
            package_dirs = [*(package_dirs or []), package]
        elif isinstance(arm, str) and not arm.endswith(".urdf") and not Path(arm).exists():
            raise ModelError(f"arm {arm!r} is neither a URDF file nor a short name of "
                             f"example-robot-data's arms ({', '.join(EXAMPLE_ROBOTS)})")
        path, text = _read_urdf(arm)
        path = path.resolve()
        root = _parse(text, f"URDF file {str(path)!r}")
        clipped = check_urdf_bodies(root, f"URDF file {str(path)!r}",
                                    inertia_tolerance=inertia_tolerance)
        arm_model, arm_collision, arm_visual = _build_pinocchio_models(
            path, package_dirs, xml=ET.tostring(root, encoding="unicode") if clipped else None)
        source = str(path)
    locked = {}
    if locked_joints:
        arm_model, (arm_collision, arm_visual), locked = _lock_joints(
            arm_model, [arm_collision, arm_visual], locked_joints)
    if source is not None:  # after the locked joints' names were checked
        check_mimic_joints(root, f"URDF file {source!r}", list(locked))
    arm_frames = [f.name for f in arm_model.frames
                  if f.type == pin.FrameType.BODY and f.parentJoint > 0]
    if end_tip_frame is None:
        end_tip_frame = default_end_tip_frame(arm_model)
    elif end_tip_frame not in arm_frames and not any(
            f.name == end_tip_frame and f.parentJoint > 0 for f in arm_model.frames):
        where = ("is the world frame" if end_tip_frame == "universe"
                 else "is a frame of the compliant base"
                 if end_tip_frame in (MOUNT_BODY_NAME, *MOUNT_JOINT_NAMES.values())
                 else "is a frame of the arm's fixed root, which the arm cannot move"
                 if arm_model.existFrame(end_tip_frame) else "is not a frame of the arm")
        raise ModelError(f"end-tip frame {end_tip_frame!r} {where}; choose a frame that an "
                         f"arm joint moves: {arm_frames}")
    taken = {f.name for f in arm_model.frames} | set(arm_model.names)
    joint_names = []
    for a in axes:
        joint_names.append(_unused(_AXES[a][1], taken))
        taken.add(joint_names[-1])
    body_name = _unused(MOUNT_BODY_NAME, taken)
    base = pin.Model()
    base.name = f"{arm_model.name}_on_{''.join(axes)}_base"
    parent = 0
    for a, jname in zip(axes, joint_names, strict=True):
        parent = base.addJoint(parent, _AXES[a][0](), pin.SE3.Identity(), jname)
        base.addJointFrame(parent)
    base.appendBodyToJoint(parent, pin.Inertia(base_mass, np.zeros(3), inertia), pin.SE3.Identity())
    body_frame = base.addBodyFrame(body_name, parent, pin.SE3.Identity(),
                                   base.getFrameId(base.names[parent], pin.FrameType.JOINT))
    mount = pin.SE3.Identity() if mount is None else mount
    renamed = _distinct_frame_names(arm_model)
    try:
        model = pin.appendModel(base, arm_model, body_frame, mount)
        # Geometry objects name their parent joint by index: re-attach each model's
        # geometry to the combined tree (the collision model too, not only the visual).
        visual, collision = (
            pin.appendModel(base, arm_model, pin.GeometryModel(), g, body_frame, mount)[1]
            if g is not None else None
            for g in (arm_visual, arm_collision))
    except ValueError as exc:
        raise ModelError(f"cannot mount the arm on the base: {exc} (the base uses the names "
                         f"{joint_names} and {body_name!r})") from None
    finally:
        if renamed:
            _restore_frame_names(arm_model)
    _restore_frame_names(model)
    model.name = base.name
    if gravity is not None:
        model.gravity.linear = _checks.vector(gravity, 3, "gravity")
    k = 6 if axes == ("free",) else len(axes)
    if joint_damping is None:
        joint_damping = np.asarray(model.damping[k:])
    spec = None
    if source is not None:
        spec = {"kind": "mount", "arm": example or source, "axes": list(axes),
                "base_mass": base_mass, "base_stiffness": _as_list(base_stiffness),
                "base_damping": _as_list(base_damping),
                "joint_damping": _as_list(joint_damping), "base_inertia": inertia.tolist(),
                "mount": np.asarray(mount.homogeneous).tolist(), "locked_joints": locked,
                "end_tip_frame": end_tip_frame,
                "package_dirs": ([str(Path(d).resolve()) for d in package_dirs or []]
                                 if example is None else []),
                "gravity": model.gravity.linear.tolist(),
                "inertia_tolerance": inertia_tolerance}
    return FlexibleBaseRobot(
        model, base_joints=joint_names, base_stiffness=base_stiffness,
        base_damping=base_damping, joint_damping=joint_damping, end_tip_frame=end_tip_frame,
        visual_model=visual, collision_model=collision, name=model.name, source=source,
        spec=spec)


def robot_from_spec(spec: Mapping) -> FlexibleBaseRobot:
    """Build again the robot that a :attr:`FlexibleBaseRobot.spec` describes (saved
    runs carry it in their metadata as ``robot_spec``).

    Raises:
        ModelError: the spec is not one flexctrl wrote, or its URDF is not on this
            machine.
    """
    if not isinstance(spec, Mapping) or "kind" not in spec:
        raise ModelError(f"a robot spec is a mapping with a 'kind', got {spec!r}")
    kind = spec["kind"]
    if kind == "paper":  # the paper's robot, Table 1 (flexctrl.paper.paper_robot)
        robot = load_robot(urdf_directory() / PAPER_URDF_NAME)
        robot.spec = {"kind": "paper"}
        return robot
    args = {key: value for key, value in spec.items() if key != "kind"}
    if kind == "urdf":
        return load_robot(args.pop("urdf"), **args)
    if kind == "mount":
        mount = args.pop("mount")
        return mount_on_compliant_base(args.pop("arm"), mount=pin.SE3(np.asarray(mount)),
                                       **args)
    raise ModelError(f"unknown robot spec kind {kind!r} (expected 'paper', 'urdf' or 'mount')")
