"""Controllers: Eq. (12)'s computed torque, reactionless motion, the three VS
controllers on the Sec. 5.1 study (the paper's claims as assertions), bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import flexctrl as fc
from flexctrl.analysis import vs_metrics
from flexctrl.controllers import PFVS, PIVS, RLVS, computed_torque
from flexctrl.paper.laws import PAPER_BETA_MAX
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration
from flexctrl.tasks import QuinticSegment

from .conftest import random_state


def test_computed_torque_realizes_the_reference_when_the_base_acceleration_is_exact(robot, rng):
    # Eq. (12) with the base acceleration the plant will actually have gives
    # qdd = qdd_ref exactly. The plant is Pinocchio's ABA (not the CRBA blocks the
    # torque is built from), with spring, damper and a base force.
    for _ in range(10):
        q, v = random_state(robot, rng, speed=1.0)
        qdd_ref = rng.normal(0.0, 5.0, robot.n)
        f_ext = rng.normal(0.0, 2.0, robot.k)
        s = robot.state(q, v)
        f_base = f_ext - s.spring_force - s.base_damping_force
        a_b = np.linalg.solve(s.H_b, f_base - s.H_bm @ qdd_ref - s.c_b)
        tau = computed_torque(robot.state(q, v, base_acceleration=a_b), qdd_ref)
        u = np.concatenate([f_base, tau - robot.D_m @ v[robot.k:]])
        acc = pin.aba(robot.model, robot.model.createData(), q, v, u)
        np.testing.assert_allclose(acc[robot.k:], qdd_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(acc[:robot.k], a_b, rtol=0, atol=1e-10)


@pytest.mark.parametrize("goal", [[0.0, 0.03, 0.0], [0.02, 0.0, 0.0], [-0.02, 0.02, 0.0]])
def test_reactionless_motion_moves_the_end_tip_without_disturbing_the_base(robot, goal):
    # The paper's RLVS with f_m_ref = 0 (g_b = 0, no f_m_des, no push), away from singularities
    # (|det A| >= 1.3e-4 along these moves, beta never clamped): the arm imposes no
    # force on the base while the end-tip follows a quintic move.
    q0 = robot.configuration(np.deg2rad([10.0, 60.0, -30.0]))
    x0 = robot.state(q0).end_tip_position
    move = QuinticSegment(x0, x0 + np.array(goal), t_start=0.5, duration=2.0)
    traj = fc.simulate(robot, RLVS.paper(robot, move, g_b=0.0, beta_max=PAPER_BETA_MAX),
                       duration=3.0, q0=q0)
    assert traj.completed
    assert traj.signals["clamped"].max() == 0.0
    # The reference: H_bm qdd_ref + C_b = 0 to solver precision (forces are O(0.1) N).
    for q, v, qdd in zip(traj.q[::50], traj.v[::50], traj.signals["qdd_ref"][::50],
                         strict=True):
        s = robot.state(q, v)
        np.testing.assert_allclose(s.H_bm @ qdd + s.c_b, 0.0, atol=1e-12)
    # The plant: measured 2e-7 m of base deflection, from the torque being held for
    # 1 ms while the state moves; the same moves without the reactionless constraint
    # deflect the base by 3e-5 to 6e-5 m (next test).
    assert np.abs(traj.base_deflection).max() < 1e-6
    np.testing.assert_allclose(traj.signals["end_tip_error"][-1], 0.0, atol=1e-8)
    np.testing.assert_allclose(traj.q[-1, :1], 0.0, atol=1e-6)


def test_without_reactionless_constraint_the_same_move_shakes_the_base(robot):
    # The converse of the test above: the end-tip task alone (PIVS with g_b = 0 and
    # a vanishing beta, so the imposed-force task is off) disturbs the base 30-60x
    # more than the 1e-6 m bound of the reactionless moves.
    q0 = robot.configuration(np.deg2rad([10.0, 60.0, -30.0]))
    x0 = robot.state(q0).end_tip_position
    move = QuinticSegment(x0, x0 + np.array([0.0, 0.03, 0.0]), t_start=0.5, duration=2.0)
    traj = fc.simulate(robot, PIVS.paper(robot, move, g_b=0.0, beta_max=1e-6),
                       duration=3.0, q0=q0)
    assert np.abs(traj.base_deflection).max() > 2e-5


@pytest.fixture(scope="module")
def sec51():
    """The three Sec. 5.1 runs with the paper's parameters (beta_max = 1e4)."""
    return {name: VSStudy(name).run() for name in ("PIVS", "RLVS", "PFVS")}


