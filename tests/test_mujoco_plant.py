"""MuJoCo as the plant (flexctrl/sim/mujoco_plant.py) against flexctrl's Pinocchio plant.

The MuJoCo model is built from the robot's description (MuJoCo's own import of the
original URDF, the mount's parameters in ``robot.spec``, the URDF's ``<flexctrl>``
block); nothing Pinocchio computed enters it, so agreement here is agreement of two
engines. mujoco is in the dev extras: these tests run, they do not skip.

What is compared:

* the dynamics, ``MujocoPlant.acceleration`` against ``PinocchioPlant.acceleration``, at
  seeded random states, torques and forces: the paper robot, a ``load_robot`` variant of
  it (other springs, dampers, rest and gravity), the Panda on an x-y-z mount with gravity
  and on a 6-DOF mount;
* the paper's runs: Fig. 6 (PFVS) to 1e-8 m of base deflection, Figs. 4 and 5 (PIVS,
  RLVS) diverging at the same control instant;
* the force's hold over a step (a smooth force converges to first order, as documented);
* what the plant refuses, and that importing flexctrl does not import mujoco.
"""

from __future__ import annotations

import importlib
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration, study_push

from .conftest import PAPER_URDF, random_state, xy_base_urdf_text

try:
    import mujoco
except ImportError:  # pragma: no cover - mujoco is a dev dependency
    pytest.fail("tests/test_mujoco_plant.py needs mujoco, which is in the dev extras: "
                "pip install -e '.[dev]' (or 'flexctrl[mujoco]')", pytrace=False)

from flexctrl.sim.mujoco_plant import MujocoPlant, coordinate_map, mujoco_model
from flexctrl.sim.plant import PinocchioPlant

SIX = ("x", "y", "z", "rx", "ry", "rz")
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
PERIOD = 1e-3


def _panda(axes) -> fc.FlexibleBaseRobot:
    return fc.mount_on_compliant_base(
        "panda", axes=axes, base_mass=20.0,
        base_stiffness=[5e4 if a in "xyz" else 5e3 for a in axes],
        base_damping=[50.0 if a in "xyz" else 5.0 for a in axes],
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=FINGERS)


CASES = {
    "paper": fc.paper.paper_robot,
    # the paper's URDF through load_robot with every parameter overridden, gravity in
    # the arm's plane (so that it does work)
    "paper_urdf_overrides": lambda: fc.load_robot(
        PAPER_URDF, base_stiffness=300.0, base_damping=0.7, joint_damping=[0.1, 0.2, 0.3],
        base_rest=0.01, gravity=[0.0, -9.81, 0.0]),
    "panda_xyz": lambda: _panda(("x", "y", "z")),
    "panda_6dof": lambda: _panda(SIX),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request) -> fc.FlexibleBaseRobot:
    return CASES[request.param]()


@pytest.fixture(scope="module")
def paper() -> fc.FlexibleBaseRobot:
    return fc.paper.paper_robot()


def test_dynamics_equal_flexctrls(case):
    """``v_dot`` from MuJoCo (``mj_forward``'s qacc) equals Pinocchio's ABA solve of
    Eq. (1) at 8 seeded random states, torques and base forces, to 1e-9 relative.

    Why 1e-9: both solve H v_dot = rhs in double precision from exact closed forms, so
    they differ by round-off amplified by the condition number of H - up to 9e3 here
    (the Panda's light distal links against its 20 kg base), about 1e-12 at worst. We
    measured at most 1e-14. 1e-9 leaves that far behind while any modelling difference
    (a mass, a placement, an axis, a damper, a sign; the Panda's hand alone is 2 % of the
    arm's mass) shows at 1e-3 or more."""
    robot = case
    mj, ref = MujocoPlant(robot), PinocchioPlant(robot)
    rng = np.random.default_rng(20260612)
    worst, cond = 0.0, 0.0
    for _ in range(8):
        q, v = random_state(robot, rng)
        tau = rng.normal(0.0, 2.0, robot.n)
        f = rng.normal(0.0, 50.0, robot.k)
        mj.reset(q, v)
        ref.reset(q, v)
        a, expected = mj.acceleration(tau, f), ref.acceleration(tau, f)
        error = float(np.linalg.norm(a - expected) / np.linalg.norm(expected))
        assert error < 1e-9, f"{robot.name}: v_dot differs by {error:.2e} relative"
        worst = max(worst, error)
        cond = max(cond, float(np.linalg.cond(robot.state(q, v).H)))
        # the state is the one set, and acceleration() did not change it
        np.testing.assert_array_equal(mj.q, q)
        np.testing.assert_array_equal(mj.v, v)
    print(f"{robot.name}: worst relative v_dot difference {worst:.1e} (cond H <= {cond:.0e})")


