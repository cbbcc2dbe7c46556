"""Write a flexible-base robot out as one URDF file, so that other tools (and
:func:`flexctrl.load_robot`) load exactly the robot flexctrl simulates.

:func:`write_urdf` turns a mounted robot (:func:`flexctrl.mount_on_compliant_base` from a
URDF) into a single URDF: the base joints as a chain, the locked joints as fixed joints,
damping in ``<dynamics damping>`` and the springs in flexctrl's ``<flexctrl>`` block (see
``urdf/flexible_base_3link.urdf``). The URDF is read and written with yourdfpy
(``pip install "flexctrl[urdf]"``), which keeps links, inertials, visuals, collisions,
materials, joint origins, axes, limits and dynamics, and drops what Pinocchio does not
use either: ``<transmission>``, ``<mimic>``, ``<safety_controller>``, ``<calibration>``,
``<gazebo>`` and comments.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._atomic import resolve_target, write_atomically
from ..errors import ModelError

if TYPE_CHECKING:
    from .robot import FlexibleBaseRobot

#: Base axis name -> (URDF joint type, unit axis).
_AXES = {
    "x": ("prismatic", (1.0, 0.0, 0.0)), "y": ("prismatic", (0.0, 1.0, 0.0)),
    "z": ("prismatic", (0.0, 0.0, 1.0)), "rx": ("revolute", (1.0, 0.0, 0.0)),
    "ry": ("revolute", (0.0, 1.0, 0.0)), "rz": ("revolute", (0.0, 0.0, 1.0)),
}
#: Pinocchio's default gravity, which a URDF cannot change.
_DEFAULT_GRAVITY = np.array([0.0, 0.0, -9.81])
#: Spec entries of a ``kind == "urdf"`` robot that override what its file says.
_OVERRIDES = ("base_joints", "base_stiffness", "base_damping", "joint_damping", "base_rest",
              "end_tip_frame", "gravity")
#: Name of the fixed joint that carries the arm's root link on the base body.
MOUNT_JOINT_NAME = "flexible_base_mount"
#: New name of an arm link called ``world`` (the exported file's root is ``world``).
ARM_WORLD = "arm_world"


def write_urdf(robot: FlexibleBaseRobot, path: str | Path) -> Path:
    """Write ``robot`` as one URDF file that :func:`flexctrl.load_robot` loads back to
    the same robot (same joints, masses, K_b, D_b, D_m, effort limits, end-tip frame).

    * ``robot.spec["kind"] == "mount"`` (a URDF arm on a compliant mount): the arm's
      URDF plus the base, a chain of one joint per base axis, root first, named as in
      the robot (``flex_x`` ... ``flex_rz``: prismatic along, or revolute about, the x, y,
      z axis of the frame the chain has reached), joined by massless links
      ``<joint>_link``; the last joint carries the base body ``flexible_base`` (mass in
      kg, inertia in kg m^2 about its origin), to which the arm's root link is fixed at
      the mount placement (joint ``flexible_base_mount``). The root of the file is the
      link ``world``; an arm link called ``world`` (the UR5's root) is renamed
      ``arm_world``, since URDF readers such as MuJoCo's take any link called
      ``world`` for the ground. Each locked joint becomes a fixed joint at its locked
      position, folded into its origin (turned by the angle about its axis, rad, or
      moved along it, m); a joint locked without a position sits at Pinocchio's
      neutral (0). Every other arm joint
      keeps its URDF limits; its ``<dynamics damping>`` is D_m's (N m s/rad, or N s/m
      for a prismatic joint), the base joints' is D_b's (N s/m, N m s/rad).
    * ``kind == "paper"`` or ``"urdf"``: the source URDF, copied byte for byte - unless
      the robot was loaded with overrides of what the file says (stiffness, damping,
      base joints, rest, end-tip frame, gravity) or the file names meshes by relative
      paths, in which case it is rewritten as above (without the mount).

    The ``<flexctrl>`` block lists every base joint with its stiffness (K_b's diagonal,
    N/m or N m/rad) and rest position (m or rad), and the end-tip frame. Mesh filenames:
    ``package://`` URIs and absolute paths are kept as written (load with the same
    ``package_dirs`` as the original, e.g. example-robot-data's ``share`` folder);
    relative paths are made absolute against the source URDF's folder, so the file
    can live anywhere. A gravity other than Pinocchio's default ``[0, 0, -9.81]`` m/s^2
    is recorded as ``<flexctrl><gravity xyz=.../>`` for the reader, but
    :func:`flexctrl.load_robot` does not read it (pass ``gravity=``); a warning says so.

    The file is written to a temporary file in the same folder and moved into place
    with ``os.replace``: a failed write leaves an existing file at ``path`` intact.

    Args:
        robot: the robot to write.
        path: the URDF file to write (its folder must exist).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ModelError: the robot was built from a bare Pinocchio model (``robot.spec`` is
            None: no URDF to start from), its K_b, D_b or D_m is not diagonal (URDF
            holds one damping, and the block one stiffness, per joint), its source URDF
            is gone, or a name the base needs is taken by the arm.
        OSError: the file cannot be written (the previous file, if any, is intact).
    """
    path = Path(path)
    resolve_target(path, "URDF file")  # a device, a FIFO: refused before any work
    spec = robot.spec
    if spec is None:
        raise ModelError(
            f"robot {robot.name!r} was built from a Pinocchio model, not from a URDF "
            "(robot.spec is None): there is no URDF to write it from; build it with "
            "load_robot or mount_on_compliant_base from a URDF file")
    kind = spec.get("kind")
    if kind == "mount" and robot.free_flyer:
        raise ModelError(f"write_urdf does not export a free-flyer base (robot {robot.name!r}, "
                         "axes=('free',)); write the arm's URDF with a 'floating' root joint "
                         "instead (see urdf/free_floating_planar_4link.urdf) and load it "
                         "with load_robot")
    if kind == "mount":
        source = _mount_source(robot)
        text = _render(robot, source, mount=True)
    elif kind in ("paper", "urdf"):
        source = Path(robot.source or spec.get("urdf", ""))
        if not source.is_file():
            raise ModelError(f"the source URDF of robot {robot.name!r}, {str(source)!r}, "
                             "does not exist")
        overrides = [key for key in _OVERRIDES if spec.get(key) is not None]
        if overrides or _relative_meshes(source):
            text = _render(robot, source, mount=False)
        else:
            data = source.read_bytes()
            return write_atomically(path, lambda f: f.write(data))
    else:
        raise ModelError(f"unknown robot spec kind {kind!r} (expected 'mount', 'paper' or "
                         "'urdf')")
    encoded = text.encode("utf-8")
    return write_atomically(path, lambda f: f.write(encoded))


# ----------------------------------------------------------------------- helpers
def _spec(robot: FlexibleBaseRobot) -> dict:
    """The robot's spec; :func:`write_urdf` refused a robot without one already."""
    assert robot.spec is not None, "write_urdf checks the spec first"
    return robot.spec


