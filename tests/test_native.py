"""flexctrl's C++ core (flexctrl/native.py loads flexctrl._cpp, built at install time from
flexctrl/cpp/*.cpp by CMakeLists.txt): the plant's RK4 step, the state kernel and the
hierarchical solver.

It must give the Python path's results (the same arithmetic around the same Pinocchio
calls: only the summation order of products may differ, so 1e-12 relative over a hundred
steps), and step aside cleanly - with a message saying why, never a crash - where it was not
built or was built against other versions of the libraries it links.
"""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl import native
from flexctrl.errors import InputError
from flexctrl.sim.plant import PinocchioPlant
from flexctrl.sim.profiles import Impulse

from .conftest import panda_6dof_mount


@pytest.fixture(scope="module")
def core():
    """The compiled core. An install without a compiler (or FLEXCTRL_NATIVE=0) has none:
    its tests are skipped there, unless FLEXCTRL_REQUIRE_NATIVE is set (CI sets it, so
    that there they fail instead)."""
    import os
    module = native.load()
    if module is None and not os.environ.get("FLEXCTRL_REQUIRE_NATIVE"):
        pytest.skip(f"the C++ core is unavailable: {native.failure() or 'FLEXCTRL_NATIVE=0'}")
    assert module is not None, f"the C++ core must be built on the test machine: {native.failure()}"
    return module


@pytest.fixture
def fresh_native(monkeypatch):
    """native.py as in a new process (nothing loaded, no failure remembered), the core
    not switched off."""
    monkeypatch.setenv("FLEXCTRL_NATIVE", "1")
    monkeypatch.setattr(native, "_loaded", None)
    monkeypatch.setattr(native, "_failure", None)


_panda_6dof = panda_6dof_mount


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


def _continuous_paper_robot(tmp_path) -> fc.FlexibleBaseRobot:
    """The paper robot with joint 3 continuous: (cos, sin) in q, so nq = 5, nv = 4."""
    from .conftest import PAPER_URDF
    path = tmp_path / "continuous.urdf"
    path.write_text(PAPER_URDF.read_text().replace(
        '<joint name="joint3" type="revolute">', '<joint name="joint3" type="continuous">'))
    return fc.load_robot(path)


def test_the_cpp_step_on_a_lie_group_equals_the_python_step(core, tmp_path, rng):
    """Continuous joints: RK4 in local coordinates, each stage's configuration advanced
    along pinocchio::integrate, in C++ as in PinocchioPlant._rk4_lie. The same calls in
    the same order (only KD y's summation order may differ), so 1e-12 relative over 100
    steps; and the configuration stays on the group (cos^2 + sin^2 = 1 to round-off)."""
    import pinocchio as pin
    robot = _continuous_paper_robot(tmp_path)
    assert not robot.is_euclidean
    fast, slow = PinocchioPlant(robot, 1e-3, native=True), PinocchioPlant(robot, 1e-3, native=False)
    assert fast.native and not slow.native
    push = Impulse(3.0, 0.0203, 0.0305)
    for _ in range(3):
        q = pin.integrate(robot.model, robot.q_rest, rng.normal(0, 0.5, robot.nv))
        v = rng.normal(0, 0.5, robot.nv)
        tau = rng.normal(0, 1.0, robot.n)
        fast.reset(q, v)
        slow.reset(q, v)
        for i in range(100):
            for plant in (fast, slow):
                plant.integrate(i * 1e-3, (i + 1) * 1e-3, tau, push)
        np.testing.assert_allclose(fast.y, slow.y, rtol=0, atol=1e-12 * np.abs(slow.y).max())
        assert abs(np.hypot(fast.q[3], fast.q[4]) - 1.0) < 1e-12
        f = push(0.1, -1)
        a_fast, a_slow = fast.acceleration(tau, f), slow.acceleration(tau, f)
        np.testing.assert_allclose(a_fast, a_slow, rtol=0, atol=1e-12 * np.abs(a_slow).max())


def test_a_free_flyer_keeps_the_python_step(core):
    """A free-flyer base's spring (on pin.difference) and its RKMK step are Python's."""
    from flexctrl.model import free_floating
    robot = free_floating.planar_benchmark()
    assert robot.free_flyer and not PinocchioPlant(robot).native
    with pytest.raises(InputError, match="free-flyer"):
        PinocchioPlant(robot, native=True)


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


def test_a_core_not_built_at_install_gives_the_python_path_and_says_why(fresh_native,
                                                                       monkeypatch):
    """An install without a compiler has no flexctrl._cpp_build: the Python step runs,
    one NativeCoreWarning says why and how to build it, native=True names the reason."""
    import sys
    monkeypatch.setitem(sys.modules, "flexctrl._cpp_build", None)  # import fails
    robot = fc.paper.paper_robot()
    with pytest.warns(native.NativeCoreWarning, match="not built when flexctrl was installed"):
        plant = PinocchioPlant(robot)
    assert not plant.native and plant.describe()["step"] == "Python"
    with pytest.raises(InputError, match=r"C\+\+ RK4 step is unavailable.*not built"):
        PinocchioPlant(robot, native=True)
    assert robot.workspace.kernel(robot) is None  # the state's Python path too