def test_coordinates_are_matched_by_name(case):
    """MuJoCo's qpos / qvel are flexctrl's q / v joint by joint, and a model of another
    robot is refused by the check the plant runs at construction."""
    robot = case
    plant = MujocoPlant(robot)
    qpos_index, dof_index = coordinate_map(robot, plant.model)
    names = [plant.model.joint(plant.model.dof_jntid[d]).name.removeprefix("arm/")
             for d in dof_index]
    assert names == list(robot.model.names)[1:]
    assert plant.model.nq == plant.model.nv == robot.nv
    assert sorted(qpos_index) == list(range(robot.nq))
    other = fc.paper.paper_robot() if robot.n != 3 else _panda(("x", "y", "z"))
    with pytest.raises(InputError, match="MuJoCo's model has the joints"):
        coordinate_map(other, plant.model)


def test_nothing_but_the_robot_in_the_model(paper):
    """No contact, limit or other constraint, no geom, no actuator: qacc is exact."""
    plant = MujocoPlant(paper)
    model = plant.model
    assert model.ngeom == model.neq == model.nu == 0
    assert not model.jnt_limited.any()
    assert not model.dof_armature.any() and not model.dof_frictionloss.any()
    for bit in (mujoco.mjtDisableBit.mjDSBL_CONTACT, mujoco.mjtDisableBit.mjDSBL_LIMIT,
                mujoco.mjtDisableBit.mjDSBL_CONSTRAINT):
        assert model.opt.disableflags & int(bit)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    plant.acceleration(np.ones(3), np.ones(1))
    assert plant._probe.nefc == 0
    # the URDF's <dynamics damping>, as MuJoCo's importer read it, is the robot's D
    np.testing.assert_array_equal(model.dof_damping, [0.33, 0.05, 0.05, 0.05])
    np.testing.assert_array_equal(model.jnt_stiffness, [191.0, 0.0, 0.0, 0.0])


def test_state_is_read_only_and_untouched_by_acceleration(paper):
    plant = MujocoPlant(paper)
    q0 = paper.configuration([0.3, 1.2, -0.5])
    plant.reset(q0, np.zeros(paper.nv))
    q, v = plant.q, plant.v
    with pytest.raises(ValueError):
        q[0] = 1.0
    with pytest.raises(ValueError):
        v[0] = 1.0
    twin = MujocoPlant(paper)
    twin.reset(q0, np.zeros(paper.nv))
    force = fc.Impulse(2.0, 0.0, 0.5)
    tau = np.array([0.1, -0.2, 0.05])
    plant.acceleration(np.full(3, 9.0), np.array([-7.0]))  # must leave no trace
    plant.integrate(0.0, PERIOD, tau, force)
    twin.integrate(0.0, PERIOD, tau, force)
    np.testing.assert_array_equal(plant.q, twin.q)
    np.testing.assert_array_equal(plant.v, twin.v)
    # new arrays after an integration; the old ones keep the old state
    assert plant.q is not q and plant.v is not v
    np.testing.assert_array_equal(q, q0)
    assert not plant.q.flags.writeable and not plant.v.flags.writeable


