"""Free-floating robots (issue 17): the free-flyer base, its state quantities and the
Pinocchio plant, checked against momentum conservation.

The robots: the Panda on a 500 kg satellite (:func:`flexctrl.model.free_floating.satellite_panda`)
and the planar 4-link benchmark (``urdf/free_floating_planar_4link.urdf``). Nothing
external acts on them, so the system's linear and angular momentum must stay at their
initial values and, at zero momentum, the centre of mass must stay put: every run here
is checked against that, whatever moves the arm.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.analysis import planar_yaw
from flexctrl.errors import ModelError
from flexctrl.model import free_floating as ff
from flexctrl.model.mounting import mount_on_compliant_base

ARM_Q = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.8])  # rad, a generic Panda posture


@pytest.fixture(scope="module")
def satellite() -> fc.FlexibleBaseRobot:
    return ff.satellite_panda()


@pytest.fixture(scope="module")
def planar() -> fc.FlexibleBaseRobot:
    return ff.planar_benchmark()


class JointSines(fc.Controller):
    """Joint-space computed torque on the free-floating dynamics: each arm joint tracks
    ``q0 + a sin(2 pi f t + phase)`` (a ~0.3 rad, f ~0.1-0.4 Hz: joint speeds below
    1 rad/s), with the base's reaction predicted from the momentum (tau = H* qdd +
    H_bm^T a0 + c_m, H* = H_m - H_bm^T H_b^-1 H_bm). Any internal torque conserves
    momentum; this one keeps the motion smooth, so the check measures the plant."""

    def __init__(self, robot, q0, amplitude=0.3, seed=0):
        super().__init__(robot, base_acceleration="predicted")
        rng = np.random.default_rng(seed)
        self.q0 = np.asarray(q0, dtype=float)
        self.a = amplitude * rng.uniform(0.5, 1.0, robot.n)
        self.w = 2 * np.pi * rng.uniform(0.1, 0.4, robot.n)
        self.phase = rng.uniform(0, 2 * np.pi, robot.n)

    def compute(self, t, state):
        r = self.robot
        arg = self.w * t + self.phase
        q_d = self.q0 + self.a * (np.sin(arg) - np.sin(self.phase))
        qd_d = self.a * self.w * np.cos(arg)
        qdd_d = -self.a * self.w**2 * np.sin(arg)
        qdd = (qdd_d + 100.0 * (q_d - state.q[r.base_nq:])
               + 20.0 * (qd_d - state.arm_velocity))
        G = state.base_acceleration_gain  # -H_b^-1 H_bm
        tau = ((state.H_m + state.H_bm.T @ G) @ qdd
               + state.H_bm.T @ state.base_acceleration + state.c_m)
        return fc.ControlOutput(tau)


def momenta(robot, traj):
    """The system momentum (6,) at every sample of a run, world frame."""
    return np.array([ff.momentum(robot.state(q, v)) for q, v in zip(traj.q, traj.v, strict=True)])


def arm_momentum_scale(robot, traj):
    """The largest momentum the arm carries relative to the base during the run,
    max |H_bm q_dot| (N s, N m s): the scale a momentum error is relative to when
    the total is zero."""
    return max(np.abs(robot.state(q, v).H_bm @ v[robot.k:]).max()
               for q, v in zip(traj.q[::50], traj.v[::50], strict=True))


# ------------------------------------------------------------------ the model
def test_free_flyer_mount_is_a_spacecraft(satellite):
    """axes=('free',) gives one JointModelFreeFlyer (nq = 7, nv = 6), no gravity (the
    default for this kind of base), zero spring and damper, and the Panda's 7 joints."""
    r = satellite
    assert r.free_flyer and r.free_floating
    assert (r.k, r.n, r.base_nq, r.nq, r.nv) == (6, 7, 7, 14, 13)
    assert r.model.joints[r.base_joint_ids[0]].shortname() == "JointModelFreeFlyer"
    assert np.all(r.model.gravity.linear == 0.0)
    assert r.base_mass == pytest.approx(500.0 + 0.629769)  # panda_link0 rides on the base
    np.testing.assert_array_equal(r.q_rest[:7], [0, 0, 0, 0, 0, 0, 1])
    assert r.spec["axes"] == ["free"]
    again = fc.robot_from_spec(r.spec)  # saved runs rebuild the same robot
    assert again.free_floating and again.nq == 14


