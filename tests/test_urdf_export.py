"""fc.write_urdf: a robot written as one URDF loads back (fc.load_robot) to the same robot.

Tolerance of the round trips: 1e-10 relative on H and c (and 1e-10 m on the end-tip).
The exporter writes every number with Python's shortest round-trip repr, so the only
round-off is yourdfpy's rpy <-> rotation-matrix conversion of each joint origin (about
1e-16); we measured at most 3e-16 relative (UR5) and 3e-17 (Panda). A modelling slip
shows far above: a Panda finger (15 g) locked at 0 instead of 0.02 m changes H by 1e-5.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
import flexctrl.model.urdf_export as urdf_export
from flexctrl.model.loaders import PAPER_URDF_NAME, urdf_directory

from .mujoco_models import exact_compiler, full_mass_matrix, strip_geometry

SIX = ("x", "y", "z", "rx", "ry", "rz")
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
RTOL = 1e-10


def _panda(locked=FINGERS, **kwargs) -> fc.FlexibleBaseRobot:
    return fc.mount_on_compliant_base(
        "panda", axes=SIX, base_mass=20.0, base_stiffness=[5e4] * 3 + [5e3] * 3,
        base_damping=[50.0] * 3 + [5.0] * 3, base_inertia=0.5 * np.eye(3),
        joint_damping=0.1, end_tip_frame="panda_hand_tcp", locked_joints=locked, **kwargs)


def _ur5(**kwargs) -> fc.FlexibleBaseRobot:
    # distinct per-axis values, a full base inertia and a tilted, offset mount
    mount = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.05, -0.02, 0.1]))
    args = {"base_damping": [20.0, 30.0, 40.0, 2.0, 3.0, 4.0],
            "joint_damping": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]} | kwargs
    return fc.mount_on_compliant_base(
        "ur5", axes=SIX, base_mass=8.0, base_stiffness=[2e4, 3e4, 4e4, 2e3, 3e3, 4e3],
        base_inertia=[[0.3, 0.01, 0.02], [0.01, 0.4, 0.03], [0.02, 0.03, 0.5]],
        end_tip_frame="tool0", mount=mount, **args)


ROBOTS = {
    "panda_6dof": lambda: _panda(),
    "panda_fingers_open": lambda: _panda({FINGERS[0]: 0.02, FINGERS[1]: 0.03}),
    "ur5_6dof_tilted": lambda: _ur5(),
}
PACKAGES = [fc.example_robot_urdf("panda")[1]]


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def exported(request, tmp_path_factory):
    robot = ROBOTS[request.param]()
    path = urdf_export.write_urdf(robot, tmp_path_factory.mktemp("urdf") / "robot.urdf")
    return robot, path, fc.load_robot(path, package_dirs=PACKAGES)


def _random_state(robot, rng):
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi)
    q[: robot.k] = rng.uniform(-0.05, 0.05, robot.k)
    return q, rng.uniform(-1.0, 1.0, robot.nv)


def _relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_reload_is_the_same_robot(exported):
    """Same joints (names, order), K_b, D_b, D_m, rest, effort limits, end-tip frame and
    masses; the same H, c and end-tip position at six seeded random states."""
    robot, path, back = exported
    assert path.is_file()
    assert path.stat().st_mode & 0o044  # readable by others, like any new file (not 0600)
    assert (back.k, back.n) == (robot.k, robot.n)
    assert back.base_joint_names == robot.base_joint_names
    assert back.arm_joint_names == robot.arm_joint_names
    assert back.end_tip_frame == robot.end_tip_frame
    np.testing.assert_array_equal(back.K_b, robot.K_b)
    np.testing.assert_array_equal(back.D_b, robot.D_b)
    np.testing.assert_array_equal(back.D_m, robot.D_m)
    np.testing.assert_array_equal(back.base_rest, robot.base_rest)
    np.testing.assert_array_equal(back.effort_limits, robot.effort_limits)
    assert back.total_mass == pytest.approx(robot.total_mass, rel=1e-14)
    assert back.visual_model is not None and (
        back.visual_model.ngeoms == robot.visual_model.ngeoms)  # package:// meshes found
    rng = np.random.default_rng(20260611)
    worst = np.zeros(3)
    for _ in range(6):
        q, v = _random_state(robot, rng)
        a, b = robot.state(q, v), back.state(q, v)
        errors = [_relative(b.H, a.H), _relative(b.c, a.c),
                  np.abs(b.end_tip_position - a.end_tip_position).max()]
        worst = np.maximum(worst, errors)
        assert errors[0] < RTOL and errors[1] < RTOL and errors[2] < RTOL, errors
    print(f"{robot.name}: reloaded vs original, worst H {worst[0]:.1e}, c {worst[1]:.1e} "
          f"(relative), end-tip {worst[2]:.1e} m")


def test_locked_finger_exported_at_its_position(tmp_path):
    """A finger locked at 0.02 m (and one at 0.03 m) becomes a fixed joint moved along
    its axis ((0, 1, 0) and (0, -1, 0)): the fixed joints' origins say so, and the
    finger bodies sit where the original robot has them (to 1e-12 m), 2-3 cm from
    where fingers locked at 0 would put them."""
    robot = ROBOTS["panda_fingers_open"]()
    path = urdf_export.write_urdf(robot, tmp_path / "panda.urdf")
    joints = {j.get("name"): j for j in ET.parse(path).getroot().findall("joint")}
    for name, y in zip(FINGERS, (0.02, -0.03), strict=True):
        assert joints[name].get("type") == "fixed"
        xyz = [float(x) for x in joints[name].find("origin").get("xyz").split()]
        np.testing.assert_allclose(xyz, [0.0, y, 0.0584], rtol=0, atol=1e-15)
    back = fc.load_robot(path, package_dirs=PACKAGES)
    closed = _panda()
    q, _ = _random_state(robot, np.random.default_rng(3))
    for link in ("panda_leftfinger", "panda_rightfinger"):
        placements = []
        for r in (robot, back, closed):
            data = r.model.createData()
            pin.framesForwardKinematics(r.model, data, q)
            placements.append(data.oMf[r.model.getFrameId(link)].translation.copy())
        np.testing.assert_allclose(placements[1], placements[0], rtol=0, atol=1e-12)
        assert np.linalg.norm(placements[2] - placements[0]) > 0.019


@pytest.mark.parametrize("failing", ["replace", "fsync"])
def test_failed_write_keeps_the_previous_file(tmp_path, monkeypatch, failing):
    """A write that fails (while moving the new file into place, or after the new text
    is written to the temporary file) raises, leaves the old file byte for byte, and
    leaves no temporary file behind."""
    path = tmp_path / "robot.urdf"
    path.write_text("<robot name='previous'/>")

    def broken(*args, **kwargs):
        raise OSError(f"simulated failure of os.{failing}")

    monkeypatch.setattr(urdf_export.os, failing, broken)
    with pytest.raises(OSError, match="simulated failure"):
        urdf_export.write_urdf(ROBOTS["panda_6dof"](), path)
    assert path.read_text() == "<robot name='previous'/>"
    assert os.listdir(tmp_path) == ["robot.urdf"]


def test_refuses_what_a_urdf_cannot_hold(tmp_path):
    """A robot from a bare Pinocchio model (no URDF, spec None) and non-diagonal D_m or
    D_b are refused with a ModelError that says why; nothing is written."""
    model = fc.paper.paper_robot().model
    bare = fc.FlexibleBaseRobot(model, base_joints=["base_x"], base_stiffness=191.0,
                                end_tip_frame="end_tip")
    with pytest.raises(fc.ModelError, match="Pinocchio model"):
        urdf_export.write_urdf(bare, tmp_path / "bare.urdf")
    coupled = 0.1 * np.eye(6) + 0.01 * (np.ones((6, 6)) - np.eye(6))
    with pytest.raises(fc.ModelError, match=r"joint damping D_m .* not diagonal"):
        urdf_export.write_urdf(_ur5(joint_damping=coupled), tmp_path / "dm.urdf")
    with pytest.raises(fc.ModelError, match=r"base damping D_b .* not diagonal"):
        urdf_export.write_urdf(_ur5(base_damping=10.0 * coupled), tmp_path / "db.urdf")
    assert os.listdir(tmp_path) == []


def test_urdf_robots_copied_or_rewritten(tmp_path):
    """The paper robot is its URDF, copied byte for byte; a URDF robot loaded with
    overrides (stiffness, joint damping) is rewritten so that the file holds them."""
    source = urdf_directory() / PAPER_URDF_NAME
    copy = urdf_export.write_urdf(fc.paper.paper_robot(), tmp_path / "paper.urdf")
    assert copy.read_bytes() == source.read_bytes()
    changed = fc.load_robot(source, base_stiffness=300.0, joint_damping=0.07)
    back = fc.load_robot(urdf_export.write_urdf(changed, tmp_path / "changed.urdf"))
    np.testing.assert_array_equal(back.K_b, [[300.0]])
    np.testing.assert_array_equal(back.D_m, 0.07 * np.eye(3))
    np.testing.assert_array_equal(back.D_b, changed.D_b)
    q, v = _random_state(changed, np.random.default_rng(5))
    assert _relative(back.state(q, v).H, changed.state(q, v).H) < RTOL


def test_gravity_is_recorded_with_a_warning(tmp_path):
    """A URDF has no gravity: a non-default one is recorded in the block and warned
    about (load_robot needs gravity=... to reproduce it)."""
    robot = _panda(gravity=[0.0, 0.0, 0.0])
    with pytest.warns(UserWarning, match="gravity"):
        path = urdf_export.write_urdf(robot, tmp_path / "g.urdf")
    assert ET.parse(path).getroot().find("flexctrl/gravity").get("xyz") == "0.0 0.0 0.0"


def test_mujoco_reads_the_exported_urdf(tmp_path):
    """A third-party URDF reader, MuJoCo's importer, reads the exported UR5 to the same
    inertia matrix, bias and joint damping forces. MuJoCo refuses massless moving bodies
    (the base chain's intermediate links), so it is given boundmass = boundinertia =
    1e-12 (kg, kg m^2); that perturbs H by about 1e-13 relative, hence 1e-9 here."""
    robot = ROBOTS["ur5_6dof_tilted"]()
    path = urdf_export.write_urdf(robot, tmp_path / "ur5.urdf")
    spec = mujoco.MjSpec.from_string(strip_geometry(path.read_text()))
    exact_compiler(spec.compiler)
    spec.compiler.boundmass = 1e-12
    spec.compiler.boundinertia = 1e-12
    for joint in spec.joints:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    model = spec.compile()
    data = mujoco.MjData(model)
    assert [model.joint(j).name for j in range(model.njnt)] == list(robot.model.names)[1:]
    q, v = _random_state(robot, np.random.default_rng(11))
    data.qpos[:] = q
    data.qvel[:] = v
    mujoco.mj_forward(model, data)
    state = robot.state(q, v)
    errors = [_relative(full_mass_matrix(model, data), state.H),
              _relative(data.qfrc_bias, state.c),
              # no springs in a URDF: MuJoCo's passive force is the exported damping alone
              _relative(data.qfrc_passive, -robot.damping_matrix @ v)]
    print("MuJoCo on the exported UR5: H {:.1e}, c {:.1e}, damping {:.1e} relative".format(
        *errors))
    assert errors[0] < 1e-9 and errors[1] < 1e-9 and errors[2] < 1e-12, errors