def _paper_run(robot, name, plant, **kwargs):
    study = VSStudy(name)
    return fc.simulate(robot, study.build_controller(robot), duration=study.duration,
                       q0=paper_initial_configuration(robot),
                       external_force=study_push(3.0), control_period=PERIOD,
                       bounds=fc.StateBounds(max_base_deflection=study.max_base_deflection,
                                             max_speed=study.max_speed),
                       plant=plant, **kwargs)


@pytest.fixture(scope="module")
def fig6(paper):
    """The Fig. 6 run (PFVS, 6 s, 3 N for 50 ms at 1 s) on MuJoCo (RK4, 0.1 ms), on
    Pinocchio's RK4 at 0.1 ms and on the default Pinocchio run (1 ms RK4 step)."""
    return {"mujoco": _paper_run(paper, "PFVS", MujocoPlant(paper, timestep=1e-4)),
            "pinocchio_0.1ms": _paper_run(paper, "PFVS", "pinocchio", integration_step=1e-4),
            "pinocchio_default": _paper_run(paper, "PFVS", "pinocchio")}


def test_fig6_on_mujoco_matches_pinocchio(fig6):
    """Same step (0.1 ms), same RK4, same sampled loop: the base deflection agrees to
    1e-8 m over the whole 6 s run (we measured 7e-18 m; the deflection reaches 4.6 mm).
    The push's edges fall on control instants, so MuJoCo's force held over each step
    is exact here."""
    mj, ref = fig6["mujoco"], fig6["pinocchio_0.1ms"]
    assert mj.status == ref.status == "completed", (mj.message, ref.message)
    np.testing.assert_array_equal(mj.t, ref.t)
    assert np.abs(ref.base_deflection).max() > 4e-3  # the push really moves the base
    diff = float(np.abs(mj.base_deflection - ref.base_deflection).max())
    print(f"Fig. 6, MuJoCo vs Pinocchio at 0.1 ms: max |d deflection| {diff:.1e} m, "
          f"max |dq| {np.abs(mj.q - ref.q).max():.1e}")
    assert diff < 1e-8
    assert mj.metadata["plant"]["type"] == "MujocoPlant"
    assert mj.metadata["integration_step"] == 1e-4


def test_fig6_on_mujoco_against_the_default_run(fig6):
    """Against the default Pinocchio run (RK4 at the 1 ms control period) MuJoCo at 0.1 ms
    differs by 1.8e-12 m of base deflection (measured). That is the default run's own RK4
    truncation error: it equals, to 1 %, the default run's difference from Pinocchio at
    0.1 ms (whose error is 1e4 times smaller, RK4 being fourth order). Bound 1e-9 m:
    500x the measured value, and 1e-6 of the 4.6 mm peak; a plant that differs in its
    dynamics or in how it holds the push does not come near it (the push moved by one
    0.1 ms step changes the impulse by 0.2 %, about 1e-5 m of deflection)."""
    mj, fine, default = fig6["mujoco"], fig6["pinocchio_0.1ms"], fig6["pinocchio_default"]
    assert default.status == "completed"
    diff = float(np.abs(mj.base_deflection - default.base_deflection).max())
    truncation = float(np.abs(fine.base_deflection - default.base_deflection).max())
    print(f"Fig. 6, MuJoCo 0.1 ms vs default Pinocchio 1 ms: {diff:.2e} m (the default run's "
          f"RK4 error, estimated from Pinocchio 0.1 ms: {truncation:.2e} m)")
    assert diff < 1e-9
    assert diff == pytest.approx(truncation, rel=1e-2)


@pytest.mark.parametrize("name", ["PIVS", "RLVS"])
def test_figs_4_and_5_diverge_at_the_same_instant(paper, name):
    """PIVS (Fig. 4) and RLVS (Fig. 5) diverge on both plants, at the same control
    instant to within one control period (we measured the same instant, 1.582 s and
    1.068 s, with the same cause: a joint speed beyond 100 rad/s), on Pinocchio at the
    same 0.1 ms step and at the default 1 ms step."""
    mj = _paper_run(paper, name, MujocoPlant(paper))
    for ref in (_paper_run(paper, name, "pinocchio", integration_step=1e-4),
                _paper_run(paper, name, "pinocchio")):
        assert mj.status == ref.status == "diverged", (mj.message, ref.message)
        assert abs(mj.stop_time - ref.stop_time) <= PERIOD * (1 + 1e-9), (
            mj.stop_time, ref.stop_time)
        assert mj.message.split(" reached")[0] == ref.message.split(" reached")[0]
    print(f"{name}: diverged at {mj.stop_time} s on MuJoCo and Pinocchio ({mj.message})")


