"""Many control periods in one C++ call (flexctrl/sim/compiled_loop.py, cpp/loop.cpp).

Specification:

* a run whose controller's step is compiled, on the Pinocchio plant's C++ step, is the
  run of the Python loop bit for bit: every array of the trajectory (state, torque,
  force, measured base acceleration, every logged signal) and its status. The C++ loop
  makes the same calls on the same numbers in the same order, so no tolerance is due;
* it runs the stretches between the force's breakpoints (the periods cut at a
  breakpoint, and the first step, stay in Python), with a measured or a predicted base
  acceleration, on a 1-coordinate and a 6-coordinate base;
* a run that ends early (a state out of bounds) ends at the same period with the same
  message, because the C++ loop stops before that period and the Python loop reports it;
* it steps aside where it does not apply (torque limits, a plant of another kind, a
  controller without a compiled step), with the same results.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.sim import compiled_loop
from flexctrl.sim.plant import PinocchioPlant

from .conftest import panda_6dof_mount, require_native_core

FIELDS = ("t", "q", "v", "tau", "f_ext", "base_acceleration", "base_deflection")


@pytest.fixture(scope="module", autouse=True)
def core():
    """The C++ core (skipped without it, unless FLEXCTRL_REQUIRE_NATIVE is set)."""
    return require_native_core()


@pytest.fixture
def calls(monkeypatch):
    """Counts the stretches run in C++ (and the periods in them)."""
    seen = []
    run = compiled_loop.CompiledPeriods.run

    def counted(self, stack, compiled, i, j, *args):
        done = run(self, stack, compiled, i, j, *args)
        seen.append((i, j, done[0]))
        return done

    monkeypatch.setattr(compiled_loop.CompiledPeriods, "run", counted)
    return seen


def _both(monkeypatch, robot, make_controller, **kwargs):
    """The same run with the C++ loop on and off (a fresh controller each)."""
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(compiled_loop, "ENABLED", enabled)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # reach / feedthrough warnings of the set-ups
            out.append(fc.simulate(robot, make_controller(), **kwargs))
    return out


def _assert_same(a: fc.Trajectory, b: fc.Trajectory) -> None:
    assert (a.status, a.message, a.stop_time) == (b.status, b.message, b.stop_time)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert list(a.signals) == list(b.signals)
    for key in a.signals:
        np.testing.assert_array_equal(a.signals[key], b.signals[key], err_msg=key)


class Sine(fc.TimeProfile):
    """0.5 sin(40 t) N: smooth, a pure function of time (it may be sampled ahead)."""

    size = 1

    def __call__(self, t: float, side: int = 1) -> np.ndarray:
        return np.array([0.5 * np.sin(40.0 * t)])

    def samples_exactly(self) -> bool:
        return True


@pytest.fixture(scope="module")
def paper():
    robot = fc.paper.paper_robot()
    q0 = fc.paper.scenarios.paper_initial_configuration(robot)
    return robot, q0, robot.state(q0).end_tip_position


@pytest.mark.parametrize("law", ["PFVS predicted", "PIVS measured", "hand posture"])
def test_a_paper_robot_run_is_the_python_loop_bit_for_bit(monkeypatch, calls, paper, law):
    robot, q0, x0 = paper
    make = {"PFVS predicted": lambda: fc.PFVS(robot, x0, (1.0, 0.0, 0.0)),
            "PIVS measured": lambda: fc.PIVS(robot, base_acceleration="measured"),
            "hand posture": lambda: fc.HandPosture(robot)}[law]
    # a push whose edges fall inside periods (0.3004 s, 0.3504 s): cut periods in Python;
    # and a smooth force, which differs at a period's start, middle and end
    push = fc.Impulse(3.0, 0.3004, 0.05) + Sine()
    a, b = _both(monkeypatch, robot, make, duration=1.0, q0=q0, external_force=push)
    _assert_same(a, b)
    assert a.status == "completed"
    # C++ ran three stretches (after the first step, between and after the edges) and
    # all but the first step and the two cut periods and the last instant
    assert [(i, j) for i, j, _ in calls] == [(1, 300), (301, 350), (351, 1000)]
    assert all(done == j - i for i, j, done in calls)


@pytest.fixture(scope="module")
def panda6():
    robot = panda_6dof_mount()
    return robot, robot.equilibrium([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])


def test_the_panda_6dof_benchmark_run_is_the_python_loop_bit_for_bit(monkeypatch, calls,
                                                                      panda6):
    """The run of benchmarks/bench_generic_stack.py (PIVS defaults, 50 N push along x)."""
    robot, q0 = panda6
    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0, 0, 0, 0])
    a, b = _both(monkeypatch, robot, lambda: fc.PIVS(robot, directions="xyz"),
                 duration=1.0, q0=q0, external_force=push)
    _assert_same(a, b)
    # the push's edges fall on control instants: no period is cut, so one stretch runs
    # every period but the first
    assert a.status == "completed" and calls == [(1, 1000, 999)]


def test_a_run_out_of_bounds_ends_at_the_same_period_with_the_same_message(
        monkeypatch, calls, paper):
    """A push that moves the base past a 0.1 mm bound: the C++ loop stops before the
    period that leaves the bounds, which the Python loop runs again and reports."""
    robot, q0, _ = paper
    bounds = fc.StateBounds(max_base_deflection=1e-4)
    a, b = _both(monkeypatch, robot, lambda: fc.HandPosture(robot), duration=1.0, q0=q0,
                 external_force=fc.Impulse(30.0, 0.2, 0.05), bounds=bounds)
    _assert_same(a, b)
    assert a.status == "diverged" and "base deflection" in a.message
    ((i, j, done),) = calls  # one stretch (the push's edges are control instants)
    assert 200 < i + done < j  # it stopped after the push began, before the end
    assert a.stop_time == pytest.approx(1e-3 * (i + done + 1))  # Python ran that period


def test_it_steps_aside_where_it_does_not_apply(monkeypatch, calls, paper):
    robot, q0, _ = paper
    push = fc.Impulse(3.0, 0.2, 0.05)

    class Plant(PinocchioPlant):
        """A plant subclass (it may integrate otherwise)."""

    cases = {"torque limits": {"torque_limits": 1e3},
             "plant subclass": {"plant": Plant(robot)},
             "Python plant": {"plant": PinocchioPlant(robot, native=False)}}
    for name, extra in cases.items():
        a, b = _both(monkeypatch, robot, lambda: fc.HandPosture(robot), duration=0.3, q0=q0,
                     external_force=push, **extra)
        _assert_same(a, b)
        assert calls == [], name
    monkeypatch.setattr(compiled_loop, "ENABLED", True)
    controller = fc.HandPosture(robot)
    controller.compiled_step = False  # its Python step: no compiled step to drive
    fc.simulate(robot, controller, duration=0.3, q0=q0, external_force=push)
    assert calls == []


def test_forces_and_steps_of_the_users_own_keep_the_python_loop(monkeypatch, calls, paper):
    """Where the C++ loop would not make the Python loop's calls, it is not used: a force
    that is a function of the user's (it may keep state, draw noise or fail at a time the
    run never reaches, so it is called time by time), a built-in profile whose __call__ a
    subclass changed, a step set on the controller instance, a compiled step of another
    class. Each run equals the Python loop's, and no stretch runs in C++."""
    robot, q0, _ = paper
    from flexctrl.controllers.fused import CompiledStep

    class Ramped(fc.Impulse):
        def __call__(self, t, side=1):
            return super().__call__(t, side) * (1.0 + 10.0 * max(t - self.start, 0.0))

    class Stepper(CompiledStep):
        def step(self, q, v, base_acceleration):
            out = super().step(q, v, base_acceleration)
            return fc.ControlOutput(out.tau + 1e-3, out.log)

    def own_step():
        c = fc.HandPosture(robot)
        step = c.step
        c.step = lambda t, q, v, a: fc.ControlOutput(step(t, q, v, a).tau + 1e-3, None)
        return c

    def own_compiled():
        c = fc.HandPosture(robot)
        compile_ = c.compile

        def compile():
            made = compile_()
            made.__class__ = Stepper
            return made

        c.compile = compile
        return c

    push = fc.Impulse(3.0, 0.1, 0.05)
    cases = {"user function": (lambda: fc.HandPosture(robot),
                               fc.FromFunction(lambda t: [0.5 * np.sin(40.0 * t)], 1)),
             "subclassed profile": (lambda: fc.HandPosture(robot), Ramped(3.0, 0.1, 0.05)),
             "step on the instance": (own_step, push),
             "compiled step subclass": (own_compiled, push)}
    for name, (make, force) in cases.items():
        a, b = _both(monkeypatch, robot, make, duration=0.3, q0=q0, external_force=force)
        _assert_same(a, b)
        assert calls == [], name
    # and the cases did differ from the plain run (the overrides took effect)
    monkeypatch.setattr(compiled_loop, "ENABLED", True)
    plain = fc.simulate(robot, fc.HandPosture(robot), duration=0.3, q0=q0, external_force=push)
    assert not np.array_equal(plain.tau, a.tau)


