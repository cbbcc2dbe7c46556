"""Shared fixtures: the paper robot and its variants, seeded random states, the Panda on
the 6-DOF mount of the benchmarks, and the C++ core (or a skip)."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.model.loaders import PAPER_URDF_NAME, urdf_directory

PAPER_URDF = urdf_directory() / PAPER_URDF_NAME


def arms_start(arm: str = "panda", mount: str = "xyz-heavy", seed: int = 0,
               spread: float = 0.3):
    """(robot, q0) of a start of the shipped ``arms`` spec: the arm on the mount preset
    at its documented posture (seed 0) or a seeded perturbation of it (of up to
    ``spread`` rad per joint; the spec's 0.3 by default), at equilibrium."""
    from flexctrl.studies import arms_run
    from flexctrl.studies.arms import complete

    p = complete({"arm": arm, "mount": mount, "push_axis": "z", "posture_seed": seed,
                  "controller": "PIVS", "posture": "documented", "posture_spread": spread})
    robot = arms_run.build_robot(p)
    q0 = robot.equilibrium(arms_run.arm_configuration(robot, arms_run.posture_angles(robot, p)))
    return robot, q0


def require_native_core():
    """The compiled core, or a skip where it was not built (an install without a
    compiler, FLEXCTRL_NATIVE=0); with FLEXCTRL_REQUIRE_NATIVE set (CI) a failure."""
    import os

    from flexctrl import native
    module = native.load()
    if module is None and not os.environ.get("FLEXCTRL_REQUIRE_NATIVE"):
        pytest.skip(f"the C++ core is unavailable: {native.failure() or 'FLEXCTRL_NATIVE=0'}")
    assert module is not None, f"the C++ core must be built here: {native.failure()}"
    return module


def panda_6dof_mount() -> fc.FlexibleBaseRobot:
    """The Franka Panda (fingers locked, the hand's TCP) on the 6-DOF mount of the README
    and the benchmarks: 20 kg, 5e4 N/m, 5e3 N m/rad, 50 N s/m, 5 N m s/rad, 0.5 kg m^2."""
    return fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


@pytest.fixture(scope="session")
def robot() -> fc.FlexibleBaseRobot:
    """The Table 1 robot."""
    return fc.paper.paper_robot()


@pytest.fixture(scope="session")
def lossless_robot() -> fc.FlexibleBaseRobot:
    """The Table 1 robot with every damper removed (spring kept)."""
    return fc.load_robot(PAPER_URDF, base_damping=0.0, joint_damping=0.0)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_state(robot: fc.FlexibleBaseRobot, rng: np.random.Generator,
                 speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A random configuration within the joint limits and a random velocity."""
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi)
    q[: robot.k] = rng.uniform(-0.05, 0.05, robot.k)
    v = rng.uniform(-speed, speed, robot.nv)
    return q, v


def xy_base_urdf_text() -> str:
    """The paper's arm on a two-DOF (x then y) flexible base, as URDF text.

    A massless intermediate link carries the y slider; the y spring is stiffer
    (300 N/m) so that the two base modes differ.
    """
    text = PAPER_URDF.read_text()
    text = text.replace(
        '<joint name="base_x" type="prismatic">\n    <parent link="world"/>\n'
        '    <child link="base"/>',
        '<joint name="base_x" type="prismatic">\n    <parent link="world"/>\n'
        '    <child link="slider_x"/>')
    extra = """
  <link name="slider_x"/>
  <joint name="base_y" type="prismatic">
    <parent link="slider_x"/>
    <child link="base"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="0.2" effort="100" velocity="10"/>
    <dynamics damping="0.2"/>
  </joint>
"""
    text = text.replace('  <link name="base">', extra + '  <link name="base">', 1)
    text = text.replace(
        '<compliant_joint name="base_x" stiffness="191.0" rest_position="0.0"/>',
        '<compliant_joint name="base_x" stiffness="191.0" rest_position="0.0"/>\n'
        '    <compliant_joint name="base_y" stiffness="300.0" rest_position="0.0"/>')
    return text
