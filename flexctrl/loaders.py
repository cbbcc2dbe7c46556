"""Building a :class:`~flexctrl.robot.FlexibleBaseRobot`: from a URDF whose compliant
joints are in the file (:func:`load_robot`, :func:`paper_robot`), by mounting any
fixed-base arm on a compliant base (:func:`mount_on_compliant_base`), from
example-robot-data by name (:func:`example_robot_urdf`), and again from the spec a
saved run carries (:func:`robot_from_spec`).
"""

from __future__ import annotations

import importlib.metadata
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import _checks
from .errors import ModelError
from .robot import FlexibleBaseRobot

#: Name of the paper robot's URDF, shipped with flexctrl.
PAPER_URDF_NAME = "flexible_base_3link.urdf"

#: Robots of example-robot-data by short name: URDF path under its ``robots/`` folder.
EXAMPLE_ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "iiwa": "iiwa_description/urdf/iiwa.urdf",
}


def urdf_directory() -> Path:
    """The folder that holds flexctrl's URDFs (``urdf/`` of the source tree, or
    ``flexctrl/urdf`` inside an installed wheel)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "urdf", here.parent / "urdf"):
        if (candidate / PAPER_URDF_NAME).is_file():
            return candidate
    raise ModelError(f"flexctrl's urdf folder with {PAPER_URDF_NAME} was not found next to {here}")


@dataclass(frozen=True)
class CompliantJointSpec:
    """One ``<compliant_joint>`` of a URDF's ``<flexctrl>`` block.

    Attributes:
        name: joint name.
        stiffness: spring stiffness to the ground, N/m (prismatic) or N m/rad (revolute).
        rest_position: joint position at which the spring is relaxed, m or rad.
    """

    name: str
    stiffness: float
    rest_position: float = 0.0


@dataclass(frozen=True)
class FlexctrlBlock:
    """What a URDF's ``<flexctrl>`` block says (empty for a plain URDF)."""

    compliant_joints: tuple[CompliantJointSpec, ...] = ()
    end_tip_frame: str | None = None


def read_flexctrl_block(urdf: str | ET.Element, source: str = "URDF") -> FlexctrlBlock:
    """Parse the ``<flexctrl>`` block of a URDF (its text, or its parsed root element):
    compliant joints and end-tip frame."""
    block = _parse(urdf, source).find("flexctrl")
    if block is None:
        return FlexctrlBlock()
    joints = []
    for el in block.findall("compliant_joint"):
        name = el.get("name")
        if not name:
            raise ModelError(f"{source}: <compliant_joint> without a name attribute")
        try:
            stiffness = float(el.get("stiffness", "nan"))
            rest = float(el.get("rest_position", "0"))
        except ValueError:
            raise ModelError(f"{source}: <compliant_joint name={name!r}> has a non-numeric "
                             "stiffness or rest_position") from None
        if not np.isfinite(stiffness):
            raise ModelError(f"{source}: <compliant_joint name={name!r}> needs a finite "
                             "stiffness attribute")
        joints.append(CompliantJointSpec(name, stiffness, rest))
    tip = block.find("end_tip")
    return FlexctrlBlock(tuple(joints), tip.get("frame") if tip is not None else None)


def _read_urdf(urdf_path: str | Path) -> tuple[Path, str]:
    path = Path(urdf_path)
    if path.is_dir():
        raise ModelError(f"URDF file {str(path)!r} is a directory, not a URDF file")
    if not path.is_file():
        raise ModelError(f"URDF file {str(path)!r} does not exist")
    try:
        return path, path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"URDF file {str(path)!r} cannot be read: {exc}") from None


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _parse(urdf: str | ET.Element, source: str) -> ET.Element:
    """The URDF's root element, parsed once (a parsed root is passed through)."""
    if isinstance(urdf, ET.Element):
        return urdf
    try:
        return ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise ModelError(f"{source} does not parse as XML: {exc}") from None