def test_long_stretches_run_in_chunks_of_max_periods(monkeypatch, calls, paper):
    """MAX_PERIODS bounds one C++ call (the force samples taken ahead, the result blocks):
    at 7, a 0.1 s run is 15 calls, and the same trajectory."""
    robot, q0, x0 = paper
    monkeypatch.setattr(compiled_loop, "MAX_PERIODS", 7)
    a, b = _both(monkeypatch, robot, lambda: fc.PFVS(robot, x0, (1.0, 0.0, 0.0)),
                 duration=0.1, q0=q0, external_force=fc.Impulse(3.0, 0.02, 0.05))
    _assert_same(a, b)
    assert calls[0] == (1, 8, 7) and calls[-1][1] == 100 and len(calls) == 15
    assert all(j - i <= 7 and done == j - i for i, j, done in calls)


def test_determinants_computed_in_python_are_those_of_the_python_loop(monkeypatch, calls):
    """On the Panda's x-y-z mount PIVS logs det_A of a 6 x 7 stack, which has no closed
    form: the compiled step returns its matrix and Python computes it for each row of a
    stretch (CompiledStep.finish) as its own step does."""
    robot = fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z"), base_mass=20.0, base_stiffness=5e4, base_damping=50.0,
        joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q0 = robot.equilibrium([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])
    made = []

    def make():
        made.append(fc.PIVS(robot, directions="xyz"))
        return made[-1]

    a, b = _both(monkeypatch, robot, make, duration=0.5, q0=q0,
                 external_force=fc.Impulse(50.0, 0.1, 0.05, direction=[1.0, 0, 0]))
    _assert_same(a, b)
    assert made[0]._compiled._python_dets, "det_A is Python's here"
    assert calls == [(1, 500, 499)] and np.isfinite(a.signals["det_A"]).all()


