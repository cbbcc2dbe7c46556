"""The closed loop's modes (flexctrl.analysis.modes): the sampled loop linearized over one
control period, checked against closed forms and against the decay fitted to simulated
runs; the matrix-pencil fit checked on a signal of known poles."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.analysis import closed_loop_modes, fit_base_decay, fit_decay
from flexctrl.controllers import VSReachWarning
from flexctrl.errors import InputError
from flexctrl.paper.scenarios import paper_initial_configuration

from .test_your_robot import ARM, panda, push


def test_fit_decay_recovers_known_poles():
    # two damped oscillations and noise-free samples: the dominant pole to 1e-6 relative
    t = np.arange(0.0, 2.0, 1e-3)
    w1, z1, w2, z2 = 40.0, 0.02, 150.0, 0.3
    y = (np.exp(-z1 * w1 * t) * np.cos(w1 * math.sqrt(1 - z1**2) * t)
         + 0.1 * np.exp(-z2 * w2 * t) * np.cos(w2 * math.sqrt(1 - z2**2) * t + 0.3))
    f = fit_decay(t, y)
    assert f.frequency == pytest.approx(w1, rel=1e-6)
    assert f.damping_ratio == pytest.approx(z1, rel=1e-5)
    assert f.amplitude == pytest.approx(1.0, rel=1e-3)
    assert f.residual < 1e-6


def test_fit_decay_refuses_too_few_samples():
    with pytest.raises(InputError, match="at least"):
        fit_decay(np.arange(5.0), np.ones(5))


def test_rigid_arm_on_the_paper_robot_rings_at_the_mount_closed_form(robot):
    # The arm held rigid: the base is a mass-spring-damper of the whole robot's mass,
    # omega = sqrt(K / H_b), zeta = D / (2 sqrt(K H_b)). The joint loop (200 rad/s) is
    # stiff but not rigid, so 1 % is allowed on both (measured: 0.04 % and 0.3 %).
    q0 = paper_initial_configuration(robot)
    modes = closed_loop_modes(robot, fc.RigidArm(robot), q0)
    base = modes.slowest_base_mode()
    H = robot.state(q0).H_b[0, 0]
    K, D = robot.K_b[0, 0], robot.D_b[0, 0]
    assert base.frequency == pytest.approx(math.sqrt(K / H), rel=0.01)
    assert base.damping_ratio == pytest.approx(D / (2 * math.sqrt(K * H)), rel=0.01)
    assert modes.stable
    assert base.base_participation == pytest.approx((1.0,))


@pytest.fixture(scope="module")
def panda_xyz():
    return panda(("x", "y", "z"))


@pytest.mark.parametrize("which", ["PIVS held", "PIVS", "PFVS held", "PFVS", "rigid", "no VS"])
def test_modes_predict_the_simulated_decay_of_the_slowest_base_mode(panda_xyz, which):
    # The bar: the slowest base mode's damping ratio and frequency within 20 %
    # of the decay fitted to a simulated run (the same loop, linearized: measured
    # within 1 %, the fit reads the run's late base motion, where that mode dominates).
    # PIVS's and PFVS's default end-tip yield saturates its 0.9 mm stroke under the 50 N
    # push, and the linearized loop then describes the motion only once it fits in the
    # stroke: they are checked under a 1 N push (held exactly, under the 50 N one).
    # PIVS's base modes are then so damped (zeta 0.87) that the fit starts at the
    # push's end and their base share is below 0.2 (the benchmark's rule: then the
    # slowest with a share of at least 0.02).
    robot = panda_xyz
    q0 = robot.equilibrium(ARM)
    make = {"PIVS held": lambda: fc.PIVS(robot, directions="xyz", hand_tolerance=None),
            "PIVS": lambda: fc.PIVS(robot, directions="xyz"), "PFVS": lambda: fc.PFVS(robot),
            "PFVS held": lambda: fc.PFVS(robot, hand_tolerance=None),
            "rigid": lambda: fc.RigidArm(robot),
            "no VS": lambda: fc.reference_for(fc.PIVS(robot, directions="xyz"))}[which]
    force = push(robot) if which not in ("PIVS", "PFVS") else fc.Impulse(
        1.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)  # tested in test_reference.py
        modes = closed_loop_modes(robot, make(), q0)
        traj = fc.simulate(robot, make(), duration=4.0, q0=q0, external_force=force)
    share = 0.2 if modes.base_modes(0.2) else 0.02
    # the yielding loops' base modes are overdamped: the slowest of every mode with that
    # share, real ones included (as the benchmark reads them)
    yields = which in ("PIVS", "PFVS")
    slow = modes.slowest_base_mode(min_share=share, oscillating=not yields)
    start = 1.5 if slow.decay_rate * 1.0 < 5.0 else 0.55
    # the run's dominant late pole; for the yielding loops, the fitted pole nearest the
    # predicted one (as the benchmark reads it)
    near = slow.s if yields else None
    fit = fit_base_decay(traj, slow.dominant_axis, start=start, near=near)
    assert fit.frequency == pytest.approx(slow.frequency, rel=0.2)
    assert fit.damping_ratio == pytest.approx(slow.damping_ratio, rel=0.2)


def _late_response(modes, axis, after, until):
    """The linearized loop's base deflection along ``axis`` after a unit impulse on it,
    by iterating z_{k+1} = A z_k (no eigenvectors), over [after, until] s."""
    nv, T = modes.inertia.shape[0], modes.control_period
    z = np.zeros(modes.matrix.shape[0])
    z[nv:2 * nv] = np.linalg.solve(modes.inertia, np.eye(nv)[:, axis])
    t, y = [], []
    for k in range(round(until / T) + 1):
        if k * T >= after - 1e-12:
            t.append(k * T)
            y.append(z[axis])
        z = modes.matrix @ z
    return np.array(t), np.array(y)


def test_impulse_shares_agree_with_the_iterated_linear_response(panda_xyz):
    # impulse_shares decomposes the impulse response over A's eigenvectors; iterating A
    # instead (power steps, no eigenvectors) and fitting the late window must give the
    # same dominant pole (1e-6: the pencil on noise-free samples) and the same RMS
    # ratio between the two modes that carry the most (2 %: the pencil fits 8 poles to
    # a response of 20 modes, and what it leaves out shifts the amplitudes a little).
    # (the posture's damping as built: the default first step makes this loop's slowest
    # return critically damped, two real poles a few % apart that a pencil merges)
    robot = panda_xyz
    q0 = robot.equilibrium(ARM)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        modes = closed_loop_modes(robot, fc.PIVS(robot, directions="xyz",
                                                 posture_damping_factors=()), q0)
    shares = modes.impulse_shares("x", after=1.5, until=3.5)
    assert shares.min() >= 0.0 and shares.sum() == pytest.approx(1.0)
    first, second = np.argsort(shares)[::-1][:2]
    settle = modes.settling_mode("x", after=1.5, until=3.5)  # the largest share's mode
    t, y = _late_response(modes, 0, 1.5, 3.5)
    fit = fit_decay(t, y)
    assert fit.frequency == pytest.approx(settle.frequency, rel=1e-6)
    assert fit.damping_ratio == pytest.approx(settle.damping_ratio, rel=1e-6)
    # the fit's shares are per pole; a complex pair's real signal has sqrt(2) times one
    # member's RMS, as impulse_shares counts it
    def fitted_rms(mode):
        i = int(np.argmin([abs(complex(p.real, abs(p.imag)) - mode.s) for p in fit.poles]))
        return fit.shares[i] * (math.sqrt(2.0) if abs(fit.poles[i].imag) > 0 else 1.0)
    assert shares[second] > 0.05  # the ratio is worth checking
    assert fitted_rms(modes.modes[second]) / fitted_rms(settle) == pytest.approx(
        shares[second] / shares[first], rel=0.02)


@pytest.mark.parametrize("name", ["PIVS", "PFVS"])
def test_the_settling_mode_predicts_the_late_base_decay_under_the_studys_push(panda_xyz,
                                                                              name):
    # The arms study's 50 N push saturates the end-tip yield's stroke, and the base
    # modes VS damps (overdamped, 24-79 rad/s) are gone within 0.2 s; the base settles
    # with a slower mode of the arm that still moves it (its return to its posture,
    # 3.7-3.8 rad/s, critically damped by the first step's posture damping).
    # settling_mode predicts it from the linearized loop alone: it must be the fitted
    # run's dominant late pole (the largest RMS contribution over [2.05, 4] s) within the
    # issue's 20 % (measured 0.7 % and 0.007 %: saturation changes the amplitudes, the
    # poles stay).
    robot = panda_xyz
    q0 = robot.equilibrium(ARM)
    make = {"PIVS": lambda: fc.PIVS(robot, directions="xyz"), "PFVS": lambda: fc.PFVS(robot)}
    axis = {"PIVS": 0, "PFVS": 1}[name]
    force = fc.Impulse(50.0, 0.5, 0.05, direction=np.eye(3)[axis])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        modes = closed_loop_modes(robot, make[name](), q0)
        traj = fc.simulate(robot, make[name](), duration=4.0, q0=q0, external_force=force)
    settle = modes.settling_mode(axis, after=2.05 - 0.525, until=4.0 - 0.525)
    assert settle.base_share < 0.02 < max(m.base_share for m in modes.base_modes(
        0.02, oscillating=False))
    fit = fit_base_decay(traj, axis, start=2.05)
    assert fit.frequency == pytest.approx(settle.frequency, rel=0.2)
    assert fit.damping_ratio == pytest.approx(settle.damping_ratio, rel=0.2)
    # and the prediction is not a pole any fit lands near: the slowest base mode (share
    # >= 0.02) is far from what the run's late window shows
    slow = modes.slowest_base_mode(min_share=0.02, oscillating=False)
    assert abs(slow.frequency - fit.frequency) > 0.5 * fit.frequency


def test_impulse_shares_name_bad_arguments(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    modes = closed_loop_modes(panda_xyz, fc.RigidArm(panda_xyz), q0)
    with pytest.raises(InputError, match="'rz' is not one of"):
        modes.impulse_shares("rz")
    with pytest.raises(InputError, match=r"outside 0\.\.2"):
        modes.settling_mode(3)
    with pytest.raises(InputError, match="later than after"):
        modes.impulse_shares("x", after=2.0, until=1.0)
    with pytest.raises(InputError, match="after must be finite and >= 0"):
        modes.impulse_shares("x", after=-1.0)
    for wrong in (1.7, None, True):
        with pytest.raises(InputError, match="a base axis is a name of"):
            modes.settling_mode(wrong)
    # the rigid arm: the base rings on the held arm, and an impulse settles with one of
    # the mount's own modes (base share near 1; the three are nearly degenerate, so
    # their shapes mix the axes)
    assert modes.settling_mode("x").base_share > 0.9


def test_a_point_that_is_no_equilibrium_is_refused(panda_xyz):
    # the arm's neutral without the springs' sag: gravity pulls the base at once
    q = panda_xyz.configuration(ARM)
    with pytest.raises(InputError, match="not an equilibrium"):
        closed_loop_modes(panda_xyz, fc.RigidArm(panda_xyz), q)


def test_the_hand_held_without_vs_destabilizes_the_panda_xyz_mount(panda_xyz):
    # What the prototype saw ("the reference itself is unstable"), by the
    # modes: holding the hand in the world couples the arm into the base so that one
    # base mode grows; the rigid arm leaves every base mode at the mount's damping.
    q0 = panda_xyz.equilibrium(ARM)
    free = closed_loop_modes(panda_xyz, fc.reference_for(fc.PIVS(panda_xyz,
                                                                  directions="xyz")), q0)
    rigid = closed_loop_modes(panda_xyz, fc.RigidArm(panda_xyz), q0)
    assert not free.stable and free.slowest_base_mode().damping_ratio < 0
    assert rigid.stable
    zeta = [m.damping_ratio for m in rigid.base_modes(0.5)]
    assert len(zeta) == 3
    assert np.allclose(zeta, zeta[0], rtol=0.05)


def test_tune_vs_damping_rejects_what_the_simulation_shows_unstable():
    # On the Panda's 6-DOF mount the modes say DampedLevel(0.1) lets a slow self-motion
    # mode grow (decay < 0) and 1.0 does not; tune_vs_damping must not choose it, and a
    # run at 0.1 must indeed grow (it diverges: the independent check of the prediction).
    from flexctrl.analysis import tune_vs_damping
    from flexctrl.solvers import DampedLevel

    robot = panda(("x", "y", "z", "rx", "ry", "rz"))
    q0 = robot.equilibrium(ARM)

    def make(method):  # the candidates as given: no choice, no raise at the first step
        return fc.PIVS(robot, directions="xyz", vs_method=method, stabilizing_dampings=(),
                       vs_damping_choices=())

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        choice = tune_vs_damping(robot, make, q0, candidates=(1.0, 0.1))
        assert choice.slowest_decay[1] < 0 < choice.slowest_decay[0]
        assert choice.damping == 1.0 and choice.vs_method == DampedLevel(1.0)
        traj = fc.simulate(robot, make(DampedLevel(0.1)), duration=6.0, q0=q0,
                           external_force=push(robot))
        assert not traj.completed
        # with PIVS's default stabilizing_dampings its first step sees the growth and
        # raises the damping (tests/test_controllers_first_step.py): the run completes
        raised = fc.PIVS(robot, directions="xyz", vs_method=DampedLevel(0.1),
                         vs_damping_choices=())
        with pytest.warns(fc.VSDampingWarning, match="damping 0.1 the loop"):
            traj = fc.simulate(robot, raised, duration=6.0, q0=q0,
                               external_force=push(robot))
    assert traj.completed and raised.raised_damping is not None
    assert raised.raised_damping.damping_before == 0.1 and raised.raised_damping.reached
    with pytest.raises(InputError, match="candidates"):
        tune_vs_damping(robot, make, q0, candidates=())


def test_bad_arguments_are_named(panda_xyz):
    q0 = panda_xyz.equilibrium(ARM)
    traj = fc.simulate(panda_xyz, fc.RigidArm(panda_xyz), duration=0.3, q0=q0,
                       external_force=push(panda_xyz))
    with pytest.raises(InputError, match="'rz' is not one of the run's"):
        fit_base_decay(traj, "rz")
    with pytest.raises(InputError, match=r"outside 0\.\.2"):
        fit_base_decay(traj, 5)
    with pytest.raises(InputError, match=r"the window \[0\.5, 0\.3\] s holds 0 of the run's "
                                         r"samples over \[0, 0\.3\] s"):
        fit_base_decay(traj, 0, start=0.5)
    plant = fc.PinocchioPlant(panda_xyz)
    with pytest.raises(InputError, match="integration_step applies to the default plant"):
        closed_loop_modes(panda_xyz, fc.RigidArm(panda_xyz), q0, plant=plant,
                          integration_step=1e-4)


def test_the_least_squares_vs_damping_is_the_best_worst_case_on_6dof_mounts():
    # Where the VS rows are solved in least squares (6 base axes, 3 joints left by the
    # hand), the default lambda is chosen by the closed loop's modes as the one whose
    # slowest mode (self-motion included) decays fastest in the worst start. Of the arms
    # spec's 6-DOF starts, the UR10's and the Kinova Jaco2's perturbed posture 2 under
    # PIVS are the worst at lambda 0.5 and 1.0; on those two the default must beat both
    # neighbours, and every mode must decay. Lambda was chosen with the hand held exactly
    # (hand_tolerance=None), as here; with the default yield for a base mode the
    # default's loop must still be stable and no slower than held exactly. This is the
    # level's own damping, before PIVS's per-start choice (vs_damping_choices=() here;
    # tests/test_controllers_vs_damping_choice.py checks the choice).
    from flexctrl.controllers import DEFAULT_VS_DAMPING_LEAST_SQUARES
    from flexctrl.solvers import DampedLevel
    from flexctrl.studies import arms, arms_run

    worst: dict[float, float] = {}
    for arm, mount in (("ur10", "6dof-heavy"), ("kinova", "6dof-light")):
        p = arms.complete({"arm": arm, "mount": mount, "posture_seed": 2})
        robot = arms_run.build_robot(p)
        q0 = robot.equilibrium(arms_run.arm_configuration(robot, arms_run.posture_angles(robot, p)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", VSReachWarning)
            default = fc.PIVS(robot, directions="xyz", hand_tolerance=None,
                              vs_damping_choices=())
            assert default.solver.methods[1] == DampedLevel(DEFAULT_VS_DAMPING_LEAST_SQUARES)
            for lam in (1.0, DEFAULT_VS_DAMPING_LEAST_SQUARES, 0.5):
                controller = (default if lam == DEFAULT_VS_DAMPING_LEAST_SQUARES else
                              fc.PIVS(robot, directions="xyz", vs_method=DampedLevel(lam),
                                      hand_tolerance=None, vs_damping_choices=()))
                modes = closed_loop_modes(robot, controller, q0)
                if lam == DEFAULT_VS_DAMPING_LEAST_SQUARES:
                    assert modes.stable
                worst[lam] = min(worst.get(lam, math.inf), modes.modes[0].decay_rate)
            yielding = closed_loop_modes(robot, fc.PIVS(robot, directions="xyz",
                                                                vs_damping_choices=()), q0)
            held = closed_loop_modes(robot, default, q0)
            assert yielding.stable
            assert yielding.modes[0].decay_rate >= held.modes[0].decay_rate
    chosen = worst[DEFAULT_VS_DAMPING_LEAST_SQUARES]
    assert chosen > worst[1.0] and chosen > worst[0.5], worst