def check_urdf_bodies(urdf: str | ET.Element, source: str = "URDF") -> None:
    """Refuse what Pinocchio would load without complaint but flexctrl cannot simulate:
    a link whose mass is negative or not finite, or whose rotational inertia is not a
    finite positive semi-definite matrix.

    Raises:
        ModelError: naming the link.
    """
    for link in _parse(urdf, source).iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name", "?")
        mass_el = inertial.find("mass")
        try:
            mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
        except ValueError:
            raise ModelError(f"{source}: link {name!r} has a non-numeric mass "
                             f"{mass_el.get('value')!r}") from None
        if not (np.isfinite(mass) and mass >= 0.0):
            raise ModelError(f"{source}: link {name!r} has mass {mass:g} kg; a mass must be "
                             "finite and >= 0")
        inertia_el = inertial.find("inertia")
        if inertia_el is None:
            continue
        try:
            xx, xy, xz, yy, yz, zz = (float(inertia_el.get(key, "0")) for key in _INERTIA_KEYS)
        except ValueError:
            raise ModelError(f"{source}: link {name!r} has a non-numeric <inertia> "
                             "entry") from None
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if not np.all(np.isfinite(inertia)):
            raise ModelError(f"{source}: link {name!r} has a non-finite <inertia>")
        smallest = float(np.linalg.eigvalsh(inertia)[0])
        if smallest < -1e-12 * max(1.0, float(np.abs(inertia).max())):
            raise ModelError(f"{source}: link {name!r} has an <inertia> that is not positive "
                             f"semi-definite (smallest eigenvalue {smallest:g} kg m^2)")


def check_mimic_joints(urdf: str | ET.Element, source: str = "URDF",
                       locked_joints: Sequence[str] = ()) -> None:
    """Refuse a ``<mimic>`` joint (Pinocchio ignores the tag, so the joint would move on
    its own) unless it is in ``locked_joints``.

    Raises:
        ModelError: naming the joint and the joint it mimics.
    """
    locked = set(locked_joints)
    for joint in _parse(urdf, source).iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and joint.get("name") not in locked:
            raise ModelError(
                f"{source}: joint {joint.get('name')!r} mimics joint {mimic.get('joint')!r} "
                "(<mimic>), which Pinocchio ignores: it would move as an independent joint. "
                "Lock it (mount_on_compliant_base(..., locked_joints=[...])) or remove the "
                "<mimic> tag to make it a joint of its own")


def _build_pinocchio_models(path: Path, package_dirs, root_joint=None):
    """Pinocchio model + collision + visual geometry from a URDF whose XML the caller
    has parsed (and so checked), with a clear error."""
    dirs = [str(path.parent)] + [str(d) for d in (package_dirs or [])]
    try:
        if root_joint is None:
            model, collision, visual = pin.buildModelsFromUrdf(str(path), package_dirs=dirs)
        else:
            model, collision, visual = pin.buildModelsFromUrdf(
                str(path), package_dirs=dirs, root_joint=root_joint)
    except (ValueError, RuntimeError, OSError) as exc:
        # Geometry may fail (missing meshes) where kinematics would not: keep the model.
        try:
            model = (pin.buildModelFromUrdf(str(path)) if root_joint is None
                     else pin.buildModelFromUrdf(str(path), root_joint))
        except (ValueError, RuntimeError, OSError) as exc2:
            raise ModelError(f"URDF file {str(path)!r} could not be loaded by Pinocchio: "
                             f"{exc2}") from None
        warnings.warn(f"URDF file {str(path)!r}: geometry not loaded ({exc}); the robot has no "
                      "visual model (pass package_dirs to find its meshes)", stacklevel=3)
        collision = visual = None
    return model, collision, visual


