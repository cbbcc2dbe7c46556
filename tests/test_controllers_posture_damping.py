"""The posture level's damping chosen at a run's first state for the mode the base
settles with (flexctrl.controllers.posture_damping): the physics it rests on (below a
damped VS level the posture's return is underdamped), the choice checked against the
sampled loop and against simulated runs, and where it must leave the posture alone."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.analysis import closed_loop_modes
from flexctrl.controllers import DEFAULT_POSTURE_DAMPING_FACTORS, first_step, posture_damping
from flexctrl.controllers.first_step import model_loop
from flexctrl.controllers.posture_damping import settling_decay
from flexctrl.errors import InputError
from flexctrl.solvers import ExactLevel
from flexctrl.studies.arms_run import energy_fraction

from .conftest import arms_start, require_native_core

pytestmark = pytest.mark.filterwarnings("ignore::flexctrl.controllers.VSReachWarning")


@pytest.fixture(scope="module")
def panda_start():
    """The Panda on the heavy x-y-z mount at its documented posture (the arms spec's)."""
    return arms_start("panda", "xyz-heavy", 0)


def _first_step(controller, robot, q0):
    controller.reset()
    controller(0.0, q0, np.zeros(robot.nv), None)
    return controller


def test_the_posture_return_below_a_damped_vs_level_is_underdamped(panda_start):
    """The physics the choice rests on: the posture task (100 1/s^2, 20 1/s: critical)
    keeps a share s of its command along the directions the damped VS level takes, so
    its return there is a spring of s K_p damped by s K_v, underdamped (zeta sqrt(s) in
    a one-joint picture); it is the mode the base settles with under PFVS (the sampled
    loop's settling_mode, an arm mode: base share below 1 %), and it is the posture's
    damping that sets its damping ratio: doubling K_v raises it at least 1.5x (in a
    one-joint picture 2x; measured 0.26 -> 0.67, the coupled modes shift as K_v moves)
    and its decay rate with it."""
    robot, q0 = panda_start
    modes = {f: closed_loop_modes(robot, fc.PFVS(robot, posture_damping_factors=(),
                                                 posture_gains=(100.0, 20.0 * f)), q0)
             for f in (1.0, 2.0)}
    settle = {f: m.settling_mode("x") for f, m in modes.items()}
    assert settle[1.0].damping_ratio < 0.5
    assert settle[1.0].base_share < 0.01  # the arm's return, not a base mode
    assert settle[2.0].damping_ratio > 1.5 * settle[1.0].damping_ratio
    assert settle[2.0].decay_rate > 1.5 * settle[1.0].decay_rate


def test_settling_decay_is_the_sampled_loops_settling_mode(panda_start):
    """settling_decay reads the controller's own model loop (continuous time, exact
    computed torque); the slowest over the axes of the sampled loop's settling modes
    (closed_loop_modes: RK4, 1 ms, the measured acceleration rule) must agree within
    5 %, as the first step's other linearizations do."""
    robot, q0 = panda_start
    pivs = _first_step(fc.PIVS(robot, directions="xyz", posture_damping_factors=()), robot, q0)
    state = robot.state(q0)
    model = settling_decay(model_loop(pivs, state, 0.0), state)
    sampled = closed_loop_modes(robot, fc.PIVS(robot, directions="xyz",
                                               posture_damping_factors=()), q0)
    slowest = min(sampled.settling_mode(j).decay_rate for j in range(robot.k))
    assert model == pytest.approx(slowest, rel=0.05)


@pytest.mark.parametrize("name", ["PIVS", "PFVS"])
def test_the_chosen_damping_lets_the_base_settle_faster_in_a_run(panda_start, name):
    """The choice against a simulated run (independent of the linearization): the arms
    spec's 50 N push along x, the base's spring energy from 1.5 s after the push over its
    peak (the issue's energy bar, 0.04 %). With the default factors the first step
    doubles the posture's damping on this start, and that fraction falls at least 5x
    (measured 470x under PIVS, 58x under PFVS) and meets the bar, while PIVS's hand keeps
    its 1 mm."""
    robot, q0 = panda_start
    make = {"PIVS": lambda **kw: fc.PIVS(robot, directions="xyz", **kw),
            "PFVS": lambda **kw: fc.PFVS(robot, **kw)}[name]
    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    K = np.diag(robot.K_b).copy()
    chosen, kept = make(), make(posture_damping_factors=())
    runs = {c: fc.simulate(robot, c, duration=4.0, q0=q0, external_force=push)
            for c in (chosen, kept)}
    assert chosen.posture_damping is not None and chosen.posture_damping.factor == 2.0
    assert kept.posture_damping is None
    fractions = {c: energy_fraction(r, K, 0.5, 2.05) for c, r in runs.items()}
    assert fractions[chosen] * 5.0 < fractions[kept]
    assert fractions[chosen] <= 4e-4  # the bar (PFVS missed it at posture 2 before)
    if name == "PIVS":
        error = np.linalg.norm(runs[chosen].signals["end_tip_error"], axis=1).max()
        assert error <= 1e-3


def test_where_the_base_settles_with_another_mode_the_posture_keeps_its_damping():
    """The UR10 on the x-y-z mount under PIVS: the base settles with a mode the
    posture's damping hardly moves (4.3-4.4 1/s at every factor, within the 10 % gain),
    so the first step keeps the posture as it is."""
    robot, q0 = arms_start("ur10", "xyz-heavy", 0)
    pivs = _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)
    chosen = pivs.posture_damping
    assert chosen is not None and chosen.factor == 1.0  # tried, and its own kept
    assert max(chosen.settling_decay) < 1.1 * chosen.settling_decay[0]
    assert "x1 (its own kept)" in repr(pivs)
    posture = next(t for t in pivs.tasks if isinstance(t, fc.tasks.PostureTask))
    np.testing.assert_array_equal(posture.K_v, 20.0)