def test_free_axis_stands_alone():
    """The free-flyer axis has all six DOF: combined with another axis it is refused."""
    with pytest.raises(ModelError, match="stands alone"):
        mount_on_compliant_base("panda", axes=("x", "free"), base_mass=10.0,
                                base_stiffness=0.0)


def test_configuration_moves_the_base_along_the_group(satellite):
    """A base deflection is a twist in the base frame applied by pin.integrate, and the
    state's base_deflection reads it back (pin.difference)."""
    twist = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    q = satellite.configuration(ARM_Q, base=twist)
    assert abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-15
    np.testing.assert_allclose(satellite.state(q).base_deflection, twist, atol=1e-14)
    np.testing.assert_array_equal(q[7:], ARM_Q)


def test_planar_benchmark_masses(planar):
    """The URDF is the issue's benchmark: 300 kg base, four 5 kg links and a 1 kg end
    body, zero gravity, base at its centre of mass."""
    assert planar.free_floating and planar.n == 4
    assert planar.base_mass == pytest.approx(300.0)
    assert planar.arm_mass == pytest.approx(21.0)
    assert np.all(planar.model.gravity.linear == 0.0)
    base = planar.model.inertias[planar.base_joint_ids[0]]
    assert base.inertia[2, 2] == pytest.approx(12.5)
    np.testing.assert_array_equal(base.lever, 0.0)


# ------------------------------------------------------- state quantities
def test_generalized_jacobian_against_finite_differences(satellite, rng):
    """J* (6 x n, all rows) against central differences of the end-tip frame under the
    zero-momentum base motion V_b = G q_dot: 1e-8 (central differences at 1e-6 rad
    have a truncation error near 1e-11 here)."""
    r = satellite
    q = r.configuration(ARM_Q + rng.uniform(-0.2, 0.2, 7),
                        base=rng.uniform(-0.3, 0.3, 6))
    J = ff.generalized_jacobian(r.state(q), "full")
    eps = 1e-6
    fd = np.zeros((6, r.n))
    for i in range(r.n):
        v = ff.zero_momentum_velocity(r, q, np.eye(r.n)[i])
        plus = r.state(pin.integrate(r.model, q, eps * v))
        minus = r.state(pin.integrate(r.model, q, -eps * v))
        fd[:3, i] = (plus.end_tip_position - minus.end_tip_position) / (2 * eps)
        dR = plus.end_tip_rotation @ minus.end_tip_rotation.T
        fd[3:, i] = pin.log3(dR) / (2 * eps)
    err = np.abs(J - fd).max()
    assert err < 1e-8, err
    np.testing.assert_array_equal(J[:3], ff.generalized_jacobian(r.state(q)))


def test_zero_momentum_velocity_has_zero_momentum(satellite, rng):
    """The base twist G q_dot cancels the arm's momentum: centroidal momentum ~ 0."""
    r = satellite
    q = r.configuration(ARM_Q)
    v = ff.zero_momentum_velocity(r, q, rng.uniform(-1, 1, 7))
    state = r.state(q, v)
    assert np.abs(ff.momentum(state)).max() < 1e-12
    assert np.abs(ff.base_momentum(state)).max() < 1e-12


def test_momentum_is_the_base_row_seen_from_the_world(satellite, rng):
    """The centroidal momentum (world, about the CoM) and the base row of Eq. (1)
    (base frame, about the base origin) are one spatial momentum in two frames."""
    r = satellite
    q = r.configuration(ARM_Q, base=rng.uniform(-0.5, 0.5, 6))
    v = rng.uniform(-1, 1, r.nv)
    state = r.state(q, v)
    h = ff.momentum(state)
    pb = ff.base_momentum(state)
    oMb = pin.SE3(pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix(), q[:3])
    world = oMb.act(pin.Force(pb[:3], pb[3:]))  # about the world origin
    np.testing.assert_allclose(world.linear, h[:3], atol=1e-12)
    np.testing.assert_allclose(world.angular, ff.angular_momentum(state), atol=1e-12)


