"""Reading and checking URDF text before Pinocchio sees it: the ``<flexctrl>`` block of
compliant joints, link inertias (with a tolerance for round-off), mimic joints."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _checks
from ..errors import ModelError

#: Default ``inertia_tolerance`` of the loaders: a link's negative principal inertia
#: down to this fraction of the robot's largest principal link inertia is round-off.
INERTIA_TOLERANCE = 1e-6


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
                             f"{mass_el.get('value') if mass_el is not None else None!r}"
                             ) from None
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
