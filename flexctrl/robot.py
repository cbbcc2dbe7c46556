"""A manipulator on a flexible (compliant) base, as a Pinocchio model split in two.

The first ``k`` velocity coordinates of the model belong to the flexible base
(the spring-damper that holds it to the ground), the remaining ``n`` to the arm,
as in Eq. (1) of Hara, Sato and Kanamiya:

.. math::

    \\begin{bmatrix} H_b & H_{bm} \\\\ H_{bm}^T & H_m \\end{bmatrix}
    \\begin{bmatrix} \\dot V_b \\\\ \\ddot q \\end{bmatrix}
    + \\begin{bmatrix} C_b \\\\ c_m \\end{bmatrix}
    + \\begin{bmatrix} D_b V_b \\\\ D_m \\dot q \\end{bmatrix}
    + \\begin{bmatrix} K_b \\Delta X_b \\\\ 0 \\end{bmatrix}
    = \\begin{bmatrix} F_{ext} \\\\ \\tau \\end{bmatrix}.

Pinocchio supplies the inertia matrix and the nonlinear terms; URDF has no field
for the base spring and Pinocchio applies no damping, so :class:`FlexibleBaseRobot`
keeps ``K_b``, ``D_b`` and ``D_m`` and the simulator applies them.
"""

from __future__ import annotations

import importlib.metadata
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import _checks
from .errors import ModelError
from .state import RobotState

#: Name of the paper robot's URDF, shipped with flexctrl.
PAPER_URDF_NAME = "flexible_base_3link.urdf"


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