def test_the_cpp_loop_refuses_wrong_sizes(core, paper):
    robot, q0, _ = paper
    controller = fc.HandPosture(robot)
    fc.simulate(robot, controller, duration=0.002, q0=q0)
    stack = controller._compiled.native_stack
    plant = PinocchioPlant(robot)
    y = np.concatenate((q0, np.zeros(robot.nv)))
    f = np.zeros((3, 1))
    times = np.arange(4) * 1e-3  # three periods
    done = core.run_periods(stack, plant._core, times, y, np.zeros(1), f, f, f, y,
                            np.ones_like(y))[0]
    assert done == 3  # the sizes below differ from these in one argument each
    with pytest.raises((ValueError, RuntimeError), match="run_periods"):
        core.run_periods(stack, plant._core, times, y[:-1], np.zeros(1), f, f, f, y,
                         np.ones_like(y))
    with pytest.raises((ValueError, RuntimeError), match="run_periods"):
        core.run_periods(stack, plant._core, times[:-1], y, np.zeros(1), f, f, f, y,
                         np.ones_like(y))
    with pytest.raises((ValueError, RuntimeError), match="run_periods"):
        core.run_periods(stack, plant._core, times, y, np.zeros(2), f, f, f, y,
                         np.ones_like(y))


def test_a_robot_with_continuous_joints_runs_in_cpp_bit_for_bit(monkeypatch, calls, tmp_path):
    """The paper robot with joint 3 continuous ((cos, sin) in q): the plant's C++ step
    on the group and the compiled step (its posture's error along pin.difference)."""
    from .conftest import PAPER_URDF
    path = tmp_path / "continuous.urdf"
    path.write_text(PAPER_URDF.read_text().replace(
        '<joint name="joint3" type="revolute">', '<joint name="joint3" type="continuous">'))
    robot = fc.load_robot(path)
    assert not robot.is_euclidean
    q0 = robot.q_rest.copy()
    q0[1:3] = np.pi / 4  # joints 1 and 2; joint 3 at (cos, sin) of 0
    a, b = _both(monkeypatch, robot, lambda: fc.PIVS(robot), duration=0.5, q0=q0,
                 external_force=fc.Impulse(3.0, 0.1, 0.05))
    _assert_same(a, b)
    assert a.status == "completed" and calls == [(1, 500, 499)]
    np.testing.assert_allclose(np.hypot(a.q[:, 3], a.q[:, 4]), 1.0, atol=1e-12)