def test_every_vs_controller_logs_the_figure_signals(sec51):
    for name, traj in sec51.items():
        n = len(traj)
        assert traj.signals["det_A"].shape == (n,)
        assert traj.signals["beta"].shape == (n,)
        assert traj.signals["end_tip_error"].shape == (n, 2)
        assert traj.signals["f_m_ref"].shape == (n, 1)
        assert traj.signals["qdd_ref"].shape == (n, 3)
        # at rest in the singular start: det A = 0 (2e-19), beta = +beta_max
        assert abs(traj.signals["det_A"][0]) < 1e-12
        if name != "PFVS":
            assert traj.signals["beta"][0] == 1e4
    assert "det_B" in sec51["PFVS"].signals and "det_B" not in sec51["PIVS"].signals
    # Fig. 6 (b): det B stays away from zero while det A is close to it.
    assert sec51["PFVS"].signals["det_B"].min() > 5e-3
    assert np.abs(sec51["PFVS"].signals["det_A"]).max() < 1e-4


def _eq5_closed_loop(t, push=3.0, m=1.14, d=0.33, g=20.0, k=191.0):
    """Eq. (5): h_b v_dot + (d_b + g_b) v + k_b x = f_ext, integrated independently."""
    def rhs(time, y):
        f = push if 1.0 <= time < 1.05 else 0.0
        return [y[1], (f - (d + g) * y[1] - k * y[0]) / m]
    return solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0], t_eval=t, max_step=1e-3,
                     rtol=1e-10, atol=1e-13).y[0]


def test_claim_pfvs_suppresses_the_base_vibration_instantly(sec51):
    # Paper: "the base vibration has been suppressed instantly". PFVS enforces the
    # imposed force exactly, so the base must follow the closed loop of Eq. (5) with
    # the added damping g_b = 20 N s/m (damping ratio 0.69). The 1 ms delay of the
    # measured base acceleration leaves 0.5 % of the peak (it shrinks ten-fold at
    # 0.1 ms, see the next test); 1 % is the bound.
    traj = sec51["PFVS"]
    assert traj.completed
    expected = _eq5_closed_loop(traj.t)
    peak = np.abs(expected).max()
    assert np.abs(traj.base_deflection[:, 0] - expected).max() < 0.01 * peak
    m = vs_metrics(traj, "PFVS")
    assert m.settling_time < 1.0  # measured 0.57 s; the base with d_b alone needs 27 s


def test_pfvs_converges_to_eq_5_as_the_control_period_shrinks():
    traj = VSStudy("PFVS", control_period=1e-4, duration=3.0).run()
    expected = _eq5_closed_loop(traj.t)
    assert np.abs(traj.base_deflection[:, 0] - expected).max() < 0.001 * np.abs(expected).max()


def test_claim_pfvs_tolerates_the_x_error_and_tracks_y(sec51):
    # Paper: "the positioning accuracy along x was not guaranteed ... in the y
    # direction faithful tracking". Measured: x drifts 4.2 cm and stays there, y
    # within 2e-8 m RMS.
    err = sec51["PFVS"].signals["end_tip_error"]
    m = vs_metrics(sec51["PFVS"], "PFVS")
    assert abs(err[-1, 0]) > 0.01
    assert m.rms_error[1] < 1e-6


