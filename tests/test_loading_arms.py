"""Every arm loads with the documented calls: the example-robot-data arms by short name,
CAD exports whose links and joints share names, round-off in a link's inertia,
continuous joints, light wrists that need a shorter RK4 step, scenario paths, robots
without a spec, equilibria the springs cannot hold, mimic tags and locked fingers.

The mount of item 4 of the report (5 kg base, 1.25e4 N/m, 12.5 N s/m, 0.125 kg m^2 of
base inertia, 0.1 N m s/rad of joint damping) is :func:`light_mount`.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.cli import main
from flexctrl.errors import InputError, ModelError
from flexctrl.model.loaders import EXAMPLE_ROBOTS, example_robot_urdf
from flexctrl.model.statics import RK4_SAFETY_FACTOR, RK4_STABILITY_LIMIT
from flexctrl.sim import RK4StepWarning
from flexctrl.studies.runfile import read_scenario, run_scenario, scenario_robot
from flexctrl.views.run_robot import robot_for

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
PANDA_ARM = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
INERTIA = '<inertia ixx="{0}" iyy="{0}" izz="{0}" ixy="0" ixz="0" iyz="0"/>'


def link(name: str, mass: float = 1.0, inertia: str | None = None) -> str:
    inertia = inertia or INERTIA.format(0.01 * mass)
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>'
            f"{inertia}</inertial></link>")


def joint(name: str, parent: str, child: str, kind: str = "revolute", z: float = 0.2,
          extra: str = "") -> str:
    limit = ('<limit lower="-3" upper="3" effort="10" velocity="1"/>'
             if kind in ("revolute", "prismatic") else "")
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 {z}"/><axis xyz="0 1 0"/>{limit}{extra}</joint>')


def write_urdf(folder: Path, parts: list[str], name: str = "arm.urdf") -> Path:
    path = folder / name
    path.write_text(f'<robot name="test_arm">{"".join(parts)}</robot>')
    return path


def cad_arm(folder: Path) -> Path:
    """Two revolute joints; the second joint and its child link are both 'elbow'."""
    return write_urdf(folder, [
        link("base"), joint("shoulder", "base", "upper", z=0.0), link("upper"),
        joint("elbow", "upper", "elbow"), link("elbow", 0.5),
        joint("tip_joint", "elbow", "tip", "fixed"), '<link name="tip"/>'])


def mount(arm, **kwargs):
    args = {"base_mass": 5.0, "base_stiffness": 1e4, "base_damping": 10.0} | kwargs
    return fc.mount_on_compliant_base(arm, **args)


def light_mount(arm, **kwargs):
    return fc.mount_on_compliant_base(arm, base_mass=5.0, base_stiffness=1.25e4,
                                      base_damping=12.5, base_inertia=0.125 * np.eye(3),
                                      joint_damping=0.1, **kwargs)


# ------------------------------------------------ 1. a link and a joint of one name
def test_a_link_and_a_joint_that_share_a_name_mount(tmp_path):
    robot = mount(cad_arm(tmp_path), end_tip_frame="elbow")
    assert robot.arm_joint_names == ("shoulder", "elbow")
    assert robot.base_joint_names == ("flex_x",)
    frame = robot.model.frames[robot.end_tip_frame_id]
    assert (frame.name, frame.type) == ("elbow", pin.FrameType.BODY)
    # both frames of that name survive the mount, with their URDF names
    kinds = {f.type for f in robot.model.frames if f.name == "elbow"}
    assert kinds == {pin.FrameType.BODY, pin.FrameType.JOINT}
    assert not any("@" in f.name for f in robot.model.frames)


def test_locking_a_joint_that_shares_its_name_with_a_link_welds_it_there(tmp_path):
    free = mount(cad_arm(tmp_path), end_tip_frame="tip")
    locked = mount(cad_arm(tmp_path), end_tip_frame="tip", locked_joints={"elbow": 0.5})
    assert (locked.n, locked.arm_joint_names) == (1, ("shoulder",))
    assert locked.spec["locked_joints"] == {"elbow": 0.5}
    # the locked tip sits where the free arm's tip is with the elbow at 0.5 rad
    for shoulder in (0.0, 0.7):
        a = free.state(free.configuration([shoulder, 0.5]))
        b = locked.state(locked.configuration([shoulder]))
        np.testing.assert_allclose(b.end_tip_position, a.end_tip_position, atol=1e-12)


def test_the_base_names_step_aside_for_an_arm_that_uses_them(tmp_path):
    arm = write_urdf(tmp_path, [link("flexible_base"), joint("flex_x", "flexible_base", "a"),
                                link("a")])
    robot = mount(arm, end_tip_frame="a")
    assert robot.base_joint_names == ("flex_x_2",)
    assert robot.arm_joint_names == ("flex_x",)
    assert robot.model.existFrame("flexible_base_2")
    again = fc.robot_from_spec(robot.spec)
    assert again.base_joint_names == ("flex_x_2",)


# ------------------------------------------------ 2. round-off in a link's inertia
def antenna_arm(folder: Path, izz: float) -> Path:
    """A 1 mg antenna whose inertia has the eigenvalue ``izz`` on a 10 kg arm."""
    bad = f'<inertia ixx="1e-7" iyy="1e-7" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
    return write_urdf(folder, [
        link("base", 10.0), joint("j1", "base", "body", z=0.0), link("body", 10.0),
        joint("j2", "body", "forearm"), link("forearm"),
        joint("antenna_joint", "forearm", "antenna", "fixed"), link("antenna", 1e-6, bad)])


def test_a_round_off_negative_inertia_of_a_negligible_link_is_clipped_with_a_warning(tmp_path):
    with pytest.warns(UserWarning, match=r"'antenna'.*-3\.5e-08 kg m\^2.*clipped"):
        robot = mount(antenna_arm(tmp_path, -3.5e-8), end_tip_frame="antenna")
    body = robot.model.inertias[robot.model.getJointId("j2")]
    assert np.linalg.eigvalsh(body.inertia)[0] > 0.0
    assert robot.spec["inertia_tolerance"] == fc.model.loaders.INERTIA_TOLERANCE


def test_no_tolerance_refuses_it_naming_the_link_the_eigenvalue_and_the_argument(tmp_path):
    with pytest.raises(ModelError, match=r"'antenna'.*-3\.5e-08 kg m\^2.*inertia_tolerance"):
        mount(antenna_arm(tmp_path, -3.5e-8), end_tip_frame="antenna", inertia_tolerance=0.0)


def test_a_materially_wrong_inertia_is_refused_at_the_default_tolerance(tmp_path):
    # -1e-3 kg m^2 against the arm's 0.1 kg m^2: 1 %, far beyond round-off
    with pytest.raises(ModelError, match=r"'antenna'.*-0\.001 kg m\^2.*inertia_tolerance"):
        mount(antenna_arm(tmp_path, -1e-3), end_tip_frame="antenna")


def test_load_robot_takes_the_tolerance_too(tmp_path):
    text = antenna_arm(tmp_path, -3.5e-8).read_text().replace(
        "</robot>", '<flexctrl><compliant_joint name="j1" stiffness="100"/>'
        '<end_tip frame="antenna"/></flexctrl></robot>')
    path = tmp_path / "flex.urdf"
    path.write_text(text)
    with pytest.warns(UserWarning, match="clipped"):
        fc.load_robot(path)
    with pytest.raises(ModelError, match="inertia_tolerance"):
        fc.load_robot(path, inertia_tolerance=0.0)


# ------------------------------------------------ 3. continuous joints
@pytest.fixture(scope="module")
def kinova():
    return light_mount("kinova")


def test_the_kinova_takes_one_angle_per_joint(kinova):
    assert kinova.continuous_joint_names == ("j2s6s200_joint_1", "j2s6s200_joint_4",
                                             "j2s6s200_joint_6")
    assert (kinova.n, kinova.nq - kinova.k) == (6, 9)
    angles = [0.3, 2.9, 1.2, -0.4, 3.0, 1.0]
    q = kinova.configuration(angles)
    np.testing.assert_allclose(q, [0.0, np.cos(0.3), np.sin(0.3), 2.9, 1.2, np.cos(-0.4),
                                   np.sin(-0.4), 3.0, np.cos(1.0), np.sin(1.0)])
    # Pinocchio's own form is still accepted, and means the same
    np.testing.assert_array_equal(kinova.configuration(q[1:]), q)
    np.testing.assert_array_equal(kinova.equilibrium(angles), kinova.equilibrium(q[1:]))


def test_a_wrong_length_names_the_continuous_joints_and_both_lengths(kinova):
    with pytest.raises(InputError, match=r"n = 6 values.*j2s6s200_joint_1.*nq - k = 9.*\(5,\)"):
        kinova.configuration(np.zeros(5))


def test_a_cos_sin_pair_off_the_unit_circle_is_refused(kinova):
    with pytest.raises(InputError, match=r"j2s6s200_joint_1.*unit circle"):
        kinova.configuration([1.0, 1.0, 2.9, 1.2, 1.0, 0.0, 3.0, 1.0, 0.0])


def test_a_small_arm_with_a_continuous_joint(tmp_path):
    arm = write_urdf(tmp_path, [link("base"), joint("spin", "base", "a", "continuous", z=0.0),
                                link("a"), joint("bend", "a", "b"), link("b")])
    robot = mount(arm, end_tip_frame="b")
    assert robot.continuous_joint_names == ("spin",)
    np.testing.assert_allclose(robot.configuration([np.pi / 2, 0.25], base=[0.01]),
                               [0.01, 0.0, 1.0, 0.25], atol=1e-15)
    with pytest.raises(InputError, match=r"n = 2 values.*continuous joints \['spin'\].*nq - k = 3"):
        robot.configuration([0.1, 0.2, 0.3, 0.4])


def test_a_scenario_starts_the_kinova_from_angles(tmp_path):
    path = tmp_path / "kinova.toml"
    path.write_text(KINOVA_SCENARIO)
    traj = run_scenario(read_scenario(path))
    assert traj.completed
    robot = scenario_robot(read_scenario(path))
    np.testing.assert_allclose(traj.q[0], robot.configuration([0.0, 3.0, 1.0, 0.0, 3.0, 0.0]))


KINOVA_SCENARIO = """
[robot]
arm = "kinova"
base_mass = 5.0
base_stiffness = 1.25e4
base_damping = 12.5
joint_damping = 0.1

