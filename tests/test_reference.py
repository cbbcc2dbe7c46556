"""Doing nothing, as references (flexctrl.controllers.reference), the comparison with them
(flexctrl.analysis.comparison), the coupled critical-damping gain of the VS task and the
reach of the VS level with its warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexctrl as fc
from flexctrl.analysis import closed_loop_modes, compare_runs
from flexctrl.controllers import VSReachWarning
from flexctrl.errors import InputError
from flexctrl.paper.scenarios import paper_initial_configuration
from flexctrl.solvers import DampedLevel, SingularityConsistentLevel, level_reach
from flexctrl.solvers.hierarchy import singularity_index
from flexctrl.tasks.imposed_force import critical_damping_gain

from .test_your_robot import ARM, panda, push


@pytest.fixture(scope="module")
def panda_xyz():
    return panda(("x", "y", "z"))


def test_rigid_arm_holds_every_joint_at_its_start(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    traj = fc.simulate(panda_xyz, fc.RigidArm(panda_xyz), duration=1.5, q0=q0,
                       external_force=push(panda_xyz))
    assert traj.completed
    k = panda_xyz.k
    # a 200 rad/s joint loop against the base's push: joints move by micro-radians
    assert np.abs(traj.q[:, k:] - q0[k:]).max() < 1e-3
    # ... while the base rings: the hand rides on it (its error is the base's motion)
    assert np.abs(traj.base_deflection - traj.base_deflection[0]).max() > 1e-3


def test_reference_for_keeps_the_task_and_drops_vs(panda_xyz):
    pivs = fc.PIVS(panda_xyz, directions="xyz", orientation=True)
    ref = fc.reference_for(pivs)
    assert ref.imposed_force is None
    assert [type(t).__name__ for t in ref.levels[0]] == ["EndTipTask", "EndTipOrientationTask"]
    assert [type(t).__name__ for t in ref.levels[1]] == ["PostureTask"]
    assert np.array_equal(ref.tasks[0].selection, pivs.end_tip.selection)
    pfvs_ref = fc.reference_for(fc.PFVS(panda_xyz))
    # PFVS's path leaves the motion along it to VS: without VS the whole point is held
    assert pfvs_ref.tasks[0].dimension == 3
    with pytest.raises(InputError, match="VS controller"):
        fc.reference_for(fc.RigidArm(panda_xyz))


def test_compare_runs_reports_per_axis_beside_the_reference(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        pivs = fc.simulate(panda_xyz, fc.PIVS(panda_xyz, directions="xyz"), duration=4.0,
                           q0=q0, external_force=push(panda_xyz))
    rigid = fc.simulate(panda_xyz, fc.RigidArm(panda_xyz), duration=4.0, q0=q0,
                        external_force=push(panda_xyz))
    K = np.diag(panda_xyz.K_b)
    c = compare_runs(pivs, rigid, stiffness=K)
    assert [a.axis for a in c.axes] == ["x", "y", "z"]
    assert c.window == pytest.approx((2.5, 4.0), abs=1.5e-3)  # push ends at 0.55 s
    w = (rigid.t >= c.window[0]) & (rigid.t <= c.window[1])
    dev = rigid.base_deflection[w] - rigid.base_deflection[0]
    np.testing.assert_allclose([a.late_rms_reference for a in c.axes],
                               np.sqrt(np.mean(dev**2, axis=0)))
    np.testing.assert_allclose([a.late_energy_reference for a in c.axes],
                               0.5 * K * np.mean(dev**2, axis=0))
    assert sum(a.energy_share for a in c.axes) == pytest.approx(1.0)
    assert not c.reference_growing  # the rigid arm: the mount's own decay
    m = fc.vs_metrics(pivs, "PIVS", reference=rigid, stiffness=K)
    assert m.comparison == c
    # print() shows the totals and the table, not the dataclass's fields
    text = str(c)
    first, *rows = text.splitlines()
    assert first.startswith("PIVS beside rigid arm, late window [2.50, 4.00] s")
    assert f"{c.late_energy:.3g} J against {c.late_energy_reference:.3g} J" in first
    assert rows == c.table().splitlines() and len(rows) == 2 + 3
    assert "AxisComparison(" not in text


def test_critical_damping_gain_on_uncoupled_axes_is_the_closed_form():
    H, K, D = np.diag([2.0, 3.0]), np.diag([50.0, 80.0]), np.diag([1.0, 0.5])
    G = critical_damping_gain(H, K, D, 0.7)
    np.testing.assert_array_equal(G, np.diag(2 * 0.7 * np.sqrt(np.diag(K) * np.diag(H))
                                             - np.diag(D)))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.2, 0.9))
def test_critical_damping_gain_gives_every_coupled_mode_the_damping_ratio(seed, zeta):
    # H s^2 + (D + G) s + K: every eigenvalue of the first-order form has damping ratio
    # zeta (where the mount's own D is below what zeta asks on every mode)
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(4, 4))
    H = X @ X.T + 4 * np.eye(4)
    Y = rng.normal(size=(4, 4))
    K = 100 * (Y @ Y.T + 4 * np.eye(4))
    D = 1e-3 * np.eye(4)
    G = critical_damping_gain(H, K, D, zeta)
    Hi = np.linalg.inv(H)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-Hi @ K, -Hi @ (D + G)]])
    s = np.linalg.eigvals(A)
    np.testing.assert_allclose(-s.real / np.abs(s), zeta, rtol=1e-6)


def test_level_reach_is_one_with_nothing_above_and_the_singularity_index_for_one_row(rng):
    A = rng.normal(size=(3, 7))
    reach = level_reach(A, None)
    # nothing above: the weakest direction is the rows' own conditioning, the best is 1
    assert reach[-1].index == pytest.approx(1.0)
    s = np.linalg.svd(A / np.linalg.norm(A, axis=1)[:, None] / 1.0, compute_uv=False)
    assert reach[0].index == pytest.approx(s[-1] / s[0], rel=1e-9)
    row, above = rng.normal(size=(1, 4)), rng.normal(size=(2, 4))
    Z = np.linalg.svd(above)[2][2:].T
    assert level_reach(row, above)[0].index == pytest.approx(
        singularity_index(row @ Z, row), rel=1e-12)


def test_reach_vanishes_at_the_paper_robots_dynamic_singularity(robot):
    # the paper's q0 = [45 45 45] deg is a dynamic singularity (det A = 0): the VS row
    # h_bm lies in the end-tip rows' span, so nothing is left to it
    s = robot.state(paper_initial_configuration(robot))
    J = s.end_tip_frame_jacobian[:2, robot.k:]
    assert level_reach(s.H_bm, J)[0].index < 1e-6
    q = robot.configuration(np.deg2rad([30.0, 60.0, 20.0]))
    s = robot.state(q)
    assert level_reach(s.H_bm, s.end_tip_frame_jacobian[:2, robot.k:])[0].index > 0.05


def test_pivs_warns_where_the_hand_leaves_vs_no_reach_naming_the_axis(panda_xyz):
    # With the hand held at the README's posture the Panda's self-motion (elbow at the
    # top of its swivel circle) can hardly push the base vertically: the warning names z
    # and the index (0.006 < 0.05), and the closed loop's slowest base mode, mostly z,
    # keeps about the mount's damping - no worse than the arm held rigid. (Held
    # exactly: by default the hand yields there, tests/test_tasks_yielding.py.)
    q0 = panda_xyz.equilibrium(ARM)
    v0 = np.zeros(panda_xyz.nv)
    pivs = fc.PIVS(panda_xyz, directions="xyz", hand_tolerance=None)
    pivs.reset()
    with pytest.warns(VSReachWarning, match=r"mostly z\): reach index 0\.00"):
        pivs(0.0, q0, v0, None)
    weak = pivs.vs_reach[0]
    assert weak.index < 0.05 and weak.dominant == 2 and abs(weak.direction[2]) > 0.8
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        modes = closed_loop_modes(panda_xyz, pivs, q0)
    rigid = closed_loop_modes(panda_xyz, fc.RigidArm(panda_xyz), q0)
    assert modes.slowest_base_mode().decay_rate >= 0.99 * rigid.slowest_base_mode().decay_rate
    # a threshold of 0 turns the check off
    quiet = fc.PIVS(panda_xyz, directions="xyz", reach_threshold=0.0, hand_tolerance=None)
    quiet.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error", VSReachWarning)
        quiet(0.0, q0, v0, None)
    assert quiet.vs_reach == ()


def test_a_five_joint_arm_takes_six_vs_axes_by_least_squares():
    # a UR5 with its last wrist joint locked has 5 joints; a 6-DOF mount gives 6 VS rows.
    # The default VS level is damped least squares, which takes any number of rows; a
    # Singularity-Consistent level needs its rows in the 2 joints the hand leaves, and
    # the refusal says so, pointing to vs_axes.
    arm = fc.mount_on_compliant_base("ur5", axes=("x", "y", "z", "rx", "ry", "rz"),
                                     base_mass=5.0, base_stiffness=1e4, base_inertia=np.eye(3),
                                     locked_joints=["wrist_3_joint"])
    assert arm.n == 5
    pivs = fc.PIVS(arm, directions="xyz")
    assert pivs.solver.methods[1] == DampedLevel(0.7)
    assert [sum(t.dimension for t in level) for level in pivs.levels] == [3, 6, 5]
    with pytest.raises(InputError, match=r"has 6 rows for 5 joints.*pass vs_axes with at most "
                                         r"2 of them.*or a DampedLevel"):
        fc.PIVS(arm, directions="xyz", vs_method=SingularityConsistentLevel(0.05))
    fc.PIVS(arm, directions="xyz", vs_axes=("x", "ry"),
            vs_method=SingularityConsistentLevel(0.05))  # accepted
    # RLVS puts VS first: six rows would take all five joints from the hand below
    with pytest.raises(InputError, match=r"RLVS: level 1 .* takes every joint from the "
                                         r"levels below.*at most 5 of them"):
        fc.RLVS(arm)


def test_the_vs_levels_default_damping_follows_the_stacks_shape(panda_xyz):
    # x-y-z: 3 VS rows in the 4 joints the hand leaves -> 0.3; a 6-DOF mount: 6 rows in 4
    # (least squares) -> 0.7, the best worst case of the 6-DOF starts by the closed
    # loop's modes (0.3 lets the self-motion grow; tests/test_modes.py checks the choice)
    six = panda(("x", "y", "z", "rx", "ry", "rz"))
    assert fc.PIVS(panda_xyz, directions="xyz").solver.methods[1].damping == 0.3
    assert fc.PFVS(panda_xyz).solver.methods[1].damping == 0.3
    assert fc.PIVS(six, directions="xyz").solver.methods[1].damping == 0.7
    assert fc.PFVS(six).solver.methods[1].damping == 0.7
    assert fc.PIVS(six, directions="xyz", vs_axes=("x", "ry")).solver.methods[1].damping == 0.3


def test_critical_damping_gain_leaves_an_axis_the_mount_already_overdamps_alone():
    # where the mount's own D exceeds what zeta asks, G is cut to PSD, never negative
    H, K = np.diag([2.0, 3.0]), np.diag([50.0, 80.0])
    D = np.diag([100.0, 0.5])  # axis 0: 2 * 0.7 * sqrt(50 * 2) = 14 < 100
    G = critical_damping_gain(H, K, D, 0.7)
    assert G[0, 0] == 0.0 and G[1, 1] == pytest.approx(2 * 0.7 * np.sqrt(240.0) - 0.5)
    X = np.array([[2.0, 0.5], [0.5, 1.0]])  # coupled: the PSD cut of the matrix formula
    G = critical_damping_gain(X, K, np.diag([100.0, 0.1]), 0.7)
    assert np.linalg.eigvalsh(G).min() >= -1e-12


def test_compare_runs_without_a_push_needs_the_window_and_takes_it(robot):
    q0 = paper_initial_configuration(robot)
    a = fc.simulate(robot, fc.RigidArm(robot), duration=0.3, q0=q0)
    with pytest.raises(InputError, match="no push"):
        compare_runs(a, a)
    c = compare_runs(a, a, window=(0.1, 0.2), push_end=0.0)
    assert c.window == (0.1, 0.2) and c.axes[0].late_rms == c.axes[0].late_rms_reference
    # the stiffness per axis, or K_b itself (its diagonal); a wrong size is named
    by_matrix = compare_runs(a, a, window=(0.1, 0.2), push_end=0.0, stiffness=robot.K_b)
    by_vector = compare_runs(a, a, window=(0.1, 0.2), push_end=0.0,
                             stiffness=np.diag(robot.K_b))
    assert by_matrix == by_vector
    with pytest.raises(InputError, match=r"stiffness must be 1 finite values"):
        compare_runs(a, a, window=(0.1, 0.2), push_end=0.0, stiffness=[1.0, 2.0, 3.0])


def test_controllers_refuse_what_is_not_a_mounted_robot_and_a_posture_of_another_size(robot):
    # at construction, naming what was given: not deep inside Pinocchio at the first step
    for make in (fc.PIVS, fc.PFVS, fc.RLVS, fc.RigidArm):
        with pytest.raises(InputError, match=r"needs a FlexibleBaseRobot.*got str 'ur5'"):
            make("ur5")
    for make in (lambda p: fc.RigidArm(robot, posture=p),
                 lambda p: fc.PIVS(robot, posture=p), lambda p: fc.PFVS(robot, posture=p)):
        with pytest.raises(InputError, match=r"posture must be the arm's configuration, 3 "
                                             r"finite values .* got shape \(2,\)"):
            make([0.1, 0.2])
        make([0.1, 0.2, 0.3])  # the paper robot's three joints: accepted