def test_a_smooth_force_is_held_over_each_step_first_order(paper):
    """MuJoCo holds qfrc_applied over a step, so a smooth force (3 sin(40 t) N here) is
    integrated to first order: halving the step halves the error (we measured 1.3e-5,
    6.6e-6, 3.3e-6 m at 0.2, 0.1, 0.05 ms against Pinocchio at 0.01 ms), as the plant's
    docstring says; a piecewise-constant force is exact (below)."""
    force = fc.FromFunction(lambda t: [3.0 * np.sin(40.0 * t)], 1)
    q0 = paper.configuration([0.3, 1.2, -0.5])
    ref = fc.simulate(paper, None, duration=0.2, q0=q0, external_force=force,
                      integration_step=1e-5)
    errors = []
    for h in (2e-4, 1e-4, 5e-5):
        run = fc.simulate(paper, None, duration=0.2, q0=q0, external_force=force,
                          plant=MujocoPlant(paper, timestep=h))
        errors.append(float(np.abs(run.base_deflection - ref.base_deflection).max()))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), (errors, ratios)
    push = fc.PiecewiseConstant([0.0, 0.05, 0.1234], [[2.0], [-1.0], [0.5]])
    exact = fc.simulate(paper, None, duration=0.2, q0=q0, external_force=push,
                        integration_step=1e-4)
    run = fc.simulate(paper, None, duration=0.2, q0=q0, external_force=push, plant="mujoco")
    assert np.abs(run.q - exact.q).max() < 1e-12


def test_simulate_builds_the_mujoco_plant_by_name(paper):
    traj = fc.simulate(paper, None, duration=0.01, plant="mujoco", integration_step=5e-4)
    assert traj.metadata["plant"]["type"] == "MujocoPlant"
    assert traj.metadata["plant"]["timestep"] == 5e-4
    assert traj.metadata["plant"]["mujoco"] == mujoco.__version__
    assert traj.metadata["integration_step"] == 5e-4
    assert fc.sim.MujocoPlant is MujocoPlant


def test_a_blown_up_state_ends_the_run_as_diverged(paper, tmp_path, monkeypatch):
    """A state MuJoCo finds bad (here a 2e10 rad/s start) is never silently reset to
    its reference configuration: the run stops as diverged after the first period. On a
    MuJoCo without the autoreset flag the plant turns a reset state into NaN (the
    branch is forced here)."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    v0 = np.array([0.0, 2e10, 0.0, 0.0])
    for watch in (False, True):
        plant = MujocoPlant(paper)
        plant._watch_resets = watch
        traj = fc.simulate(paper, None, duration=0.01, v0=v0, plant=plant)
        assert traj.status == "diverged" and traj.stop_time == PERIOD, traj.message
    plant.reset(paper.q_rest, v0)
    plant.integrate(0.0, PERIOD, np.zeros(3), fc.Zero(1))
    assert np.isnan(plant.q).all() and np.isnan(plant.v).all()


# ------------------------------------------------------------------ refusals


def test_non_diagonal_stiffness_is_refused():
    """MuJoCo's springs are per joint: a coupled K_b has no place in its model."""
    robot = fc.mount_on_compliant_base(
        "ur5", axes=("x", "y"), base_mass=8.0,
        base_stiffness=[[2e4, 1e3], [1e3, 3e4]], base_damping=[20.0, 30.0],
        end_tip_frame="tool0")
    with pytest.raises(InputError, match="non-diagonal base stiffness K_b"):
        MujocoPlant(robot)


