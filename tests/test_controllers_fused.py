"""The compiled VS step (flexctrl/controllers/fused.py, cpp/stack.cpp): after a run's first
step a generic VS controller runs its whole control period in one C++ call.

Specification:

* it gives the Python step's torque and signals at the same state: the same arithmetic
  on the same Pinocchio quantities, so only the summation order of small products may
  differ (the tolerance, 1e-12 relative to each quantity's size, is a thousand times the
  round-off of a 13-coordinate product, and a millionth of any physical effect);
* it applies exactly where it can (every task holding what it latched, a robot with
  Euclidean joints that is not a free flyer, the C++ core available) and steps aside,
  unnoticed, everywhere else;
* a run is the same run: same signals, same keys, same shapes, no row missing.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import flexctrl as fc
from flexctrl import native
from flexctrl.controllers.base import LogLayout, PackedLog
from flexctrl.sim.plant import PinocchioPlant
from flexctrl.tasks import QuinticSegment


@pytest.fixture(scope="module", autouse=True)
def core():
    """The C++ core (skipped without it, unless FLEXCTRL_REQUIRE_NATIVE is set)."""
    module = native.load()
    if module is None and not os.environ.get("FLEXCTRL_REQUIRE_NATIVE"):
        pytest.skip(f"the C++ core is unavailable: {native.failure() or 'FLEXCTRL_NATIVE=0'}")
    assert module is not None, native.failure()
    return module


def _panda(axes=("x", "y", "z", "rx", "ry", "rz")) -> fc.FlexibleBaseRobot:
    six = len(axes) == 6
    return fc.mount_on_compliant_base(
        "panda", axes=axes, base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3 if six else 5e4,
        base_damping=[50.0] * 3 + [5.0] * 3 if six else 50.0,
        base_inertia=0.5 * np.eye(3) if six else None, joint_damping=0.1,
        end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


PANDA_ARM = [0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8]


@pytest.fixture(scope="module")
def panda6():
    return _panda()


@pytest.fixture(scope="module")
def panda3():
    return _panda(("x", "y", "z"))


@pytest.fixture(scope="module")
def paper():
    return fc.paper.paper_robot()


def _q0(robot):
    if robot.n == 3:
        return fc.paper.paper_initial_configuration(robot)
    return robot.equilibrium(PANDA_ARM)


def _stacks(robot):
    """The generic controllers a user builds for ``robot``, each twice (compiled, Python)."""
    makes = {
        "PIVS": lambda: fc.PIVS(robot, directions="xyz" if robot.n > 3 else "xy"),
        "PFVS": lambda: fc.PFVS(robot) if robot.n > 3 else fc.PFVS(
            robot, robot.state(_q0(robot)).end_tip_position, (1.0, 0.0, 0.0)),
        "RLVS": lambda: fc.RLVS(robot, directions="xyz" if robot.n > 3 else "xy"),
        "PIVS measured": lambda: fc.PIVS(robot, directions="xyz" if robot.n > 3 else "xy",
                                         base_acceleration="measured"),
        # the references VS is compared with: the stack without VS, the arm held rigid
        "no VS": lambda: fc.reference_for(fc.PIVS(
            robot, directions="xyz" if robot.n > 3 else "xy")),
        "rigid arm": lambda: fc.RigidArm(robot),
    }
    return makes


def _started(make, robot, compiled: bool):
    """A controller after a run's first step at the start (where it latches)."""
    import warnings

    c = make()
    c.compiled_step = compiled
    c.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # reach and feedthrough warnings of these stacks
        c(0.0, _q0(robot), np.zeros(robot.nv), np.zeros(robot.k))
    return c


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    scale = max(1.0, float(np.nanmax(np.abs(b))) if b.size and np.isfinite(b).any() else 1.0)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=what)
    np.testing.assert_allclose(np.nan_to_num(a), np.nan_to_num(b), rtol=0,
                               atol=1e-12 * scale, err_msg=what)


@pytest.mark.parametrize("robot_name", ["paper", "panda3", "panda6"])
@pytest.mark.parametrize("law", ["PIVS", "PFVS", "RLVS", "PIVS measured", "no VS",
                                 "rigid arm"])