def test_a_core_built_against_another_pinocchio_is_refused_before_it_is_loaded(core,
                                                                                fresh_native,
                                                                                monkeypatch):
    """The extension links libpinocchio_default.so and libeigenpy.so, whose names carry no
    version: a core built against other versions is not imported (that could crash),
    and the message names the versions and how to rebuild."""
    import importlib
    import sys
    build = importlib.import_module("flexctrl._cpp_build")
    monkeypatch.setattr(build, "PINOCCHIO", "0.0.1")
    monkeypatch.delitem(sys.modules, "flexctrl._cpp", raising=False)
    with pytest.warns(native.NativeCoreWarning,
                      match=r"built against Pinocchio 0\.0\.1 \(installed: \d"):
        assert native.load() is None
    assert "flexctrl._cpp" not in sys.modules
    assert "pip install" in native.failure()


def test_the_version_check_compares_what_the_libraries_abi_depends_on():
    """Pinocchio, eigenpy and Boost exactly; NumPy by its major version (its C ABI holds
    within one)."""
    built = {"Pinocchio": "4.1.0", "eigenpy": "3.13.0", "NumPy": "2.4.6", "Boost": "1.90.0"}
    assert native.mismatch(built, {**built, "NumPy": "2.0.1"}) is None
    assert native.mismatch(built, {**built, "Boost": None}) is None
    assert "NumPy 2.4.6 (installed: 1.26.4)" in native.mismatch(built,
                                                                  {**built, "NumPy": "1.26.4"})
    why = native.mismatch(built, {**built, "eigenpy": "3.12.0", "Pinocchio": "4.1.1"})
    assert "Pinocchio 4.1.0 (installed: 4.1.1)" in why and "eigenpy 3.13.0" in why


def test_the_loaded_core_is_the_one_its_record_describes(core):
    """The module's own compiled-in versions equal the record the check reads."""
    built = native.built_versions()
    assert built is not None
    assert (core.PINOCCHIO_VERSION, core.EIGENPY_VERSION) == (built["Pinocchio"],
                                                              built["eigenpy"])
    assert native.mismatch(built, native.installed_versions()) is None