def read_flexctrl_block(urdf_text: str, source: str = "URDF") -> FlexctrlBlock:
    """Parse the ``<flexctrl>`` block of a URDF: compliant joints and end-tip frame."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise ModelError(f"{source} does not parse as XML: {exc}") from None
    block = root.find("flexctrl")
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


class FlexibleBaseRobot:
    """A Pinocchio model whose first ``k`` velocity coordinates are a compliant base.

    Build one with :func:`paper_robot`, :func:`load_robot` or
    :func:`mount_on_compliant_base`; this constructor takes a ready model.

    Args:
        model: Pinocchio model. The base joints must be the root of the kinematic
            tree (velocity indices ``0 .. k-1``) and have ``nq == nv``.
        base_joints: names of the base joints, root first.
        base_stiffness: ``K_b`` (k x k, or a scalar / k-vector for a diagonal),
            N/m or N m/rad. Positive semi-definite.
        base_damping: ``D_b`` (k x k), N s/m or N m s/rad. Defaults to the
            ``<dynamics damping>`` of the base joints (``model.damping``).
        joint_damping: ``D_m`` (n x n), N m s/rad (N s/m for prismatic arm joints).
            Defaults to the ``<dynamics damping>`` of the arm joints.
        base_rest: base position at which the spring is relaxed, k-vector, m or rad.
        end_tip_frame: name of the frame whose position the end-tip tasks control.
        visual_model: optional Pinocchio visual geometry model, for viewers.
        collision_model: optional Pinocchio collision geometry model.
        name: a human-readable name.
        source: where the model came from (a URDF path), for reports.

    Attributes:
        model: the Pinocchio model (treat as read-only).
        data: the Pinocchio data that :meth:`state` computes into.
        k: number of base velocity coordinates.
        n: number of arm velocity coordinates.
        K_b, D_b, D_m: base stiffness, base damping and joint damping matrices.
        stiffness_matrix, damping_matrix: the same, as nv x nv block-diagonal matrices
            acting on the full velocity vector (base block first).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        base_joints: Sequence[str],
        base_stiffness: ArrayLike,
        end_tip_frame: str,
        base_damping: ArrayLike | None = None,
        joint_damping: ArrayLike | None = None,
        base_rest: ArrayLike | None = None,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        name: str | None = None,
        source: str | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.name = name or model.name or "robot"
        self.source = source

        base_joints = _checks.names(base_joints, "base_joints")
        if not base_joints:
            raise ModelError("a flexible-base robot needs at least one base joint")
        joint_names = list(model.names)
        ids = []
        for jn in base_joints:
            if jn not in joint_names:
                raise ModelError(f"base joint {jn!r} is not in the model; its joints are "
                                 f"{joint_names[1:]}")
            ids.append(joint_names.index(jn))
        k = 0
        for jid in ids:
            jm = model.joints[jid]
            if jm.idx_v != k:
                raise ModelError(
                    f"base joint {model.names[jid]!r} has velocity index {jm.idx_v}, expected {k}: "
                    "the base joints must be the root of the tree, listed root first")
            if jm.nq != jm.nv:
                raise ModelError(
                    f"base joint {model.names[jid]!r} has nq={jm.nq} != nv={jm.nv}; a base "
                    "deflection must be a plain difference of coordinates (use prismatic or "
                    "revolute base joints)")
            k += jm.nv
        if k >= model.nv:
            raise ModelError(f"the base takes all {model.nv} velocity coordinates: no arm is left")
        self.base_joint_ids: tuple[int, ...] = tuple(ids)
        self.base_joint_names: tuple[str, ...] = base_joints
        self.arm_joint_ids: tuple[int, ...] = tuple(
            j for j in range(1, model.njoints) if j not in ids)
        self.arm_joint_names: tuple[str, ...] = tuple(model.names[j] for j in self.arm_joint_ids)
        self.k: int = k
        self.n: int = model.nv - k
        self.nq: int = model.nq
        self.nv: int = model.nv
        self.is_euclidean: bool = model.nq == model.nv

        if not model.existFrame(end_tip_frame):
            frames = [f.name for f in model.frames]
            raise ModelError(f"end-tip frame {end_tip_frame!r} is not in the model; "
                             f"its frames are {frames}")
        self.end_tip_frame: str = end_tip_frame
        self.end_tip_frame_id: int = model.getFrameId(end_tip_frame)

        k, n = self.k, self.n
        self.K_b = _checks.positive_semidefinite(base_stiffness, k, "base stiffness K_b")
        self.D_b = _checks.positive_semidefinite(
            model.damping[:k] if base_damping is None else base_damping, k, "base damping D_b")
        self.D_m = _checks.positive_semidefinite(
            model.damping[k:] if joint_damping is None else joint_damping, n,
            "joint damping D_m")
        self.base_rest = _checks.vector(
            np.zeros(k) if base_rest is None else base_rest, k, "base rest position")

        self.stiffness_matrix = np.zeros((self.nv, self.nv))
        self.stiffness_matrix[:k, :k] = self.K_b
        self.damping_matrix = np.zeros((self.nv, self.nv))
        self.damping_matrix[:k, :k] = self.D_b
        self.damping_matrix[k:, k:] = self.D_m
        #: D_m as a vector when it is diagonal (the usual case), else None
        self.D_m_diagonal = _checks.diagonal_or_none(self.D_m)
        #: configuration at which every spring is relaxed (arm at Pinocchio's neutral)
        self.q_rest = pin.neutral(model)
        self.q_rest[:k] = self.base_rest

        # Arm = every body outside the base: the subtrees hanging from the base.
        self.arm_root_ids: tuple[int, ...] = tuple(
            j for j in self.arm_joint_ids if model.parents[j] in ids)
        data = self.data
        pin.computeAllTerms(model, data, self.q_rest, np.zeros(self.nv))
        self.total_mass: float = float(data.mass[0])
        self.arm_mass: float = float(sum(data.mass[j] for j in self.arm_root_ids))
        self.base_mass: float = self.total_mass - self.arm_mass
        if self.arm_mass <= 0.0:
            raise ModelError("the arm has no mass: nothing to react against the base")
        # A purely translational base (prismatic joints along fixed orthonormal world
        # directions E) makes H_bm q_dot integrable: the arm's moment relative to the
        # base, X = M_arm E (c_arm - p_base), with X_dot = H_bm q_dot.
        J = pin.getJointJacobian(model, data, ids[-1], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        E = J[:3, :k].T
        translational = (np.abs(J[3:, :k]).max() < 1e-12
                         and np.allclose(E @ E.T, np.eye(k), atol=1e-12)
                         and all(model.joints[j].shortname().startswith("JointModelP")
                                 for j in ids))
        #: world directions of a translational base (k x 3), else None
        self.base_axes: np.ndarray | None = E.copy() if translational else None
        self._base_origin = (E @ data.oMi[ids[-1]].translation - self.base_rest
                             if translational else None)

        self._data_owner = None  # the RobotState whose terms self.data holds

    # ------------------------------------------------------------------ states
    def state(self, q: ArrayLike, v: ArrayLike | None = None,
              base_acceleration: ArrayLike | None = None) -> RobotState:
        """The split dynamics and kinematics at ``(q, v)``, computed once.

        Args:
            q: configuration, shape (nq,): base coordinates first, then the arm (m, rad).
            v: generalized velocity, shape (nv,) (m/s, rad/s); zero if omitted.
            base_acceleration: the measured base acceleration :math:`\\dot V_b`,
                shape (k,) (m/s^2, rad/s^2), which controllers use in Eq. (6) and
                (12); zero if omitted.

        Returns:
            A :class:`flexctrl.state.RobotState`.
        """
        q = _checks.vector(q, self.nq, "q (configuration)", copy=False)
        v = (np.zeros(self.nv) if v is None
             else _checks.vector(v, self.nv, "v (velocity)", copy=False))
        a = (np.zeros(self.k) if base_acceleration is None
             else _checks.vector(base_acceleration, self.k, "base_acceleration"))
        return RobotState(self, q, v, a)

    def check_configuration(self, q: ArrayLike) -> np.ndarray:
        """``q`` as a finite (nq,) array (a copy), or an :class:`InputError` naming
        the problem."""
        return _checks.vector(q, self.nq, "q (configuration)")

    def configuration(self, arm: ArrayLike, base: ArrayLike | None = None) -> np.ndarray:
        """A full configuration from arm joint positions and a base deflection.

        Args:
            arm: arm joint coordinates, shape (nq - k,), rad or m.
            base: base deflection from its rest position, shape (k,), m or rad; zero
                if omitted.
        """
        arm = _checks.vector(arm, self.nq - self.k, "arm configuration")
        base = np.zeros(self.k) if base is None else _checks.vector(base, self.k, "base deflection")
        return np.concatenate([self.base_rest + base, arm])

    # ---------------------------------------------------------------- reports
    def describe(self) -> str:
        """A human-readable summary: joints, masses, stiffness and damping."""
        m = self.model
        lines = [f"robot {self.name!r}" + (f" from {self.source}" if self.source else ""),
                 f"  k = {self.k} base coordinate(s), n = {self.n} arm joint(s), "
                 f"nq = {self.nq}, nv = {self.nv}",
                 f"  total mass {self.total_mass:.4f} kg: base {self.base_mass:.4f} kg, "
                 f"arm {self.arm_mass:.4f} kg",
                 "  joints:"]
        for jid in range(1, m.njoints):
            j = m.joints[jid]
            role = "base" if jid in self.base_joint_ids else "arm "
            lines.append(f"    [{role}] {m.names[jid]:<16s} {j.shortname():<22s} "
                         f"v index {j.idx_v}, body mass {m.inertias[jid].mass:.4f} kg")
        lines += [f"  base stiffness K_b = {np.array2string(self.K_b, precision=4)} (N/m, N m/rad)",
                  f"  base damping   D_b = {np.array2string(self.D_b, precision=4)} "
                  "(N s/m, N m s/rad)",
                  f"  joint damping  D_m = diag{np.array2string(np.diag(self.D_m), precision=4)} "
                  "(N m s/rad)",
                  f"  end-tip frame  {self.end_tip_frame!r}"]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"FlexibleBaseRobot({self.name!r}, k={self.k}, n={self.n})"


def _read_urdf(urdf_path: str | Path) -> tuple[Path, str]:
    path = Path(urdf_path)
    if not path.is_file():
        raise ModelError(f"URDF file {str(path)!r} does not exist")
    try:
        return path, path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"URDF file {str(path)!r} cannot be read: {exc}") from None


