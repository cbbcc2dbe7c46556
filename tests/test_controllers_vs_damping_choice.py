"""The least-squares VS level's damping chosen at a run's first state
(flexctrl.controllers.vs_damping_choice): the late-energy arithmetic against an
independent integration, the choice against simulated runs beside the no-VS stack, the
rule that keeps a damping whose loop grows once the stroke is spent out, and where no
choice is made."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import flexctrl as fc
from flexctrl.analysis import compare_runs
from flexctrl.controllers import DEFAULT_VS_DAMPING_CHOICES, reference_for
from flexctrl.controllers.first_step import model_loop
from flexctrl.controllers.vs_damping_choice import (
    choose_vs_damping,
    late_impulse_energy,
    worst_ratio,
)
from flexctrl.errors import InputError
from flexctrl.sim.profiles import Impulse
from flexctrl.solvers import DampedLevel

from .conftest import arms_start, require_native_core

pytestmark = pytest.mark.filterwarnings("ignore::flexctrl.controllers.VSReachWarning")


def _first_step(controller, robot, q0):
    controller.reset()
    controller(0.0, q0, np.zeros(robot.nv), None)
    return controller


@pytest.fixture(scope="module")
def xarm7_start():
    """The xArm7 on the heavy 6-DOF mount, the arms spec's posture 1: at the old fixed
    damping 0.7 a torque about z left y and rx ringing above the no-VS stack's."""
    return arms_start("xarm7", "6dof-heavy", 1)


def test_late_impulse_energy_is_the_sampled_integral(xarm7_start):
    """The window's mean spring energy from the Lyapunov equation against the same mean
    by the trapezoid rule over 15000 steps of expm(A dt) of PIVS's own loop (an
    independent route: no Lyapunov solve). The trapezoid's error at 1e-4 s steps on
    modes up to about 200 rad/s is below 1e-6 relative; 1e-5 leaves room."""
    robot, q0 = xarm7_start
    pivs = _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)
    state = robot.state(q0, None, "predicted")
    A = model_loop(pivs, state, 0.0)
    energy = late_impulse_energy(A, state, 1.5, 3.0)
    t = np.linspace(1.5, 3.0, 15001)
    step = scipy.linalg.expm(A * (t[1] - t[0]))
    nv, k = robot.nv, robot.k
    inverse = np.linalg.inv(state.H)
    K = np.diag(robot.K_b)
    for i in range(k):
        x = scipy.linalg.expm(A * t[0]) @ np.concatenate((np.zeros(nv), inverse[:, i]))
        samples = np.empty(t.size)
        for j in range(t.size):
            samples[j] = 0.5 * np.sum(K * x[:k] ** 2)
            x = step @ x
        mean = np.sum(samples[1:] + samples[:-1]) * 0.5 * (t[1] - t[0]) / 1.5
        assert energy[i] == pytest.approx(mean, rel=1e-5), i


def test_a_growing_loop_has_infinite_late_energy_and_ratio_zero(xarm7_start):
    """A loop with an eigenvalue in the right half-plane: infinite energy on every axis,
    and a worst ratio of 0 (it can never be chosen over one that decays)."""
    robot, q0 = xarm7_start
    state = robot.state(q0, None, "predicted")
    n = 2 * robot.nv
    A = -np.eye(n)
    A[0, 0] = 0.1
    energy = late_impulse_energy(A, state)
    assert np.all(np.isinf(energy))
    assert worst_ratio(energy, np.ones(robot.k)) == 0.0
    with pytest.raises(ValueError, match="after < until"):
        late_impulse_energy(-np.eye(n), state, 2.0, 1.0)
    # a mode decaying slower than min_rate (its Lyapunov solution is ill-conditioned)
    slow = -np.eye(n)
    slow[0, 0] = -1e-9
    assert np.all(np.isinf(late_impulse_energy(slow, state)))


def test_worst_ratio_reads_zero_energies_as_physics_says():
    """An axis that ends at rest in both loops says nothing (left out); one at rest
    under VS only is infinitely better; an infinite energy (a loop that grows) is 0."""
    assert worst_ratio(np.array([1.0, 0.0]), np.array([4.0, 0.0])) == 4.0
    assert worst_ratio(np.array([0.0, 2.0]), np.array([3.0, 4.0])) == 2.0
    assert worst_ratio(np.array([0.0, 0.0]), np.array([0.0, 0.0])) == float("inf")
    assert worst_ratio(np.array([np.inf, 1.0]), np.array([1.0, 1.0])) == 0.0


