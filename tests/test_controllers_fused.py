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

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl import native
from flexctrl.controllers.base import LogLayout, PackedLog
from flexctrl.sim.plant import PinocchioPlant
from flexctrl.tasks import QuinticSegment

from .conftest import require_native_core


@pytest.fixture(scope="module", autouse=True)
def core():
    """The C++ core (skipped without it, unless FLEXCTRL_REQUIRE_NATIVE is set)."""
    return require_native_core()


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


@pytest.fixture(scope="module")
def kinova6():
    """The Kinova Jaco2 of the arms sweep on its 6-DOF mount: three continuous joints,
    each (cos, sin) in q (nq = 15, nv = 12)."""
    from flexctrl.studies import arms_run
    robot = arms_run.build_robot({"arm": "kinova", "end_tip_frame": None,
                                  "mount": "6dof-light", "gravity": 9.81})
    assert not robot.is_euclidean
    return robot


def _q0(robot):
    if robot.n == 3:
        return fc.paper.paper_initial_configuration(robot)
    if not robot.is_euclidean:  # the Kinova, at the sweep's documented posture
        from flexctrl.studies import arms_run
        from flexctrl.studies.arms import ARMS
        return robot.equilibrium(arms_run.arm_configuration(robot, ARMS["kinova"].posture))
    return robot.equilibrium(PANDA_ARM)


def _moved(robot, q0, dv):
    """q0 moved by dv (nv,): along the joints' group where they are not Euclidean."""
    return q0 + dv if robot.is_euclidean else pin.integrate(robot.model, q0, dv)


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


#: closed-form determinants (a Gram matrix of two rows, a 3 x 3 triple product) are products
#: that cancel near a singularity: the two paths' products of the same rows differ by an ulp,
#: which the cancellation amplifies by the Gram matrix's condition number; 1e-9 allows
#: conditions up to 1e6, more than these states near the start reach. (Without a closed form
#: both paths compute them from the same rows with the same function: exactly equal.)
DETERMINANTS = {"det_A": 1e-9, "det_B": 1e-9}


def _close(a, b, what, rtol=1e-12):
    """Equal to ``rtol`` of the signal's own size (NaN where the other is NaN)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    finite = b[np.isfinite(b)]
    scale = float(np.abs(finite).max()) if finite.size else 0.0
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=what)
    np.testing.assert_allclose(np.nan_to_num(a), np.nan_to_num(b), rtol=0,
                               atol=rtol * scale, err_msg=what)


def _same_steps(fast, slow, robot, rng, n=5):
    """The two controllers' steps at ``n`` seeded states about the start."""
    q0 = _q0(robot)
    for _ in range(n):  # deflected, moving, accelerating
        q = _moved(robot, q0, np.r_[rng.normal(0, 1e-3, robot.k), rng.normal(0, 0.05, robot.n)])
        v = rng.normal(0, 0.1, robot.nv)
        a = rng.normal(0, 0.5, robot.k)
        out_f, out_s = fast.step(0.1, q, v, a), slow.step(0.1, q, v, a)
        _close(out_f.tau, out_s.tau, "tau")
        assert list(out_f.log) == list(out_s.log), "the same signals, in the same order"
        for key in out_s.log:
            _close(out_f.log[key], out_s.log[key], key, DETERMINANTS.get(key, 1e-12))


@pytest.mark.parametrize("robot_name", ["paper", "panda3", "panda6", "kinova6"])
@pytest.mark.parametrize("law", ["PIVS", "PFVS", "RLVS", "PIVS measured", "no VS",
                                 "rigid arm"])
def test_the_compiled_step_equals_the_python_step(robot_name, law, request, rng):
    robot = request.getfixturevalue(robot_name)
    make = _stacks(robot)[law]
    fast, slow = _started(make, robot, True), _started(make, robot, False)
    assert fast._compiled is not None, "the default stacks are compiled"
    assert slow._compiled is None
    _same_steps(fast, slow, robot, rng)


