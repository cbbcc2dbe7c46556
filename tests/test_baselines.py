"""The predecessors' controllers [5]-[8] against their definitions."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper.baselines.nullspace_vs import ClassicalPrioritySolver, NullSpaceVS
from flexctrl.paper.baselines.rlm_tracking import RLMTracking
from flexctrl.paper.baselines.switching import Hysteresis
from flexctrl.paper.baselines.vs_momentum_switch import VSMomentumSwitch
from flexctrl.paper.baselines.vs_switch_off import VSSwitchOff
from flexctrl.paper.laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from flexctrl.paper.scenarios import STUDY_BOUNDS, paper_initial_configuration, study_push
from flexctrl.solvers.linalg import min_norm_solution

#: The paper's gains, and its law beyond them where vs.py names it (measured base
#: acceleration, no gravity load, no posture level): PIVS and RLVS are built as the
#: baselines build them.
GAINS = {"K_p": PAPER_K_P, "K_v": PAPER_K_V}
GENERIC_DEG = (30.0, 60.0, -40.0)  # det A = 3.1e-4 kg m^3, far from a dynamic singularity


@pytest.fixture(scope="module")
def robot():
    return fc.paper.paper_robot()


def random_states(robot, count, seed=0):
    """Random states near the generic configuration, with velocities and a base
    acceleration, so that every term of every task is non-zero."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = robot.configuration(np.deg2rad(GENERIC_DEG) + rng.uniform(-0.3, 0.3, 3),
                                rng.uniform(-5e-3, 5e-3, 1))
        yield robot.state(q, rng.uniform(-1, 1, robot.nv), rng.uniform(-2, 2, 1))


def replay(measure, threshold_off, threshold_on):
    """The switch rule, written out independently of :class:`Hysteresis`."""
    on, out = True, []
    for d in measure:
        on = (d >= threshold_off) if on else (d >= threshold_on)
        out.append(float(on))
    return np.array(out)


def test_hysteresis_switches_where_the_thresholds_are_crossed():
    # off strictly below threshold_off, on again at or above threshold_on, kept between
    h = Hysteresis(1e-5, 3e-5)
    seq = [(0.0, 2e-5), (1.0, 1e-5), (2.0, 0.99e-5), (3.0, 2.9e-5), (4.0, 3e-5), (5.0, 1.5e-5)]
    states = [h.update(t, d) for t, d in seq]
    assert states == [True, True, False, False, True, True]
    assert h.switches == [(2.0, False), (4.0, True)]
    h.reset()
    assert h.active and h.switches == []
    with pytest.raises(InputError, match="threshold_on"):
        Hysteresis(1e-4, 1e-5)
    with pytest.raises(InputError, match="threshold_off"):
        Hysteresis(0.0)


@pytest.mark.parametrize("cls", [VSSwitchOff, VSMomentumSwitch])
@pytest.mark.parametrize("threshold_on_factor", [1.0, 3.0])
def test_switch_instants_are_the_threshold_crossings(robot, cls, threshold_on_factor):
    # The paper's push from the singular q0: the switching controllers switch off at
    # t = 0 and then flip as |det A| crosses the thresholds. The logged switch state
    # must equal the rule replayed on the logged |det A| at every sample (exact: the
    # same floats decide), and the switch times listed by describe() must be the
    # samples where it flips.
    threshold = 1e-6
    q0 = paper_initial_configuration(robot)
    x0 = robot.state(q0).end_tip_position
    c = cls(robot, x0, threshold=threshold, threshold_on=threshold * threshold_on_factor,
            g_b=PAPER_G_B, beta_max=PAPER_BETA_MAX, **GAINS)
    traj = fc.simulate(robot, c, duration=2.0, q0=q0, external_force=study_push(3.0),
                       bounds=STUDY_BOUNDS)
    d = traj.signals["switch_measure"]
    active = traj.signals["vs_active"]
    np.testing.assert_array_equal(active, replay(d, threshold, threshold * threshold_on_factor))
    flips = np.flatnonzero(np.diff(np.concatenate(([1.0], active))))
    switch = c.describe()["switch"]
    assert switch["switch_times"] == [float(traj.t[i]) for i in flips]
    assert len(flips) >= 4  # off at t = 0, then on and off again after the push
    assert flips[0] == 0 and switch["switched_to"][0] == "off"
    # the decision's |det A| is the logged det A (same matrix, another arithmetic path:
    # they differ by round-off, ~1e-17 kg m^3 for entries of order 0.1-1)
    np.testing.assert_allclose(d, np.abs(traj.signals["det_A"]), rtol=1e-9, atol=1e-15)