[start]
arm_q = [0.0, 3.0, 1.0, 0.0, 3.0, 0.0]

[controller]
type = "PIVS"
directions = "xyz"

[run]
duration = 0.05
integration_step = 1e-4
"""


# ------------------------------------------------ 4. light wrists and the RK4 step
@pytest.fixture(scope="module")
def so100():
    return light_mount("so100")


def test_the_fastest_mode_is_the_light_gripper_s_damping(so100):
    mode = so100.fastest_mode()
    # the gripper jaw's damping: 0.1 N m s/rad over a tiny inertia, a real eigenvalue
    assert mode.joint == "gripper"
    assert mode.eigenvalue.real < 0.0 and abs(mode.eigenvalue.imag) < 1e-6 * mode.rate
    assert mode.rate == pytest.approx(mode.damping_rate, rel=1e-3)
    assert mode.rate > 3e3 and mode.undamped_rate < 100.0
    assert mode.recommended_step == pytest.approx(
        RK4_STABILITY_LIMIT / (RK4_SAFETY_FACTOR * mode.rate))
    assert not mode.stable_step(1e-3) and mode.stable_step(mode.recommended_step)


def test_rk4_diverges_just_beyond_the_limit_and_not_just_within(so100):
    rate = so100.fastest_mode().rate
    with warnings.catch_warnings():
        warnings.simplefilter("error", RK4StepWarning)
        within = fc.simulate(so100, None, duration=0.2, control_period=2.6 / rate)
    assert within.completed
    with pytest.warns(RK4StepWarning):
        beyond = fc.simulate(so100, None, duration=0.2, control_period=3.0 / rate)
    assert beyond.status == "diverged"


def test_a_run_diverging_at_the_default_step_says_the_step_is_the_cause(so100):
    with pytest.warns(RK4StepWarning, match=r"0\.001 s.*beyond RK4's stability limit"):
        traj = fc.simulate(so100, None, duration=0.5)
    assert traj.status == "diverged"
    step = so100.fastest_mode().recommended_step
    assert "beyond RK4's stability limit" in traj.message
    assert f"integration_step={step:.2g}" in traj.message
    assert "'gripper'" in traj.message
    assert fc.simulate(so100, None, duration=0.5, integration_step=1e-4).completed


def test_a_stable_step_neither_warns_nor_blames_the_step(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RK4StepWarning)
        traj = fc.simulate(robot, None, duration=0.1, v0=[1e4, 0, 0, 0])
    assert traj.status == "diverged" and "RK4" not in traj.message


def test_the_scenario_sets_the_integration_step(tmp_path):
    path = tmp_path / "so100.toml"
    path.write_text(KINOVA_SCENARIO.replace('"kinova"', '"so100"').replace(
        "arm_q = [0.0, 3.0, 1.0, 0.0, 3.0, 0.0]", "arm_q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"))
    traj = run_scenario(read_scenario(path))
    assert traj.completed and traj.metadata["integration_step"] == 1e-4
    # at the default step (the control period, 1 ms) the light gripper diverges, with PIVS
    # (measured: at 0.46 s) as without a controller
    path.write_text(path.read_text().replace("integration_step = 1e-4\n", "").replace(
        "duration = 0.05", "duration = 1.0"))
    with pytest.warns(RK4StepWarning):
        assert run_scenario(read_scenario(path)).status == "diverged"


# ------------------------------------------------ 5. the short names
#: the end-tip frame each short name gets by default
END_TIPS = {"panda": "panda_hand_tcp", "ur3": "tool0", "ur5": "tool0", "ur10": "tool0",
            "kinova": "j2s6s200_end_effector", "jaco2": "j2s6s200_end_effector",
            "xarm7": "link_eef", "z1": "gripperMover", "so100": "jaw",
            "so101": "gripper_frame_link"}


def test_every_short_name_is_an_installed_arm_that_mounts():
    assert set(EXAMPLE_ROBOTS) == set(END_TIPS)
    assert "iiwa" not in EXAMPLE_ROBOTS
    for name in EXAMPLE_ROBOTS:
        path, package = example_robot_urdf(name)
        assert path.is_file() and package.is_dir()
        robot = light_mount(name, locked_joints=FINGERS if name == "panda" else None)
        assert robot.end_tip_frame == END_TIPS[name], name
        assert robot.spec["arm"] == name and robot.n >= 5


def test_an_unknown_name_lists_the_short_names():
    with pytest.raises(ModelError, match=r"iiwa_description.*short names.*xarm7"):
        example_robot_urdf("iiwa_description/urdf/iiwa.urdf")
    # a mistyped short name (no file, no .urdf) is named as one, with the names
    with pytest.raises(ModelError, match=r"'ur55' is neither a URDF file nor a short name.*"
                                         r"ur5, ur10.*so101"):
        fc.mount_on_compliant_base("ur55", axes=("x",), base_mass=1.0, base_stiffness=1.0)


# ------------------------------------------------ 6. scenario paths
def test_a_relative_arm_path_is_the_toml_file_s_and_is_stored_absolute(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    folder.mkdir()
    cad_arm(folder)
    path = folder / "mine.toml"
    path.write_text(KINOVA_SCENARIO.replace('arm = "kinova"', 'arm = "arm.urdf"\n'
                                            'end_tip_frame = "tip"').replace(
        "[0.0, 3.0, 1.0, 0.0, 3.0, 0.0]", "[0.1, 0.2]"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scenario = read_scenario(path)
    assert scenario["robot"]["arm"] == str(folder / "arm.urdf")
    robot = scenario_robot(scenario)
    assert robot.spec["arm"] == str(folder / "arm.urdf")
    monkeypatch.chdir(tmp_path)
    assert fc.robot_from_spec(robot.spec).arm_joint_names == ("shoulder", "elbow")


def test_a_relative_urdf_path_is_the_toml_file_s(tmp_path, monkeypatch):
    scenario_file = tmp_path / "robot.toml"
    scenario_file.write_text('[robot]\nurdf = "sub/flex.urdf"\n[controller]\ntype = "PIVS"\n'
                             "[run]\nduration = 0.1\n")
    monkeypatch.chdir(Path(fc.model.loaders.urdf_directory()))
    assert read_scenario(scenario_file)["robot"]["urdf"] == str(tmp_path / "sub" / "flex.urdf")


# ------------------------------------------------ 7. robots without a spec
def test_viewing_a_run_of_a_robot_built_from_a_model_is_refused(tmp_path, capsys):
    model = pin.buildModelFromUrdf(str(cad_arm(tmp_path)))
    robot = mount(model, end_tip_frame="tip")
    assert robot.spec is None
    saved = fc.simulate(robot, None, duration=0.01).save(tmp_path / "run.npz")
    traj = fc.Trajectory.load(saved)
    with pytest.raises(ModelError, match=r"has no spec: it was built from a pin.Model.*pass "
                                         "the robot"):
        robot_for(traj)
    # and `flexctrl view` says so in one line, before starting any viewer
    assert main(["view", str(saved), "--no-wait"]) == 2
    out, err = capsys.readouterr()
    assert "has no spec" in err and "Meshcat" not in out
    # a run of a robot from a file is rebuilt as it was
    filed = mount(cad_arm(tmp_path), end_tip_frame="tip")
    again = robot_for(fc.simulate(filed, None, duration=0.01))
    assert again.arm_joint_names == filed.arm_joint_names


# ------------------------------------------------ 8. equilibria the springs cannot hold
def test_an_unstable_equilibrium_is_refused_naming_the_negative_stiffness():
    robot = fc.mount_on_compliant_base("panda", axes=("rx", "ry"), base_mass=20.0,
                                       base_stiffness=1.0, base_inertia=0.5 * np.eye(3),
                                       locked_joints=FINGERS)
    with pytest.raises(ModelError, match=r"unstable.*-84\.\d+ N m/rad.*'flex_rx'.*"
                                         "allow_unstable=True"):
        robot.equilibrium(PANDA_ARM)
    q = robot.equilibrium(PANDA_ARM, allow_unstable=True)
    np.testing.assert_allclose(q[:2], [0.0123, -0.0467], atol=1e-4)
    # and it is unstable indeed: a free run from it tips over
    assert fc.simulate(robot, None, duration=2.0, q0=q).status == "diverged"


def test_a_sag_larger_than_the_robot_is_refused_naming_it():
    robot = fc.mount_on_compliant_base("panda", axes=("z",), base_mass=20.0, base_stiffness=1.0,
                                       locked_joints=FINGERS)
    with pytest.raises(ModelError, match=r"'flex_z' by -367\.\d m.*max_sag = 0\.76\d* m "
                                         r"\(the robot's size\)"):
        robot.equilibrium(PANDA_ARM)
    q = robot.equilibrium(PANDA_ARM, max_sag=np.inf)
    assert q[0] == pytest.approx(-robot.total_mass * 9.81, rel=1e-9)
    stiff = fc.mount_on_compliant_base("panda", axes=("z",), base_mass=20.0,
                                       base_stiffness=5e4, locked_joints=FINGERS)
    assert stiff.equilibrium(PANDA_ARM)[0] == pytest.approx(-stiff.total_mass * 9.81 / 5e4)


# ------------------------------------------------ 9. mimic, locked fingers, end tips
def test_mimic_tags_on_fixed_joints_are_accepted():
    path, package = example_robot_urdf("talos_data/robots/talos_left_arm.urdf")
    robot = light_mount(str(path), package_dirs=[package])
    assert robot.n == 7 and robot.end_tip_frame in {f.name for f in robot.model.frames}


def test_a_mimic_on_a_moving_joint_is_still_refused(tmp_path):
    arm = write_urdf(tmp_path, [
        link("base"), joint("a", "base", "l1", z=0.0), link("l1"),
        joint("b", "l1", "l2", extra='<mimic joint="a"/>'), link("l2")])
    with pytest.raises(ModelError, match="'b' mimics joint 'a'"):
        mount(arm)


def test_a_finger_locked_outside_its_limits_is_refused():
    with pytest.raises(ModelError, match=r"'panda_finger_joint1' at 5 is outside its limits "
                                         r"\[0, 0\.04\]"):
        light_mount("panda", locked_joints={"panda_finger_joint1": 5.0,
                                            "panda_finger_joint2": 0.02})


@pytest.mark.parametrize(("frame", "why"), [
    ("universe", "is the world frame"), ("flexible_base", "compliant base"),
    ("flex_x", "compliant base"), ("panda_link0", "fixed root")])
def test_an_end_tip_the_arm_cannot_move_is_refused_listing_the_arm_s_frames(frame, why):
    with pytest.raises(ModelError, match=rf"'{frame}' .*{why}.*\['panda_link1'.*'panda_hand_tcp'"):
        light_mount("panda", locked_joints=FINGERS, end_tip_frame=frame)


def test_the_robot_itself_refuses_an_end_tip_on_the_base():
    robot = fc.paper.paper_robot()
    with pytest.raises(ModelError, match="not moved by an arm joint"):
        fc.FlexibleBaseRobot(robot.model, base_joints=robot.base_joint_names,
                             base_stiffness=191.0, end_tip_frame="universe")
