"""A researcher's own robot: the Franka Panda of example-robot-data (fingers locked,
n = 7) on a compliant mount with gravity, held by the default PIVS / PFVS.

The mount is the prototype's of issue 11: 20 kg, 5e4 N/m per translation and 5e3 N m/rad
per rotation, 50 N s/m and 5 N m s/rad of damping, 0.5 kg m^2 of base inertia, 0.1 N m
s/rad of joint damping; the arm at [0, -0.785, 0, -2.356, 0, 1.571, 0.785] rad; a 50 N
push along x for 50 ms at t = 0.5 s. The reference the VS runs are compared with is the
same stack without the VS level: the hand, then the posture.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.controllers import FeedthroughWarning
from flexctrl.errors import InputError, ModelError
from flexctrl.solvers import SingularityConsistentLevel

ARM = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def panda(axes):
    six = len(axes) == 6
    return fc.mount_on_compliant_base(
        "panda", axes=axes, base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3 if six else 5e4,
        base_damping=[50.0] * 3 + [5.0] * 3 if six else 50.0,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=FINGERS)


@pytest.fixture(scope="module")
def panda_xyz():
    return panda(("x", "y", "z"))


@pytest.fixture(scope="module")
def panda_6():
    return panda(("x", "y", "z", "rx", "ry", "rz"))


def push(robot):
    return fc.Impulse(50.0, 0.5, 0.05, direction=[1.0] + [0.0] * (robot.k - 1))


def hand_and_posture(robot):
    """The stack without VS: hand (3-D, the default gains), then posture."""
    return fc.HandPosture(robot, directions="xyz", name="hand + posture")


def rms(traj, start, end):
    """RMS base deviation from the start (the equilibrium) over [start, end] s, per axis."""
    m = (traj.t >= start) & (traj.t <= end)
    dev = traj.base_deflection[m] - traj.base_deflection[0]
    return np.sqrt(np.mean(dev**2, axis=0))


@pytest.fixture(scope="module")
def runs_xyz(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    return {name: fc.simulate(panda_xyz, c, duration=4.0, q0=q0, external_force=push(panda_xyz))
            for name, c in {"pivs": fc.PIVS(panda_xyz, directions="xyz", g_b=2000.0),
                            "reference": hand_and_posture(panda_xyz)}.items()}


@pytest.fixture(scope="module")
def runs_6(panda_6):
    q0 = panda_6.equilibrium(ARM)
    return {name: fc.simulate(panda_6, c, duration=6.0, q0=q0, external_force=push(panda_6))
            for name, c in {"pivs": fc.PIVS(panda_6, directions="xyz"),
                            "pfvs": fc.PFVS(panda_6),
                            "reference": hand_and_posture(panda_6)}.items()}


def test_the_panda_mounts_with_its_fingers_locked(panda_6):
    assert (panda_6.k, panda_6.n) == (6, 7)
    assert not any("finger" in name for name in panda_6.arm_joint_names)
    # every geometry hangs from a joint of the mounted tree, none from a base joint
    # but the last (the arm's root link rides on the base body)
    for geometries in (panda_6.visual_model, panda_6.collision_model):
        parents = {panda_6.model.names[g.parentJoint] for g in geometries.geometryObjects}
        assert parents <= set(panda_6.arm_joint_names) | {"flex_rz"}
    assert panda_6.spec["locked_joints"] == dict.fromkeys(FINGERS, 0.0)
    np.testing.assert_array_equal(panda_6.effort_limits, [87, 87, 87, 87, 12, 12, 12])


def test_the_spec_rebuilds_the_same_robot(panda_6, rng):
    again = fc.robot_from_spec(panda_6.spec)
    q = panda_6.equilibrium(ARM) + np.r_[np.zeros(6), rng.normal(0, 0.2, 7)]
    v = rng.normal(0, 0.5, panda_6.nv)
    a, b = panda_6.state(q, v), again.state(q, v)
    np.testing.assert_array_equal(a.H, b.H)
    np.testing.assert_array_equal(a.c, b.c)


def test_locking_a_joint_that_is_not_there_names_it():
    with pytest.raises(ModelError, match="panda_finger_joint9"):
        fc.mount_on_compliant_base("panda", base_mass=1.0, base_stiffness=1.0,
                                   end_tip_frame="panda_hand",
                                   locked_joints=["panda_finger_joint9"])


def test_equilibrium_balances_gravity_with_the_springs(panda_6):
    # K_b dX_b + C_b(q, 0) = 0 at the returned q; the z spring carries the whole weight
    # (M g / k_z), the rotational springs the arm's moment.
    q = panda_6.equilibrium(ARM)
    s = panda_6.state(q)
    np.testing.assert_allclose(panda_6.K_b @ s.base_deflection + s.c_b, 0.0, atol=1e-9)
    assert q[2] == pytest.approx(-panda_6.total_mass * 9.81 / 5e4, rel=1e-9)
    np.testing.assert_allclose(panda_6.static_base_load(q), -panda_6.K_b @ s.base_deflection,
                               atol=1e-9)


def test_a_spring_too_soft_for_the_weight_has_no_equilibrium():
    soft = fc.mount_on_compliant_base("panda", axes=("z",), base_mass=20.0, base_stiffness=0.0,
                                      end_tip_frame="panda_hand", locked_joints=FINGERS)
    with pytest.raises(ModelError, match="stiffness"):
        soft.equilibrium(ARM)


def test_at_equilibrium_the_mount_stays_at_rest(panda_6):
    # PIVS with its defaults, started at the static equilibrium, no push: the static
    # load is the VS task's reference, so nothing moves. Bound from the issue: 1e-9 m
    # over 2 s (measured: 3e-15 m).
    q0 = panda_6.equilibrium(ARM)
    traj = fc.simulate(panda_6, fc.PIVS(panda_6, directions="xyz"), duration=2.0, q0=q0)
    assert traj.completed
    assert np.abs(traj.base_deflection - traj.base_deflection[0]).max() < 1e-9


def test_without_the_static_load_the_arm_is_asked_to_cancel_its_weight(panda_xyz):
    # The converse: measuring the VS reference from zero (static_load=None) asks the
    # arm to cancel the whole static load at the start, and the mount leaves rest.
    q0 = panda_xyz.equilibrium(ARM)
    c = fc.PIVS(panda_xyz, directions="xyz", static_load=None)
    traj = fc.simulate(panda_xyz, c, duration=0.2, q0=q0)
    assert not traj.completed or np.abs(traj.base_deflection - traj.base_deflection[0]).max() \
        > 1e-4


def test_feedthrough_gain_of_a_measured_base_acceleration(panda_xyz, panda_6, robot):
    # rho((H_b - L)^-1 L), L = H_bm H_m^-1 H_bm^T: the prototype's 0.22 (paper robot),
    # 0.39 (Panda, x-y-z mount), 2.49 (6-DOF mount).
    q0 = robot.configuration(np.deg2rad([45.0, 45.0, 45.0]))
    assert robot.state(q0).base_acceleration_feedthrough == pytest.approx(0.22, abs=0.01)
    assert panda_xyz.state(panda_xyz.equilibrium(ARM)).base_acceleration_feedthrough == \
        pytest.approx(0.39, abs=0.01)
    assert panda_6.state(panda_6.equilibrium(ARM)).base_acceleration_feedthrough == \
        pytest.approx(2.49, abs=0.01)


def test_a_measured_base_acceleration_that_would_be_unstable_warns_and_is(panda_6):
    q0 = panda_6.equilibrium(ARM)
    c = fc.PIVS(panda_6, directions="xyz", base_acceleration="measured")
    with pytest.warns(FeedthroughWarning, match="2.49"):
        traj = fc.simulate(panda_6, c, duration=1.0, q0=q0, external_force=push(panda_6))
    assert not traj.completed  # the warning is right: the loop diverges


def test_the_predicted_base_acceleration_is_exact_without_external_force(panda_6, rng):
    # Eq. (12) with the predicted V_b_dot = a0 + G qdd: the plant (Pinocchio's ABA with
    # springs and dampers) then realizes exactly qdd_ref and that V_b_dot (1e-9).
    import pinocchio as pin
    q = panda_6.equilibrium(ARM) + np.r_[rng.normal(0, 1e-3, 6), rng.normal(0, 0.2, 7)]
    v = rng.normal(0, 0.5, panda_6.nv)
    qdd_ref = rng.normal(0, 5.0, panda_6.n)
    s = panda_6.state(q, v, base_acceleration="predicted")
    tau = fc.computed_torque(s, qdd_ref)
    u = np.concatenate([np.zeros(6), tau]) - panda_6.stiffness_matrix @ (q - panda_6.q_rest) \
        - panda_6.damping_matrix @ v
    acc = pin.aba(panda_6.model, panda_6.model.createData(), q, v, u)
    np.testing.assert_allclose(acc[6:], qdd_ref, atol=1e-9)
    np.testing.assert_allclose(acc[:6], s.base_acceleration_of(qdd_ref), atol=1e-9)


def test_pivs_on_the_xyz_mount_holds_the_hand_and_damps_the_base(runs_xyz):
    pivs, ref = runs_xyz["pivs"], runs_xyz["reference"]
    assert pivs.completed and ref.completed
    assert np.abs(pivs.signals["end_tip_error"]).max() < 1e-3  # through the push
    late_pivs, late_ref = rms(pivs, 2.5, 4.0), rms(ref, 2.5, 4.0)
    # measured: x 6.8e-5 m against 2.8e-3 m (42x), z 7.8e-5 against 1.7e-3 (21x)
    assert late_ref[0] > 10.0 * late_pivs[0]
    assert np.linalg.norm(late_ref) > 10.0 * np.linalg.norm(late_pivs)


def test_pivs_on_the_6dof_mount_completes_holds_the_hand_and_damps_x_and_ry(runs_6):
    pivs, ref = runs_6["pivs"], runs_6["reference"]
    assert pivs.completed and ref.completed
    assert pivs.t[-1] == pytest.approx(6.0)
    assert np.abs(pivs.signals["end_tip_error"]).max() < 1e-3
    early, late = rms(pivs, 2.5, 4.0), rms(pivs, 4.5, 6.0)
    assert np.all(late < early)  # decays on every axis
    ratio = rms(ref, 2.5, 4.0) / early
    # measured per axis (x, y, z, rx, ry, rz): 7.7, 3.2, 0.47, 6.2, 19, 8.1 (5.8, 2.6, 0.5,
    # 4.9, 16.3, 5.7 with the earlier least-squares damping 1.0)
    assert ratio[0] > 5.0 and ratio[4] > 5.0


def test_pfvs_with_no_arguments_holds_the_path_and_damps_the_base(runs_6):
    pfvs, ref = runs_6["pfvs"], runs_6["reference"]
    assert pfvs.completed
    # the hand is held normal to the path (y, z); along it (x) it is free
    normal = pfvs.signals["end_tip_error"][:, 1:]
    assert np.abs(normal).max() < 1e-3
    assert rms(ref, 2.5, 4.0)[0] > 5.0 * rms(pfvs, 2.5, 4.0)[0]


def test_a_stack_too_large_for_the_arm_fails_when_built(panda_6):
    # 6 hand rows, then 6 VS rows by the Singularity-Consistent method: the hand
    # leaves 1 of 7 joints.
    with pytest.raises(InputError, match=r"6 rows .* leave 1 of the arm's 7 joints"):
        fc.PIVS(panda_6, directions="xyz", orientation=True,
                vs_method=SingularityConsistentLevel(0.05))
    # the paper's two-level law needs rows <= joints: 3 + 6 = 9 > 7
    with pytest.raises(InputError, match=r"9 rows \(end_tip: 3, imposed_force: 6\) .* 7 joints"):
        fc.PIVS.paper(panda_6, directions="xyz", beta_max=1e4)


def test_the_default_hand_task_is_3d_on_a_robot_that_leaves_the_plane(panda_xyz, robot):
    # PIVS(robot) with no directions: x, y, z for the Panda (its end-tip leaves the x-y
    # plane), x, y for the paper's planar arm.
    assert fc.PIVS(panda_xyz).end_tip.dimension == 3
    assert fc.PIVS(robot).end_tip.dimension == 2
    q0 = panda_xyz.equilibrium(ARM)
    traj = fc.simulate(panda_xyz, fc.PIVS(panda_xyz), duration=1.0, q0=q0,
                       external_force=push(panda_xyz))
    assert np.abs(traj.signals["end_tip_error"]).max() < 1e-3  # z included


def test_a_6d_hand_with_vs_on_the_xyz_mount(panda_xyz):
    # position and orientation held (6 rows), VS damped in the one joint left
    q0 = panda_xyz.equilibrium(ARM)
    traj = fc.simulate(panda_xyz, fc.PIVS(panda_xyz, directions="xyz", orientation=True),
                       duration=1.5, q0=q0, external_force=push(panda_xyz))
    assert traj.completed
    assert np.abs(traj.signals["end_tip_error"]).max() < 1e-3
    assert np.abs(traj.signals["orientation_error"]).max() < 1e-3


def test_torque_limits_saturate_and_are_logged(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    limits = np.full(panda_xyz.n, 5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = fc.simulate(panda_xyz, fc.PIVS(panda_xyz, directions="xyz"), duration=0.3,
                           q0=q0, torque_limits=limits)
    assert np.abs(traj.tau).max() <= 5.0
    assert traj.signals["torque_saturated"].max() >= 1  # the arm's weight needs > 5 N m
    np.testing.assert_array_equal(np.clip(traj.signals["tau_command"], -5, 5), traj.tau)
    assert traj.metadata["torque_limits"] == [5.0] * 7


def test_a_saved_run_rebuilds_its_robot(panda_xyz, tmp_path):
    from flexctrl.views.run_robot import robot_for
    q0 = panda_xyz.equilibrium(ARM)
    traj = fc.simulate(panda_xyz, None, duration=0.01, q0=q0)
    path = traj.save(tmp_path / "run.npz")
    again = robot_for(fc.Trajectory.load(path))
    assert again.name == panda_xyz.name and again.n == 7
    np.testing.assert_array_equal(again.state(q0).H, panda_xyz.state(q0).H)
