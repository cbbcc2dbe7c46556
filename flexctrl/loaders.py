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

#: Fixed-base arms of example-robot-data (6.x) by short name: URDF path under its
#: ``robots/`` folder. ``"kinova"`` is the Kinova Jaco2 (``j2s6s200``: 6 DOF,
#: spherical wrist, two fixed fingers), also ``"jaco2"``; ``"so100"`` / ``"so101"`` are
#: the 5-DOF SO-ARM100 / SO-101 arms with their gripper joint (n = 6). The Panda's
#: second finger mimics the first: lock the fingers to mount it.
EXAMPLE_ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "jaco2": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
}

#: The end-tip frame :func:`mount_on_compliant_base` chooses for a short name when
#: none is given, where the arm's last body frame (the default for any arm) is not
#: its tool: the Jaco2's last body frame is the tip of its second finger.
EXAMPLE_END_TIP_FRAMES = {
    "kinova": "j2s6s200_end_effector",
    "jaco2": "j2s6s200_end_effector",
}

#: Default ``inertia_tolerance`` of the loaders: a link's negative principal inertia
#: down to this fraction of the robot's largest principal link inertia is round-off.
INERTIA_TOLERANCE = 1e-6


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


def _link_inertias(root: ET.Element, source: str):
    """Each link's name, ``<inertia>`` element and 3 x 3 rotational inertia (kg m^2), and
    the mass check, for :func:`check_urdf_bodies`."""
    for link in root.iter("link"):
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
        yield name, inertia_el, inertia


def check_urdf_bodies(urdf: str | ET.Element, source: str = "URDF", *,
                      inertia_tolerance: float = INERTIA_TOLERANCE) -> bool:
    """Refuse what Pinocchio would load without complaint but flexctrl cannot simulate:
    a link whose mass is negative or not finite, or whose rotational inertia is not a
    finite positive semi-definite matrix beyond round-off.

    A negative principal inertia no larger in size than ``inertia_tolerance`` times the
    robot's inertia scale (the largest principal inertia of any of its links) is
    round-off in the file (a CAD export's 1 mg antenna with a -3.5e-8 kg m^2 eigenvalue,
    say): that link's inertia is clipped to positive semi-definite (its negative
    eigenvalues set to 0) in ``urdf`` when it is a parsed root element, with a warning
    naming the link and the eigenvalue.

    Args:
        urdf: the URDF's text, or its parsed root element (edited in place when a link
            is clipped).
        source: how messages name the file.
        inertia_tolerance: the largest negative principal inertia accepted (and clipped),
            as a fraction of the robot's inertia scale (>= 0; 0 refuses any).

    Returns:
        Whether a link's inertia was clipped (the root element was then edited).

    Raises:
        ModelError: naming the link (and, for an inertia, its eigenvalue and
            ``inertia_tolerance``).
    """
    tolerance = _checks.nonnegative(inertia_tolerance, "inertia_tolerance")
    root = _parse(urdf, source)
    links = list(_link_inertias(root, source))
    scale = max([float(np.abs(np.linalg.eigvalsh(i)).max()) for _, _, i in links] or [0.0])
    clipped = False
    for name, element, inertia in links:
        eig, vectors = np.linalg.eigh(inertia)
        smallest = float(eig[0])
        if smallest >= -1e-12 * max(1.0, float(np.abs(inertia).max())):
            continue
        if -smallest > tolerance * scale:
            raise ModelError(
                f"{source}: link {name!r} has an <inertia> that is not positive "
                f"semi-definite (smallest eigenvalue {smallest:g} kg m^2, "
                f"{-smallest / scale if scale else np.inf:.3g} of the robot's largest "
                f"principal link inertia {scale:g} kg m^2, beyond inertia_tolerance = "
                f"{tolerance:g}); fix the link's inertia, or pass a larger "
                "inertia_tolerance to clip it to positive semi-definite")
        fixed = vectors @ np.diag(np.maximum(eig, 0.0)) @ vectors.T
        warnings.warn(f"{source}: link {name!r} has an <inertia> with a negative eigenvalue "
                      f"{smallest:g} kg m^2 (round-off: within inertia_tolerance = "
                      f"{tolerance:g} of the robot's largest principal link inertia "
                      f"{scale:g} kg m^2); clipped to positive semi-definite", stacklevel=3)
        if isinstance(urdf, ET.Element):
            for key, (r, c) in zip(_INERTIA_KEYS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2),
                                                   (2, 2)), strict=True):
                element.set(key, repr(float(fixed[r, c])))
            clipped = True
    return clipped


