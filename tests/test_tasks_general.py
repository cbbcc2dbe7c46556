"""The tasks a general robot needs, against finite differences along pin.integrate:
the end-tip orientation (with the position task a 6-D hand), the posture task, VS on
a subset of the base axes, and the rows seen through a predicted base acceleration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.tasks import EndTipOrientationTask, EndTipTask, ImposedForceTask, PostureTask

from .conftest import random_state

H = 1e-4  # finite-difference step, s: truncation O(H^2) ~ 1e-8, round-off O(eps/H) ~ 1e-12


@pytest.fixture(scope="module")
def ur5():
    path, packages = fc.example_robot_urdf("ur5")
    return fc.mount_on_compliant_base(path, axes=("x", "y", "rz"), base_mass=5.0,
                                      base_stiffness=[2000.0, 3000.0, 500.0], base_damping=5.0,
                                      joint_damping=0.5, end_tip_frame="tool0",
                                      package_dirs=[packages])


def angular_acceleration(robot, q, v, acc):
    """d/dt of the frame's angular velocity along q(t) = q + v t + acc t^2/2, by
    central differences."""
    out = []
    for t in (-H, H):
        qt = pin.integrate(robot.model, q, v * t + 0.5 * acc * t * t)
        vt = v + acc * t
        out.append(robot.state(qt, vt).end_tip_frame_jacobian[3:] @ vt)
    return (out[1] - out[0]) / (2 * H)


def test_orientation_rows_and_drift_give_the_angular_acceleration(ur5, rng):
    task = EndTipOrientationTask(np.eye(3), K_p=1.0, K_v=1.0)
    for _ in range(6):
        q, v = random_state(ur5, rng, speed=1.0)
        acc = rng.normal(0.0, 3.0, ur5.nv)
        rows = task.evaluate(ur5.state(q, v, base_acceleration=acc[: ur5.k]), 0.0)
        np.testing.assert_allclose(rows.rows @ acc[ur5.k:] + rows.drift,
                                   angular_acceleration(ur5, q, v, acc), atol=2e-6)


def test_predicted_base_acceleration_rows_see_the_base_move(ur5, rng):
    # With V_b_dot = a0 + G qdd the end-tip task's rows J_e + J_eb G and drift
    # J_dot q_dot + J_eb a0 give the end-tip acceleration of the motion in which the
    # base does accelerate so.
    task = EndTipTask([0.3, 0.1, 0.4], K_p=1.0, K_v=1.0, directions="xyz")
    from .test_tasks import _along_motion
    for _ in range(4):
        q, v = random_state(ur5, rng, speed=1.0)
        qdd = rng.normal(0.0, 3.0, ur5.n)
        s = ur5.state(q, v, base_acceleration="predicted")
        acc = np.concatenate([s.base_acceleration_of(qdd), qdd])
        rows = task.evaluate(s, 0.0)
        np.testing.assert_allclose(rows.rows @ qdd + rows.drift,
                                   _along_motion(ur5, q, v, acc, lambda st: st.end_tip_position),
                                   atol=5e-6)


def test_orientation_error_is_the_rotation_vector_to_the_target(ur5, rng):
    q, _ = random_state(ur5, rng)
    s = ur5.state(q)
    turn = pin.exp3(np.array([0.1, -0.2, 0.05]))
    task = EndTipOrientationTask(turn @ s.end_tip_rotation, K_p=4.0, K_v=0.0)
    np.testing.assert_allclose(task.error(s), [0.1, -0.2, 0.05], atol=1e-12)
    np.testing.assert_allclose(task.reference(s, 0.0), 4.0 * np.array([0.1, -0.2, 0.05]),
                               atol=1e-12)
    latched = EndTipOrientationTask(None, K_p=1.0, K_v=1.0)
    np.testing.assert_allclose(latched.error(s), 0.0, atol=1e-12)  # holds the first one
    with pytest.raises(InputError, match="rotation matrix"):
        EndTipOrientationTask(2 * np.eye(3), K_p=1.0, K_v=1.0)


def test_posture_task_is_a_joint_spring_and_damper(ur5, rng):
    q, v = random_state(ur5, rng)
    nominal = q[ur5.k:] + 0.1
    task = PostureTask(ur5.n, K_p=100.0, K_v=20.0, nominal=nominal)
    rows = task.evaluate(ur5.state(q, v), 0.0)
    np.testing.assert_array_equal(rows.rows, np.eye(ur5.n))
    np.testing.assert_allclose(rows.reference, 100.0 * 0.1 - 20.0 * v[ur5.k:], atol=1e-12)
    held = PostureTask(ur5.n, K_p=1.0, K_v=0.0)
    np.testing.assert_allclose(held.evaluate(ur5.state(q, v), 0.0).reference, 0.0)
    held.reset()
    assert held.nominal is None


def test_vs_on_a_subset_of_the_base_axes(ur5, rng):
    q, v = random_state(ur5, rng)
    s = ur5.state(q, v)
    task = ImposedForceTask(G_b=[10.0, 30.0], k=3, axes=[0, 2])
    rows = task.evaluate(s, 0.0)
    np.testing.assert_array_equal(rows.rows, s.H_bm[[0, 2]])
    np.testing.assert_array_equal(rows.drift, s.c_b[[0, 2]])
    np.testing.assert_allclose(rows.reference, [10.0 * v[0], 30.0 * v[2]], atol=1e-12)
    np.testing.assert_allclose(rows.metric, np.diag(1.0 / np.sqrt([10.0, 30.0])))
    with pytest.raises(InputError, match="axes"):
        ImposedForceTask(G_b=1.0, k=3, axes=[3])


def test_default_vs_gain_gives_the_base_mode_its_damping_ratio(robot, rng):
    # G_b = 2 zeta sqrt(K_b H_b) - D_b: with zeta = 0.69 the paper robot gets about the
    # paper's 20 N s/m (K_b = 191 N/m, H_b = 1.14 kg, D_b = 0.33 N s/m).
    task = ImposedForceTask(G_b=None, k=1, damping_ratio=0.69)
    q, v = random_state(robot, rng)
    task.evaluate(robot.state(q, v), 0.0)
    assert task.G_b[0, 0] == pytest.approx(2 * 0.69 * np.sqrt(191.0 * 1.14) - 0.33, rel=1e-3)
    assert task.G_b[0, 0] == pytest.approx(20.0, rel=0.02)
