"""RobotState: the split dynamics and end-tip kinematics of Eq. (1)/(11).

Pinocchio's numbers are checked against things it did not compute: a symbolic
Lagrangian of the Table 1 robot written here from the paper's numbers, the centre
of mass, and finite differences along ``pin.integrate``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

import flexctrl as fc
from flexctrl.paper.scenarios import paper_initial_configuration

from .conftest import random_state

# Table 1, typed in from the paper (not read from the URDF).
M_B = 0.4
LINK_MASS = (0.025, 0.025, 0.025)  # m1, m3, m5
POINT_MASS = (0.285, 0.285, 0.095)  # m2 (joint 2), m4 (joint 3), m6 (end-tip)
L = (0.1, 0.1, 0.1)
LG = (0.05, 0.05, 0.05)
I_JOINT = (0.0135, 0.0135, 0.00307)  # about the joint centres


@pytest.fixture(scope="module")
def lagrangian_model():
    """M(q) and c(q, q_dot) of the planar 4-DOF system from its kinetic energy.

    T = 1/2 m_b xb_dot^2 + sum over links of (1/2 m |v_G|^2 + 1/2 I_G theta_dot^2)
    + sum over point masses 1/2 m |v|^2, with I_G = I_joint - m l_g^2 and absolute
    link angles theta_i = q1 + ... + qi. Then M = d2T/dqd2 and
    c_i = sum_j (dM_ij/dq . q_dot) q_dot_j - dT/dq_i.
    """
    xb, q1, q2, q3 = sp.symbols("xb q1 q2 q3")
    dxb, dq1, dq2, dq3 = sp.symbols("dxb dq1 dq2 dq3")
    coords, speeds = [xb, q1, q2, q3], [dxb, dq1, dq2, dq3]

    def vel(p):
        return [sum(sp.diff(pc, c) * s for c, s in zip(coords, speeds, strict=True)) for pc in p]

    theta = [q1, q1 + q2, q1 + q2 + q3]
    dtheta = [dq1, dq1 + dq2, dq1 + dq2 + dq3]
    T = sp.Rational(1, 2) * M_B * dxb**2
    joint = [xb, sp.Integer(0)]
    for i in range(3):
        c, s = sp.cos(theta[i]), sp.sin(theta[i])
        com = [joint[0] + LG[i] * c, joint[1] + LG[i] * s]
        v = vel(com)
        i_g = I_JOINT[i] - LINK_MASS[i] * LG[i] ** 2
        T += sp.Rational(1, 2) * LINK_MASS[i] * (v[0] ** 2 + v[1] ** 2)
        T += sp.Rational(1, 2) * i_g * dtheta[i] ** 2
        joint = [joint[0] + L[i] * c, joint[1] + L[i] * s]
        v = vel(joint)
        T += sp.Rational(1, 2) * POINT_MASS[i] * (v[0] ** 2 + v[1] ** 2)
    M = sp.Matrix(4, 4, lambda a, b: sp.diff(T, speeds[a], speeds[b]))
    c = sp.Matrix([
        sum(sum(sp.diff(M[a, b], coords[j]) * speeds[j] for j in range(4)) * speeds[b]
            for b in range(4)) - sp.diff(T, coords[a])
        for a in range(4)])
    tip = sp.Matrix([joint[0], joint[1]])
    f_M = sp.lambdify([coords], M, "numpy")
    f_c = sp.lambdify([coords, speeds], c, "numpy")
    f_tip = sp.lambdify([coords], tip, "numpy")
    return f_M, f_c, f_tip


def test_split_dynamics_match_an_independent_lagrangian(robot, rng, lagrangian_model):
    # Both sides are exact expressions in double precision; 1e-10 leaves room for
    # round-off in entries of order 1 (kg) and 1e-2 (kg m^2).
    f_M, f_c, f_tip = lagrangian_model
    for _ in range(20):
        q, v = random_state(robot, rng, speed=2.0)
        s = robot.state(q, v)
        M = np.array(f_M(q), dtype=float)
        c = np.array(f_c(q, v), dtype=float).reshape(-1)
        np.testing.assert_allclose(s.H, M, rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.H_b, M[:1, :1], rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.H_bm, M[:1, 1:], rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.H_m, M[1:, 1:], rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.c_b, c[:1], rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.c_m, c[1:], rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.end_tip_position[:2], np.array(f_tip(q)).reshape(-1),
                                   rtol=0, atol=1e-12)


def test_blocks_have_the_paper_shapes(robot):
    s = robot.state(paper_initial_configuration(robot))
    k, n = robot.k, robot.n
    assert (k, n) == (1, 3)
    shapes = {"H_b": (k, k), "H_bm": (k, n), "H_m": (n, n), "c_b": (k,), "c_m": (n,),
              "end_tip_jacobian": (3, n), "end_tip_base_jacobian": (3, k),
              "end_tip_drift": (3,), "arm_com_jacobian": (3, n)}
    for name, shape in shapes.items():
        assert getattr(s, name).shape == shape, name
    np.testing.assert_array_equal(s.H, s.H.T)


def test_paper_initial_configuration_is_dynamically_singular(robot):
    # det [J_e; h_bm] is a polynomial in sines and cosines of order 1e-3 here;
    # zero to round-off means far below 1e-12 (kg m^3).
    s = robot.state(paper_initial_configuration(robot))
    A = np.vstack([s.end_tip_jacobian[:2], s.H_bm])
    assert abs(np.linalg.det(A)) < 1e-12
    # ... and a generic configuration is not: |det A| is of order 1e-4 there.
    s = robot.state(robot.configuration(np.deg2rad([10.0, 60.0, -30.0])))
    A = np.vstack([s.end_tip_jacobian[:2], s.H_bm])
    assert abs(np.linalg.det(A)) > 1e-5


def test_inertia_coupling_is_arm_mass_times_com_jacobian(robot, rng):
    # For a prismatic x base, H_bm = d(sum m_i x_i)/dq = M_arm * (row x of J_com,arm):
    # CRBA against Pinocchio's centre-of-mass algorithm, two separate computations.
    assert robot.arm_mass == pytest.approx(0.74, abs=1e-12)
    for _ in range(10):
        q, v = random_state(robot, rng)
        s = robot.state(q, v)
        np.testing.assert_allclose(s.H_bm[0], robot.arm_mass * s.arm_com_jacobian[0],
                                   rtol=0, atol=1e-12)
        assert s.inertia_coupling is s.H_bm


def _fd_tip(robot, q, v, h):
    """End-tip position along q(t) = integrate(q, t v) at t = -h, 0, +h."""
    out = []
    for t in (-h, 0.0, h):
        s = robot.state(pin.integrate(robot.model, q, t * v))
        out.append(s.end_tip_position)
    return out


def test_end_tip_jacobian_matches_finite_differences(robot, rng):
    # Central differences have O(h^2) error: h = 1e-6 gives ~1e-12 m/rad.
    h = 1e-6
    for _ in range(10):
        q, v = random_state(robot, rng)
        s = robot.state(q, v)
        xm, _, xp = _fd_tip(robot, q, v, h)
        J_full = np.hstack([s.end_tip_base_jacobian, s.end_tip_jacobian])
        np.testing.assert_allclose((xp - xm) / (2 * h), J_full @ v, rtol=0, atol=1e-8)
        np.testing.assert_allclose(s.end_tip_velocity, J_full @ v, rtol=0, atol=1e-14)


def test_end_tip_drift_is_the_classical_acceleration_at_zero_joint_acceleration(robot, rng):
    # Along q(t) = integrate(q, t v) the joint acceleration is zero, so the end-tip's
    # second time derivative is exactly J_dot q_dot. A second central difference
    # (error O(h^2) from truncation, O(eps/h^2) from round-off) with h = 1e-4
    # resolves it to ~1e-7 m/s^2; the spatial acceleration differs from it by
    # omega x v, of order 1e-1 here, so the test tells the two apart.
    h = 1e-4
    for _ in range(10):
        q, v = random_state(robot, rng, speed=2.0)
        s = robot.state(q, v)
        xm, x0, xp = _fd_tip(robot, q, v, h)
        np.testing.assert_allclose((xp - 2 * x0 + xm) / h**2, s.end_tip_drift, rtol=0, atol=1e-6)
        # It is also the finite difference of the Jacobian along the motion.
        sp_ = robot.state(pin.integrate(robot.model, q, 1e-6 * v))
        sm_ = robot.state(pin.integrate(robot.model, q, -1e-6 * v))
        Jdot = (np.hstack([sp_.end_tip_base_jacobian, sp_.end_tip_jacobian])
                - np.hstack([sm_.end_tip_base_jacobian, sm_.end_tip_jacobian])) / 2e-6
        np.testing.assert_allclose(Jdot @ v, s.end_tip_drift, rtol=0, atol=1e-7)


def test_arm_centre_of_mass(robot, rng):
    # Stretched along +x from a base at 0.02 m: masses at 0.05, 0.1, ..., 0.3 m
    # (Table 1), so x_com = 0.02 + 0.12525 / 0.74 m.
    s = robot.state(robot.configuration(np.zeros(3), base=[0.02]))
    np.testing.assert_allclose(s.arm_com, [0.02 + 0.12525 / 0.74, 0.0, 0.0], atol=1e-15)
    # A state asked for its centre of mass after another state was computed still
    # answers for its own q (Pinocchio recomputes it), and agrees with the moment.
    q1, _ = random_state(robot, rng)
    s1 = robot.state(q1)
    expected = robot.state(q1).arm_com.copy()
    robot.state(random_state(robot, rng)[0])
    np.testing.assert_allclose(s1.arm_com, expected, atol=1e-15)
    np.testing.assert_allclose(
        s1.arm_com[0] * robot.arm_mass + 0.4 * s1.q[0],
        robot.total_mass * robot.state(q1)._com_terms[0][0], atol=1e-14)


def test_states_do_not_share_memory(robot, rng):
    q1, v1 = random_state(robot, rng)
    q2, v2 = random_state(robot, rng)
    s1 = robot.state(q1, v1)
    H1, tip1, drift1 = s1.H.copy(), s1.end_tip_position.copy(), s1.end_tip_drift.copy()
    robot.state(q2, v2)  # reuses robot.data
    np.testing.assert_array_equal(s1.H, H1)
    np.testing.assert_array_equal(s1.end_tip_position, tip1)
    np.testing.assert_array_equal(s1.end_tip_drift, drift1)
    with pytest.raises(ValueError):
        s1.q[0] = 1.0  # read-only, as the state's quantities depend on it
    q1[1] += 1.0  # the caller's array is copied
    assert s1.q[1] != q1[1]


def test_spring_damper_and_energy_terms(robot):
    q = robot.configuration(np.deg2rad([45, 45, 45]), base=[0.01])
    v = np.array([0.2, 0.0, 0.0, 0.0])
    s = robot.state(q, v)
    np.testing.assert_allclose(s.base_deflection, [0.01])
    np.testing.assert_allclose(s.spring_force, [191.0 * 0.01])
    np.testing.assert_allclose(s.base_damping_force, [0.33 * 0.2])
    np.testing.assert_allclose(s.joint_damping_torque, np.zeros(3))
    # Pure base translation: T = 1/2 (m_b + m_arm) v^2, spring energy 1/2 k dx^2.
    assert s.kinetic_energy == pytest.approx(0.5 * 1.14 * 0.2**2, rel=1e-12)
    assert s.spring_energy == pytest.approx(0.5 * 191.0 * 0.01**2, rel=1e-12)
    assert s.potential_energy == pytest.approx(0.0, abs=1e-15)  # horizontal plane
    np.testing.assert_allclose(s.base_momentum, [1.14 * 0.2], rtol=1e-12)


@pytest.mark.parametrize(
    ("q", "v", "a", "message"),
    [
        (np.zeros(3), None, None,
         r"q \(configuration: 1 base \+ 3 arm coordinates\) must have shape \(4,\)"),
        ([0.0, np.nan, 0.0, 0.0], None, None, "must be finite"),
        (np.zeros(4), np.zeros(5), None, r"v \(velocity\) must have shape \(4,\)"),
        (np.zeros(4), [0, 0, np.inf, 0], None, "must be finite"),
        (np.zeros(4), None, [1.0, 2.0], r"base_acceleration must have shape \(1,\)"),
        ("abc", None, None, "numeric"),
    ],
)
def test_bad_state_input_is_a_clear_error(robot, q, v, a, message):
    with pytest.raises(fc.InputError, match=message):
        robot.state(q, v, a)