def test_reaction_null_space_leaves_the_attitude(satellite, rng):
    """Arm speeds in the angular reaction null space (4-D for the 7-DOF Panda) give a
    zero base angular velocity at zero momentum; the full one (1-D) a still base."""
    r = satellite
    state = r.state(r.configuration(ARM_Q))
    G = ff.base_motion_gain(state)
    N = ff.reaction_null_space(state)
    assert N.shape == (7, 4)
    assert np.abs(G[3:] @ N).max() < 1e-12
    assert np.abs(G[:3] @ N).max() > 1e-4  # the base translates: only its attitude is kept
    Nf = ff.reaction_null_space(state, "full")
    assert Nf.shape == (7, 1)
    assert np.abs(G @ Nf).max() < 1e-12


def test_dynamic_singularity_index(satellite):
    """The index is |det J*| for a square J* and sqrt(det J* J*^T) otherwise; it is
    not the fixed-base one (the base's motion shifts the singularities)."""
    state = satellite.state(satellite.configuration(ARM_Q))
    J = ff.generalized_jacobian(state)
    assert ff.dynamic_singularity_index(state) == pytest.approx(
        np.sqrt(np.linalg.det(J @ J.T)), rel=1e-12)
    assert ff.dynamic_singularity_index(state, joints=[0, 1, 3]) == pytest.approx(
        np.linalg.det(J[:, [0, 1, 3]]), rel=1e-12)
    fixed = np.linalg.det(state.end_tip_jacobian[:, [0, 1, 3]])
    assert abs(fixed - np.linalg.det(J[:, [0, 1, 3]])) > 1e-6 * abs(fixed)


def test_free_floating_functions_refuse_a_compliant_base():
    """The free-floating quantities need a free-flyer base: a clear error otherwise."""
    robot = fc.paper.paper_robot()
    with pytest.raises(ModelError, match="free-flyer"):
        ff.generalized_jacobian(robot.state(robot.q_rest))


# ------------------------------------------------------------ the plant
def test_momentum_and_centre_of_mass_conserved_over_10_s(satellite):
    """10 s of smooth joint motion on the satellite from zero momentum:
    the momentum stays zero to 1e-10 of the arm's own momentum (RK4 on the Lie group
    at 1 ms; measured ~1e-13), and the centre of mass stays put to 1e-10 m."""
    r = satellite
    q0 = r.configuration(ARM_Q)
    ctrl = JointSines(r, ARM_Q)
    v0 = ff.zero_momentum_velocity(r, q0, ctrl.a * ctrl.w * np.cos(ctrl.phase))
    traj = fc.simulate(r, ctrl, duration=10.0,
                       control_period=1e-3, q0=q0, v0=v0)
    assert traj.status == "completed"
    h = momenta(r, traj)
    scale = arm_momentum_scale(r, traj)
    assert scale > 1.0  # the arm really moved
    drift = np.abs(h - h[0]).max() / scale
    assert drift < 1e-10, drift
    com = np.array([ff.centre_of_mass(r.state(q)) for q in traj.q[::100]])
    assert np.abs(com - com[0]).max() < 1e-10
    assert np.abs(traj.q[:, :3] - traj.q[0, :3]).max() > 1e-3  # the base itself moved


def test_momentum_of_a_tumbling_satellite_is_conserved(satellite):
    """From a non-zero momentum (the base tumbling at ~0.1 rad/s and drifting) with the
    arm driven: linear and angular momentum (about the world origin) stay at their
    initial values to 1e-10 relative."""
    r = satellite
    q0 = r.configuration(ARM_Q)
    v0 = np.concatenate([[0.05, -0.02, 0.01, 0.1, -0.05, 0.08], np.zeros(7)])
    traj = fc.simulate(r, JointSines(r, ARM_Q, seed=3), duration=5.0,
                       control_period=1e-3, q0=q0, v0=v0)
    assert traj.status == "completed"
    P = np.array([ff.momentum(r.state(q, v))[:3] for q, v in zip(traj.q, traj.v, strict=True)])
    L = np.array([ff.angular_momentum(r.state(q, v)) for q, v in zip(traj.q, traj.v,
                                                                      strict=True)])
    assert np.abs(P - P[0]).max() / np.linalg.norm(P[0]) < 1e-10
    assert np.abs(L - L[0]).max() / np.linalg.norm(L[0]) < 1e-10
    # the base quaternion stays a unit quaternion (pin.integrate, not q + v dt)
    assert np.abs(np.linalg.norm(traj.q[:, 3:7], axis=1) - 1.0).max() < 1e-12