@pytest.fixture
def no_choice(monkeypatch):
    """Fail if the first step tries the posture's damping at all."""
    def refuse(*args, **kwargs):
        raise AssertionError("the posture damping choice was made")
    monkeypatch.setattr(first_step, "choose_posture_damping", refuse)


def test_a_least_squares_vs_level_leaves_the_posture_alone(no_choice):
    """On a 6-DOF mount the VS rows outnumber the joints the hand leaves: the posture's
    authority is then what the raise of the VS damping trades, and the choice is not
    made (with the posture's damping doubled on every case, the arms sweep's 6-DOF 3x bar
    fell from 93 and 96 of 96 to 77 against both references)."""
    robot, q0 = arms_start("panda", "6dof-heavy", 0)
    pivs = _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)
    assert pivs.posture_damping is None


def test_no_choice_without_a_damped_vs_level_or_with_vs_first(panda_start, no_choice):
    """The leak the choice answers is a damped level's: an exact VS level leaves the
    posture nothing along its rows; and RLVS (VS first, the hand below) does not try it
    by default (not measured there)."""
    robot, q0 = panda_start
    exact = fc.PIVS(robot, directions="xyz", vs_method=ExactLevel())
    assert _first_step(exact, robot, q0).posture_damping is None
    rlvs = fc.RLVS(robot, directions="xyz")
    assert rlvs.posture_damping_factors == ()
    assert _first_step(rlvs, robot, q0).posture_damping is None


def test_a_failed_linearization_leaves_the_posture_as_it_was(panda_start, monkeypatch):
    """If the choice fails part way (here the third factor's linearization raises, after
    the second has won), the posture keeps its own damping and no choice is recorded, so
    that nothing of it outlives the failed run."""
    robot, q0 = panda_start
    calls = []
    real = posture_damping.settling_decay

    def fail_third(A, state, *args):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("linearization failed")
        return real(A, state, *args)

    monkeypatch.setattr(posture_damping, "settling_decay", fail_third)
    pfvs = fc.PFVS(robot)
    with pytest.raises(RuntimeError, match="linearization failed"):
        _first_step(pfvs, robot, q0)
    posture = next(t for t in pfvs.tasks if isinstance(t, fc.tasks.PostureTask))
    np.testing.assert_array_equal(posture.K_v, 20.0)
    assert pfvs.posture_damping is None


