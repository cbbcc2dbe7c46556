"""flexctrl's C++ core (flexctrl/native.py, flexctrl/cpp/native.cpp): the plant's RK4 step
and the state kernel.

It must give the Python RK4's results (the same arithmetic around the same Pinocchio
ABA: only the matrix-vector products' summation order may differ, so 1e-12 relative
over a hundred steps), be built once and atomically, and step aside cleanly where it
cannot be built.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import flexctrl as fc
from flexctrl import native
from flexctrl.errors import InputError
from flexctrl.sim.plant import PinocchioPlant
from flexctrl.sim.profiles import Impulse


@pytest.fixture(scope="module")
def core():
    module = native.load()
    assert module is not None, f"the C++ core must build on the test machine: {native.failure()}"
    return module


@pytest.fixture(scope="module")
def built_library(core):
    """The path of the library this machine built."""
    return native.build()


@pytest.fixture
def fresh_native(monkeypatch, tmp_path):
    """native.py as in a new process, with an empty cache folder."""
    monkeypatch.setattr(native, "_loaded", None)
    monkeypatch.setattr(native, "_failure", None)
    monkeypatch.setenv("FLEXCTRL_CACHE", str(tmp_path / "cache"))
    return tmp_path


def _panda_6dof():
    return fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


@pytest.mark.parametrize("make_robot", [fc.paper.paper_robot, _panda_6dof],
                         ids=["paper", "panda-6dof"])
def test_the_cpp_step_equals_the_python_step(core, make_robot, rng):
    robot = make_robot()
    fast, slow = PinocchioPlant(robot, 1e-3, native=True), PinocchioPlant(robot, 1e-3, native=False)
    assert fast.native and not slow.native
    push = Impulse(3.0, 0.0203, 0.0305, direction=np.eye(robot.k)[0])
    for _ in range(3):
        q = robot.q_rest + rng.normal(0, 0.3, robot.nq)
        v = rng.normal(0, 0.5, robot.nv)
        tau = rng.normal(0, 1.0, robot.n)
        fast.reset(q, v)
        slow.reset(q, v)
        for i in range(100):  # 100 ms with a push edge inside a period (two pieces)
            for plant in (fast, slow):
                plant.integrate(i * 1e-3, (i + 1) * 1e-3, tau, push)
        scale = np.abs(slow.y).max()
        np.testing.assert_allclose(fast.y, slow.y, rtol=0, atol=1e-12 * scale)
        f = push(0.1, -1)
        a_fast, a_slow = fast.acceleration(tau, f), slow.acceleration(tau, f)
        np.testing.assert_allclose(a_fast, a_slow, rtol=0, atol=1e-12 * np.abs(a_slow).max())


def test_several_steps_per_piece_equal_the_python_step(core, rng):
    robot = fc.paper.paper_robot()
    fast = PinocchioPlant(robot, 2.5e-4, native=True)
    slow = PinocchioPlant(robot, 2.5e-4, native=False)
    q, v = robot.q_rest + rng.normal(0, 0.3, robot.nq), rng.normal(0, 0.5, robot.nv)
    for plant in (fast, slow):
        plant.reset(q, v)
        plant.integrate(0.0, 1e-3, np.ones(robot.n), Impulse(1.0, 0.0, 1.0))
    np.testing.assert_allclose(fast.y, slow.y, rtol=0, atol=1e-14)


def test_the_paper_runs_do_not_move(core):
    """Fig. 6 on both steps: base deflection equal to 1e-15 m (measured: 0 to 1e-17)."""
    from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration, study_push
    robot = fc.paper.paper_robot()
    study = VSStudy("PFVS", duration=2.0)
    runs = [fc.simulate(robot, study.build_controller(robot), duration=2.0,
                        q0=paper_initial_configuration(robot), external_force=study_push(3.0),
                        plant=PinocchioPlant(robot, 1e-3, native=flag)) for flag in (True, False)]
    assert runs[0].metadata["plant"]["step"] == "C++"
    assert runs[1].metadata["plant"]["step"] == "Python"
    np.testing.assert_allclose(runs[0].base_deflection, runs[1].base_deflection, rtol=0,
                               atol=1e-15)


def test_the_core_refuses_wrong_sizes(core):
    robot = fc.paper.paper_robot()
    plant = PinocchioPlant(robot, native=True)
    with pytest.raises(ValueError, match="wrong sizes"):
        plant._core.step(np.zeros(8), 1e-3, np.zeros(2), np.zeros(1), np.zeros(1), np.zeros(3))


def _fake_compiler(folder, body: str) -> str:
    path = folder / "fake-cxx"
    path.write_text("#!/bin/sh\n" + textwrap.dedent(body))
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return str(path)


def test_without_a_compiler_the_python_step_runs_and_says_why(fresh_native, monkeypatch):
    failing = _fake_compiler(fresh_native, "echo 'error: no compiler here' >&2\nexit 1\n")
    monkeypatch.setenv("CXX", failing)
    robot = fc.paper.paper_robot()
    with pytest.warns(native.NativeCoreWarning, match="no compiler here"):
        plant = PinocchioPlant(robot)
    assert not plant.native and plant.describe()["step"] == "Python"
    with pytest.raises(InputError, match=r"C\+\+ RK4 step is unavailable.*no compiler here"):
        PinocchioPlant(robot, native=True)
    # a failed build leaves nothing behind but the lock and the note of its failure
    assert sorted(p.name for p in (fresh_native / "cache" / "native").iterdir()) == [
        f".{native.MODULE_NAME}-{native.build_key()}.failed", ".lock"]


def test_flexctrl_native_0_turns_it_off(fresh_native, monkeypatch):
    monkeypatch.setenv("FLEXCTRL_NATIVE", "0")
    monkeypatch.setenv("CXX", "/nonexistent/compiler")  # would fail if it were tried
    assert native.load() is None
    assert not PinocchioPlant(fc.paper.paper_robot()).native


def test_two_processes_build_once(built_library, fresh_native, monkeypatch):
    """Two processes that need the core at once: one compiles (under the lock), the
    other waits and loads the same file; the fake compiler (which copies the library
    this machine built) counts its calls."""
    cache, count = fresh_native / "cache", fresh_native / "count"
    cxx = _fake_compiler(fresh_native, f"""\
        echo x >> {count}
        sleep 1
        while [ "$#" -gt 0 ]; do if [ "$1" = "-o" ]; then out=$2; fi; shift; done
        cp {built_library} "$out"
        """)
    env = {**os.environ, "FLEXCTRL_CACHE": str(cache), "CXX": cxx, "FLEXCTRL_NATIVE": "1"}
    code = "from flexctrl import native; assert native.load() is not None, native.failure()"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    assert count.read_text().count("x") == 1
    assert len(list((cache / "native").glob("flexctrl_native-*"))) == 1


STATE_FIELDS = ("H", "c", "end_tip_frame_jacobian", "end_tip_position", "end_tip_rotation",
                "end_tip_drift", "end_tip_angular_drift", "arm_com",
                "arm_com_jacobian", "potential_energy")


@pytest.mark.parametrize("make_robot", [fc.paper.paper_robot, _panda_6dof],
                         ids=["paper", "panda-6dof"])
def test_the_cpp_state_kernel_gives_the_python_states_numbers(core, make_robot, rng):
    """RobotState through the C++ kernel and through the Python calls of the same
    Pinocchio algorithms: every field equal bit for bit (the same library functions,
    the arm's centre of mass summed in the same order), except the end-tip velocity
    J v, whose sum numpy's BLAS orders differently (to 4e-16 m/s measured; 1e-14 of
    its scale allowed)."""
    fast, slow = make_robot(), make_robot()
    slow.workspace._kernel = None  # the Python path
    assert fast.workspace.kernel(fast) is not None
    for _ in range(20):
        q = fast.q_rest + rng.normal(0, 0.5, fast.nq)
        v = rng.normal(0, 1.0, fast.nv)
        a, b = fast.state(q, v), slow.state(q, v)
        assert a._packed is not None and b._packed is None
        for name in STATE_FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(a.joint_positions, b.joint_positions)
        np.testing.assert_allclose(a.end_tip_velocity, b.end_tip_velocity, rtol=0,
                                   atol=1e-14 * max(1.0, np.abs(b.end_tip_velocity).max()))


def test_a_kernel_state_is_its_own(core, rng):
    robot = fc.paper.paper_robot()
    s1 = robot.state(robot.q_rest + 0.2, np.ones(robot.nv))
    H1 = s1.H.copy()
    robot.state(robot.q_rest - 0.4, -np.ones(robot.nv))
    np.testing.assert_array_equal(s1.H, H1)
    with pytest.raises(ValueError):
        s1.q[0] = 1.0  # read-only, as the state's quantities depend on it


def test_a_cache_others_can_write_is_refused(fresh_native, monkeypatch):
    """The core is code flexctrl runs: a library in a folder another user could write
    to is not loaded (the Python path runs, and says why)."""
    shared = fresh_native / "cache" / "native"
    shared.mkdir(parents=True)
    shared.chmod(0o777)
    monkeypatch.setenv("CXX", "/nonexistent/compiler")
    with pytest.warns(native.NativeCoreWarning, match="not private to this user"):
        assert native.load() is None


def test_a_terminated_build_leaves_nothing_running_or_half_written(built_library,
                                                                    fresh_native):
    """SIGTERM to a process while its compiler (here a shell with a child of its own)
    runs: the compiler's whole process group is stopped; the temporary files it leaves
    are removed by the next build, which succeeds."""
    import signal
    import time

    cache, pids = fresh_native / "cache", fresh_native / "compiler.pids"
    slow = _fake_compiler(fresh_native, f"""\
        sleep 60 &
        echo $$ $! > {pids}
        wait
        """)
    env = {**os.environ, "FLEXCTRL_CACHE": str(cache), "CXX": slow, "FLEXCTRL_NATIVE": "1"}
    code = "from flexctrl import native; native.load()"
    parent = subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE)
    for _ in range(200):
        if pids.exists() and len(pids.read_text().split()) == 2:
            break
        time.sleep(0.05)
    compiler = [int(p) for p in pids.read_text().split()]
    parent.send_signal(signal.SIGTERM)
    parent.wait(timeout=20)
    alive = []
    for pid in compiler:
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            alive.append(pid)
            os.kill(pid, signal.SIGKILL)
    assert not alive, f"compiler processes {alive} outlived the build"
    folder = cache / "native"
    copy = _fake_compiler(fresh_native, f"""\
        while [ "$#" -gt 0 ]; do if [ "$1" = "-o" ]; then out=$2; fi; shift; done
        cp {built_library} "$out"
        """)
    env["CXX"] = copy
    subprocess.run([sys.executable, "-c", code + "; assert native.failure() is None"],
                   env=env, check=True, capture_output=True)
    assert not list(folder.glob(".*.tmp")) and not list(folder.glob(".build-*"))
    assert len(list(folder.glob("flexctrl_native-*"))) == 1


def test_a_failed_build_is_remembered_until_asked_again(fresh_native):
    """A compiler that fails runs once, not once per process; FLEXCTRL_NATIVE=rebuild
    tries again."""
    count = fresh_native / "count"
    failing = _fake_compiler(fresh_native, f"echo x >> {count}\necho 'error: nope' >&2\n"
                                           "exit 1\n")
    env = {**os.environ, "FLEXCTRL_CACHE": str(fresh_native / "cache"), "CXX": failing,
           "FLEXCTRL_NATIVE": "1"}
    code = ("import warnings; warnings.simplefilter('ignore'); from flexctrl import native; "
            "assert native.load() is None; print(native.failure())")
    outs = [subprocess.run([sys.executable, "-c", code], env=env, check=True,
                           capture_output=True, text=True).stdout for _ in range(2)]
    assert count.read_text().count("x") == 1
    assert "nope" in outs[1] and "an earlier build" in outs[1]
    subprocess.run([sys.executable, "-c", code], env={**env, "FLEXCTRL_NATIVE": "rebuild"},
                   check=True, capture_output=True)
    assert count.read_text().count("x") == 2


def _translation_base_robot():
    """A base joint with three coordinates (pin.JointModelTranslation): k = 3 from one
    joint, under a planar 3-link arm."""
    import pinocchio as pin
    m = pin.Model()
    b = m.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "base")
    m.appendBodyToJoint(b, pin.Inertia(2.0, np.zeros(3), 0.1 * np.eye(3)), pin.SE3.Identity())
    j = b
    for i in range(3):
        j = m.addJoint(j, pin.JointModelRZ(),
                       pin.SE3(np.eye(3), np.array([0.3 if i else 0.0, 0, 0])), f"j{i}")
        m.appendBodyToJoint(j, pin.Inertia(1.0, np.array([0.15, 0, 0]), 0.01 * np.eye(3)),
                            pin.SE3.Identity())
    m.addFrame(pin.Frame("tip", j, 0, pin.SE3(np.eye(3), np.array([0.3, 0, 0])),
                         pin.FrameType.OP_FRAME))
    return fc.FlexibleBaseRobot(m, base_joints=["base"], base_stiffness=[100.0] * 3,
                                end_tip_frame="tip", joint_damping=0.1)


@pytest.mark.parametrize("make_robot", [fc.paper.paper_robot, _panda_6dof, _translation_base_robot],
                         ids=["paper", "panda-6dof", "translation-joint"])
def test_the_kernels_bias_terms_and_predicted_path_equal_the_pythons(core, make_robot, rng):
    """With a measured base acceleration (random, not zero) the two bias terms, and with
    the predicted one every term, from the kernel equal the Python path's (bias sums
    ordered differently by Eigen and numpy: 1e-14 of their scale)."""
    fast, slow = make_robot(), make_robot()
    slow.workspace._kernel = None
    for _ in range(10):
        q = fast.q_rest + rng.normal(0, 0.4, fast.nq)
        v = rng.normal(0, 1.0, fast.nv)
        a = rng.normal(0, 2.0, fast.k)
        for acc in (a, "predicted"):
            x, y = fast.state(q, v, acc), slow.state(q, v, acc)
            predicted = isinstance(acc, str)
            for name in ("end_tip_bias_acceleration", "arm_bias_torque", "base_acceleration"):
                ref = getattr(y, name)
                np.testing.assert_allclose(getattr(x, name), ref, rtol=0,
                                           atol=1e-14 * max(1.0, np.abs(ref).max()),
                                           err_msg=f"{name}, predicted={predicted}")
            if predicted:
                np.testing.assert_array_equal(x.base_acceleration_gain, y.base_acceleration_gain)


def test_robots_controllers_and_plants_pickle_after_use(core):
    import copy
    import pickle

    from flexctrl.paper.scenarios import VSStudy
    robot = fc.paper.paper_robot()
    study = VSStudy("PFVS", duration=0.05)
    controller = study.build_controller(robot)
    fc.simulate(robot, controller, duration=0.05)
    plant = PinocchioPlant(robot)
    for thing in (robot, controller, plant):
        clone = pickle.loads(pickle.dumps(thing))
        copy.deepcopy(thing)
        assert type(clone) is type(thing)
    clone = pickle.loads(pickle.dumps(plant))
    assert clone.native
    clone.reset(robot.q_rest, np.ones(robot.nv))
    plant.reset(robot.q_rest, np.ones(robot.nv))
    for p in (plant, clone):
        p.integrate(0.0, 1e-3, np.ones(robot.n), Impulse(1.0, 0.0, 1.0))
    np.testing.assert_array_equal(clone.y, plant.y)
    q = robot.q_rest + 0.1
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(robot)).state(q).H, robot.state(q).H)


def test_the_python_path_passes_the_state_task_and_controller_tests():
    """The fallback (no C++ core) is the reference the kernel is compared with: the
    state, task and controller tests pass on it too (run with FLEXCTRL_NATIVE=0)."""
    tests = Path(__file__).resolve().parent
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
         str(tests / "test_state.py"), str(tests / "test_tasks.py"),
         str(tests / "test_controllers.py"), str(tests / "test_sim.py")],
        env={**os.environ, "FLEXCTRL_NATIVE": "0"}, capture_output=True, text=True,
        timeout=600, cwd=tests.parent)
    assert done.returncode == 0, done.stdout[-3000:]