def test_switch_off_is_pivs_when_on_and_the_end_tip_task_alone_when_off(robot):
    # [7]: far from the singularity with a low threshold it is PIVS bit for bit; with
    # a threshold above |det A| it returns J_e^+ r_e (beta 0).
    pivs = fc.PIVS.paper(robot, np.array([0.1, 0.2, 0.0]), g_b=PAPER_G_B,
                         beta_max=PAPER_BETA_MAX, **GAINS)
    on = VSSwitchOff(robot, np.array([0.1, 0.2, 0.0]), threshold=1e-8, g_b=PAPER_G_B,
                     beta_max=PAPER_BETA_MAX, **GAINS)
    off = VSSwitchOff(robot, np.array([0.1, 0.2, 0.0]), threshold=1.0, g_b=PAPER_G_B,
                      beta_max=PAPER_BETA_MAX, **GAINS)
    for s in random_states(robot, 20):
        ref = pivs.compute(0.5, s)
        got = on.compute(0.5, s)
        np.testing.assert_array_equal(got.tau, ref.tau)
        assert got.log["vs_active"] == 1.0
        got = off.compute(0.5, s)
        rows = off.end_tip.evaluate(s, 0.5)
        expected, _ = min_norm_solution(rows.rows, rows.rhs, damping=0.0, rank_threshold=1e-12,
                                        rcond=1e-10)
        np.testing.assert_allclose(got.log["qdd_ref"], expected, rtol=1e-12, atol=1e-12)
        assert got.log["vs_active"] == 0.0 and got.log["beta"] == 0.0


def test_momentum_switch_is_rlvs_when_on_and_reactionless_when_off(robot):
    # [8]: on, it is RLVS bit for bit; off, the reference force is 0 and the imposed
    # force h_bm qdd + c_b is zero to round-off (terms of ~1e2 N: 1e-10 N is round-off).
    target = np.array([0.1, 0.2, 0.0])
    rlvs = fc.RLVS.paper(robot, target, g_b=PAPER_G_B, beta_max=PAPER_BETA_MAX, **GAINS)
    on = VSMomentumSwitch(robot, target, threshold=1e-8, g_b=PAPER_G_B,
                          beta_max=PAPER_BETA_MAX, **GAINS)
    off = VSMomentumSwitch(robot, target, threshold=1.0, g_b=PAPER_G_B,
                           beta_max=PAPER_BETA_MAX, **GAINS)
    for s in random_states(robot, 20, seed=1):
        np.testing.assert_array_equal(on.compute(0.5, s).tau, rlvs.compute(0.5, s).tau)
        out = off.compute(0.5, s)
        assert out.log["f_m_ref"][0] == 0.0
        force = s.H_bm @ out.log["qdd_ref"] + s.c_b
        assert abs(force[0]) < 1e-10, force
        assert abs(s.c_b[0]) > 1e-4  # ... although the drift alone is not small
    with pytest.raises(InputError, match="primary"):
        VSMomentumSwitch(robot, target, threshold=1e-5, primary="base")


def test_classical_priority_equals_pivs_where_no_clamping_occurs(robot):
    # [6]: for the square stack [J_e; h_bm] classical priority is A^-1 r, and so is
    # PIVS's Singularity-Consistent solution with beta = 1/det A (unclamped). Relative
    # 1e-8: two different factorizations of A with condition numbers up to ~1e4.
    target = np.array([0.1, 0.2, 0.0])
    pivs = fc.PIVS.paper(robot, target, g_b=PAPER_G_B, beta_max=PAPER_BETA_MAX, **GAINS)
    nsvs = NullSpaceVS(robot, target, g_b=PAPER_G_B, **GAINS)
    for s in random_states(robot, 50, seed=2):
        ref = pivs.compute(0.3, s)
        assert ref.log["clamped"] == 0.0
        got = nsvs.compute(0.3, s)
        np.testing.assert_allclose(got.log["qdd_ref"], ref.log["qdd_ref"], rtol=1e-8,
                                   atol=1e-8 * np.abs(ref.log["qdd_ref"]).max())
        assert got.log["det_A"] == pytest.approx(ref.log["det_A"], rel=1e-10)
        rows = [t.evaluate(s, 0.3) for t in nsvs.tasks]
        A = np.vstack([r.rows for r in rows])
        rhs = np.concatenate([r.rhs for r in rows])
        np.testing.assert_allclose(A @ got.log["qdd_ref"], rhs, rtol=1e-8,
                                   atol=1e-8 * np.abs(rhs).max())