def test_the_compiled_step_equals_the_python_step(robot_name, law, request, rng):
    robot = request.getfixturevalue(robot_name)
    make = _stacks(robot)[law]
    fast, slow = _started(make, robot, True), _started(make, robot, False)
    assert fast._compiled is not None, "the default stacks are compiled"
    assert slow._compiled is None
    q0 = _q0(robot)
    for _ in range(5):  # seeded states about the start: deflected, moving, accelerating
        q = q0 + np.r_[rng.normal(0, 1e-3, robot.k), rng.normal(0, 0.05, robot.n)]
        v = rng.normal(0, 0.1, robot.nv)
        a = rng.normal(0, 0.5, robot.k)
        out_f, out_s = fast.step(0.1, q, v, a), slow.step(0.1, q, v, a)
        _close(out_f.tau, out_s.tau, "tau")
        assert list(out_f.log) == list(out_s.log), "the same signals, in the same order"
        for key in out_s.log:
            _close(out_f.log[key], out_s.log[key], key)


def test_a_compiled_run_is_the_python_run(panda6):
    """6 s of the README's Panda run: the same signals (keys, shapes, no row missing),
    the state equal to round-off grown over 6000 steps."""
    import warnings

    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0, 0, 0, 0])
    runs = []
    for compiled in (True, False):
        c = fc.PIVS(panda6, directions="xyz")
        c.compiled_step = compiled
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs.append(fc.simulate(panda6, c, duration=6.0, q0=_q0(panda6),
                                    external_force=push,
                                    plant=PinocchioPlant(panda6, 1e-3)))
        assert (c._compiled is not None) == compiled
    fast, slow = runs
    assert fast.status == slow.status == "completed"
    assert list(fast.signals) == list(slow.signals)
    for key, series in slow.signals.items():
        assert fast.signals[key].shape == series.shape, key
        np.testing.assert_array_equal(np.isnan(fast.signals[key]), np.isnan(series), key)
    # the base deflection of this run is of order 1e-3 m; round-off of 1e-16 per step
    np.testing.assert_allclose(fast.base_deflection, slow.base_deflection, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.tau, slow.tau, rtol=0, atol=1e-8 * np.abs(slow.tau).max())


