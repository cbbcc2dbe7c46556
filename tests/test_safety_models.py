"""Bad robot models are refused at load time with a ModelError naming the culprit.

Each class of bad input is one parametrized test: a negative or non-finite link mass, a
rotational inertia that is not positive semi-definite, a moving body that carries no
mass (the forward dynamics would be singular: NaN), a ``<mimic>`` joint (Pinocchio
ignores it), a URDF path that is a directory, and a base inertia that is not symmetric
positive definite. The URDFs are small edits of the paper's, written to ``tmp_path``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.errors import FlexctrlError, ModelError
from flexctrl.model.loaders import PAPER_URDF_NAME, urdf_directory

PAPER_TEXT = (urdf_directory() / PAPER_URDF_NAME).read_text()


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    """``text`` as a URDF file in ``tmp_path``."""
    path = tmp_path / name
    path.write_text(text)
    return path


def edit_link(link: str, old: str, new: str) -> str:
    """The paper URDF with ``old`` replaced by ``new`` inside ``<link name=link>`` only."""
    start = PAPER_TEXT.index(f'<link name="{link}">')
    end = PAPER_TEXT.index("</link>", start)
    body = PAPER_TEXT[start:end]
    assert old in body, (link, old)
    return PAPER_TEXT[:start] + body.replace(old, new, 1) + PAPER_TEXT[end:]


def mass_of(link: str, value: str) -> str:
    start = PAPER_TEXT.index(f'<link name="{link}">')
    end = PAPER_TEXT.index("</link>", start)
    body = re.sub(r'<mass value="[^"]*"/>', f'<mass value="{value}"/>', PAPER_TEXT[start:end])
    return PAPER_TEXT[:start] + body + PAPER_TEXT[end:]


def with_leaf(joint_type: str, inertial: str) -> str:
    """The paper URDF with a moving leaf joint ``joint4`` on link 3 carrying ``link4``."""
    leaf = f"""
  <joint name="joint4" type="{joint_type}">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="link4">{inertial}</link>
  <flexctrl>"""
    return PAPER_TEXT.replace("\n  <flexctrl>", leaf, 1)


ZERO_INERTIA = '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'


def test_the_paper_urdf_and_a_massless_fixed_leaf_load(tmp_path):
    """The checks refuse only what is wrong: a zero-mass *fixed* leaf merges into its
    parent and is harmless; a moving leaf with mass is fine."""
    fixed = PAPER_TEXT.replace("\n  <flexctrl>", """
  <joint name="marker_mount" type="fixed">
    <parent link="link3"/><child link="marker"/><origin xyz="0.1 0 0"/>
  </joint>
  <link name="marker"><inertial><mass value="0"/>""" + ZERO_INERTIA + """</inertial></link>
  <flexctrl>""", 1)
    assert fc.load_robot(write(tmp_path, fixed)).n == 3
    heavy = with_leaf("revolute", '<inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" '
                                  'ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>')
    assert fc.load_robot(write(tmp_path, heavy, "heavy.urdf")).n == 4


# ------------------------------------------------------------ negative link mass
@pytest.mark.parametrize(("link", "value"), [
    ("link1", "-0.025"), ("link3", "-1e-9"), ("mass2", "-0.285"), ("base", "-0.4"),
    ("end_tip", "nan"), ("link2", "inf"),
])
def test_a_negative_or_non_finite_link_mass_is_refused_naming_the_link(tmp_path, link, value):
    path = write(tmp_path, mass_of(link, value))
    with pytest.raises(ModelError, match=rf"link '{link}' has mass") as err:
        fc.load_robot(path)
    assert str(path) in str(err.value)


# ------------------------------------------- inertia not positive semi-definite
@pytest.mark.parametrize(("link", "old", "new"), [
    ("link1", 'iyy="0.0134375"', 'iyy="-0.0134375"'),
    ("link3", 'ixx="0.0000010"', 'ixx="-0.5"'),
    ("link2", 'ixy="0"', 'ixy="0.1"'),  # |ixy| far above sqrt(ixx iyy): indefinite
    ("mass4", 'izz="0"', 'izz="-1e-3"'),
])
def test_an_inertia_that_is_not_psd_is_refused_naming_the_link(tmp_path, link, old, new):
    with pytest.raises(ModelError, match=rf"link '{link}' has an <inertia> that is not "
                                         "positive semi-definite"):
        fc.load_robot(write(tmp_path, edit_link(link, old, new)))


def test_a_non_numeric_inertia_is_refused_naming_the_link(tmp_path):
    with pytest.raises(ModelError, match="link 'link2' has a non-numeric <inertia>"):
        fc.load_robot(write(tmp_path, edit_link("link2", 'ixz="0"', 'ixz="heavy"')))


def test_a_negative_body_mass_in_a_pinocchio_model_is_refused_naming_the_joint(robot):
    # A model built in Python, not from a URDF: the check on the bodies names the joint
    # and the links merged into its body.
    model = pin.Model(robot.model)
    model.inertias[model.getJointId("joint2")] = pin.Inertia(-1.0, np.zeros(3),
                                                             1e-3 * np.eye(3))
    with pytest.raises(ModelError, match=r"joint 'joint2' \(links link2, mass4\) has a "
                                         r"negative mass \(-1 kg\)"):
        fc.FlexibleBaseRobot(model, base_joints=["base_x"], base_stiffness=191.0,
                             end_tip_frame="end_tip")


# ------------------------------------------ a moving body that carries no mass
@pytest.mark.parametrize(("joint_type", "inertial"), [
    ("revolute", f'<inertial><mass value="0"/>{ZERO_INERTIA}</inertial>'),
    ("revolute", ""),  # no <inertial> at all: Pinocchio reads zero mass and inertia
    ("prismatic", '<inertial><mass value="0"/><inertia ixx="1e-3" ixy="0" ixz="0" '
                  'iyy="1e-3" iyz="0" izz="1e-3"/></inertial>'),  # inertia, but no mass
    ("continuous", f'<inertial><mass value="0.1"/>{ZERO_INERTIA}</inertial>'),  # on its axis
])
def test_a_moving_body_without_mass_is_refused_naming_the_joint(tmp_path, joint_type,
                                                                  inertial):
    with pytest.raises(ModelError, match=r"not positive definite.*joint 'joint4' "
                                         r"\(link link4\) moves no mass"):
        fc.load_robot(write(tmp_path, with_leaf(joint_type, inertial)))


def test_a_massless_leaf_is_refused_when_mounting_a_model_too(tmp_path):
    # mount_on_compliant_base of a fixed-base arm whose last joint moves nothing
    arm_model = pin.buildModelFromUrdf(str(write(tmp_path, with_leaf("revolute", ""))))
    with pytest.raises(ModelError, match=r"joint 'joint4'.*moves no mass"):
        fc.mount_on_compliant_base(arm_model, base_mass=1.0, base_stiffness=100.0,
                                   end_tip_frame="end_tip")


# ------------------------------------------------------------------ mimic joints
MIMIC = PAPER_TEXT.replace(
    '<dynamics damping="0.05" friction="0.0"/>\n  </joint>\n  <link name="link3">',
    '<dynamics damping="0.05" friction="0.0"/>\n    <mimic joint="joint2" multiplier="1"/>'
    '\n  </joint>\n  <link name="link3">', 1)


def test_a_mimic_joint_is_refused_by_load_robot_naming_it_and_why(tmp_path):
    assert MIMIC != PAPER_TEXT
    with pytest.raises(ModelError, match=r"joint 'joint3' mimics joint 'joint2' \(<mimic>\), "
                                         "which Pinocchio ignores"):
        fc.load_robot(write(tmp_path, MIMIC))


def test_a_mimic_joint_is_refused_when_mounting_unless_it_is_locked(tmp_path):
    arm = write(tmp_path, MIMIC)
    args = {"base_mass": 1.0, "base_stiffness": 100.0, "end_tip_frame": "end_tip"}
    with pytest.raises(ModelError, match="joint 'joint3' mimics"):
        fc.mount_on_compliant_base(arm, **args)
    locked = fc.mount_on_compliant_base(arm, locked_joints=["joint3"], **args)
    assert "joint3" not in locked.arm_joint_names and locked.n == 3  # base_x, joint1, 2


# ------------------------------------------------------------- directory paths
@pytest.mark.parametrize("how", ["load_robot", "mount_on_compliant_base", "robot_from_spec"])
def test_a_urdf_path_that_is_a_directory_says_so(tmp_path, how):
    folder = tmp_path / "robot.urdf"
    folder.mkdir()
    calls = {
        "load_robot": lambda: fc.load_robot(folder),
        "mount_on_compliant_base": lambda: fc.mount_on_compliant_base(
            folder, base_mass=1.0, base_stiffness=1.0, end_tip_frame="tip"),
        "robot_from_spec": lambda: fc.robot_from_spec({"kind": "urdf", "urdf": str(folder)}),
    }
    with pytest.raises(ModelError, match="is a directory") as err:
        calls[how]()
    assert str(folder) in str(err.value) and "does not exist" not in str(err.value)


# --------------------------------------------------------------- base inertia
@pytest.mark.parametrize(("inertia", "error", "says"), [
    (-np.eye(3), ModelError, "smallest eigenvalue is -1"),
    (np.zeros((3, 3)), ModelError, "smallest eigenvalue is 0"),
    (np.diag([1.0, -1.0, 1.0]), ModelError, "smallest eigenvalue is -1"),
    ([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ModelError, "non-symmetric"),
    (np.full((3, 3), np.nan), FlexctrlError, "must be finite"),
    (np.eye(2), FlexctrlError, "3x3"),
])
def test_a_base_inertia_that_is_not_spd_is_refused(inertia, error, says):
    with pytest.raises(error, match="base_inertia") as err:
        fc.mount_on_compliant_base(str(urdf_directory() / PAPER_URDF_NAME),
                                   axes=("x", "rz"), base_mass=1.0, base_stiffness=100.0,
                                   end_tip_frame="end_tip", base_inertia=inertia)
    assert says in str(err.value)
    if error is ModelError:
        assert "symmetric positive definite" in str(err.value)


def test_loading_the_paper_robot_stays_fast():
    import time

    fc.paper.paper_robot()
    start = time.perf_counter()
    for _ in range(20):
        fc.paper.paper_robot()
    assert (time.perf_counter() - start) / 20 < 0.05  # measured: about 7 ms