def _mount_source(robot: FlexibleBaseRobot) -> Path:
    from .loaders import EXAMPLE_ROBOTS, example_robot_urdf

    arm = _spec(robot)["arm"]
    source = Path(robot.source) if robot.source else (
        example_robot_urdf(arm)[0] if arm in EXAMPLE_ROBOTS else Path(arm))
    if not source.is_file():
        raise ModelError(f"the arm URDF of robot {robot.name!r}, {str(source)!r}, does "
                         "not exist")
    return source


def _relative_meshes(source: Path) -> bool:
    """Whether the URDF names a mesh or texture by a relative path."""
    try:
        root = ET.parse(source).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"URDF file {str(source)!r} does not parse as XML: {exc}") from None
    names = [el.get("filename", "") for el in root.iter() if el.tag in ("mesh", "texture")]
    return any(_is_relative(n) for n in names)


def _is_relative(filename: str) -> bool:
    return bool(filename) and "://" not in filename and not os.path.isabs(filename)


def _diagonal(matrix: np.ndarray, name: str, robot: FlexibleBaseRobot) -> np.ndarray:
    off = matrix - np.diag(np.diag(matrix))
    if np.any(off != 0.0):
        raise ModelError(
            f"{name} of robot {robot.name!r} is not diagonal (largest off-diagonal entry "
            f"{np.abs(off).max():.3g}): a URDF holds one value per joint, so it cannot be "
            "written")
    return np.diag(matrix).copy()