def test_flexctrl_native_0_turns_it_off(fresh_native, monkeypatch):
    """FLEXCTRL_NATIVE=0 chooses the Python path without a warning."""
    import warnings
    monkeypatch.setenv("FLEXCTRL_NATIVE", "0")
    with warnings.catch_warnings():
        warnings.simplefilter("error", native.NativeCoreWarning)
        assert native.load() is None and native.failure() is None
        assert not PinocchioPlant(fc.paper.paper_robot()).native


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
    the predicted one (computed by the kernel's compute_predicted) every term, equal the
    Python path's (sums ordered differently by Eigen and numpy, Eigen's Cholesky solve
    against LAPACK's: 1e-14 of their scale; measured up to 7e-15)."""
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
            if predicted:  # Eigen's Cholesky solve against LAPACK's dposv
                ref = y.base_acceleration_gain
                np.testing.assert_allclose(x.base_acceleration_gain, ref, rtol=0,
                                           atol=1e-14 * max(1.0, np.abs(ref).max()))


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


# ------------------------------------------------ the hierarchical solver in C++
def _python_twin(controller, robot):
    """The same controller on the Python path: the robot's states without the kernel,
    the solver without its C++ core."""
    robot.workspace._kernel = None
    object.__setattr__(controller.solver, "_native", False)
    return controller


def _default_controllers(robot):
    """The generic defaults: PFVS and PIVS with the hierarchical stack (posture level,
    damped VS level, predicted base acceleration)."""
    if robot.n == 3:  # the paper robot, holding its initial end-tip point
        from flexctrl.paper.scenarios import paper_initial_configuration
        q0 = paper_initial_configuration(robot)
        x0 = robot.state(q0).end_tip_position
        return q0, {"PFVS": fc.PFVS(robot, x0, (1.0, 0.0, 0.0)), "PIVS": fc.PIVS(robot, x0)}
    q0 = robot.equilibrium([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    return q0, {"PFVS": fc.PFVS(robot), "PIVS": fc.PIVS(robot, directions="xyz")}


@pytest.mark.parametrize("make_robot", [fc.paper.paper_robot, _panda_6dof],
                         ids=["paper", "panda-6dof"])
@pytest.mark.parametrize("name", ["PFVS", "PIVS"])
def test_the_compiled_default_stack_equals_the_python_stack_per_step(core, make_robot, name, rng):
    """One control step at seeded states, compiled (state kernel with the prediction,
    C++ hierarchical solver) and Python (the reference): torque, qdd_ref and every
    logged signal agree to 1e-12 of their scale. The two differ only in summation order
    and in the SVD's algorithm (Eigen's Jacobi against LAPACK's dgesdd), whose singular
    values agree to round-off; measured differences are below 1e-14 relative."""
    import warnings
    fast_robot, slow_robot = make_robot(), make_robot()
    q0, fast_all = _default_controllers(fast_robot)
    _, slow_all = _default_controllers(slow_robot)
    fast, slow = fast_all[name], _python_twin(slow_all[name], slow_robot)
    assert type(fast.solver).__name__ == "HierarchicalSolver" and fast.solver._core() is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reach warning of the 6-DOF mount
        for c in (fast, slow):  # latch targets and gains at the same first state
            c.reset()
            c(0.0, q0, np.zeros(fast_robot.nv), None)
    for i in range(40):
        q = q0 + np.r_[rng.normal(0, 1e-3, fast_robot.k), rng.normal(0, 0.3, fast_robot.n)]
        v = rng.normal(0, 0.5, fast_robot.nv)
        a, b = fast(1e-3 * i, q, v, None), slow(1e-3 * i, q, v, None)
        scale = max(1.0, np.abs(b.tau).max())
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-12 * scale)
        assert a.log.keys() == b.log.keys()
        for key, ref in b.log.items():
            ref = np.asarray(ref, dtype=float)
            np.testing.assert_allclose(np.asarray(a.log[key], dtype=float), ref, rtol=0,
                                       atol=1e-12 * max(1.0, np.abs(ref).max()), err_msg=key)


@pytest.mark.parametrize("make_robot", [fc.paper.paper_robot, _panda_6dof],
                         ids=["paper", "panda-6dof"])
def test_the_compiled_solver_stays_finite_and_equal_at_singularities(core, make_robot):
    """At a singular arm (stretched out: the end-tip rows lose rank) and with a level
    whose projected rows vanish, the C++ solver with the damped levels of the defaults
    gives what the Python solver gives: finite, the same ranks, indices and fractions met
    (1e-12 of the solution's scale; an undamped level there is ill-posed on both paths,
    its answer set by round-off, and is not compared)."""
    from flexctrl.solvers import DampedLevel, ExactLevel, HierarchicalSolver
    from flexctrl.tasks.task import TaskRows, identity_rows
    robot = make_robot()
    q = robot.q_rest.copy()  # every arm joint at 0: the stretched arm
    state = robot.state(q, np.ones(robot.nv), "predicted")
    n, k = robot.n, robot.k
    J = state.end_tip_jacobian
    zeros = np.zeros(robot.k)
    stacks = [
        [TaskRows("hand", J, np.zeros(3), np.ones(3)),
         TaskRows("vs", state.H_bm, state.c_b, zeros, None, np.eye(k)),
         TaskRows("posture", identity_rows(n), np.zeros(n), np.ones(n))],
        [TaskRows("hand", J, np.zeros(3), np.ones(3)),
         TaskRows("again", 2.0 * J, np.zeros(3), np.ones(3)),  # nothing left of it
         TaskRows("posture", identity_rows(n), np.zeros(n), np.ones(n))],
    ]
    for methods in [(ExactLevel(), DampedLevel(0.3), ExactLevel()),
                    (ExactLevel(), DampedLevel(1.0), ExactLevel())]:
        solver = HierarchicalSolver(methods)
        for rows in stacks:
            a, b = solver.solve(rows), solver.solve(rows, native=False)
            assert np.isfinite(a.qdd).all()
            scale = max(1.0, np.abs(b.qdd).max())
            np.testing.assert_allclose(a.qdd, b.qdd, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(a.measures, b.measures, rtol=0, atol=1e-12)
            np.testing.assert_allclose(a.scales, b.scales, rtol=0, atol=1e-12)


def test_the_compiled_solver_leaves_errors_to_the_python_path(core):
    """Sizes the C++ solver cannot take (here a level of another width) go to the Python
    path, whose InputError names the task; a Singularity-Consistent level with more rows
    than coordinates left too."""
    from flexctrl.solvers import ExactLevel, HierarchicalSolver, SingularityConsistentLevel
    from flexctrl.tasks.task import TaskRows
    solver = HierarchicalSolver((ExactLevel(), ExactLevel()))
    rows = [TaskRows("a", np.eye(2, 3), np.zeros(2), np.ones(2)),
            TaskRows("wide", np.eye(2, 4), np.zeros(2), np.ones(2))]
    with pytest.raises(InputError, match="'wide' has 4 columns"):
        solver.solve(rows)
    sc = HierarchicalSolver((ExactLevel(), SingularityConsistentLevel()))
    rows = [TaskRows("a", np.eye(2, 3), np.zeros(2), np.ones(2)),
            TaskRows("b", np.ones((2, 3)), np.zeros(2), np.ones(2))]
    with pytest.raises(InputError, match="at most as many rows"):
        sc.solve(rows)


def test_a_pickled_solver_makes_its_core_again(core):
    import pickle

    from flexctrl.solvers import DampedLevel, ExactLevel, HierarchicalSolver
    solver = HierarchicalSolver((ExactLevel(), DampedLevel(0.3)))
    assert solver._core() is not None
    clone = pickle.loads(pickle.dumps(solver))
    assert clone == solver and "_native" not in clone.__dict__
    assert clone._core() is not None
