"""MuJoCo as the plant of free-floating robots (issue 17) against flexctrl's Pinocchio
plant: a MuJoCo free joint (qpos: position, quaternion w x y z; qvel: world-frame
linear, body-frame angular velocity) against Pinocchio's JointModelFreeFlyer
(quaternion x y z w; twist in the base frame), the coordinates and frames mapped by
MujocoPlant. Two engines built from the same description, compared."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.controllers import free_floating as ffc
from flexctrl.model import free_floating as ff
from flexctrl.studies import free_floating as demo

mujoco = pytest.importorskip("mujoco")
from flexctrl.sim.mujoco_plant import MujocoPlant  # noqa: E402


@pytest.fixture(scope="module", params=["satellite", "planar"])
def robot(request):
    return ff.satellite_panda() if request.param == "satellite" else ff.planar_benchmark()


def test_the_base_is_a_mujoco_free_joint(robot):
    """The base of MuJoCo's model is one free joint (7 qpos, 6 dofs), and a state
    set in flexctrl's coordinates reads back unchanged."""
    plant = MujocoPlant(robot, timestep=1e-3)
    assert mujoco.mjtJoint.mjJNT_FREE in list(plant.model.jnt_type)
    q = robot.configuration(np.full(robot.n, 0.3), base=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    v = np.linspace(-1.0, 1.0, robot.nv)
    plant.reset(q, v)
    np.testing.assert_allclose(plant.q, q, atol=1e-15)
    np.testing.assert_allclose(plant.v, v, atol=1e-15)


def test_accelerations_equal_pinocchios(robot, rng):
    """v_dot of both plants at 20 random states, torques and base forces (the base
    turned, so the frame mapping of velocity, acceleration and force is exercised):
    equal to 1e-9 relative (measured ~3e-14)."""
    mj, pp = MujocoPlant(robot, timestep=1e-3), fc.PinocchioPlant(robot, 1e-3)
    worst = 0.0
    for _ in range(20):
        q = robot.configuration(rng.uniform(-1, 1, robot.n), base=rng.uniform(-1, 1, 6))
        v = rng.uniform(-1, 1, robot.nv)
        tau, f = rng.uniform(-2, 2, robot.n), rng.uniform(-3, 3, 6)
        mj.reset(q, v)
        pp.reset(q, v)
        a_mj, a_pin = mj.acceleration(tau, f), pp.acceleration(tau, f)
        worst = max(worst, np.abs(a_mj - a_pin).max() / np.abs(a_pin).max())
    assert worst < 1e-9, worst


def test_free_tumble_agrees_over_5_s():
    """The satellite tumbling freely (0.2 rad/s, arm joints moving) for 5 s: MuJoCo's RK4
    and flexctrl's RK4 on SE(3), both at 1 ms, end with hands within 1e-8 m (measured
    ~1e-14)."""
    r = ff.satellite_panda()
    q0 = r.configuration(demo.READY)
    v0 = np.concatenate([[0.05, -0.02, 0.03, 0.2, -0.1, 0.15], np.linspace(-0.5, 0.5, 7)])
    ends = []
    for plant in (fc.PinocchioPlant(r, 1e-3), MujocoPlant(r, timestep=1e-3)):
        plant.reset(q0, v0)
        plant.integrate(0.0, 5.0, np.zeros(7), lambda t, side: np.zeros(6))
        ends.append(r.state(plant.q).end_tip_position)
    assert np.abs(ends[0] - ends[1]).max() < 1e-8


def test_a_5_s_maneuver_agrees():
    """The generalized-Jacobian controller moving the satellite's hand 0.37 m in 4 s
    (then held 1 s), simulated by each plant: the hands stay within 1e-8 m of each other
    (measured ~4e-16) and the base poses too."""
    r = ff.satellite_panda()
    q0 = r.configuration(demo.READY)
    runs = [fc.simulate(r, ffc.GeneralizedJacobianControl(r, (0.2, 0.1, 0.3), 4.0),
                        duration=5.0, control_period=1e-3, q0=q0, plant=plant)
            for plant in (fc.PinocchioPlant(r, 1e-3), MujocoPlant(r, timestep=1e-3))]
    assert all(t.status == "completed" for t in runs)
    x = [np.array([r.state(q).end_tip_position for q in t.q]) for t in runs]
    assert np.abs(x[0] - x[1]).max() < 1e-8
    assert np.abs(runs[0].q[:, :7] - runs[1].q[:, :7]).max() < 1e-8