def test_the_choice_keeps_the_own_damping_unless_another_gains(xarm7_start):
    """choose_vs_damping's bookkeeping, on stand-in loops whose late energies are set by
    the damping: the best worst-axis ratio wins only where it beats the own damping's by
    min_gain; a damping ruled out (None) scores 0."""
    robot, q0 = xarm7_start
    state = robot.state(q0, None, "predicted")
    nv = robot.nv
    rates = {0.3: 2.0, 0.5: 1.01, 0.7: 1.0}  # faster decay, less late energy

    def decaying(rate):  # q(t) = t exp(-rate t) v0: a critically damped stand-in
        A = -rate * np.eye(2 * nv)
        A[:nv, nv:] = np.eye(nv)
        return A

    reference = late_impulse_energy(decaying(0.5), state)

    def loop_at(d):
        return decaying(rates[d])

    chosen = choose_vs_damping((0.3, 0.5), 0.7, 0.1, state, loop_at, reference)
    assert chosen.damping == 0.3 and chosen.damping_before == 0.7
    assert chosen.dampings == (0.3, 0.5, 0.7)
    assert chosen.worst_ratios[0] > chosen.worst_ratios[1] > chosen.worst_ratios[2] > 1.0
    kept = choose_vs_damping((0.5,), 0.7, 0.1, state, loop_at, reference)
    assert kept.damping == 0.7  # 1.01 1/s against 1.0: about 4 % less late energy
    assert "its own kept" in kept.message()
    ruled_out = choose_vs_damping((0.3,), 0.7, 0.1, state,
                                  lambda d: None if d == 0.3 else loop_at(d), reference)
    assert ruled_out.worst_ratios[0] == 0.0 and ruled_out.damping == 0.7
    # the own damping's score above the threshold: nothing else is tried
    tried = []
    good = choose_vs_damping((0.3, 0.5), 0.7, 0.1, state,
                             lambda d: tried.append(d) or loop_at(d), reference,
                             threshold=0.5 * chosen.worst_ratios[2])
    assert good.dampings == (0.7,) and good.damping == 0.7 and tried == [0.7]
    assert good.threshold == 0.5 * chosen.worst_ratios[2] and "not tried" in good.message()
    only_own = choose_vs_damping((0.7,), 0.7, 0.1, state, loop_at, reference, threshold=1e9)
    assert only_own.dampings == (0.7,) and "not tried" not in only_own.message()


def test_where_the_own_damping_scores_well_it_stands():
    """The Panda's documented 6-DOF start: the level's own 0.7 scores above the threshold
    (10: every base axis at least 10x below the no-VS stack in the linear loop), so
    nothing else is tried. Why: there the 50 N push saturates the hand's stroke, which
    the linear loop does not see; the choice made without the threshold (0.3, scored
    166 against 61.5) leaves more late base energy in the run than 0.7 does (in the
    6 s run of docs/your_robot.md 3000x below the rigid arm's against 4900x), so the
    threshold keeps the better of the two; here over [2.5, 4] s of a 4 s run."""
    from .test_your_robot import ARM, panda, push

    robot = panda(("x", "y", "z", "rx", "ry", "rz"))
    q0 = robot.equilibrium(ARM)
    K = np.diag(robot.K_b).copy()
    default = fc.PIVS(robot, directions="xyz")
    always = fc.PIVS(robot, directions="xyz", vs_damping_choice_threshold=1e12)
    runs = {name: fc.simulate(robot, c, duration=4.0, q0=q0, external_force=push(robot))
            for name, c in (("default", default), ("always", always))}
    assert default.vs_damping_choice.dampings == (0.7,)
    assert default.vs_damping_choice.worst_ratios[0] > 10.0
    assert always.vs_damping_choice.damping == 0.3
    late = {name: compare_runs(t, t, window=(2.5, 4.0), stiffness=K).late_energy
            for name, t in runs.items()}
    assert late["default"] < late["always"]