def _as_list(value) -> list | float | None:
    """A JSON-friendly copy of a scalar / array argument (for robot specs)."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def load_robot(
    urdf_path: str | Path,
    *,
    base_joints: str | Sequence[str] | None = None,
    base_stiffness: ArrayLike | None = None,
    base_damping: ArrayLike | None = None,
    joint_damping: ArrayLike | None = None,
    base_rest: ArrayLike | None = None,
    end_tip_frame: str | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    gravity: ArrayLike | None = None,
) -> FlexibleBaseRobot:
    """Load a flexible-base robot from a URDF whose base joints are in the file.

    Every argument left at ``None`` is read from the URDF: the base joints and
    their stiffness and rest position from the ``<flexctrl>`` block (see
    ``urdf/flexible_base_3link.urdf``), damping from ``<dynamics damping>``, the
    end-tip frame from ``<flexctrl><end_tip frame=.../>``.

    Args:
        urdf_path: path of the URDF file.
        base_joints: names of the compliant base joints, root first.
        base_stiffness: ``K_b``, N/m or N m/rad (scalar, k-vector or k x k).
        base_damping: ``D_b``, N s/m or N m s/rad.
        joint_damping: ``D_m``, N m s/rad.
        base_rest: base position at which the springs are relaxed, m or rad.
        end_tip_frame: name of the end-tip frame.
        package_dirs: extra folders in which to look for meshes.
        gravity: gravity vector in the world frame, m/s^2 (Pinocchio's default
            ``[0, 0, -9.81]`` if omitted).

    Raises:
        ModelError: the file is missing or does not parse, a named joint or frame is
            not in it, or the base is not at the root of the tree.
    """
    spec = {"kind": "urdf", "urdf": str(Path(urdf_path).resolve()),
            "base_joints": None if base_joints is None else list(_checks.names(
                base_joints, "base_joints")),
            "base_stiffness": _as_list(base_stiffness), "base_damping": _as_list(base_damping),
            "joint_damping": _as_list(joint_damping), "base_rest": _as_list(base_rest),
            "end_tip_frame": end_tip_frame,
            "package_dirs": [str(d) for d in package_dirs or []],
            "gravity": _as_list(gravity)}
    path, text = _read_urdf(urdf_path)
    source = f"URDF file {str(path)!r}"
    root = _parse(text, source)
    block = read_flexctrl_block(root, source)
    check_urdf_bodies(root, source)
    check_mimic_joints(root, source)
    model, collision, visual = _build_pinocchio_models(path, package_dirs)

    if base_joints is None:
        if not block.compliant_joints:
            raise ModelError(f"URDF file {str(path)!r} names no compliant joint: pass base_joints")
        base_joints = tuple(j.name for j in block.compliant_joints)
    base_joints = _checks.names(base_joints, "base_joints")
    for jn in base_joints:
        if not model.existJointName(jn):
            raise ModelError(f"base joint {jn!r} is not in the model; its joints are "
                             f"{list(model.names)[1:]}")
    specs = {j.name: j for j in block.compliant_joints}
    if base_stiffness is None:
        missing = [j for j in base_joints if j not in specs]
        if missing:
            raise ModelError(f"no stiffness for base joint(s) {missing} in {str(path)!r}: "
                             "pass base_stiffness")
        base_stiffness = [specs[j].stiffness for j in base_joints]
    if base_rest is None:
        base_rest = [specs[j].rest_position if j in specs else 0.0 for j in base_joints]
    if end_tip_frame is None:
        if block.end_tip_frame is None:
            raise ModelError(f"URDF file {str(path)!r} names no end-tip frame: pass end_tip_frame")
        end_tip_frame = block.end_tip_frame
    if gravity is not None:
        model.gravity.linear = _checks.vector(gravity, 3, "gravity")
    return FlexibleBaseRobot(
        model, base_joints=base_joints, base_stiffness=base_stiffness,
        base_damping=base_damping, joint_damping=joint_damping, base_rest=base_rest,
        end_tip_frame=end_tip_frame, visual_model=visual, collision_model=collision,
        name=model.name, source=str(path), spec=spec)


def example_robot_urdf(robot: str) -> tuple[Path, Path]:
    """A URDF shipped by the ``example-robot-data`` package (``pip install
    "flexctrl[examples]"``), and the folder to pass as ``package_dirs`` for its meshes.

    We read the package's files directly (its data files are its public interface
    and need no loader module).

    Args:
        robot: a short name of :data:`EXAMPLE_ROBOTS` (``"panda"``, ``"ur5"``, ...) or a
            path under ``example-robot-data/robots``, e.g.
            ``"ur_description/urdf/ur5_robot.urdf"``.
    """
    relative = EXAMPLE_ROBOTS.get(robot, robot)
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise ModelError("example-robot-data is not installed: pip install "
                         "'flexctrl[examples]'") from None
    suffix = "example-robot-data/robots/" + relative.lstrip("/")
    for f in files:
        if str(f).endswith(suffix):
            path = Path(f.locate())
            return path, path.parents[len(Path(relative).parts) + 1]
    raise ModelError(f"example-robot-data has no {relative!r} (short names: "
                     f"{sorted(EXAMPLE_ROBOTS)})")


def paper_robot() -> FlexibleBaseRobot:
    """The planar three-link arm on a one-DOF flexible base of Table 1.

    Base: 0.4 kg on a spring of 191 N/m and a damper of 0.33 N s/m along world x.
    Arm: three 0.1 m links of 0.025 kg (centre of mass at 0.05 m, inertia 0.0135,
    0.0135, 0.00307 kg m^2 about the joint), point masses 0.285, 0.285 and 0.095 kg at
    joints 2, 3 and the end-tip, joint damping 0.05 N m s/rad. See
    ``urdf/flexible_base_3link.urdf`` for the reading of Table 1.
    """
    robot = load_robot(urdf_directory() / PAPER_URDF_NAME)
    robot.spec = {"kind": "paper"}
    return robot


_AXES = {
    "x": (pin.JointModelPX, "flex_x"), "y": (pin.JointModelPY, "flex_y"),
    "z": (pin.JointModelPZ, "flex_z"), "rx": (pin.JointModelRX, "flex_rx"),
    "ry": (pin.JointModelRY, "flex_ry"), "rz": (pin.JointModelRZ, "flex_rz"),
}

#: Names the mount adds to the model: one joint per axis and the base body's frame.
MOUNT_JOINT_NAMES = {axis: name for axis, (_, name) in _AXES.items()}
MOUNT_BODY_NAME = "flexible_base"


def _lock_joints(model: pin.Model, geometries: list, locked: Mapping[str, float] | Sequence[str]):
    """The arm with ``locked`` joints welded at the given positions (Pinocchio's
    ``buildReducedModel``), and its geometry models re-attached to the reduced tree."""
    positions = dict(locked) if isinstance(locked, Mapping) else dict.fromkeys(locked)
    q_ref = pin.neutral(model)
    ids = []
    for name, value in positions.items():
        if not model.existJointName(name):
            raise ModelError(f"locked joint {name!r} is not in the arm; its joints are "
                             f"{list(model.names)[1:]}")
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if value is not None:
            if joint.nq != 1:
                raise ModelError(f"locked joint {name!r} has nq = {joint.nq}: give no "
                                 "position for it (it is locked at Pinocchio's neutral)")
            q_ref[joint.idx_q] = _checks.vector(value, 1, f"position of locked joint {name!r}")[0]
        ids.append(jid)
    present = [g for g in geometries if g is not None]
    if present:
        reduced, reduced_geoms = pin.buildReducedModel(model, present, ids, q_ref)
        it = iter(reduced_geoms)
        geoms = [next(it) if g is not None else None for g in geometries]
    else:
        reduced, geoms = pin.buildReducedModel(model, ids, q_ref), list(geometries)
    reduced.name = model.name
    # every locked joint is recorded (those with nq != 1 at Pinocchio's neutral: None)
    return reduced, geoms, {n: (float(q_ref[model.joints[model.getJointId(n)].idx_q])
                                if model.joints[model.getJointId(n)].nq == 1 else None)
                            for n in positions}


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
    end_tip_frame: str,
    base_damping: ArrayLike = 0.0,
    joint_damping: ArrayLike | None = None,
    base_inertia: ArrayLike | None = None,
    mount: pin.SE3 | None = None,
    locked_joints: Mapping[str, float] | Sequence[str] | None = None,
    visual_model: pin.GeometryModel | None = None,
    collision_model: pin.GeometryModel | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    gravity: ArrayLike | None = None,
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
    come first. Links welded to the arm's root (its fixed base) ride on the compliant
    base and add to its mass.

    Args:
        arm: URDF path, a short name of :data:`EXAMPLE_ROBOTS` (``"panda"``), or a
            Pinocchio model of a fixed-base arm.
        axes: base directions, root first; k = len(axes).
        base_mass: mass of the base body, kg (> 0).
        base_stiffness: ``K_b`` (scalar, k-vector or k x k), N/m or N m/rad.
        end_tip_frame: frame of the arm that the end-tip tasks control.
        base_damping: ``D_b``, N s/m or N m s/rad.
        joint_damping: ``D_m``; defaults to the arm's ``<dynamics damping>``.
        base_inertia: rotational inertia of the base body about its centre, 3 x 3,
            kg m^2 (needed when ``axes`` has rotations; a solid sphere of radius
            5 cm by default).
        mount: placement of the arm's root in the base frame (identity by default).
        locked_joints: arm joints to weld, by name (at Pinocchio's neutral) or as a
            mapping name -> position (rad or m), e.g. the Panda's fingers
            ``{"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}``.
        visual_model, collision_model: the arm's geometry when ``arm`` is a model.
        package_dirs: extra folders in which to look for meshes.
        gravity: gravity vector, m/s^2 (Pinocchio's default ``[0, 0, -9.81]`` if
            omitted).
    """
    axes = tuple(axes)
    bad = [a for a in axes if a not in _AXES]
    if bad or not axes:
        raise ModelError(f"unknown base axes {bad or axes}; choose among {sorted(_AXES)}")
    if len(set(axes)) != len(axes):
        raise ModelError(f"base axes repeat: {axes}")
    base_mass = _checks.positive(base_mass, "base_mass")
    inertia = (np.eye(3) * 0.4 * base_mass * 0.05**2 if base_inertia is None
               else _base_inertia(base_inertia))
    source = None
    example = None
    if isinstance(arm, pin.Model):
        arm_model, arm_collision, arm_visual = arm, collision_model, visual_model
    else:
        if isinstance(arm, str) and arm in EXAMPLE_ROBOTS:
            example = arm
            arm, package = example_robot_urdf(arm)
            package_dirs = [*(package_dirs or []), package]
        path, text = _read_urdf(arm)
        root = _parse(text, f"URDF file {str(path)!r}")
        check_urdf_bodies(root, f"URDF file {str(path)!r}")
        arm_model, arm_collision, arm_visual = _build_pinocchio_models(path, package_dirs)
        source = str(path)
    locked = {}
    if locked_joints:
        arm_model, (arm_collision, arm_visual), locked = _lock_joints(
            arm_model, [arm_collision, arm_visual], locked_joints)
    if source is not None:  # after the locked joints' names were checked
        check_mimic_joints(root, f"URDF file {source!r}", list(locked))
    base = pin.Model()
    base.name = f"{arm_model.name}_on_{''.join(axes)}_base"
    parent = 0
    for a in axes:
        joint_type, jname = _AXES[a]
        parent = base.addJoint(parent, joint_type(), pin.SE3.Identity(), jname)
        base.addJointFrame(parent)
    base.appendBodyToJoint(parent, pin.Inertia(base_mass, np.zeros(3), inertia), pin.SE3.Identity())
    body_frame = base.addBodyFrame(MOUNT_BODY_NAME, parent, pin.SE3.Identity(),
                                   base.getFrameId(base.names[parent]))
    mount = pin.SE3.Identity() if mount is None else mount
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
                         f"{[_AXES[a][1] for a in axes]} and {MOUNT_BODY_NAME!r})") from None
    model.name = base.name
    if gravity is not None:
        model.gravity.linear = _checks.vector(gravity, 3, "gravity")
    k = len(axes)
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
                "package_dirs": [str(d) for d in package_dirs or []] if example is None else [],
                "gravity": model.gravity.linear.tolist()}
    return FlexibleBaseRobot(
        model, base_joints=[_AXES[a][1] for a in axes], base_stiffness=base_stiffness,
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
    if kind == "paper":
        return paper_robot()
    args = {key: value for key, value in spec.items() if key != "kind"}
    if kind == "urdf":
        return load_robot(args.pop("urdf"), **args)
    if kind == "mount":
        mount = args.pop("mount")
        return mount_on_compliant_base(args.pop("arm"), mount=pin.SE3(np.asarray(mount)),
                                       **args)
    raise ModelError(f"unknown robot spec kind {kind!r} (expected 'paper', 'urdf' or 'mount')")
