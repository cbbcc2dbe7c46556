"""Planning: the RLM area, a goal's moment range, and the moment-shift plan."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import flexctrl as fc
from flexctrl.paper import arm_moment, goal_moment_range, joint_limits, rlm_area
from flexctrl.paper.moment import MomentShiftPlan, plan_moment_shift, predict_rest

Q0 = np.deg2rad([45.0, 45.0, 45.0])


@pytest.fixture(scope="module")
def paper():
    return fc.paper.paper_robot()


@pytest.fixture(scope="module")
def goal(paper):
    return paper.state(paper.configuration(Q0)).end_tip_position + np.array([-0.1, 0.0, 0.0])


@pytest.fixture(scope="module")
def goal_range(paper, goal):
    return goal_moment_range(paper, goal)


@pytest.fixture(scope="module")
def initial_area(paper):
    return rlm_area(paper, Q0, grid=61)


def test_rlm_area_points_keep_the_moment_and_the_limits(paper, initial_area):
    # X is recomputed from each point's configuration by Pinocchio's centre of mass;
    # the closed-form solve for the last joint must reproduce it to round-off.
    X0 = arm_moment(paper, Q0)
    assert initial_area.moment == pytest.approx(X0, abs=1e-15)
    lo, hi = joint_limits(paper)
    assert len(initial_area.configurations) > 200
    for q, tip in zip(initial_area.configurations[::7], initial_area.end_tip[::7], strict=True):
        assert arm_moment(paper, q) == pytest.approx(X0, abs=1e-12)
        assert np.all(q >= lo) and np.all(q <= hi)
        np.testing.assert_allclose(paper.state(paper.configuration(q)).end_tip_position, tip,
                                   atol=1e-15)
    # the reference configuration itself lies on the area (its nearest grid point is
    # within a grid cell of it in q1, q2)
    d = np.abs(initial_area.configurations[:, :2] - Q0[:2]).max(axis=1).min()
    assert d <= (hi[0] - lo[0]) / 60


def test_membership_agrees_with_the_points(initial_area):
    for tip in initial_area.end_tip[::25]:
        assert initial_area.contains(tip)
        assert initial_area.distance(tip) == 0.0
    far = initial_area.end_tip.mean(axis=0) + np.array([1.0, 0.0, 0.0])
    assert not initial_area.contains(far)
    assert initial_area.contains(far, tolerance=10.0)


def test_goal_is_outside_the_initial_area(initial_area, goal, goal_range, paper):
    # Fig. 7 (a): "the final position is out of the RLM area" - and consistently
    # X(q0) lies outside the goal's range.
    assert not initial_area.contains(goal)
    assert initial_area.distance(goal) > 0.05
    assert not goal_range.contains(arm_moment(paper, Q0))


def test_goal_range_configurations_reach_the_goal(paper, goal, goal_range):
    assert goal_range.minimum < goal_range.maximum
    for q, X in zip(goal_range.configurations[::10], goal_range.moments[::10], strict=True):
        s = paper.state(paper.configuration(q))
        np.testing.assert_allclose(s.end_tip_position[:2], goal[:2], atol=1e-9)
        assert float(s.arm_moment[0]) == pytest.approx(X, abs=1e-14)


def test_goal_range_agrees_with_the_dot_map(paper, goal, goal_range):
    # Inside the range: the area at that X, through a configuration that reaches the
    # goal, contains the goal. Outside it: no configuration with that X - connected
    # or not - comes near the goal.
    for X in (goal_range.minimum + 0.004, goal_range.centre, goal_range.maximum - 0.004):
        q = goal_range.configurations[np.argmin(np.abs(goal_range.moments - X))]
        area = rlm_area(paper, q, grid=61, moment=X)
        assert area.contains(goal), X
    for X in (goal_range.minimum - 0.01, goal_range.maximum + 0.01):
        area = rlm_area(paper, Q0, grid=61, moment=X)
        every = np.vstack([area.end_tip, area.other_end_tip])
        nearest = np.linalg.norm(every - goal, axis=1).min()
        assert nearest > 2.0 * area.spacing, X


def test_unreachable_goal_is_a_clear_error(paper):
    with pytest.raises(fc.InputError, match="cannot be reached"):
        goal_moment_range(paper, [0.5, 0.0, 0.0])  # beyond the 0.3 m reach


def test_rlm_area_needs_a_one_dof_translational_base(tmp_path):
    from .conftest import xy_base_urdf_text

    path = tmp_path / "xy.urdf"
    path.write_text(xy_base_urdf_text())
    with pytest.raises(fc.ModelError, match="one-DOF translational base"):
        rlm_area(fc.load_robot(path), Q0)


@pytest.mark.parametrize("shape", ["push_pull", "sine"])
def test_moment_shift_plan_integrals(shape):
    # The plan's closed forms against numerical quadrature of its own profile.
    plan = MomentShiftPlan(shift=-0.0856, start=0.2, duration=3.0, shape=shape)
    f = plan.profile()
    breaks = [0.2, 1.7, 3.2]

    def force(t):
        return f(t)[0]

    total, _ = quad(force, 0.2, 3.2, points=breaks, limit=200)
    assert total == pytest.approx(0.0, abs=1e-10)  # zero mean: the arm ends at rest
    shift, _ = quad(lambda u: (3.2 - u) * force(u), 0.2, 3.2, points=breaks, limit=200)
    assert shift == pytest.approx(-0.0856, rel=1e-9)  # double integral = the shift
    for t in (0.0, 0.9, 1.7, 2.5, 3.5):
        F, G = plan.remaining(t)
        F_ref, _ = quad(force, max(t, 0.2), 3.2, points=breaks, limit=200)
        G_ref, _ = quad(lambda u, t=t: (u - t) * force(u), max(t, 0.2), 3.2, points=breaks,
                        limit=200)
        assert F == pytest.approx(F_ref, abs=1e-12)
        assert G == pytest.approx(G_ref, abs=1e-12)
    assert plan.peak_rate == pytest.approx(abs(plan.cumulative_force(1.7)))
    with pytest.raises(fc.InputError, match="plan duration"):
        MomentShiftPlan(shift=0.1, start=0.0, duration=0.0)
    with pytest.raises(fc.InputError, match="shape"):
        MomentShiftPlan(shift=0.1, start=0.0, duration=1.0, shape="ramp")


def test_plan_targets_the_centre_of_the_goal_range(goal_range):
    plan = plan_moment_shift(0.0438, goal_range, duration=3.0)
    assert 0.0438 + plan.shift == pytest.approx(goal_range.centre)
    # a known impulse is compensated by g_b / k_b times itself
    comp = plan_moment_shift(0.0438, goal_range, duration=3.0, expected_impulse=0.15,
                             g_b=20.0, k_b=191.0)
    assert comp.shift - plan.shift == pytest.approx(-20.0 / 191.0 * 0.15)


def test_rest_prediction_at_rest_is_the_plan(paper, goal_range):
    s = paper.state(paper.configuration(Q0))
    plan = plan_moment_shift(float(s.arm_moment[0]), goal_range, duration=3.0)
    rest = predict_rest(plan, 0.0, s, g_b=20.0)
    assert rest.moment == pytest.approx(goal_range.centre, abs=1e-12)
    assert rest.final_rate == pytest.approx(0.0, abs=1e-15)
