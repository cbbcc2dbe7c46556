"""Loading flexible-base robots: the paper robot, other URDFs, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.model.urdf import read_flexctrl_block

from .conftest import PAPER_URDF, random_state, xy_base_urdf_text


def test_paper_robot_carries_table_1(robot):
    # Guards the URDF against edits: every number of Table 1 that the model keeps.
    assert robot.k == 1 and robot.n == 3
    assert robot.base_joint_names == ("base_x",)
    assert robot.arm_joint_names == ("joint1", "joint2", "joint3")
    assert robot.total_mass == pytest.approx(0.4 + 3 * 0.025 + 0.285 + 0.285 + 0.095, abs=1e-12)
    assert robot.base_mass == pytest.approx(0.4, abs=1e-12)
    np.testing.assert_array_equal(robot.K_b, [[191.0]])
    np.testing.assert_array_equal(robot.D_b, [[0.33]])
    np.testing.assert_array_equal(robot.D_m, np.diag([0.05, 0.05, 0.05]))
    np.testing.assert_array_equal(robot.base_rest, [0.0])
    assert robot.end_tip_frame == "end_tip"
    # q = 0 stretches the arm along +x: the end-tip at 0.3 m.
    s = robot.state(robot.configuration(np.zeros(3)))
    np.testing.assert_allclose(s.end_tip_position, [0.3, 0.0, 0.0], atol=1e-15)
    assert robot.visual_model is not None and robot.visual_model.ngeoms >= 7


def test_flexctrl_block_is_read():
    block = read_flexctrl_block(PAPER_URDF.read_text())
    assert [(j.name, j.stiffness, j.rest_position) for j in block.compliant_joints] == [
        ("base_x", 191.0, 0.0)]
    assert block.end_tip_frame == "end_tip"


def test_arguments_override_the_urdf():
    r = fc.load_robot(PAPER_URDF, base_stiffness=50.0, base_damping=1.0,
                      joint_damping=[0.1, 0.2, 0.3], base_rest=0.02)
    np.testing.assert_array_equal(r.K_b, [[50.0]])
    np.testing.assert_array_equal(r.D_b, [[1.0]])
    np.testing.assert_array_equal(np.diag(r.D_m), [0.1, 0.2, 0.3])
    s = r.state(r.configuration(np.zeros(3)))
    np.testing.assert_allclose(s.base_deflection, [0.0])
    np.testing.assert_allclose(s.q[0], 0.02)


def test_two_dof_base_from_urdf(tmp_path, rng):
    path = tmp_path / "xy.urdf"
    path.write_text(xy_base_urdf_text())
    r = fc.load_robot(path)
    assert (r.k, r.n) == (2, 3)
    np.testing.assert_array_equal(r.K_b, np.diag([191.0, 300.0]))
    np.testing.assert_array_equal(r.D_b, np.diag([0.33, 0.2]))
    # Both base rows of H_bm are the arm mass times the x and y rows of J_com,arm.
    for _ in range(5):
        q, v = random_state(r, rng)
        s = r.state(q, v)
        assert s.H_bm.shape == (2, 3)
        np.testing.assert_allclose(s.H_bm, r.arm_mass * s.arm_com_jacobian[:2], atol=1e-12)
        np.testing.assert_allclose(s.H_b, np.eye(2) * r.total_mass, atol=1e-12)


def _arm_only_urdf(tmp_path):
    """The paper arm with its base welded to the world (a fixed-base arm)."""
    text = PAPER_URDF.read_text().replace('<joint name="base_x" type="prismatic">',
                                          '<joint name="base_x" type="fixed">')
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def test_mount_any_arm_on_a_compliant_base(tmp_path, robot, rng):
    # The welded arm keeps its 0.4 kg root link, which now rides on the mounted
    # base together with the base body's own base_mass: the result must be the
    # paper robot with a base heavier by exactly base_mass, and nothing else changed.
    arm = _arm_only_urdf(tmp_path)
    mounted = fc.mount_on_compliant_base(arm, axes=("x",), base_mass=0.25, base_stiffness=191.0,
                                         base_damping=0.33, end_tip_frame="end_tip")
    assert (mounted.k, mounted.n) == (1, 3)
    assert mounted.base_joint_names == ("flex_x",)
    extra = np.zeros((4, 4))
    extra[0, 0] = 0.25
    for _ in range(5):
        q, v = random_state(robot, rng)
        a, b = robot.state(q, v), mounted.state(q, v)
        np.testing.assert_allclose(b.H, a.H + extra, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.c, a.c, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.end_tip_position, a.end_tip_position, rtol=0, atol=1e-12)
    # base_mass counts what moves with the base alone: the mount's 0.25 kg and the
    # arm's 0.4 kg root link; describe() says so, beside the arm's moving mass
    assert mounted.base_mass == pytest.approx(0.25 + 0.4, abs=1e-12)
    assert mounted.arm_mass == pytest.approx(robot.arm_mass, abs=1e-12)
    assert (f"base {0.65:.4f} kg (the base body and the arm's links fixed to it"
            in mounted.describe())
    xy = fc.mount_on_compliant_base(arm, axes=("x", "y"), base_mass=0.4,
                                    base_stiffness=[191.0, 300.0], end_tip_frame="end_tip")
    assert (xy.k, xy.n) == (2, 3)
    assert xy.visual_model is not None


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"base_joints": ["no_such_joint"]}, fc.ModelError,
         "base joint 'no_such_joint' is not in the model"),
        ({"base_joints": ["joint1"], "base_stiffness": 1.0}, fc.ModelError,
         "must be the root of the tree"),
        ({"base_stiffness": -1.0}, fc.InputError, "positive semi-definite"),
        ({"base_damping": -0.1}, fc.InputError, "positive semi-definite"),
        ({"joint_damping": [0.1, 0.2]}, fc.InputError, "3 entries"),
        ({"base_stiffness": np.nan}, fc.InputError, "finite"),
        ({"end_tip_frame": "tool0"}, fc.ModelError, "end-tip frame 'tool0' is not in the model"),
    ],
)
def test_bad_robot_arguments_are_clear_errors(kwargs, error, message):
    with pytest.raises(error, match=message):
        fc.load_robot(PAPER_URDF, **kwargs)


def test_missing_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(fc.ModelError, match="does not exist"):
        fc.load_robot(tmp_path / "nope.urdf")


def test_unparsable_urdf_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(fc.ModelError, match="does not parse"):
        fc.load_robot(bad)


def test_urdf_that_pinocchio_rejects_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><joint name='j' type='revolute'><parent link='a'/>"
                   "<child link='b'/></joint></robot>")
    with pytest.raises(fc.ModelError, match="could not be loaded by Pinocchio"):
        fc.load_robot(bad, base_joints=["j"], base_stiffness=1.0, end_tip_frame="b")


def test_urdf_without_flexctrl_block_needs_arguments(tmp_path):
    text = PAPER_URDF.read_text()
    start = text.rindex("<flexctrl>")
    end = text.rindex("</flexctrl>") + len("</flexctrl>")
    path = tmp_path / "plain.urdf"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(fc.ModelError, match="names no compliant joint"):
        fc.load_robot(path)
    with pytest.raises(fc.ModelError, match="names no end-tip frame"):
        fc.load_robot(path, base_joints="base_x", base_stiffness=191.0)
    r = fc.load_robot(path, base_joints="base_x", base_stiffness=191.0, end_tip_frame="end_tip")
    assert r.k == 1


def test_bad_mount_arguments(tmp_path):
    arm = _arm_only_urdf(tmp_path)
    with pytest.raises(fc.ModelError, match="unknown base axes"):
        fc.mount_on_compliant_base(arm, axes=("w",), base_mass=1.0, base_stiffness=1.0,
                                   end_tip_frame="end_tip")
    with pytest.raises(fc.InputError, match="base_mass"):
        fc.mount_on_compliant_base(arm, axes=("x",), base_mass=0.0, base_stiffness=1.0,
                                   end_tip_frame="end_tip")