def _stacks_of_every_kind(robot):
    """Stacks beyond the defaults, with what each task kind takes: a full G_b, a desired
    base velocity, a given static load, a subset of axes with a singular G_b (no metric),
    tasks stacked in one level, a Singularity-Consistent level, two imposed-force tasks in
    one level (one G_b from a damping ratio), a path in 3-D."""
    k, n = robot.k, robot.n
    hand = lambda: fc.EndTipTask(None, K_p=4e4, K_v=300.0, directions="xyz")  # noqa: E731
    posture = lambda: fc.PostureTask(n, K_p=100.0, K_v=20.0)  # noqa: E731
    G = np.array([[30.0, 5.0, 0.0], [5.0, 20.0, 2.0], [0.0, 2.0, 25.0]])
    full = fc.ImposedForceTask(G, k=k, v_b_des=[0.01, 0.0, -0.02],
                               static_load=np.linspace(-5.0, 5.0, k))
    subset = fc.ImposedForceTask(np.diag([20.0, 0.0]), k=k, axes=[0, 2])
    both = [fc.ImposedForceTask(20.0, k=k, axes=[0]),
            fc.ImposedForceTask(None, k=k, axes=[1, 2], damping_ratio=1.0)]
    path = fc.PathFollowingTask(None, (1.0, 1.0, 0.0), K_p=4e4, K_v=300.0, plane="xyz")

    def vs(levels, end_tip, force, **kw):
        return lambda: fc.VSController(robot, levels(), end_tip=end_tip, imposed_force=force,
                                       name="mine", **kw)
    out = {}
    h = hand()
    out["full G_b, v_b_des, static load"] = vs(
        lambda: [fc.Level(h), fc.Level(full, fc.DampedLevel(0.3)), fc.Level(posture())],
        h, full, base_acceleration="predicted")
    h2 = hand()
    out["axes subset, singular G_b, measured"] = vs(
        lambda: [fc.Level(h2), fc.Level(subset, fc.DampedLevel(0.3)), fc.Level(posture())],
        h2, subset, base_acceleration="measured")
    h3, f3 = hand(), fc.ImposedForceTask(20.0, k=k)
    out["hand and VS in one level"] = vs(
        lambda: [fc.Level([h3, f3], fc.DampedLevel(0.3)), fc.Level(posture())], h3, f3,
        base_acceleration="predicted")
    h4, f4 = hand(), fc.ImposedForceTask(20.0, k=k)
    out["Singularity-Consistent level"] = vs(
        lambda: [fc.Level(h4), fc.Level(f4, fc.SingularityConsistentLevel(0.05)),
                 fc.Level(posture())], h4, f4, base_acceleration="predicted")
    h5 = hand()
    out["two VS tasks in one level"] = vs(
        lambda: [fc.Level(h5), fc.Level(both, fc.DampedLevel(0.3)), fc.Level(posture())],
        h5, both[1], base_acceleration="predicted")
    h6, f6 = hand(), fc.ImposedForceTask(20.0, k=k)
    out["a path in 3-D"] = vs(
        lambda: [fc.Level(path), fc.Level(f6, fc.DampedLevel(0.3)), fc.Level(posture())],
        h6, f6, base_acceleration="predicted")
    return out


@pytest.mark.parametrize("case", list(_stacks_of_every_kind(_panda(("x", "y", "z")))))
def test_every_task_parameter_compiles_to_the_python_step(case, panda3, rng):
    make = _stacks_of_every_kind(panda3)[case]
    fast, slow = _started(make, panda3, True), _started(make, panda3, False)
    assert fast._compiled is not None
    _same_steps(fast, slow, panda3, rng)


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
        # round-off grown over 6000 steps; level_scale (the fraction of a level met) is
        # ill-conditioned where a level's residual is near zero: 1e-6 of each signal's size,
        # and level_scale only while the base moves at above 1e-4 of its peak speed (after
        # that - from about 4 s, the hand yielding - the posture level's fraction is a
        # ratio of round-off: up to 3e-6 apart at 1e-5 of the peak speed, the states
        # agreeing to 1e-12)
        finite = np.isfinite(series)
        if key == "level_scale":
            speed = np.linalg.norm(slow.v[:, :panda6.k], axis=1)
            finite = finite & (speed > 1e-4 * speed.max())[:, None]
        if finite.any():
            np.testing.assert_allclose(fast.signals[key][finite], series[finite], rtol=0,
                                       atol=1e-6 * np.abs(series[finite]).max(), err_msg=key)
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
    other.reset(plant.q, plant.v)  # the same state, nothing cached
    f = push(1e-3, -1)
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