def _fold(joint, position: float) -> np.ndarray:
    """The origin of ``joint`` with the joint held at ``position``."""
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
    axis = axis / np.linalg.norm(axis)
    motion = np.eye(4)
    if joint.type in ("revolute", "continuous"):
        c, s = np.cos(position), np.sin(position)
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                      [-axis[1], axis[0], 0.0]])
        motion[:3, :3] = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    elif joint.type == "prismatic":
        motion[:3, 3] = axis * position
    elif position != 0.0:
        raise ModelError(f"locked joint {joint.name!r} of type {joint.type!r} can only be "
                         "written at its neutral position")
    return origin @ motion


def _render(robot: FlexibleBaseRobot, source: Path, *, mount: bool) -> str:
    """The URDF text of ``robot``, from its source URDF (yourdfpy)."""
    try:
        import yourdfpy
        from lxml import etree
    except ImportError:
        raise ModelError("writing a URDF needs yourdfpy: pip install 'flexctrl[urdf]'"
                         ) from None
    K_b = _diagonal(robot.K_b, "the base stiffness K_b", robot)
    D_b = _diagonal(robot.D_b, "the base damping D_b", robot)
    D_m = _diagonal(robot.D_m, "the joint damping D_m", robot)
    try:
        urdf = yourdfpy.URDF.load(str(source), build_scene_graph=False, load_meshes=False,
                                  filename_handler=yourdfpy.filename_handler_null)
    except Exception as exc:  # yourdfpy raises what its parser raises
        raise ModelError(f"URDF file {str(source)!r} could not be read by yourdfpy: "
                         f"{exc}") from None
    model = urdf.robot
    joints = {j.name: j for j in model.joints}
    links = {link.name for link in model.links}

    # Mesh and texture filenames: package:// and absolute kept, relative made absolute.
    folder = source.resolve().parent
    for link in model.links:
        for item in [*link.visuals, *link.collisions]:
            mesh = item.geometry.mesh if item.geometry is not None else None
            if mesh is not None and _is_relative(mesh.filename):
                mesh.filename = str(folder / mesh.filename)
    for material in [*model.materials, *(v.material for link in model.links
                                          for v in link.visuals if v.material is not None)]:
        if material.texture is not None and _is_relative(material.texture.filename):
            material.texture.filename = str(folder / material.texture.filename)

    arm_names = robot.arm_joint_names if mount else list(robot.model.names)[1:]
    missing = [n for n in arm_names if n not in joints]
    if missing:
        raise ModelError(f"joints {missing} of robot {robot.name!r} are not in {str(source)!r}")

    if mount:
        spec = _spec(robot)
        locked = dict(spec.get("locked_joints") or {})
        # every movable joint of the URDF that the robot does not move was locked
        # (at the given position, or at Pinocchio's neutral, 0)
        for joint in model.joints:
            if joint.type != "fixed" and joint.name not in robot.arm_joint_names:
                joint.origin = _fold(joint, float(locked.get(joint.name) or 0.0))
                joint.type = "fixed"
                joint.axis = joint.limit = joint.dynamics = joint.mimic = None
                joint.calibration = joint.safety_controller = None
        _add_base(robot, yourdfpy, model, links, joints, D_b)

    for i, name in enumerate(robot.base_joint_names if not mount else ()):
        joints[name].dynamics = _dynamics(yourdfpy, joints[name], D_b[i])
    for i, name in enumerate(robot.arm_joint_names):
        joints[name].dynamics = _dynamics(yourdfpy, joints[name], D_m[i])

    root = urdf.write_xml().getroot()
    root.insert(0, etree.Comment(
        f" Written by flexctrl.write_urdf from {source} (robot {robot.name!r}, k = "
        f"{robot.k} base coordinates, n = {robot.n} arm joints). SI units. "))
    block = etree.SubElement(root, "flexctrl")
    for name, stiffness, rest in zip(robot.base_joint_names, K_b, robot.base_rest,
                                     strict=True):
        etree.SubElement(block, "compliant_joint", attrib={
            "name": name, "stiffness": repr(float(stiffness)),
            "rest_position": repr(float(rest))})
    tip = ARM_WORLD if mount and robot.end_tip_frame == "world" else robot.end_tip_frame
    etree.SubElement(block, "end_tip", attrib={"frame": tip})
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    if not np.array_equal(gravity, _DEFAULT_GRAVITY):
        etree.SubElement(block, "gravity",
                         attrib={"xyz": " ".join(repr(float(g)) for g in gravity)})
        warnings.warn(f"robot {robot.name!r} has gravity {gravity.tolist()} m/s^2, which a URDF "
                      "cannot hold: it is recorded in <flexctrl><gravity>, but load_robot "
                      "uses Pinocchio's default unless given gravity=...", stacklevel=3)
    return etree.tostring(root, xml_declaration=True, encoding="utf-8",
                          pretty_print=True).decode("utf-8")