def test_lie_group_rk4_keeps_fourth_order(satellite):
    """The plant's step on SE(3) (RKMK4) converges at fourth order: halving the step
    divides the error of a 0.5 s free tumble by ~16 (without the dexp^-1 correction
    it would be ~4)."""
    r = satellite
    q0 = r.configuration(ARM_Q)
    v0 = np.concatenate([[0.2, 0.1, -0.1, 1.0, -0.7, 0.9], np.linspace(-1, 1, 7)])

    def end(step):
        plant = fc.PinocchioPlant(r, step)
        plant.reset(q0, v0)
        plant.integrate(0.0, 0.5, np.zeros(7), lambda t, side: np.zeros(6))
        return plant.q

    ref = end(1e-4)
    e1 = np.linalg.norm(pin.difference(r.model, ref, end(4e-3)))
    e2 = np.linalg.norm(pin.difference(r.model, ref, end(2e-3)))
    assert 12.0 < e1 / e2 < 20.0, e1 / e2


def test_free_flyer_spring_is_conservative():
    """A 6 x 6 spring on a free-flyer base acts on the base twist d from its rest pose
    (pin.difference) as the gradient of 1/2 d^T K d: near rest it pulls back as K d, and
    a free oscillation from a large deflection (0.3 rad, 5 cm) keeps kinetic + spring
    energy to 1e-6 relative over 1 s (RK4 on SE(3) at 0.5 ms)."""
    r = ff.free_floating_robot(
        "panda", base_mass=20.0, base_inertia=[0.5, 0.5, 0.5],
        base_stiffness=[5e4] * 3 + [5e3] * 3, joint_damping=0.0,
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    assert r.free_flyer and not r.free_floating
    plant = fc.PinocchioPlant(r, 5e-4)
    d = np.array([1e-6, 0, 0, 0, 0, 0])
    q = r.configuration(np.zeros(7), base=d)
    plant.reset(q, np.zeros(r.nv))
    vdot = plant.acceleration(np.zeros(7), np.zeros(6))
    np.testing.assert_allclose(r.state(q).H @ vdot, -np.concatenate([5e4 * d, np.zeros(7)]),
                               atol=1e-9)
    q = r.configuration(np.zeros(7), base=[0.05, -0.03, 0.02, 0.3, -0.2, 0.1])
    plant.reset(q, np.zeros(r.nv))
    e0 = r.state(q).total_energy
    plant.integrate(0.0, 1.0, np.zeros(7), lambda t, side: np.zeros(6))
    e1 = r.state(plant.q, plant.v).total_energy
    assert e0 > 10.0 and abs(e1 - e0) < 1e-6 * e0, (e0, e1)


# ------------------------------------------------------ the planar benchmark
def test_planar_yaw_by_ode_quadrature_and_closed_form(planar):
    """The base yaw after joint 1 turns 0 -> 90 deg: the ODE (solve_ivp, DOP853 at
    rtol 1e-13), Gauss-Kronrod quadrature and the closed form agree to 1e-12 rad;
    the square loop's net yaw, by ODE and quadrature, too, and it is not zero (the
    holonomy of the non-integrable zero-momentum constraint)."""
    v = planar_yaw.planar_yaw_values(planar)
    assert abs(v["joint1_90"] - v["joint1_90_closed_form"]) < 1e-12
    assert abs(v["joint1_90_quad"] - v["joint1_90_closed_form"]) < 1e-12
    assert abs(v["square_loop"] - v["square_loop_quad"]) < 1e-12
    assert abs(v["square_loop"]) > 1e-3
    report = planar_yaw.planar_yaw_report(planar)
    assert f"{v['joint1_90']:.12g}" in report and f"{v['square_loop']:.12g}" in report


def test_planar_yaw_matches_the_dynamic_simulation(planar):
    """Joint 1 driven from 0 to 90 deg along a quintic in 2 s by computed torque, from
    zero momentum, in the full dynamic simulation (RK4, 1 ms): the base yaw at the end
    equals the closed form's to 1e-8 rad. Measured 2.9e-9 rad, first order in the
    control period (1.5e-9 at 0.5 ms): the torque held over a period moves joints 2-4
    by ~3e-6 rad, so the simulated joint path is not exactly the one-joint path."""
    r = planar
    T = 2.0

    class Quintic(fc.Controller):
        def compute(self, t, state):
            s = min(t / T, 1.0)
            q_d = np.array([np.pi / 2 * (10 * s**3 - 15 * s**4 + 6 * s**5), 0, 0, 0])
            qd_d = np.array([np.pi / 2 * (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0, 0, 0])
            qdd_d = np.array([np.pi / 2 * (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0, 0, 0])
            qa = state.q[r.base_nq:]
            qdd = qdd_d + 400 * (q_d - qa) + 40 * (qd_d - state.arm_velocity)
            G = ff.base_motion_gain(state)
            a0 = -np.linalg.solve(state.H_b, state.c_b)
            tau = (state.H_m + state.H_bm.T @ G) @ qdd + state.H_bm.T @ a0 + state.c_m
            return fc.ControlOutput(tau)

    traj = fc.simulate(r, Quintic(r, base_acceleration="predicted"), duration=T + 0.5,
                       control_period=1e-3, q0=r.configuration(np.zeros(4)))
    q = traj.q[-1]
    yaw = 2.0 * np.arctan2(q[5], q[6])  # a rotation about z: quaternion (0, 0, sin, cos)
    assert abs(q[7] - np.pi / 2) < 1e-6
    expected = planar_yaw.one_joint_yaw_closed_form(r, q[7])
    assert abs(yaw - expected) < 1e-8, yaw - expected


def test_state_kernel_serves_the_free_flyer(satellite, rng):
    """The C++ state kernel (where it is built) and Pinocchio's Python calls give the same
    state for a free-flyer configuration (q of 14 coordinates, v of 13): the state's
    arrays to 1e-12."""
    from flexctrl.model.state import RobotState

    r = satellite
    q = r.configuration(ARM_Q, base=rng.uniform(-0.5, 0.5, 6))
    v, a = rng.uniform(-1, 1, r.nv), rng.uniform(-1, 1, 6)
    with_kernel = r.state(q, v, a)
    saved = r.workspace._kernel
    try:
        r.workspace._kernel = None  # the Python path
        python = RobotState(r, q, v, a)
    finally:
        r.workspace._kernel = saved
    for name in ("H", "c", "end_tip_position", "end_tip_velocity", "end_tip_drift",
                 "end_tip_frame_jacobian", "end_tip_rotation", "end_tip_angular_drift",
                 "arm_com", "end_tip_bias_acceleration", "arm_bias_torque"):
        np.testing.assert_allclose(getattr(with_kernel, name), getattr(python, name),
                                   atol=1e-12, err_msg=name)


def test_predicted_base_acceleration_of_a_sprung_free_flyer_is_the_plants():
    """With a 6 x 6 spring on the free flyer, the state's predicted base acceleration
    (zero arm acceleration, no external force) is the plant's base v_dot for the torque
    that gives zero arm acceleration: the controllers' model and the plant agree."""
    r = ff.free_floating_robot("panda", base_mass=20.0, base_inertia=[0.5, 0.5, 0.5],
                               base_stiffness=[5e4] * 3 + [5e3] * 3, joint_damping=0.0,
                               locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q = r.configuration(ARM_Q, base=[0.05, -0.03, 0.02, 0.3, -0.2, 0.1])
    v = np.linspace(-0.5, 0.5, r.nv)
    state = r.state(q, v, "predicted")
    tau = state.H_bm.T @ state.base_acceleration + state.c_m  # Eq. (12) at qdd = 0
    plant = fc.PinocchioPlant(r)
    plant.reset(q, v)
    vdot = plant.acceleration(tau, np.zeros(6))
    np.testing.assert_allclose(vdot[6:], 0.0, atol=1e-9)
    np.testing.assert_allclose(vdot[:6], state.base_acceleration, rtol=1e-9, atol=1e-9)
