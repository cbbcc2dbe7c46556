"""Tasks: their rows and drift against finite differences taken along the motion,
their references, and bad input.

Each task claims ``rows @ qdd + drift`` is the second time derivative of a task
quantity (the end-tip position, the arm's moment about the base). We move the
robot with constant joint accelerations (base included) for a short time +/-h and
take a second central difference of that quantity, computed from positions only,
never from the Jacobians under test.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.tasks import (
    EndTipTask,
    HoldPosition,
    ImposedForceTask,
    PathFollowingTask,
    QuinticSegment,
    normal_directions,
)

from .conftest import random_state, xy_base_urdf_text

H = 1e-4  # second differences: truncation O(h^2) ~ 1e-8, round-off O(eps/h^2) ~ 1e-8


def _along_motion(robot, q, v, acc, quantity):
    """quantity(state) at t = -H, 0, +H along q(t) = q + v t + acc t^2 / 2."""
    out = []
    for t in (-H, 0.0, H):
        dq = v * t + 0.5 * acc * t * t
        qt = pin.integrate(robot.model, q, dq)
        out.append(quantity(robot.state(qt)))
    return (out[2] - 2.0 * out[1] + out[0]) / H**2


@pytest.fixture(scope="module")
def xy_robot(tmp_path_factory):
    path = tmp_path_factory.mktemp("xy") / "xy.urdf"
    path.write_text(xy_base_urdf_text())
    return fc.load_robot(path)


@pytest.mark.parametrize("which", ["paper", "xy"])
def test_end_tip_rows_and_drift_give_the_end_tip_acceleration(robot, xy_robot, rng, which):
    r = robot if which == "paper" else xy_robot
    task = EndTipTask([0.1, 0.2, 0.0], K_p=1.0, K_v=1.0, directions="xy")
    for _ in range(8):
        q, v = random_state(r, rng, speed=1.5)
        acc = rng.normal(0.0, 3.0, r.nv)  # base acceleration included
        state = r.state(q, v, base_acceleration=acc[: r.k])
        rows = task.evaluate(state, 0.0)
        predicted = rows.rows @ acc[r.k:] + rows.drift
        measured = _along_motion(r, q, v, acc, lambda s: s.end_tip_position[:2])
        np.testing.assert_allclose(predicted, measured, rtol=0, atol=2e-6)


@pytest.mark.parametrize("which", ["paper", "xy"])
def test_imposed_force_is_the_second_derivative_of_the_arm_moment(robot, xy_robot, rng, which):
    # F_m = H_bm qdd + C_b must equal X_ddot, X = M_arm (c_arm - x_b): the rate of
    # change of the arm's momentum relative to the base. X comes from the centre of
    # mass, a different Pinocchio algorithm from the CRBA/RNEA behind the rows.
    r = robot if which == "paper" else xy_robot
    task = ImposedForceTask(G_b=0.0, k=r.k)
    for _ in range(8):
        q, v = random_state(r, rng, speed=1.5)
        acc = rng.normal(0.0, 3.0, r.nv)
        state = r.state(q, v)
        rows = task.evaluate(state, 0.0)
        predicted = rows.rows @ acc[r.k:] + rows.drift

        def moment(s):
            return r.arm_mass * (s.arm_com[: r.k] - s.q[: r.k])

        measured = _along_motion(r, q, v, acc, moment)
        # X ~ 0.74 kg x 0.2 m: the same relative accuracy as above
        np.testing.assert_allclose(predicted, measured, rtol=0, atol=2e-6)


def test_imposed_force_reference_has_the_sign_of_eq_5(robot):
    # F_m_ref = f_des + G_b (v_b - v_des): a base moving toward +x is met with +F_m,
    # i.e. a force -F_m on the base (Eq. (3)), which damps it.
    task = ImposedForceTask(G_b=20.0, f_m_des=fc.PiecewiseConstant([0.0, 2.0], [-0.25, 0.0]))
    q = robot.configuration(np.deg2rad([30, 40, 50]))
    s = robot.state(q, [0.1, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(task.reference(s, 1.0), [-0.25 + 20.0 * 0.1])
    np.testing.assert_allclose(task.reference(s, 3.0), [20.0 * 0.1])
    np.testing.assert_array_equal(task.rows(s), s.H_bm)
    np.testing.assert_array_equal(task.drift(s), s.c_b)


def test_end_tip_reference_is_the_pd_law(robot, rng):
    target = QuinticSegment([0.0, 0.2, 0.0], [-0.1, 0.2, 0.0], t_start=0.0, duration=2.0)
    task = EndTipTask(target, K_p=[4e4, 3e4], K_v=[300.0, 200.0], directions="xy")
    q, v = random_state(robot, rng)
    s = robot.state(q, v)
    x_d, v_d, a_d = target(0.7)
    expected = (a_d[:2] + np.array([300.0, 200.0]) * (v_d - s.end_tip_velocity)[:2]
                + np.array([4e4, 3e4]) * (x_d - s.end_tip_position)[:2])
    rows = task.evaluate(s, 0.7)
    np.testing.assert_allclose(rows.reference, expected, rtol=1e-14)
    np.testing.assert_allclose(rows.error, (x_d - s.end_tip_position)[:2])
    # A full (non-diagonal) gain matrix goes through the general path.
    K = np.array([[2.0, 0.5], [0.5, 1.0]])
    full = EndTipTask(target, K_p=K, K_v=K, directions="xy")
    np.testing.assert_allclose(full.reference(s, 0.7),
                               a_d[:2] + K @ (v_d - s.end_tip_velocity)[:2]
                               + K @ (x_d - s.end_tip_position)[:2], rtol=1e-14)


def test_fast_paths_equal_the_general_formulas(robot, xy_robot, rng):
    # A held point with diagonal gains, and the imposed force with a diagonal G_b and
    # v_b_des = 0, take shortcuts; they must give the general formulas' numbers.
    q, v = random_state(robot, rng)
    s = robot.state(q, v)
    point = np.array([0.05, 0.2, 0.0])
    held = EndTipTask(point, K_p=[4e4, 3e4], K_v=[300.0, 200.0]).evaluate(s, 1.0)
    np.testing.assert_allclose(
        held.reference, np.array([300.0, 200.0]) * -s.end_tip_velocity[:2]
        + np.array([4e4, 3e4]) * (point - s.end_tip_position)[:2], rtol=1e-14)
    q2, v2 = random_state(xy_robot, rng)
    s2 = xy_robot.state(q2, v2)
    G = np.array([[20.0, 3.0], [3.0, 10.0]])
    general = ImposedForceTask(G_b=G, v_b_des=[0.01, -0.02], k=2, f_m_des=[0.1, 0.2])
    np.testing.assert_allclose(general.reference(s2, 0.0),
                               [0.1, 0.2] + G @ (s2.base_velocity - [0.01, -0.02]), rtol=1e-14)
    diagonal = ImposedForceTask(G_b=[20.0, 10.0], k=2).evaluate(s2, 0.0)
    np.testing.assert_allclose(diagonal.reference, [20.0, 10.0] * s2.base_velocity, rtol=1e-14)
    np.testing.assert_array_equal(diagonal.rows, s2.H_bm)
    np.testing.assert_array_equal(diagonal.drift, s2.c_b)


def test_quintic_segment_is_at_rest_at_both_ends_and_differentiates_right():
    seg = QuinticSegment([0.0, 0.2, 0.0], [-0.1, 0.25, 0.0], t_start=4.0, duration=3.0)
    for t in (3.0, 4.0):
        x, v, a = seg(t)
        np.testing.assert_allclose(x, [0.0, 0.2, 0.0])
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
        np.testing.assert_allclose(a, 0.0, atol=1e-15)
    x, v, a = seg(7.0)
    np.testing.assert_allclose(x, [-0.1, 0.25, 0.0])
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    np.testing.assert_allclose(a, 0.0, atol=1e-15)
    h = 1e-5
    for t in (4.3, 5.5, 6.9):
        xp, vp, _ = seg(t + h)
        xm, vm, _ = seg(t - h)
        _, v, a = seg(t)
        np.testing.assert_allclose((xp - xm) / (2 * h), v, atol=1e-9)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-7)
    with pytest.raises(fc.InputError, match="spline duration"):
        QuinticSegment([0, 0, 0], [1, 0, 0], t_start=0.0, duration=0.0)


def test_path_following_task_is_the_end_tip_task_normal_to_the_path(robot, rng):
    np.testing.assert_allclose(normal_directions([1.0, 0.0, 0.0]), [[0.0, 1.0, 0.0]])
    np.testing.assert_allclose(normal_directions([2.0, 2.0, 0.0]),
                               [[-np.sqrt(0.5), np.sqrt(0.5), 0.0]])
    S = normal_directions([1.0, 1.0, 1.0], "xyz")
    assert S.shape == (2, 3)
    np.testing.assert_allclose(S @ S.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(S @ np.ones(3), 0.0, atol=1e-12)
    task = PathFollowingTask([0.0, 0.24, 0.0], [1.0, 0.0, 0.0], K_p=4e4, K_v=300.0)
    q, v = random_state(robot, rng)
    s = robot.state(q, v, base_acceleration=[2.0])
    rows = task.evaluate(s, 0.0)
    np.testing.assert_array_equal(rows.rows, s.end_tip_jacobian[1:2])   # J_ey
    np.testing.assert_allclose(rows.drift, s.end_tip_drift[1:2])        # base moves along x only
    np.testing.assert_allclose(rows.reference,
                               [300.0 * -s.end_tip_velocity[1]
                                + 4e4 * (0.24 - s.end_tip_position[1])])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"K_p": [1.0, 2.0, 3.0]}, "K_p as a diagonal must have 2 entries"),
        ({"K_p": np.eye(3)}, "K_p must be a scalar, a 2-vector or a 2x2 matrix"),
        ({"K_p": -1.0}, "positive semi-definite"),
        ({"K_v": [[1.0, 2.0], [0.0, 1.0]]}, "must be symmetric"),
        ({"K_v": np.nan}, "finite"),
        ({"directions": "xw"}, "distinct letters"),
        ({"directions": [[1.0, 1.0, 0.0]]}, "orthonormal"),
    ],
)
def test_bad_end_tip_task_input(kwargs, message):
    args = {"target": [0.0, 0.2, 0.0], "K_p": 1.0, "K_v": 1.0, **kwargs}
    with pytest.raises(fc.InputError, match=message):
        EndTipTask(**args)


def test_bad_task_input():
    with pytest.raises(fc.InputError, match="G_b"):
        ImposedForceTask(G_b=-20.0)
    with pytest.raises(fc.InputError, match="f_m_des"):
        ImposedForceTask(G_b=20.0, f_m_des=fc.Zero(2))
    with pytest.raises(fc.InputError, match="does not lie in the task's plane"):
        PathFollowingTask([0, 0, 0], [0.0, 0.0, 1.0], K_p=1.0, K_v=1.0)
    with pytest.raises(fc.InputError, match="non-zero"):
        PathFollowingTask([0, 0, 0], [0.0, 0.0, 0.0], K_p=1.0, K_v=1.0)
    with pytest.raises(fc.InputError, match="end-tip target position"):
        HoldPosition([0.0, 1.0])