def test_classical_priority_meets_the_primary_task_on_a_wide_stack():
    # Classical priority on 4 joints, 1 + 1 rows: the primary holds exactly and the
    # secondary too (2 rows, 4 joints: enough freedom); the solver drops a secondary
    # singular value at or below min_singular_value (then the secondary is ignored).
    from flexctrl.tasks.task import TaskRows

    rng = np.random.default_rng(3)
    P, S = rng.normal(size=(1, 4)), rng.normal(size=(1, 4))
    tasks = [TaskRows("p", P, np.zeros(1), np.array([1.0])),
             TaskRows("s", S, np.zeros(1), np.array([-2.0]))]
    res = ClassicalPrioritySolver().solve(tasks)
    np.testing.assert_allclose(P @ res.qdd, [1.0], rtol=1e-12)
    np.testing.assert_allclose(S @ res.qdd, [-2.0], rtol=1e-12)
    res = ClassicalPrioritySolver(min_singular_value=1e6).solve(tasks)
    np.testing.assert_allclose(res.qdd, np.linalg.pinv(P) @ [1.0], rtol=1e-12)
    assert res.clamped


def test_nullspace_vs_follows_pivs_along_a_pushed_run(robot):
    # A push at a generic configuration, where |det A| stays far above 1/beta_max:
    # PIVS never clamps, so [6] and PIVS are the same law and the runs agree to
    # round-off growth (1e-9 m, 1e-7 rad/s over 1.5 s).
    q0 = robot.configuration(np.deg2rad(GENERIC_DEG))
    x0 = robot.state(q0).end_tip_position
    runs = []
    for c in (fc.PIVS.paper(robot, x0, g_b=PAPER_G_B, beta_max=PAPER_BETA_MAX, **GAINS),
              NullSpaceVS(robot, x0, g_b=PAPER_G_B, **GAINS)):
        runs.append(fc.simulate(robot, c, duration=1.5, q0=q0, external_force=study_push(3.0),
                                bounds=STUDY_BOUNDS))
    pivs, nsvs = runs
    assert pivs.completed and nsvs.completed
    assert not pivs.signals["clamped"].any()
    assert np.abs(pivs.base_deflection).max() > 1e-3  # the push did move the base
    np.testing.assert_allclose(nsvs.q, pivs.q, atol=1e-9)
    np.testing.assert_allclose(nsvs.v, pivs.v, atol=1e-7)


def test_rlm_tracking_imposes_zero_force(robot):
    # [5]: a 3 cm quintic move from a generic configuration, no push. The reference
    # force is exactly 0; the force the reference accelerations impose, h_bm qdd + c_b,
    # is 0 to round-off (terms of ~1 N: 1e-12 N); the base barely moves (the measured
    # base acceleration lags one period: 1e-6 m).
    q0 = robot.configuration(np.deg2rad(GENERIC_DEG))
    x0 = robot.state(q0).end_tip_position
    move = fc.QuinticSegment(x0, x0 + np.array([0.03, 0.0, 0.0]), t_start=0.2, duration=1.0)
    c = RLMTracking(robot, move, beta_max=PAPER_BETA_MAX, **GAINS)
    assert c.name == "RLM [5]"
    traj = fc.simulate(robot, c, duration=1.5, q0=q0, bounds=STUDY_BOUNDS)
    assert traj.completed
    assert not traj.signals["f_m_ref"].any()
    force = []
    for q, v, a, qdd in zip(traj.q, traj.v, traj.base_acceleration, traj.signals["qdd_ref"],
                            strict=True):
        s = robot.state(q, v, a)
        force.append(s.H_bm @ qdd + s.c_b)
        assert abs(s.H_bm @ qdd).max() < 10.0
    assert np.abs(force).max() < 1e-12
    assert np.abs(traj.base_deflection).max() < 1e-6
    assert np.abs(traj.signals["end_tip_error"][-1]).max() < 1e-6  # it did track the move