def check_mimic_joints(urdf: str | ET.Element, source: str = "URDF",
                       locked_joints: Sequence[str] = ()) -> None:
    """Refuse a ``<mimic>`` joint (Pinocchio ignores the tag, so the joint would move on
    its own) unless it is in ``locked_joints``; a ``<mimic>`` on a fixed joint means
    nothing and is accepted.

    Raises:
        ModelError: naming the joint and the joint it mimics.
    """
    locked = set(locked_joints)
    for joint in _parse(urdf, source).iter("joint"):
        mimic = joint.find("mimic")
        if joint.get("type") == "fixed":
            continue  # a fixed joint's <mimic> means nothing: it does not move
        if mimic is not None and joint.get("name") not in locked:
            raise ModelError(
                f"{source}: joint {joint.get('name')!r} mimics joint {mimic.get('joint')!r} "
                "(<mimic>), which Pinocchio ignores: it would move as an independent joint. "
                "Lock it (mount_on_compliant_base(..., locked_joints=[...])) or remove the "
                "<mimic> tag to make it a joint of its own")


def _build_pinocchio_models(path: Path, package_dirs, root_joint=None, xml: str | None = None):
    """Pinocchio model + collision + visual geometry from a URDF whose XML the caller
    has parsed (and so checked), with a clear error; from ``xml`` (the file's text as
    the checks edited it) when given, its meshes looked for beside ``path`` too."""
    dirs = [str(path.parent)] + [str(d) for d in (package_dirs or [])]
    extra = () if root_joint is None else (root_joint,)

    def kinematics():
        return (pin.buildModelFromUrdf(str(path), *extra) if xml is None
                else pin.buildModelFromXML(xml, *extra))

    try:
        if xml is None:
            model, collision, visual = pin.buildModelsFromUrdf(
                str(path), *extra, package_dirs=dirs)
        else:
            model = kinematics()
            collision, visual = (pin.buildGeomFromUrdfString(model, xml, kind, package_dirs=dirs)
                                 for kind in (pin.GeometryType.COLLISION,
                                              pin.GeometryType.VISUAL))
    except (ValueError, RuntimeError, OSError) as exc:
        # Geometry may fail (missing meshes) where kinematics would not: keep the model.
        try:
            model = kinematics()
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
    inertia_tolerance: float = INERTIA_TOLERANCE,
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
        inertia_tolerance: the largest negative principal inertia of a link accepted as
            round-off (clipped to 0, with a warning), as a fraction of the robot's
            largest principal link inertia (see :func:`check_urdf_bodies`).

    Raises:
        ModelError: the file is missing or does not parse, a named joint or frame is
            not in it, the base is not at the root of the tree, or a link's inertia is
            not positive semi-definite beyond ``inertia_tolerance``.
    """
    inertia_tolerance = _checks.nonnegative(inertia_tolerance, "inertia_tolerance")
    spec = {"kind": "urdf", "urdf": str(Path(urdf_path).resolve()),
            "base_joints": None if base_joints is None else list(_checks.names(
                base_joints, "base_joints")),
            "base_stiffness": _as_list(base_stiffness), "base_damping": _as_list(base_damping),
            "joint_damping": _as_list(joint_damping), "base_rest": _as_list(base_rest),
            "end_tip_frame": end_tip_frame,
            "package_dirs": [str(Path(d).resolve()) for d in package_dirs or []],
            "gravity": _as_list(gravity), "inertia_tolerance": float(inertia_tolerance)}
    path, text = _read_urdf(urdf_path)
    source = f"URDF file {str(path)!r}"
    root = _parse(text, source)
    block = read_flexctrl_block(root, source)
    clipped = check_urdf_bodies(root, source, inertia_tolerance=inertia_tolerance)
    check_mimic_joints(root, source)
    model, collision, visual = _build_pinocchio_models(
        path, package_dirs, xml=ET.tostring(root, encoding="unicode") if clipped else None)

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
    free_flyer = (len(base_joints) == 1 and model.joints[model.getJointId(
        base_joints[0])].shortname() == "JointModelFreeFlyer")  # a URDF "floating" joint
    if free_flyer:  # one stiffness for its six DOF; gravity off unless given
        if base_stiffness is None and base_joints[0] in specs:
            base_stiffness = specs[base_joints[0]].stiffness
        if base_rest is None:
            base_rest = np.zeros(6)
        if gravity is None:
            gravity = np.zeros(3)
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
    # a free-flyer base (nq = 7, nv = 6): alone, see flexctrl.free_floating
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
    spacecraft; gravity off unless given), see :mod:`flexctrl.free_floating`. Links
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