def test_claim_rlvs_cannot_stabilize_after_the_push(sec51):
    # Paper: "the system cannot be stabilized after the base disturbance". Ours
    # diverges within 0.1 s of the push, beta flipping between +/- beta_max.
    traj = sec51["RLVS"]
    assert not traj.completed and traj.stop_time < 1.2
    beta = traj.signals["beta"][traj.t >= 1.0]
    assert beta.max() == 1e4 and beta.min() == -1e4


def test_rlvs_outcome_depends_on_the_push_direction():
    # Confirms the prototype's lead: a push toward -x leaves RLVS bounded and
    # settled (det A moves away from zero), +x makes it diverge.
    minus = VSStudy("RLVS", push=-3.0).run()
    assert minus.completed
    assert vs_metrics(minus, "RLVS").settling_time is not None


def test_claim_pivs_with_the_papers_beta_max_diverges(sec51):
    # Paper: PIVS "can be stabilized after a while". With beta_max = 1e4 (SI units,
    # beta = 1/det A in 1/(kg m^3)) ours diverges about 0.6 s after the push: the
    # disagreement is reported in the README.
    traj = sec51["PIVS"]
    assert not traj.completed and 1.2 < traj.stop_time < 2.5


def test_pivs_with_a_tighter_clamp_behaves_as_the_paper_describes():
    # With beta_max = 100, beta switches between its maximum and minimum after the
    # push, the base vibrates for a while, and then settles (measured: 6.9 s after
    # the push, against 0.57 s for PFVS); the end-tip error settles too.
    traj = VSStudy("PIVS", beta_max=100.0, duration=9.0).run()
    assert traj.completed
    beta = traj.signals["beta"][traj.t > 1.0]
    assert beta.max() == 100.0 and beta.min() == -100.0
    m = vs_metrics(traj, "PIVS")
    assert m.settling_time is not None and 2.0 < m.settling_time < 8.0
    assert np.abs(traj.signals["end_tip_error"][-1]).max() < 1e-5


@pytest.mark.parametrize(
    ("cls", "kwargs", "message"),
    [
        (PIVS, {"K_p": [1.0, 2.0, 3.0]}, "K_p as a diagonal must have 2 entries"),
        (RLVS, {"K_v": -300.0}, "positive semi-definite"),
        (PIVS, {"beta_max": 0.0}, "beta_max"),
        (RLVS, {"beta_max": -1e4}, "beta_max"),
        (PIVS, {"g_b": -20.0}, "inertial damping G_b"),
        (PFVS, {"K_p": [1.0, 2.0]}, "K_p as a diagonal must have 1 entries"),
        (PFVS, {"g_b": [1.0, 2.0]}, "G_b"),
    ],
)
def test_bad_controller_input_is_a_clear_error(robot, cls, kwargs, message):
    x0 = robot.state(paper_initial_configuration(robot)).end_tip_position
    make = cls.paper if "beta_max" in kwargs else cls  # beta_max is the paper law's clamp
    with pytest.raises(fc.InputError, match=message):
        make(robot, x0, **kwargs)


def test_bad_study_input():
    with pytest.raises(fc.InputError, match="unknown controller"):
        VSStudy("XYZ")


def test_the_sign_printed_in_sec_4_destabilizes_the_base(robot):
    # Confirms the prototype's lead: f_m_ref = f_des + g_b (v_des - v), as printed,
    # leaves the base a net damping d_b - g_b < 0. With it PFVS, stable with the sign of
    # Eq. (5), diverges about 0.2 s after the push (measured 1.232 s; PIVS and RLVS too,
    # at 1.223 s and 1.218 s).
    from flexctrl.tasks.imposed_force import ImposedForceTask

    class Printed(ImposedForceTask):
        def reference(self, state, t):
            return self.f_m_des(t) - self.G_b @ (state.base_velocity - self.v_b_des)

    controller = VSStudy("PFVS").build_controller(robot)
    controller.imposed_force.__class__ = Printed
    traj = fc.simulate(robot, controller, duration=3.0, q0=paper_initial_configuration(robot),
                       external_force=fc.Impulse(), bounds=fc.StateBounds(0.2, 100.0))
    assert not traj.completed and 1.05 < traj.stop_time < 1.5
