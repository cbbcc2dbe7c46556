"""The gross path-following VS motion strategy of Sec. 5.2 (Fig. 7), as runs."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.analysis import gross_motion_metrics
from flexctrl.paper import rlm_area
from flexctrl.paper.scenarios import GrossMotionStudy


@pytest.fixture(scope="module")
def paper():
    return fc.paper.paper_robot()


@pytest.fixture(scope="module")
def fixed(paper):
    return GrossMotionStudy().run(paper)


@pytest.fixture(scope="module")
def auto(paper, fixed):
    return GrossMotionStudy(switch="auto").run(paper, fixed.goal_range)


def test_fixed_switch_reaches_the_goal_accurately(fixed):
    # Phase II tracks a quintic that is at rest at both ends with K_p = 4e4 1/s^2,
    # K_v = 300 1/s: with exact computed torque the end-tip error obeys
    # e'' + K_v e' + K_p e = 0 up to the 1 ms measurement delay, with poles at
    # -150 +/- 132i 1/s, so after the spline and 1 s of hold it has decayed far below
    # the 1 mm the issue asks for (measured: 1e-15 m).
    traj = fixed.trajectory
    assert traj.completed and fixed.switch_time == 4.0
    err = np.linalg.norm(traj.signals["end_tip"][-1] - fixed.goal[:2])
    assert err < 1e-3
    assert err < 1e-9  # what we measure, with room for round-off


def test_phase_two_barely_disturbs_the_base(fixed):
    # RLVS keeps F_m = g_b v_b exactly at each control instant; what is left comes
    # from the torque held over 1 ms while the state moves (as in the reactionless
    # test of the controllers): measured 2.3e-7 m, bound 1e-6 m - against 4.8 mm
    # for the push in Phase I.
    i = fixed.switch_index
    assert np.abs(fixed.trajectory.base_deflection[i:]).max() < 1e-6
    assert np.abs(fixed.trajectory.base_deflection[:i]).max() > 4e-3


def test_phase_one_shifts_the_rlm_area_onto_the_goal(paper, fixed):
    traj = fixed.trajectory
    i = fixed.switch_index
    X_switch = traj.signals["arm_moment"][i]
    assert fixed.goal_range.contains(X_switch)
    assert not fixed.goal_range.contains(traj.signals["arm_moment"][0])
    start = rlm_area(paper, traj.arm_q()[0], grid=61)
    at_switch = rlm_area(paper, traj.arm_q()[i], grid=61)
    assert not start.contains(fixed.goal)
    assert at_switch.contains(fixed.goal)
    assert at_switch.moment == pytest.approx(X_switch, abs=1e-12)


def test_the_vs_term_moves_x_as_planned(fixed):
    # The plan aims X at the centre of the goal's range without knowing the push.
    # Under VS the push's 0.15 N s moves X by g_b / k_b x 0.15 = 0.01571 kg m once the
    # base has settled (planning/moment.py); measured 0.01572 (0.1 %).
    X_switch = fixed.trajectory.signals["arm_moment"][fixed.switch_index]
    assert X_switch - fixed.goal_range.centre == pytest.approx(20.0 / 191.0 * 0.15, rel=0.02)


def test_claims_of_sec_5_2(paper, fixed):
    # Phase I stays stable although det A is almost zero; the end-tip goes past the
    # goal along x during Phase I; det B stays away from zero.
    traj = fixed.trajectory
    area0 = rlm_area(paper, traj.arm_q()[0], grid=61)
    m = gross_motion_metrics(traj, "fixed", fixed.goal, area0, None, fixed.switch_time)
    assert m.bounded
    assert m.max_abs_det_A_phase1 < 1e-4  # 1/beta_max: RLVS would be clamped here
    assert m.min_det_B_phase1 > 5e-3
    assert m.overshoot > 0.01  # measured 28.5 mm past the goal
    assert m.time_to_goal is not None and m.time_to_goal < traj.t[-1]


def test_automatic_switch_fires_at_the_first_step_the_goal_is_in_reach(auto):
    traj = auto.trajectory
    study = auto.study
    tol = study.margin / (study.spline_duration + study.hold)
    ok = ((traj.t >= 3.0 - 1e-12) & (np.abs(traj.signals["final_rate"]) <= tol)
          & (traj.signals["rest_moment"] >= auto.goal_range.minimum + study.margin)
          & (traj.signals["rest_moment"] <= auto.goal_range.maximum - study.margin))
    first = int(np.flatnonzero(ok)[0])
    assert auto.switch_index == first
    assert traj.signals["phase"][first - 1] == 0 and traj.signals["phase"][first] == 1
    np.testing.assert_allclose(traj.signals["end_tip"][-1], auto.goal[:2], atol=1e-6)


def test_automatic_switch_reaches_the_goal_sooner(paper, fixed, auto):
    area0 = rlm_area(paper, fixed.trajectory.arm_q()[0], grid=61)
    m_fixed = gross_motion_metrics(fixed.trajectory, "fixed", fixed.goal, area0, None,
                                   fixed.switch_time)
    m_auto = gross_motion_metrics(auto.trajectory, "auto", auto.goal, area0, None,
                                  auto.switch_time)
    assert m_auto.time_to_goal < m_fixed.time_to_goal - 0.5  # measured 5.50 s vs 6.50 s


def test_a_goal_never_in_reach_is_reported(paper, fixed):
    # A margin wider than half the goal's range: no moment can satisfy it.
    study = GrossMotionStudy(switch="auto", margin=0.05, max_duration=4.0)
    result = study.run(paper, fixed.goal_range)
    assert result.trajectory.completed
    assert result.switch_time is None
    assert "never fired" in result.report
    assert np.all(result.trajectory.signals["phase"] == 0)


def test_literal_profile_runs_into_the_workspace_boundary(paper, fixed):
    # Sec. 5.2's f_m_des = -0.25 N for 2 s gives the arm 0.5 N s relative to the base:
    # the end-tip runs to the workspace boundary, det B falls to zero and the run is
    # stopped with a report, not NaNs.
    result = GrossMotionStudy(profile="literal").run(paper, fixed.goal_range)
    traj = result.trajectory
    assert not traj.completed and traj.stop_time < 2.0
    assert "det B fell" in result.report
    assert np.nanmin(traj.signals["det_B"]) < 0.1 * traj.signals["det_B"][0]
    assert np.all(np.isfinite(traj.q))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"spline_duration": 0.0}, "spline duration must be > 0"),
        ({"switch_time": -1.0}, "switch time must be > 0"),
        ({"profile": "fast"}, "profile"),
        ({"switch": "manual"}, "switch"),
    ],
)
def test_bad_study_parameters(kwargs, message):
    with pytest.raises(fc.InputError, match=message):
        GrossMotionStudy(**kwargs)


def test_goal_outside_the_workspace_is_a_clear_error(paper):
    with pytest.raises(fc.InputError, match="cannot be reached"):
        GrossMotionStudy(goal_offset=(-0.5, 0.0)).run(paper)