def _build_pinocchio_models(path: Path, text: str, package_dirs, root_joint=None):
    """Pinocchio model + collision + visual geometry from a URDF, with a clear error."""
    try:
        ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"URDF file {str(path)!r} does not parse as XML: {exc}") from None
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
    path, text = _read_urdf(urdf_path)
    block = read_flexctrl_block(text, f"URDF file {str(path)!r}")
    model, collision, visual = _build_pinocchio_models(path, text, package_dirs)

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
        name=model.name, source=str(path))


def example_robot_urdf(relative: str) -> tuple[Path, Path]:
    """A URDF shipped by the ``example-robot-data`` package (``pip install
    "flexctrl[examples]"``), and the folder to pass as ``package_dirs`` for its meshes.

    Args:
        relative: path under ``example-robot-data/robots``, e.g.
            ``"ur_description/urdf/ur5_robot.urdf"``.
    """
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
    raise ModelError(f"example-robot-data has no {relative!r}")


def paper_robot() -> FlexibleBaseRobot:
    """The planar three-link arm on a one-DOF flexible base of Table 1.

    Base: 0.4 kg on a spring of 191 N/m and a damper of 0.33 N s/m along world x.
    Arm: three 0.1 m links of 0.025 kg (centre of mass at 0.05 m, inertia 0.0135,
    0.0135, 0.00307 kg m^2 about the joint), point masses 0.285, 0.285 and 0.095 kg at
    joints 2, 3 and the end-tip, joint damping 0.05 N m s/rad. See
    ``urdf/flexible_base_3link.urdf`` for the reading of Table 1.
    """
    return load_robot(urdf_directory() / PAPER_URDF_NAME)