def test_non_diagonal_joint_damping_is_refused():
    D = np.array([[0.1, 0.01, 0.0], [0.01, 0.1, 0.0], [0.0, 0.0, 0.1]])
    robot = fc.load_robot(PAPER_URDF, joint_damping=D)
    with pytest.raises(InputError, match="non-diagonal joint damping D_m"):
        MujocoPlant(robot)


def test_a_robot_without_a_spec_is_refused():
    """A mount of a Pinocchio model has no URDF to build MuJoCo's model from."""
    arm = pin.buildModelFromUrdf(str(fc.example_robot_urdf("ur5")[0]))
    robot = fc.mount_on_compliant_base(arm, axes=("x",), base_mass=8.0,
                                       base_stiffness=2e4, end_tip_frame="tool0")
    assert robot.spec is None
    with pytest.raises(InputError, match="the robot has no spec"):
        MujocoPlant(robot)
    with pytest.raises(InputError, match="the robot has no spec"):
        fc.simulate(robot, None, duration=0.01, plant="mujoco")


def test_an_unknown_robot_kind_is_refused():
    robot = fc.paper.paper_robot()
    robot.spec = {"kind": "sdf", "path": "robot.sdf"}
    with pytest.raises(InputError, match="cannot build a robot of kind 'sdf'"):
        MujocoPlant(robot)


def test_continuous_joints_are_refused(tmp_path):
    """A continuous joint is (cos, sin) in Pinocchio's q and one angle in MuJoCo's."""
    text = PAPER_URDF.read_text().replace(
        '<joint name="joint3" type="revolute">', '<joint name="joint3" type="continuous">')
    path = tmp_path / "continuous.urdf"
    path.write_text(text)
    robot = fc.load_robot(path)
    assert robot.nq == robot.nv + 1
    with pytest.raises(InputError, match="needs nq == nv"):
        MujocoPlant(robot)


def test_a_massless_moving_link_is_refused_with_mujocos_reason(tmp_path):
    """The two-axis paper base has a massless slider link between its joints: Pinocchio
    takes it, MuJoCo does not, and the plant says so."""
    path = tmp_path / "xy.urdf"
    path.write_text(xy_base_urdf_text())
    robot = fc.load_robot(path)
    with pytest.raises(InputError, match="mass and inertia of moving bodies"):
        MujocoPlant(robot)


def test_a_robot_changed_after_it_was_built_is_refused():
    robot = fc.paper.paper_robot()
    robot.D_m = 0.2 * np.eye(3)
    with pytest.raises(InputError, match=r"joint damping .* changed after it was built"):
        MujocoPlant(robot)


@pytest.mark.parametrize("kwargs, message", [
    ({"timestep": 0.0}, "timestep"),
    ({"integrator": "RK45"}, "integrator must be one of"),
])
def test_bad_plant_arguments(paper, kwargs, message):
    with pytest.raises(InputError, match=message):
        MujocoPlant(paper, **kwargs)


def test_missing_mujoco_names_the_extra(paper, monkeypatch):
    """Without the mujoco package: importing the plant says which extra to install, and
    ``simulate(..., plant="mujoco")`` turns that into an InputError."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now fails
    monkeypatch.delitem(sys.modules, "flexctrl.sim.mujoco_plant")
    with pytest.raises(ImportError, match=r"pip install 'flexctrl\[mujoco\]'"):
        importlib.import_module("flexctrl.sim.mujoco_plant")
    with pytest.raises(InputError, match=r"plant='mujoco' needs the mujoco package: pip "
                                         r"install 'flexctrl\[mujoco\]'"):
        fc.simulate(paper, None, duration=0.01, plant="mujoco")


def test_importing_flexctrl_does_not_import_mujoco():
    code = ("import sys, flexctrl, flexctrl.sim; "
            "assert 'mujoco' not in sys.modules, 'flexctrl imported mujoco'; "
            "flexctrl.sim.MujocoPlant; assert 'mujoco' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_model_builder_refuses_what_the_plant_refuses():
    robot = fc.paper.paper_robot()
    robot.spec = None
    with pytest.raises(InputError, match="no spec"):
        mujoco_model(robot)
