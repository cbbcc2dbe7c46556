"""Batched det A maps (flexctrl.analysis.singularity) and the batched RLM area terms,
against the path they replace: a full RobotState per configuration.

The reference here is written out in the test (``robot.state`` at the base's rest,
then :func:`flexctrl.solvers.linalg.singularity_measure` of the stack), independent
of the module under test; the paper robot is also checked against a closed form of
det A typed in from Table 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.analysis.singularity import det_A, det_A_grid, det_A_many
from flexctrl.errors import InputError
from flexctrl.model.directions import world_directions
from flexctrl.paper import rlm
from flexctrl.solvers.linalg import singularity_measure

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="module")
def paper():
    return fc.paper.paper_robot()


@pytest.fixture(scope="module")
def panda_6dof():
    """The Panda of tests/test_your_robot.py on its six-DOF mount."""
    return fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=FINGERS)


def reference_det_A(robot, arm_q, directions):
    """det A as flexctrl.analysis.det_A computed it: a RobotState at the base's rest."""
    s = robot.state(robot.configuration(arm_q))
    S = world_directions(directions)
    return singularity_measure(np.vstack([S @ s.end_tip_jacobian, s.H_bm]))


def random_arm(robot, rng, size):
    lo = np.maximum(robot.model.lowerPositionLimit[robot.k:], -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit[robot.k:], np.pi)
    return rng.uniform(lo, hi, size=(size, robot.n))


OBLIQUE = [[math.sqrt(0.5), math.sqrt(0.5), 0.0], [0.0, 0.0, 1.0]]


@pytest.mark.parametrize("which, directions", [
    ("paper", "xy"), ("paper", "xyz"), ("paper", "y"), ("panda_6dof", "xyz"),
    ("panda_6dof", "xy"), ("panda_6dof", OBLIQUE)])
def test_det_A_many_is_the_robot_state_path(request, which, directions, rng):
    # square (paper "xy": signed), tall (paper "xyz", Panda 6-DOF "xyz": 9 x 7) and
    # wide (paper "y": 2 x 3) stacks
    robot = request.getfixturevalue(which)
    arm = random_arm(robot, rng, 60)
    ref = np.array([reference_det_A(robot, q, directions) for q in arm])
    got = det_A_many(robot, arm, directions)
    assert got.shape == (60,) and got.dtype == np.float64
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0.0)
    for q, r in zip(arm[:5], ref[:5], strict=True):
        one = det_A(robot, q, directions)
        assert isinstance(one, float)
        assert one == pytest.approx(r, rel=1e-12, abs=0.0)
    if which == "paper" and directions == "xy":
        assert (ref < 0).any() and (ref > 0).any()  # the sign is kept


@pytest.mark.parametrize("which, directions", [("paper", "xy"), ("panda_6dof", "xyz")])
def test_det_A_grid_is_the_robot_state_path(request, which, directions, rng):
    robot = request.getfixturevalue(which)
    arm_q = random_arm(robot, rng, 1)[0]
    a, b = np.linspace(-2.0, 2.0, 7), np.linspace(-1.0, 1.5, 5)
    for sweep in ((0, 1), (2, 0), (1, -1)):
        grid = det_A_grid(robot, arm_q, sweep, (a, b), directions)
        assert grid.shape == (7, 5)
        ref = np.empty((7, 5))
        for i, x in enumerate(a):
            for j, y in enumerate(b):
                q = arm_q.copy()
                q[sweep[0]], q[sweep[1]] = x, y
                ref[i, j] = reference_det_A(robot, q, directions)
        np.testing.assert_allclose(grid, ref, rtol=1e-12, atol=0.0)


def test_many_configurations_in_blocks(paper, rng, monkeypatch):
    # the batched loop runs in blocks of CHUNK configurations; a short last block
    from flexctrl.analysis import singularity

    arm = random_arm(paper, rng, 23)
    whole = det_A_many(paper, arm)
    monkeypatch.setattr(singularity, "CHUNK", 5)
    np.testing.assert_array_equal(det_A_many(paper, arm), whole)
    assert det_A_many(paper, np.zeros((0, 3))).shape == (0,)
    assert det_A_grid(paper, np.zeros(3), (0, 1), ([], [0.0, 1.0])).shape == (0, 2)