def test_pivs_chooses_a_damping_that_leaves_no_axis_worse_than_doing_nothing(xarm7_start):
    """The start the fixed damping failed: the xArm7 under PIVS, a 5 N m torque about z
    for 50 ms. With the damping fixed at 0.7 (vs_damping_choices=()) y and rx end with
    more late vibration than the no-VS stack (ratios about 0.7 and 0.5) and the late base
    energy is only 1.6x below it; the default tries 0.3, 0.4 and 0.5 on its own loop, keeps
    0.3 (worst-axis scores 78, 9.0, 2.6 and 0.84 for 0.3, 0.4, 0.5, 0.7: asserted at 5x
    the next), and the run ends below
    the no-VS stack on every axis by 12x or more and 2400x in late base energy (asserted
    at half and at 1000x: the bar is 1x and 3x). Both runs beside the same reference, the
    same push, per axis."""
    robot, q0 = xarm7_start
    push = Impulse(5.0, 0.5, 0.05, direction=[0, 0, 0, 0, 0, 1.0])
    K = np.diag(robot.K_b).copy()
    runs = {}
    for name, choices in (("fixed", ()), ("default", None)):
        pivs = fc.PIVS(robot, directions="xyz", vs_damping_choices=choices)
        traj = fc.simulate(robot, pivs, duration=4.0, q0=q0, external_force=push)
        runs[name] = (pivs, traj)
    reference = fc.simulate(robot, reference_for(runs["default"][0]), duration=4.0, q0=q0,
                            external_force=push)
    window = (2.5, 4.0)
    fixed = compare_runs(runs["fixed"][1], reference, window=window, stiffness=K)
    default = compare_runs(runs["default"][1], reference, window=window, stiffness=K)
    assert runs["fixed"][0].vs_damping_choice is None
    choice = runs["default"][0].vs_damping_choice
    assert choice is not None and choice.damping == 0.3 and choice.damping_before == 0.7
    assert choice.dampings == tuple(sorted({*DEFAULT_VS_DAMPING_CHOICES, 0.7}))
    assert min(a.late_rms_reference / a.late_rms for a in fixed.axes) < 0.8
    assert fixed.late_energy_reference / fixed.late_energy < 3.0
    assert min(a.late_rms_reference / a.late_rms for a in default.axes) > 6.0
    assert default.late_energy_reference / default.late_energy > 1000.0
    assert choice.worst_ratios[0] > 5.0 * max(choice.worst_ratios[1:])


def test_a_damping_whose_held_loop_grows_is_ruled_out():
    """The UR10 on the heavy 6-DOF mount, the arms spec's posture 2: at 0.3 the loop with
    the hand held exactly grows (at 0.30 1/s: what the loop meets once the yield's stroke
    is spent), so 0.3 scores 0 (with the yield it scored 24 and was chosen, then raised
    to 1.0, before this rule); the damping kept passes raise_vs_damping's test, which
    then raises nothing."""
    robot, q0 = arms_start("ur10", "6dof-heavy", 2)
    pivs = _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)
    choice = pivs.vs_damping_choice
    assert choice is not None
    assert choice.worst_ratios[choice.dampings.index(0.3)] == 0.0
    assert choice.damping != 0.3
    assert pivs.raised_damping is None
    assert pivs.solver.methods[1].damping == choice.damping


def test_reset_restores_the_level_and_no_choice_where_it_does_not_apply(xarm7_start):
    """The choice lasts one run (reset restores the constructed solver), and print() and
    describe() record it; it is made only for a least-squares DampedLevel: not where the
    VS rows fit (the x-y-z mount), not with an explicit empty sequence, not where the
    user gives vs_method (run as given), and RLVS has none (its VS level comes first)."""
    robot, q0 = xarm7_start
    pivs = _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)
    choice = pivs.vs_damping_choice
    assert choice is not None and pivs.solver.methods[1].damping == choice.damping != 0.7
    assert choice.message() in repr(pivs)
    assert pivs.describe()["solver"]["vs_damping_choice"]["damping"] == choice.damping
    pivs.reset()
    assert pivs.vs_damping_choice is None and pivs.solver.methods[1].damping == 0.7
    assert "vs_damping_choice" not in pivs.describe()["solver"]
    given = _first_step(fc.PIVS(robot, directions="xyz", vs_method=DampedLevel(0.5)), robot, q0)
    assert given.vs_damping_choice is None and given.solver.methods[1] == DampedLevel(0.5)
    off = _first_step(fc.PIVS(robot, directions="xyz", vs_damping_choices=()), robot, q0)
    assert off.vs_damping_choice is None and off.solver.methods[1] == DampedLevel(0.7)
    assert fc.RLVS(robot).vs_damping_choices == ()
    assert fc.PFVS(robot).vs_damping_choices == DEFAULT_VS_DAMPING_CHOICES
    assert fc.PIVS(robot, directions="xyz").vs_damping_choices == DEFAULT_VS_DAMPING_CHOICES
    xyz, q_xyz = arms_start("xarm7", "xyz-heavy", 1)
    assert _first_step(fc.PIVS(xyz, directions="xyz"), xyz, q_xyz).vs_damping_choice is None


def test_the_compiled_step_runs_the_chosen_damping(xarm7_start):
    """The compiled step is built after the first step, so it holds the chosen damping:
    the same run on the Python path agrees to round-off (1e-9 m), and differs from the
    fixed 0.7 by far more (the damping matters to the torques)."""
    require_native_core()
    robot, q0 = xarm7_start
    push = Impulse(5.0, 0.5, 0.05, direction=[0, 0, 0, 0, 0, 1.0])
    runs = []
    for compiled, choices in ((True, None), (False, None), (True, ())):
        c = fc.PIVS(robot, directions="xyz", vs_damping_choices=choices)
        c.compiled_step = compiled
        runs.append(fc.simulate(robot, c, duration=1.0, q0=q0, external_force=push))
        assert (c._compiled is not None) == compiled  # the C++ step ran, or the Python one
    np.testing.assert_allclose(runs[0].base_deflection, runs[1].base_deflection, atol=1e-9)
    assert np.abs(runs[0].base_deflection - runs[2].base_deflection).max() > 1e-7