def test_the_choice_lasts_one_run_and_is_reported(panda_start):
    robot, q0 = panda_start
    pfvs = _first_step(fc.PFVS(robot), robot, q0)
    posture = next(t for t in pfvs.tasks if isinstance(t, fc.tasks.PostureTask))
    chosen = pfvs.posture_damping
    assert chosen is not None and chosen.factors == DEFAULT_POSTURE_DAMPING_FACTORS
    np.testing.assert_array_equal(posture.K_v, 20.0 * chosen.factor)
    np.testing.assert_array_equal(chosen.K_v_before, 20.0)
    assert chosen.settling_decay[1] > 1.1 * chosen.settling_decay[0]
    assert f"posture damping x{chosen.factor:g} at the first step" in repr(pfvs)
    assert pfvs.describe()["solver"]["posture_damping"]["factor"] == chosen.factor
    pfvs.reset()
    np.testing.assert_array_equal(posture.K_v, 20.0)
    assert pfvs.posture_damping is None
    # a user's own posture damping is the start the factors scale: half the default's,
    # and the choice (made here) multiplies that
    own = _first_step(fc.PFVS(robot, posture_gains=(100.0, 10.0)), robot, q0)
    assert own.posture_damping is not None
    np.testing.assert_array_equal(own.posture_damping.K_v_before, 10.0)
    mine = next(t for t in own.tasks if isinstance(t, fc.tasks.PostureTask))
    np.testing.assert_array_equal(mine.K_v, 10.0 * own.posture_damping.factor)


def test_factors_are_checked():
    robot, _ = arms_start("panda", "xyz-heavy", 0)
    with pytest.raises(InputError, match="must start at 1"):
        fc.PFVS(robot, posture_damping_factors=(2.0, 3.0))
    with pytest.raises(InputError, match="posture_damping_factors must be finite and > 0"):
        fc.PFVS(robot, posture_damping_factors=(1.0, -2.0))
    with pytest.raises(InputError, match="posture_damping_factors must increase"):
        fc.PFVS(robot, posture_damping_factors=(1.0, 3.0, 2.0))
    for one in (2.0, "12"):
        with pytest.raises(InputError, match="posture_damping_factors must be a sequence"):
            fc.PFVS(robot, posture_damping_factors=one)
    with pytest.raises(InputError, match="stabilizing_dampings must be a sequence"):
        fc.PFVS(robot, stabilizing_dampings=2.0)
    with pytest.raises(InputError, match="posture_damping_gain"):
        fc.PIVS(robot, directions="xyz", posture_damping_gain=-0.1)


def test_the_compiled_step_runs_the_chosen_damping(panda_start):
    """The compiled step is built after the first step, so it holds the chosen K_v: the
    same run on the Python path agrees to round-off (1e-9 m)."""
    require_native_core()
    robot, q0 = panda_start
    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    runs = []
    for compiled in (True, False):
        c = fc.PFVS(robot)
        c.compiled_step = compiled
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs.append(fc.simulate(robot, c, duration=1.5, q0=q0, external_force=push))
        assert c.posture_damping is not None
        assert (c._compiled is not None) == compiled  # the C++ step ran, or the Python one
    np.testing.assert_allclose(runs[0].base_deflection, runs[1].base_deflection, atol=1e-9)


def test_the_reference_keeps_the_posture_as_built(panda_start):
    """reference_for after a first step: the no-VS stack has no VS level for the posture
    to leak through, so it takes the posture's damping as built, not this run's choice."""
    robot, q0 = panda_start
    pfvs = _first_step(fc.PFVS(robot), robot, q0)
    assert pfvs.posture_damping is not None
    reference = fc.reference_for(pfvs)
    posture = next(t for t in reference.tasks if isinstance(t, fc.tasks.PostureTask))
    np.testing.assert_array_equal(posture.K_v, 20.0)