def test_the_maps_leave_the_robots_states_alone(paper):
    # a state computed before a map keeps reading its own terms (com on first use)
    q = paper.configuration(np.deg2rad([10.0, 60.0, -30.0]))
    s = paper.state(q)
    det_A_grid(paper, np.zeros(3), (0, 1), (np.linspace(-1, 1, 4),) * 2)
    rlm.arm_moment(paper, [0.3, 0.2, 0.1])
    assert float(s.arm_moment[0]) == float(paper.state(q).arm_moment[0])


# Table 1, typed in from the paper as tests/test_state.py does (not read from the URDF).
LINK_MASS = (0.025, 0.025, 0.025)  # m1, m3, m5
POINT_MASS = (0.285, 0.285, 0.095)  # m2 (joint 2), m4 (joint 3), m6 (end-tip)
L = (0.1, 0.1, 0.1)
LG = (0.05, 0.05, 0.05)


def closed_form_det_A(q):
    """det [J_e; h_bm] of the planar arm on an x base, from Table 1.

    With absolute angles t_i = q_1 + ... + q_i, J_e's columns are
    sum_{i >= j} L_i (-sin t_i, cos t_i) and h_bm's are -sum_{i >= j} mu_i sin t_i,
    mu_i = m_i l_gi + L_i (mass beyond link i's centre). Subtracting neighbouring
    columns leaves single terms, and expanding along the last row gives
    det A = L1 L2 L3 (-a1 sin t1 sin q3 + a2 sin t2 sin(q2 + q3) - a3 sin t3 sin q2),
    a_i = mu_i / L_i.
    """
    q1, q2, q3 = q
    t = (q1, q1 + q2, q1 + q2 + q3)
    beyond = [sum(LINK_MASS[j] + POINT_MASS[j] for j in range(i + 1, 3)) + POINT_MASS[i]
              for i in range(3)]
    a = [(LINK_MASS[i] * LG[i] + L[i] * beyond[i]) / L[i] for i in range(3)]
    return L[0] * L[1] * L[2] * (-a[0] * math.sin(t[0]) * math.sin(q3)
                                 + a[1] * math.sin(t[1]) * math.sin(q2 + q3)
                                 - a[2] * math.sin(t[2]) * math.sin(q2))


def test_paper_robot_against_the_closed_form(paper, rng):
    arm = random_arm(paper, rng, 200)
    closed = np.array([closed_form_det_A(q) for q in arm])
    # entries of order 0.1 m and 0.07 kg m: round-off of order 1e-19 kg m^3
    np.testing.assert_allclose(det_A_many(paper, arm), closed, rtol=1e-10, atol=1e-17)
    # the paper's initial configuration [45 45 45] deg is dynamically singular
    q0 = np.deg2rad([45.0, 45.0, 45.0])
    assert abs(closed_form_det_A(q0)) < 1e-18
    assert abs(det_A(paper, q0)) < 1e-15


@pytest.mark.parametrize("arm_qs, match", [
    (np.zeros(3), r"shape \(N, 3\).*got shape \(3,\)"),
    (np.zeros((4, 2)), r"shape \(N, 3\).*got shape \(4, 2\)"),
    (np.zeros((2, 3, 1)), r"shape \(N, 3\)"),
    ([[0.0, 0.0, np.nan], [0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]],
     r"finite: 2 row\(s\) are not, the first is row 0"),
    (np.ones((2, 3)) * 1j, "real"),
    ([["a", "b", "c"]], "numeric"),
])
def test_bad_configurations_are_input_errors(paper, arm_qs, match):
    with pytest.raises(InputError, match=match):
        det_A_many(paper, arm_qs)