def test_ctrl_c_stops_a_long_cpp_stretch_and_other_threads_run(monkeypatch, calls, paper):
    """One C++ stretch of 300 000 periods (MAX_PERIODS raised for it; about 5-15 s here).
    The loop releases the GIL while it computes - a thread counting meanwhile must
    advance about every 10 ms - and takes it back every 200 periods for Python's signal
    handlers: Ctrl-C (here _thread.interrupt_main, the flag SIGINT sets), 0.2 s into the
    stretch, must end the run with KeyboardInterrupt from inside it (the stretch never
    returns) within 1.5 s, not at the stretch's end; 1.5 s leaves room for a loaded
    machine against the 5 ms a chunk of 200 periods takes."""
    import _thread
    import threading
    import time

    robot, q0, x0 = paper
    monkeypatch.setattr(compiled_loop, "MAX_PERIODS", 10**6)
    ticks: list[float] = []
    stop = threading.Event()
    fired: list[float] = []

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.01)

    def interrupt():
        time.sleep(0.2)
        fired.append(time.perf_counter())
        _thread.interrupt_main()

    entered = []
    run = compiled_loop.CompiledPeriods.run

    def entering(self, *args):
        entered.append(args[2:4])  # (i, j)
        threading.Thread(target=interrupt, daemon=True).start()
        return run(self, *args)

    monkeypatch.setattr(compiled_loop.CompiledPeriods, "run", entering)
    counter = threading.Thread(target=count, daemon=True)
    controller = fc.PFVS(robot, x0, (1.0, 0.0, 0.0))
    counter.start()
    with pytest.raises(KeyboardInterrupt):
        fc.simulate(robot, controller, duration=300.0, q0=q0)
    raised = time.perf_counter()
    stop.set()
    assert entered == [(1, 300000)] and calls == [], "interrupted inside the C++ stretch"
    assert fired and raised - fired[0] < 1.5
    # the counter ran while the C++ loop computed (ticks 0.01 s apart over 0.2 s and more)
    during = [t for t in ticks if fired[0] - 0.2 <= t <= fired[0]]
    assert len(during) >= 5