def _dynamics(yourdfpy, joint, damping: float):
    friction = None if joint.dynamics is None else joint.dynamics.friction
    return yourdfpy.Dynamics(damping=repr(float(damping)), friction=friction)


def _add_base(robot: FlexibleBaseRobot, yourdfpy, model, links: set, joints: dict,
              D_b: np.ndarray) -> None:
    """Prepend the base chain, the base body and the mount joint to ``model``."""
    from .mounting import MOUNT_BODY_NAME
    spec = _spec(robot)
    children = {j.child for j in model.joints}
    roots = [link.name for link in model.links if link.name not in children]
    if len(roots) != 1:
        raise ModelError(f"the arm URDF has {len(roots)} root links {roots}; expected one")
    ground = "world"
    chain = [*(f"{name}_link" for name in robot.base_joint_names[:-1]), MOUNT_BODY_NAME]
    renamed = {ground: ARM_WORLD} if ground in links else {}
    taken = sorted(({*chain, *renamed.values()} & links)
                   | ({*robot.base_joint_names, MOUNT_JOINT_NAME} & set(joints)))
    if taken:
        raise ModelError(f"the arm URDF already has links or joints named {taken}, which "
                         "the exported base needs")
    # A link called "world" that is not the root is the ground to MuJoCo's URDF importer
    # (it would weld the arm to the ground): the arm's "world" becomes "arm_world".
    for link in model.links:
        link.name = renamed.get(link.name, link.name)
    for joint in model.joints:
        joint.parent = renamed.get(joint.parent, joint.parent)
        joint.child = renamed.get(joint.child, joint.child)
    root = renamed.get(roots[0], roots[0])
    inertia = np.asarray(spec["base_inertia"], dtype=np.float64)
    new_links = [yourdfpy.Link(name=ground)]
    new_links += [yourdfpy.Link(name=name) for name in chain[:-1]]  # massless
    new_links.append(yourdfpy.Link(name=MOUNT_BODY_NAME, inertial=yourdfpy.Inertial(
        origin=np.eye(4), mass=float(spec["base_mass"]), inertia=inertia)))
    pm = robot.model
    new_joints = []
    parent = ground
    for i, (axis, name, child) in enumerate(zip(spec["axes"], robot.base_joint_names, chain,
                                                strict=True)):
        joint_type, direction = _AXES[axis]
        v = pm.joints[robot.base_joint_ids[i]].idx_v
        new_joints.append(yourdfpy.Joint(
            name=name, type=joint_type, parent=parent, child=child, origin=np.eye(4),
            axis=np.array(direction),
            limit=yourdfpy.Limit(effort=float(pm.effortLimit[v]),
                                 velocity=float(pm.velocityLimit[v]),
                                 lower=float(pm.lowerPositionLimit[v]),
                                 upper=float(pm.upperPositionLimit[v])),
            dynamics=yourdfpy.Dynamics(damping=repr(float(D_b[i])))))
        parent = child
    new_joints.append(yourdfpy.Joint(
        name=MOUNT_JOINT_NAME, type="fixed", parent=MOUNT_BODY_NAME, child=root,
        origin=np.asarray(spec["mount"], dtype=np.float64)))
    model.links[:0] = new_links
    model.joints[:0] = new_joints