def test_a_subclass_runs_the_python_step(panda3, rng):
    """A subclass of a task, of the controller or of the solver has arithmetic of its own,
    which the compiled step does not reproduce: it runs the Python step."""
    from flexctrl.paper.baselines.switching import Hysteresis
    from flexctrl.paper.baselines.vs_momentum_switch import SwitchedImposedForce

    class Doubled(fc.EndTipTask):
        def rows(self, state):
            return 2.0 * super().rows(state)

    class Mine(fc.VSController):
        def _evaluate(self, state, t):
            return super()._evaluate(state, t)

    class HalfSolver(fc.HierarchicalSolver):
        def solve(self, tasks, *, native=True):
            return super().solve(tasks, native=native)

    class Logging(fc.PFVS):
        def extra_log(self, state, result):
            return {**super().extra_log(state, result), "mine": 1.0}

    k, n = panda3.k, panda3.n
    methods = (fc.ExactLevel(), fc.DampedLevel(0.3), fc.ExactLevel())

    def stack(hand, force, cls=fc.VSController, solver=None):
        levels = [fc.Level(hand), fc.Level(force, fc.DampedLevel(0.3)),
                  fc.Level(fc.PostureTask(n, K_p=100.0, K_v=20.0))]
        if solver is None:
            return cls(panda3, levels, end_tip=hand, imposed_force=force, name="mine",
                       base_acceleration="predicted")
        tasks = [lv.tasks for lv in levels]
        return cls(panda3, tasks, solver, end_tip=hand, imposed_force=force, name="mine",
                   base_acceleration="predicted")

    hand = lambda: fc.EndTipTask(None, K_p=4e4, K_v=300.0, directions="xyz")  # noqa: E731
    cases = {
        "task": lambda: stack(Doubled(None, K_p=4e4, K_v=300.0, directions="xyz"),
                              fc.ImposedForceTask(20.0, k=k)),
        "imposed-force task": lambda: stack(hand(), SwitchedImposedForce(
            fc.ImposedForceTask(20.0, k=k), Hysteresis(1e-3))),
        "controller": lambda: stack(hand(), fc.ImposedForceTask(20.0, k=k), cls=Mine),
        "solver": lambda: stack(hand(), fc.ImposedForceTask(20.0, k=k),
                                solver=HalfSolver(methods)),
        "extra_log": lambda: Logging(panda3),
    }
    for name, make in cases.items():
        c = _started(make, panda3, True)
        assert c._compiled is None, name
    control = _started(lambda: stack(hand(), fc.ImposedForceTask(20.0, k=k)), panda3, True)
    assert control._compiled is not None  # the same stack of the library's own classes


def test_the_cpp_step_refuses_to_run_unconfigured(core, panda3):
    """The C++ object on its own: a step before its logs are set is an error, not a crash."""
    kernel = panda3.workspace.kernel(panda3)
    stack = core.VSStack(kernel, True, [0], [1e-10], 1e-10)
    q, v = _q0(panda3), np.zeros(panda3.nv)
    with pytest.raises(ValueError, match="set_logs"):
        stack.step(q, v, np.zeros(panda3.k))
    with pytest.raises(ValueError, match="tasks"):
        stack.set_logs(-1, np.eye(3), np.zeros(3), -1, False, False, -1, False)
    stack.add_posture(0, q[panda3.k:], np.full(panda3.n, 100.0), np.full(panda3.n, 20.0))
    stack.set_logs(-1, np.eye(3), np.zeros(3), -1, False, False, -1, False)
    assert np.isfinite(stack.step(q, v, np.zeros(panda3.k))[:panda3.n]).all()


def test_the_cached_acceleration_is_dropped_when_the_state_moves(panda6, rng):
    """After reset, or a step in several pieces, the plant computes the acceleration afresh."""
    plant = PinocchioPlant(panda6, 1e-3, native=True)
    fresh = PinocchioPlant(panda6, 1e-3, native=True)
    q, v = _q0(panda6), rng.normal(0, 0.1, panda6.nv)
    tau, f = rng.normal(0, 1.0, panda6.n), np.zeros(panda6.k)
    push = fc.Impulse(1.0, 5.0, 0.1, direction=np.eye(panda6.k)[0])  # zero until 5 s
    plant.reset(q, v)
    plant.integrate(0.0, 1e-3, tau, push)
    assert plant._end is not None
    plant.reset(q, 2.0 * v)
    assert plant._end is None
    fresh.reset(q, 2.0 * v)
    np.testing.assert_array_equal(plant.acceleration(tau, f), fresh.acceleration(tau, f))
    plant.integrate(0.0, 3e-3, tau, push)  # three RK4 steps: no cached end
    assert plant._end is None
    a = plant.acceleration(tau, f)
    a += 1.0  # the caller's copy
    np.testing.assert_array_equal(plant.acceleration(tau, f) + 1.0, a)
