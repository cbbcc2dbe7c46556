"""Loading a :class:`~flexctrl.model.robot.FlexibleBaseRobot` from a URDF whose
compliant joints are in the file (:func:`load_robot`), and example-robot-data arms by
name (:func:`example_robot_urdf`). Mounting a fixed-base arm on a compliant base is
:mod:`~flexctrl.model.mounting`; reading and checking URDF text is
:mod:`~flexctrl.model.urdf`.
"""

from __future__ import annotations

import importlib.metadata
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import ModelError
from .robot import FlexibleBaseRobot
from .urdf import (
    INERTIA_TOLERANCE,
    _parse,
    _read_urdf,
    check_mimic_joints,
    check_urdf_bodies,
    read_flexctrl_block,
)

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



def urdf_directory() -> Path:
    """The folder that holds flexctrl's URDFs (``urdf/`` of the source tree, or
    ``flexctrl/urdf`` inside an installed wheel)."""
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "urdf", package.parent / "urdf"):
        if (candidate / PAPER_URDF_NAME).is_file():
            return candidate
    raise ModelError(f"flexctrl's urdf folder with {PAPER_URDF_NAME} was not found in "
                     f"{package} or beside it")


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


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