def test_each_run_compiles_what_it_latched(panda3):
    """reset() drops the compiled step; the next run holds its own start (a target
    latched at the first state), as the Python step does."""
    import warnings

    fast, slow = fc.PIVS(panda3, directions="xyz"), fc.PIVS(panda3, directions="xyz")
    slow.compiled_step = False
    q_a = panda3.equilibrium(PANDA_ARM)
    q_b = panda3.equilibrium([0.3, -0.2, 0.1, -2.0, 0.1, 1.7, 0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for q0 in (q_a, q_b):
            tr = [fc.simulate(panda3, c, duration=0.05, q0=q0) for c in (fast, slow)]
            np.testing.assert_allclose(tr[0].tau, tr[1].tau, rtol=0, atol=1e-9)
            assert fast._compiled is not None
    x_b = panda3.state(q_b).end_tip_position
    np.testing.assert_allclose(fast.end_tip._hold, x_b)


def test_task_rows_after_a_compiled_step(panda6, rng):
    fast = _started(_stacks(panda6)["PIVS"], panda6, True)
    slow = _started(_stacks(panda6)["PIVS"], panda6, False)
    q = _q0(panda6) + rng.normal(0, 0.01, panda6.nq)
    v = rng.normal(0, 0.1, panda6.nv)
    for c in (fast, slow):
        c.step(0.0, q, v, None)
    rows_f, rows_s = fast.task_rows, slow.task_rows
    assert [t.name for t in rows_f] == [t.name for t in rows_s]
    for (tf, rf), (_, rs) in zip(rows_f.items(), rows_s.items(), strict=True):
        _close(rf.rows, rs.rows, tf.name)
        _close(rf.rhs, rs.rhs, tf.name)


def test_what_is_not_compiled_runs_in_python(panda3, paper):
    """A moving target, a desired-force profile, an orientation task, a controller of a
    user's own (compute overridden), compiled_step=False: the Python step, unnoticed."""
    import warnings

    x0 = panda3.state(_q0(panda3)).end_tip_position
    moving = fc.PIVS(panda3, QuinticSegment(x0, x0 + np.array([0.05, 0, 0]), 0.0, 1.0),
                     directions="xyz")

    class Mine(fc.PIVS):
        def compute(self, t, state):
            return super().compute(t, state)

    mine = Mine(panda3, directions="xyz")
    off = fc.PIVS(panda3, directions="xyz")
    off.compiled_step = False
    oriented = fc.PIVS(panda3, directions="xyz", orientation=True) \
        if "orientation" in fc.PIVS.__init__.__code__.co_varnames else None
    cases = [moving, mine, off] + ([oriented] if oriented is not None else [])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for c in cases:
            tr = fc.simulate(panda3, c, duration=0.01, q0=_q0(panda3))
            assert tr.status == "completed"
            assert c._compiled is None, c
        plain = fc.PIVS(panda3, directions="xyz")
        fc.simulate(panda3, plain, duration=0.01, q0=_q0(panda3))
        assert plain._compiled is not None  # the control case: the same stack, compiled


def test_a_desired_force_profile_is_not_compiled(paper):
    from flexctrl.tasks import ImposedForceTask

    task = ImposedForceTask(20.0, f_m_des=lambda t: [np.sin(t)], k=1)
    assert task.compiled_spec() is None
    assert ImposedForceTask(20.0, k=1).compiled_spec() is not None


def test_the_core_off_is_the_python_step(panda3, monkeypatch):
    monkeypatch.setattr(native, "load", lambda: None)
    c = fc.PIVS(panda3, directions="xyz")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fc.simulate(panda3, c, duration=0.01, q0=_q0(panda3))
    assert c._compiled is None


def test_a_packed_log_reads_as_its_signals():
    layout = LogLayout({"beta": 0, "qdd_ref": slice(1, 3)}, 3)
    log = PackedLog(layout, np.array([0.5, 1.0, 2.0]))
    assert dict(log).keys() == {"beta", "qdd_ref"}
    assert log["beta"] == 0.5 and isinstance(log["beta"], float)
    np.testing.assert_array_equal(log["qdd_ref"], [1.0, 2.0])
    assert {**log, "x": 1.0}["x"] == 1.0  # the simulator adds torque-limit signals this way


def test_the_plant_step_brings_the_acceleration_it_ends_at(panda6, rng):
    """The acceleration returned with the C++ step is the one computed afresh at its end
    (bit for bit: the same ABA on the same inputs), and a different torque or force is
    computed afresh."""
    plant = PinocchioPlant(panda6, 1e-3, native=True)
    other = PinocchioPlant(panda6, 1e-3, native=True)
    q = _q0(panda6)
    v = rng.normal(0, 0.1, panda6.nv)
    push = fc.Impulse(50.0, 0.0, 0.01, direction=[1.0, 0, 0, 0, 0, 0])
    tau = rng.normal(0, 1.0, panda6.n)
    plant.reset(q, v)
    plant.integrate(0.0, 1e-3, tau, push)
    other.reset(plant.q, plant.v)
    f = push(1e-3, -1)
    other._end = None
    np.testing.assert_array_equal(plant.acceleration(tau, f), other.acceleration(tau, f))
    assert plant._end is not None
    np.testing.assert_array_equal(plant.acceleration(tau + 1.0, f),
                                  other.acceleration(tau + 1.0, f))
    np.testing.assert_array_equal(plant.acceleration(tau, f + 1.0),
                                  other.acceleration(tau, f + 1.0))


def test_a_controller_pickles_and_copies_without_its_compiled_step(panda3, rng):
    """The compiled step holds C++ objects: a pickled or copied controller drops it and
    compiles again after its next step, giving the same torque."""
    import copy
    import pickle

    c = _started(_stacks(panda3)["PIVS"], panda3, True)
    assert c._compiled is not None
    q = _q0(panda3) + rng.normal(0, 0.01, panda3.nq)
    v = rng.normal(0, 0.1, panda3.nv)
    expected = c.step(0.0, q, v, None).tau
    for twin in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
        assert twin._compiled is None
        _close(twin.step(0.0, q, v, None).tau, expected, "tau, Python step")
        assert twin._compiled is not None
        _close(twin.step(0.0, q, v, None).tau, expected, "tau, compiled again")
