"""The signal schema (flexctrl.sim.signals): the docs' table (docs/simulation.md) is the
registry's, every signal a shipped controller, monitor or the simulator logs is in it with
the declared shape, and check_signals finds what does not fit."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import numpy as np
import pytest

import flexctrl as fc
from flexctrl import controllers
from flexctrl.controllers import Controller
from flexctrl.controllers import free_floating as ffc
from flexctrl.model import free_floating as ff
from flexctrl.paper.scenarios import moment_monitor, paper_impulse, paper_initial_configuration
from flexctrl.sim import signals
from flexctrl.sim.signals import SIGNALS, check_signals
from flexctrl.solvers import ExactLevel, HierarchicalSolver
from flexctrl.studies.perturb import Perturbed
from flexctrl.tasks import EndTipTask, PostureTask

#: the page that shows the registry's table (it was the README's "Signals" section)
SIGNALS_PAGE = Path(__file__).resolve().parent.parent / "docs" / "simulation.md"


def docs_signals_table() -> str:
    text = SIGNALS_PAGE.read_text()
    section = text.split("\n## Signals\n", 1)[1].split("\n## ", 1)[0]
    return "\n".join(line for line in section.splitlines() if line.startswith("|"))


def test_the_docs_table_is_the_registry():
    assert docs_signals_table() == signals.markdown_table()


def test_every_constant_names_its_registry_entry():
    constants = {value for name, value in vars(signals).items()
                 if name.isupper() and not name.startswith("_") and isinstance(value, str)}
    assert constants == set(SIGNALS)
    for name, spec in SIGNALS.items():
        assert spec.name == name
        assert all(isinstance(d, int) or d in signals.DIMENSIONS for d in spec.shape)
    for options in signals.READERS.values():
        assert all(name in SIGNALS for option in options for name in option)


# ------------------------------------------- what the shipped controllers log


@pytest.fixture(scope="module")
def paper():
    robot = fc.paper.paper_robot()
    q0 = paper_initial_configuration(robot)
    return robot, q0, robot.state(q0).end_tip_position


def _runs(robot, q0, x0):
    """(label, controller, simulate options) for a short run of every shipped
    controller class, in the variants that log different signals."""
    law = {"beta_max": 1e4, "g_b": 20.0}
    end_tip = EndTipTask(x0, K_p=4e4, K_v=300.0, directions="xy", name="end_tip")
    hand = controllers.VSController(
        robot, [end_tip, PostureTask(robot.n, K_p=100.0, K_v=20.0)],
        HierarchicalSolver((ExactLevel(), ExactLevel())), end_tip=end_tip,
        imposed_force=None, name="hand")
    phases = controllers.PhaseSequence(
        robot, [controllers.Phase("I", fc.PFVS.paper(robot, x0, g_b=20.0), 0.01),
                controllers.Phase("II", fc.RLVS.paper(robot, x0, **law))],
        monitors=[moment_monitor(20.0, fc.Zero(1))])
    return [
        ("PIVS (paper)", fc.PIVS.paper(robot, x0, **law), {}),
        ("RLVS (paper)", fc.RLVS.paper(robot, x0, **law), {}),
        ("PFVS (paper)", fc.PFVS.paper(robot, x0, g_b=20.0), {}),
        ("PIVS (hierarchical)", fc.PIVS(robot, x0), {}),
        ("PFVS (hierarchical)", fc.PFVS(robot, x0), {}),
        ("NullSpaceVS", fc.paper.NullSpaceVS(robot, x0), {}),
        ("RLMTracking", fc.paper.RLMTracking(robot, x0), {}),
        ("VSSwitchOff", fc.paper.VSSwitchOff(robot, x0, threshold=1e-4), {}),
        ("VSMomentumSwitch", fc.paper.VSMomentumSwitch(robot, x0, threshold=1e-4), {}),
        ("VSController (no VS)", hand, {}),
        ("PhaseSequence + moment_monitor", phases, {}),
        ("JointPD", controllers.JointPD(robot, q0[robot.k:]), {}),
        ("RigidArm", controllers.RigidArm(robot), {}),
        ("HandPosture", controllers.HandPosture(robot), {}),
        ("PIVS, torque limits", fc.PIVS.paper(robot, x0, **law), {"torque_limits": [0.01] * 3}),
        ("Perturbed PIVS", Perturbed(fc.PIVS.paper(robot, x0, **law), delay=1, k=robot.k), {}),
    ]


def _classes(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _classes(sub)


def test_every_controller_logs_only_schema_signals_of_the_declared_shape(paper):
    robot, q0, x0 = paper
    covered, logged = set(), set()
    for label, controller, options in _runs(robot, q0, x0):
        traj = fc.simulate(robot, controller, duration=0.03, q0=q0,
                           external_force=paper_impulse(), **options)
        assert traj.completed, (label, traj.message)
        report = check_signals(traj, dimensions={"m": 2})
        assert report.unknown == (), (label, report.unknown)
        assert set(report.known) == set(traj.signals), label
        logged.update(traj.signals)
        inner = controller.controller if isinstance(controller, Perturbed) else controller
        covered.add(type(inner))
        if isinstance(inner, controllers.PhaseSequence):
            covered.update(type(p.controller) for p in inner.phases)
        if label == "PhaseSequence + moment_monitor":
            check_signals(traj, require="gross_motion_figure")
        if label.startswith(("PIVS", "RLVS", "PFVS")) and "Perturbed" not in label:
            check_signals(traj, require="vs_figure")
            check_signals(traj, require="vs_metrics")
    # the free-floating controllers need a free-flyer robot: the planar benchmark
    planar = ff.planar_benchmark()
    start = planar.configuration([0.3, 0.6, 0.6, 0.6])
    for controller in (ffc.GeneralizedJacobianControl(planar, (-0.1, 0, 0), 1.0),
                       ffc.ReactionlessControl(planar, (-0.1, 0, 0), 1.0),
                       ffc.FixedBaseJacobianControl(planar, (-0.1, 0, 0), 1.0),
                       ffc.SingularityConsistentPathControl(planar, (-0.1, 0, 0), 1.0)):
        traj = fc.simulate(planar, controller, duration=0.03, q0=start)
        assert traj.completed, (type(controller).__name__, traj.message)
        report = check_signals(traj, dimensions={"m": 3})
        assert report.unknown == () and set(report.known) == set(traj.signals)
        logged.update(traj.signals)
        covered.add(type(controller))
    shipped = {cls for cls in _classes(Controller)
               if cls.__module__.startswith("flexctrl.") and not cls.__name__.startswith("_")
               and not inspect.isabstract(cls)}
    assert shipped <= covered, f"controllers without a run here: {shipped - covered}"
    # and the registry has no entry nothing writes (orientation_error: the next test)
    assert logged | {signals.ORIENTATION_ERROR} == set(SIGNALS)


def test_an_orientation_task_on_a_spatial_arm():
    path, packages = fc.example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    ur5 = fc.mount_on_compliant_base(path, axes=("x", "y"), base_mass=5.0,
                                     base_stiffness=[2000.0, 3000.0], base_damping=5.0,
                                     joint_damping=0.5, end_tip_frame="tool0",
                                     package_dirs=[packages])
    q0 = ur5.q_rest.copy()
    q0[2:] = [0.3, -1.0, 1.2, -0.5, 1.0, 0.2]
    runs = []
    for controller in (fc.PIVS(ur5, orientation=True), fc.PFVS(ur5)):
        traj = fc.simulate(ur5, controller, duration=0.02, q0=q0)
        runs.append(traj)
        report = check_signals(traj)
        assert report.unknown == () and set(report.known) == set(traj.signals)
        assert report.dimensions["k"] == 2 and report.dimensions["n"] == 6
        assert report.dimensions["m"] == 3 and report.dimensions["k_vs"] == 2
    assert report.dimensions["levels"] == 3  # PFVS: path, VS, posture
    assert signals.ORIENTATION_ERROR in runs[0].signals


# ------------------------------------------------------------ check_signals


def test_check_signals_reports_unknown_names_and_refuses_wrong_shapes(paper):
    robot, q0, x0 = paper
    traj = fc.simulate(robot, fc.PIVS.paper(robot, x0, beta_max=1e4), duration=0.01,
                       q0=q0)
    N = len(traj)
    traj.signals["my_signal"] = np.zeros((N, 4))
    report = check_signals(traj)
    assert report.unknown == ("my_signal",)
    assert report.dimensions == {"k": 1, "n": 3, "m": 2, "k_vs": 1}
    with pytest.raises(fc.InputError, match=r"'det_A' has per-sample shape \(2,\)"):
        check_signals({**traj.signals, signals.DET_A: np.zeros((N, 2))})
    with pytest.raises(fc.InputError, match=r"'qdd_ref' has per-sample shape \(4,\).*n = 3"):
        traj.signals[signals.QDD_REF] = np.zeros((N, 4))
        check_signals(traj)
    traj.signals[signals.QDD_REF] = np.zeros((N, 3))
    with pytest.raises(fc.InputError, match="'my_signal' has 3 rows"):
        check_signals({**traj.signals, "my_signal": np.zeros(3)})
    with pytest.raises(fc.InputError, match="m = 3"):
        check_signals(traj, dimensions={"m": 3})
    with pytest.raises(fc.InputError, match="required but missing"):
        check_signals(traj, require=[signals.DET_B])
    with pytest.raises(fc.InputError, match="gross_motion_metrics needs"):
        check_signals(traj, require="gross_motion_metrics")
    with pytest.raises(fc.InputError, match="unknown reader"):
        check_signals(traj, require="no_such_reader")
    # a trajectory of another engine: the names are all the metrics and figure read
    other = {signals.END_TIP_ERROR: np.zeros((N, 2)), signals.DET_A: np.zeros(N),
             signals.BETA: np.zeros(N)}
    assert check_signals(other, require="vs_figure").known == tuple(sorted(other))


def test_the_table_lists_every_signal_once():
    rows = docs_signals_table().splitlines()[2:]
    names = [re.match(r"\| `(\w+)` \|", row).group(1) for row in rows]
    assert names == list(SIGNALS)
    assert all(row.count("|") == 7 for row in rows)  # no cell holds a "|"


def test_metrics_and_figures_take_a_run_of_another_loop():
    """A closed loop written here on raw MuJoCo (mj_step at 0.1 ms; the controller called
    every 1 ms on the state and on qacc, the base acceleration, read before the step),
    not through flexctrl.simulate, put into a Trajectory with the core arrays and the
    signals READERS lists: vs_metrics and vs_figure read it, and the metrics equal those
    of simulate(plant="mujoco") (the same loop, so to 1e-9 relative: only the order of
    floating-point operations differs)."""
    import matplotlib

    matplotlib.use("Agg")
    mujoco = pytest.importorskip("mujoco")
    from flexctrl.analysis import vs_metrics
    from flexctrl.paper.scenarios import VSStudy, study_push
    from flexctrl.sim import Trajectory
    from flexctrl.sim.mujoco_plant import coordinate_map, mujoco_model
    from flexctrl.sim.signals import READERS
    from flexctrl.views import figures as plots

    robot = fc.paper.paper_robot()
    study = VSStudy("PFVS", duration=2.0)
    push = study_push(3.0)
    q0 = paper_initial_configuration(robot)
    model = mujoco_model(robot, timestep=1e-4)
    data = mujoco.MjData(model)
    qi, vi = coordinate_map(robot, model)
    data.qpos[qi] = q0
    controller = study.build_controller(robot)
    n_samples, k = 2001, robot.k
    rows = {key: [] for key in ("t", "q", "v", "tau", "f", "a")}
    logs: dict[str, list] = {}
    tau = np.zeros(robot.n)
    for i in range(n_samples):
        t = 1e-3 * i
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[vi] = np.concatenate((push(t, -1), tau))
        mujoco.mj_forward(model, data)  # the accelerometer: qacc under the held torque
        q, v, a = data.qpos[qi].copy(), data.qvel[vi].copy(), data.qacc[vi][:k].copy()
        out = controller(t, q, v, a)
        tau = out.tau
        for key in READERS["vs_figure"][1]:  # end_tip_error, det_A, det_B
            logs.setdefault(key, []).append(out.log[key])
        for key, value in zip(("t", "q", "v", "tau", "f", "a"),
                              (t, q, v, tau, push(t, 1), a), strict=True):
            rows[key].append(value)
        if i == n_samples - 1:
            break
        for s in range(10):  # the push's edges (1 s, 1.05 s) fall on control instants
            data.qfrc_applied[vi] = np.concatenate((push(t + 1e-4 * s, 1), tau))
            mujoco.mj_step(model, data)
    q = np.array(rows["q"])
    foreign = Trajectory(
        t=np.array(rows["t"]), q=q, v=np.array(rows["v"]), tau=np.array(rows["tau"]),
        f_ext=np.array(rows["f"]), base_acceleration=np.array(rows["a"]),
        base_deflection=q[:, :k] - robot.base_rest,
        signals={key: np.array(values) for key, values in logs.items()},
        metadata={"duration": 2.0, "t0": 0.0})
    check_signals(foreign, require=READERS["vs_metrics"][0])
    ours = fc.simulate(robot, study.build_controller(robot), duration=2.0, q0=q0,
                       external_force=push, plant="mujoco")
    mine, theirs = vs_metrics(ours, "PFVS"), vs_metrics(foreign, "PFVS")
    for field in ("peak_deflection", "rms_error", "peak_torque"):
        np.testing.assert_allclose(getattr(theirs, field), getattr(mine, field), rtol=1e-9)
    fig = plots.vs_figure(foreign, "PFVS on a loop of its own")
    assert len(fig.axes) >= 4  # the four panels of Figs. 4-6