@pytest.mark.parametrize("bad", ["0.3", 0.3, (0.5, 0.3), (0.0, 0.5), (-0.3,), {0.3, 0.5}])
def test_vs_damping_choices_are_checked_at_the_door(xarm7_start, bad):
    robot, _ = xarm7_start
    with pytest.raises(InputError, match="vs_damping_choices"):
        fc.PIVS(robot, directions="xyz", vs_damping_choices=bad)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "x"])
def test_vs_damping_choice_gain_is_checked_at_the_door(xarm7_start, bad):
    robot, _ = xarm7_start
    with pytest.raises(InputError, match="vs_damping_choice_gain"):
        fc.PIVS(robot, directions="xyz", vs_damping_choice_gain=bad)


def test_the_rigid_loop_is_the_arm_held_rigid(xarm7_start):
    """rigid_loop (the base with the arm's links locked to it, on the mount) against the
    simulator's own sampled loop of the RigidArm controller (fc.analysis.closed_loop_modes:
    the plant, the arm held by a stiff PD, sampled at 1 ms): the same base modes, the
    frequencies within 1 % (measured 0.3 %) and the damping ratios within 6 % (measured
    4 %: the PD's joints are stiff, not locked, and the joints' own damping acts)."""
    from flexctrl.analysis import closed_loop_modes
    from flexctrl.controllers import RigidArm
    from flexctrl.controllers.vs_damping_choice import rigid_loop

    robot, q0 = xarm7_start
    state = robot.state(q0, None, "predicted")
    s = np.linalg.eigvals(rigid_loop(state))
    s = s[s.imag > 0]
    predicted = sorted(zip(np.abs(s), -s.real / np.abs(s), strict=True))
    modes = closed_loop_modes(robot, RigidArm(robot), q0)
    base = sorted((m.frequency, m.damping_ratio) for m in modes.modes
                  if m.base_share > 0.5 and m.frequency > 0)[:len(predicted)]
    assert len(base) == len(predicted) == robot.k
    for (w, z), (w_m, z_m) in zip(predicted, base, strict=True):
        assert w == pytest.approx(w_m, rel=0.01) and z == pytest.approx(z_m, rel=0.06)


def test_pfvs_chooses_against_the_arm_held_rigid(xarm7_start):
    """PFVS scores against the arm held rigid (its no-VS loop, linearized at this start,
    grows at 0.77 1/s while its run does not): on the xArm7 start it keeps 0.4 (scores
    13.5, 336, 53.2 and 9.53 at 0.3, 0.4, 0.5, 0.7), and under the 5 N m torque about z
    every base axis ends below the no-VS stack's late RMS (measured: the worst, rz, 1.62x;
    asserted above 1.2, the bar being 1) and the late base energy 18.9x below it
    (asserted above 6; the 6-DOF bar is 3), where the fixed 0.7 ends above it in energy
    (0.815x) and on three axes (y, rx, rz about 0.4-0.5), and 0.5, the previous grid's
    choice, left rz at 0.73. All beside the same no-VS run, the same push, per axis."""
    robot, q0 = xarm7_start
    push = Impulse(5.0, 0.5, 0.05, direction=[0, 0, 0, 0, 0, 1.0])
    K = np.diag(robot.K_b).copy()
    default = fc.PFVS(robot)
    fixed = fc.PFVS(robot, vs_damping_choices=())
    coarse = fc.PFVS(robot, vs_damping_choices=(0.3, 0.5))
    assert default.vs_damping_reference == "rigid"
    runs = [fc.simulate(robot, c, duration=4.0, q0=q0, external_force=push)
            for c in (default, fixed, coarse)]
    reference = fc.simulate(robot, reference_for(fixed), duration=4.0, q0=q0,
                            external_force=push)
    assert default.vs_damping_choice.damping == 0.4
    assert coarse.vs_damping_choice.damping == 0.5
    assert default.vs_damping_choice.reference == "rigid"
    assert "the rigid arm over VS" in default.vs_damping_choice.message()
    chosen, held, before = (compare_runs(t, reference, window=(2.5, 4.0), stiffness=K)
                            for t in runs)
    assert min(a.late_rms_reference / a.late_rms for a in chosen.axes) > 1.2
    assert chosen.late_energy_reference / chosen.late_energy > 6.0
    assert held.late_energy_reference / held.late_energy < 1.0
    assert min(a.late_rms_reference / a.late_rms for a in before.axes) < 1.0  # the bar