_AXES = {
    "x": (pin.JointModelPX, "flex_x"), "y": (pin.JointModelPY, "flex_y"),
    "z": (pin.JointModelPZ, "flex_z"), "rx": (pin.JointModelRX, "flex_rx"),
    "ry": (pin.JointModelRY, "flex_ry"), "rz": (pin.JointModelRZ, "flex_rz"),
}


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
    visual_model: pin.GeometryModel | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    gravity: ArrayLike | None = None,
) -> FlexibleBaseRobot:
    """Put any fixed-base arm (a URDF or a Pinocchio model) on a compliant base.

    The base is a chain of one-DOF joints, one per entry of ``axes`` (``"x"``,
    ``"y"``, ``"z"`` for translations, ``"rx"``, ``"ry"``, ``"rz"`` for rotations
    about world axes through the mount point), carrying one rigid body of mass
    ``base_mass``; the arm's root is fixed to that body at ``mount``. Links welded
    to the arm's root (its fixed base) ride on the compliant base and add to its mass.

    Args:
        arm: URDF path or Pinocchio model of a fixed-base arm.
        axes: base directions, root first; k = len(axes).
        base_mass: mass of the base body, kg (> 0).
        base_stiffness: ``K_b`` (scalar, k-vector or k x k), N/m or N m/rad.
        end_tip_frame: frame of the arm that the end-tip tasks control.
        base_damping: ``D_b``, N s/m or N m s/rad.
        joint_damping: ``D_m``; defaults to the arm's ``<dynamics damping>``.
        base_inertia: rotational inertia of the base body about its centre, 3 x 3,
            kg m^2 (needed when ``axes`` has rotations; a small sphere by default).
        mount: placement of the arm's root in the base frame (identity by default).
        visual_model: the arm's visual model when ``arm`` is a Pinocchio model.
        package_dirs: extra folders in which to look for meshes.
        gravity: gravity vector, m/s^2 (Pinocchio's default if omitted).
    """
    axes = tuple(axes)
    bad = [a for a in axes if a not in _AXES]
    if bad or not axes:
        raise ModelError(f"unknown base axes {bad or axes}; choose among {sorted(_AXES)}")
    if len(set(axes)) != len(axes):
        raise ModelError(f"base axes repeat: {axes}")
    base_mass = _checks.positive(base_mass, "base_mass")
    inertia = (np.eye(3) * 0.4 * base_mass * 0.05**2 if base_inertia is None
               else _checks.square_matrix(base_inertia, 3, "base_inertia"))
    source = None
    collision = None
    if isinstance(arm, pin.Model):
        arm_model, arm_visual = arm, visual_model
    else:
        path, text = _read_urdf(arm)
        arm_model, collision, arm_visual = _build_pinocchio_models(path, text, package_dirs)
        source = str(path)
    base = pin.Model()
    base.name = f"{arm_model.name}_on_{''.join(axes)}_base"
    parent = 0
    for a in axes:
        joint_type, jname = _AXES[a]
        parent = base.addJoint(parent, joint_type(), pin.SE3.Identity(), jname)
        base.addJointFrame(parent)
    base.appendBodyToJoint(parent, pin.Inertia(base_mass, np.zeros(3), inertia), pin.SE3.Identity())
    body_frame = base.addBodyFrame("flexible_base", parent, pin.SE3.Identity(),
                                   base.getFrameId(base.names[parent]))
    mount = pin.SE3.Identity() if mount is None else mount
    try:
        if arm_visual is not None:
            model, visual = pin.appendModel(base, arm_model, pin.GeometryModel(), arm_visual,
                                            body_frame, mount)
        else:
            model, visual = pin.appendModel(base, arm_model, body_frame, mount), None
    except ValueError as exc:
        raise ModelError(f"cannot mount the arm on the base: {exc} (the base uses the names "
                         f"{[_AXES[a][1] for a in axes]} and 'flexible_base')") from None
    model.name = base.name
    if gravity is not None:
        model.gravity.linear = _checks.vector(gravity, 3, "gravity")
    k = len(axes)
    if joint_damping is None:
        joint_damping = np.asarray(model.damping[k:])
    return FlexibleBaseRobot(
        model, base_joints=[_AXES[a][1] for a in axes], base_stiffness=base_stiffness,
        base_damping=base_damping, joint_damping=joint_damping, end_tip_frame=end_tip_frame,
        visual_model=visual, collision_model=collision, name=model.name, source=source)