def test_bad_arguments_are_input_errors(paper):
    with pytest.raises(InputError, match=r"arm configuration must have shape \(3,\)"):
        det_A(paper, [0.0, 0.0])
    with pytest.raises(InputError, match="arm configuration must be finite"):
        det_A(paper, [0.0, np.nan, 0.0])
    with pytest.raises(InputError, match="distinct letters"):
        det_A_many(paper, np.zeros((1, 3)), "xw")
    with pytest.raises(InputError, match="orthonormal"):
        det_A(paper, np.zeros(3), [[1.0, 1.0, 0.0]])
    g = np.linspace(-1.0, 1.0, 3)
    cases = [
        ((0, 3), r"sweep index 3 is out of range: the arm has 3 joint coordinates"),
        ((0, -4), "sweep index -4 is out of range"),
        ((1, 1), "two different arm joints"),
        ((0, -3), "two different arm joints"),  # -3 is joint 0
        ((0,), "two arm joint indices"),
        (5, "two arm joint indices"),
        ((0, 1.0), "integers"),
        ((True, 1), "integers"),
    ]
    for sweep, match in cases:
        with pytest.raises(InputError, match=match):
            det_A_grid(paper, np.zeros(3), sweep, (g, g))
    for values, match in [((g,), "two sequences"), ((g, g, g), "two sequences"),
                          (3.0, "two sequences"), ((g, [[0.0]]), r"values\[1\] must be one-d"),
                          (([np.nan], g), r"values\[0\] must be finite"),
                          ((g, ["x"]), r"values\[1\] must be a numeric")]:
        with pytest.raises(InputError, match=match):
            det_A_grid(paper, np.zeros(3), (0, 1), values)
    with pytest.raises(InputError, match=r"arm configuration must have shape \(3,\)"):
        det_A_grid(paper, np.zeros(4), (0, 1), (g, g))


# ---------------------------------------------------------------- the RLM area


def test_arm_moments_are_the_robot_states_bit_for_bit(paper, rng):
    # CRBA's world-frame composite inertia is the one computeAllTerms sums, and the
    # paper's base runs along x (E @ c is exact): the same floats, not just close ones
    arm = random_arm(paper, rng, 300)
    ref = np.array([paper.state(paper.configuration(q)).arm_moment for q in arm])
    np.testing.assert_array_equal(rlm._arm_moments(paper, arm), ref)
    assert all(rlm.arm_moment(paper, q) == r[0] for q, r in zip(arm[:20], ref[:20], strict=True))
    tips = np.array([paper.state(paper.configuration(q)).end_tip_position for q in arm])
    np.testing.assert_array_equal(rlm._end_tip_positions(paper, arm), tips)


def test_last_joint_solutions_are_the_per_state_ones(paper):
    # the old per-cell solve, written out with RobotState X, against the batched one
    X0 = rlm.arm_moment(paper, np.deg2rad([45.0, 45.0, 45.0]))
    lo, hi = rlm.joint_limits(paper)
    axes = [np.linspace(lo[i], hi[i], 25) for i in range(2)]
    prefixes = np.array([[a, b] for a in axes[0] for b in axes[1]])

    def X(prefix, qn):
        return float(paper.state(paper.configuration(np.append(prefix, qn))).arm_moment[0])

    expected = []
    for prefix in prefixes:
        x0, x1, x2 = (X(prefix, a) for a in (0.0, 0.5 * np.pi, np.pi))
        A, B = 0.5 * (x0 + x2), 0.5 * (x0 - x2)
        C = x1 - A
        R = math.hypot(B, C)
        c = (X0 - A) / R if R else math.inf
        if abs(c) > 1.0:
            expected.append([])
            continue
        phi, d = math.atan2(C, B), math.acos(c)
        expected.append([(1, (phi + d + math.pi) % (2 * math.pi) - math.pi),
                         (-1, (phi - d + math.pi) % (2 * math.pi) - math.pi)])
    got = rlm._last_joint_solutions(paper, prefixes, X0, revolute=True)
    assert got == expected
    assert sum(map(len, got)) > 100
