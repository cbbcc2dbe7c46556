"""A saved run's robot, rebuilt from the spec in its metadata: :func:`robot_for`,
after :func:`check_robot_spec` has checked every file the spec names (a run file is
data: it may name only URDF files and the meshes in their folders)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import InputError, ModelError
from ..model.loaders import load_robot
from ..model.mounting import robot_from_spec
from ..model.robot import FlexibleBaseRobot
from ..sim.trajectory import Trajectory


def load_trajectory(source: Trajectory | str | Path) -> Trajectory:
    """A trajectory, from itself or from a ``.npz`` written by :meth:`Trajectory.save`."""
    return source if isinstance(source, Trajectory) else Trajectory.load(source)


#: What a mesh a run file's URDF names may be (by suffix; textures are images).
MESH_SUFFIXES = frozenset({".stl", ".dae", ".obj", ".ply", ".off", ".3ds", ".glb", ".gltf",
                           ".fbx", ".png", ".jpg", ".jpeg"})


def _urdf_file(value: object, where: str) -> Path:
    """``value`` as the real path of a URDF file a run file may name: a string naming a
    regular file ending ``.urdf`` (through a link too), else an :class:`InputError`
    naming it. Nothing is opened."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{where} must be the path of a URDF file, got {value!r}")
    real = Path(os.path.realpath(value))
    if Path(value).suffix.lower() != ".urdf" or real.suffix.lower() != ".urdf":
        raise InputError(f"{where} {value!r} is not a .urdf file: a run file may name only "
                         f"URDF files (and the meshes in their folders)")
    try:
        regular = stat.S_ISREG(os.stat(real).st_mode)
    except OSError:
        raise InputError(f"{where}: the URDF file {value!r} does not exist") from None
    if not regular:
        raise InputError(f"{where} {value!r} is not a regular file")
    return real


def _package_dirs(value: object, where: str) -> list[Path]:
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(d, str) for d in value):
        raise InputError(f"{where} must be a list of folders, got {value!r}")
    dirs = [Path(os.path.realpath(d)) for d in value]
    for given, real in zip(value, dirs, strict=True):
        if not real.is_dir():
            raise InputError(f"{where}: {given!r} is not a folder")
    return dirs


def check_urdf_meshes(urdf: Path, package_dirs: list[Path], where: str) -> None:
    """Refuse a URDF naming, as a mesh or texture, a file outside its own folder and
    its package folders, or one without a mesh's suffix (``/etc/shadow``), before the
    mesh loader opens anything; meshes that do not exist are left to it (no visual)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(urdf.read_bytes())
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{where}: URDF file {str(urdf)!r} cannot be read: {exc}") from None
    roots = [urdf.parent, *package_dirs]
    for element in (*root.iter("mesh"), *root.iter("texture")):
        name = element.get("filename")
        if not name:
            continue
        if name.startswith("package://"):
            rest = name[len("package://"):]
            candidates = [d / rest for d in package_dirs] + [
                d / rest.partition("/")[2] for d in package_dirs]
            candidates += [urdf.parent / rest]
        else:
            plain = name[len("file://"):] if name.startswith("file://") else name
            candidates = [urdf.parent / plain]
        for candidate in candidates:
            real = Path(os.path.realpath(candidate))
            if real.suffix.lower() not in MESH_SUFFIXES or Path(name).suffix.lower() \
                    not in MESH_SUFFIXES:
                raise InputError(f"{where}: URDF file {str(urdf)!r} names {name!r} as a mesh, "
                                 f"which has no mesh suffix ({', '.join(sorted(MESH_SUFFIXES))})"
                                 f": refused before anything is opened")
            if not any(real.is_relative_to(r) for r in roots):
                raise InputError(f"{where}: URDF file {str(urdf)!r} names the mesh {name!r}, "
                                 f"which is outside its folder and package folders "
                                 f"({', '.join(str(r) for r in roots)}): refused")


def check_robot_spec(spec: object, where: str = "the run file's robot_spec") -> None:
    """Check, before anything is opened, the files a saved robot spec names: only URDF
    files (regular files ending ``.urdf``) and, in them, meshes inside their folders or
    package folders (:func:`check_urdf_meshes`); an :class:`InputError` names the key
    and the value. Example-robot-data names are flexctrl's own files."""
    from ..model.loaders import EXAMPLE_ROBOTS

    if not isinstance(spec, dict):
        raise InputError(f"{where} must be a mapping, got {spec!r}")
    kind = spec.get("kind")
    if kind == "paper":
        return
    if kind not in ("urdf", "mount"):
        raise InputError(f"{where}: unknown kind {kind!r} (expected 'paper', 'urdf' or "
                         f"'mount')")
    key = "urdf" if kind == "urdf" else "arm"
    if kind == "mount" and spec.get("arm") in EXAMPLE_ROBOTS:
        return
    urdf = _urdf_file(spec.get(key), f"{where} {key}")
    dirs = _package_dirs(spec.get("package_dirs"), f"{where} package_dirs")
    check_urdf_meshes(urdf, dirs, where)


def robot_for(traj: Trajectory) -> FlexibleBaseRobot:
    """The robot a saved trajectory was simulated with, rebuilt from the spec in its
    metadata (``robot_spec``: URDF, locked joints, mount parameters); runs saved
    before specs existed fall back to their URDF, or to the paper robot.

    A run file is data: the files it names are checked first
    (:func:`check_robot_spec`), so it cannot make flexctrl read anything but URDF files
    and their meshes.

    Raises:
        ModelError: the run's robot has no spec (``robot_spec`` is recorded as empty: it
            was built from a ``pin.Model`` or by the :class:`FlexibleBaseRobot`
            constructor, which flexctrl cannot write down): pass the robot itself.
    """
    meta = traj.metadata
    spec = meta.get("robot_spec")
    if spec:
        check_robot_spec(spec)
        return robot_from_spec(spec)
    if "robot_spec" in meta:  # recorded, and empty: not a run saved before specs existed
        raise ModelError(
            f"this run's robot {meta.get('robot', '?')!r} has no spec: it was built from a "
            "pin.Model (or by the FlexibleBaseRobot constructor), which cannot be rebuilt "
            "from the run; pass the robot: MeshcatView(robot).animate(traj), "
            "export_html(traj, path, robot=robot), or build it from a URDF "
            "(mount_on_compliant_base(path, ...)) so its runs carry a spec")
    source = traj.metadata.get("robot_source")
    if source:
        where = "the run file's robot_source"
        urdf = _urdf_file(source, where)
        check_urdf_meshes(urdf, [], where)
        return load_robot(urdf)
    return robot_from_spec({"kind": "paper"})  # saved before specs: the paper's robot
