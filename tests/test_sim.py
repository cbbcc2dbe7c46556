"""The simulator: physics checked by conservation laws, the impulse, step halving,
the sampled control loop, divergence reports and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.paper.scenarios import paper_impulse, paper_initial_configuration

from .conftest import PAPER_URDF, random_state, xy_base_urdf_text


def _energy(robot, traj):
    return np.array([robot.state(q, v).total_energy for q, v in zip(traj.q, traj.v, strict=True)])


def test_energy_is_conserved_without_dampers_or_torque(lossless_robot, rng):
    # With D_b = D_m = 0 and tau = 0 the system is conservative (kinetic + spring).
    # RK4's energy error over 10 s at 1 ms is measured at ~7e-10 relative for these
    # speeds; 1e-8 is the bound and still 100x below what a wrong damping
    # term or a wrong mass matrix in the integrator would give.
    q0, v0 = random_state(lossless_robot, rng, speed=1.0)
    traj = fc.simulate(lossless_robot, None, duration=10.0, q0=q0, v0=v0)
    assert traj.completed
    E = _energy(lossless_robot, traj)
    assert np.abs(E - E[0]).max() / E[0] < 1e-8


def test_dampers_dissipate_energy(robot, rng):
    # The converse: with the Table 1 dampers the energy only goes down.
    q0, v0 = random_state(robot, rng, speed=1.0)
    traj = fc.simulate(robot, None, duration=2.0, q0=q0, v0=v0)
    E = _energy(robot, traj)
    assert E[-1] < 0.9 * E[0]
    assert np.all(np.diff(E) <= 1e-12 * E[0])


def test_base_momentum_is_conserved_without_spring(rng):
    # k_b = d_b = 0: x_b is a cyclic coordinate, so the x-momentum of the whole
    # system, H_b v_b + H_bm q_dot, is constant (to round-off: RK4 is exact for
    # conserved linear invariants). Joint damping is internal and may stay.
    free = fc.load_robot(PAPER_URDF, base_stiffness=0.0, base_damping=0.0)
    q0, v0 = random_state(free, rng, speed=1.0)
    traj = fc.simulate(free, None, duration=10.0, q0=q0, v0=v0)
    p = np.array([free.state(q, v).base_momentum[0] for q, v in zip(traj.q, traj.v, strict=True)])
    assert abs(p[0]) > 1e-2
    assert np.abs(p - p[0]).max() < 1e-12


@pytest.mark.parametrize(("start", "duration"), [(1.0, 0.05), (1.0003, 0.0504)])
def test_impulse_imparts_its_momentum_exactly(rng, start, duration):
    # Without spring and damper the base momentum jumps by exactly the impulse
    # integral (3 N x duration). RK4 steps that straddled an edge would smear it by
    # up to 3 N x 1 ms = 3e-3 N s; steps landing on the edges (also when they fall
    # inside a control period, the second case) leave only round-off.
    free = fc.load_robot(PAPER_URDF, base_stiffness=0.0, base_damping=0.0)
    push = fc.Impulse(3.0, start, duration)
    assert push.impulse[0] == pytest.approx(3.0 * duration, rel=1e-15)
    q0, v0 = random_state(free, rng, speed=0.5)
    traj = fc.simulate(free, None, duration=2.0, q0=q0, v0=v0, external_force=push)
    p = [free.state(traj.q[i], traj.v[i]).base_momentum[0] for i in (0, -1)]
    assert p[1] - p[0] == pytest.approx(3.0 * duration, abs=1e-12)
    assert np.isclose(traj.f_ext[:, 0].sum() * 1e-3, 0.15, atol=3e-3)


def test_paper_impulse_is_0_15_newton_seconds():
    push = paper_impulse()
    assert push.impulse[0] == pytest.approx(0.15, rel=1e-15)
    assert push.breakpoints == (1.0, 1.05)
    assert push(1.0)[0] == 3.0 and push(1.0, side=-1)[0] == 0.0
    assert push(1.05)[0] == 0.0 and push(1.05, side=-1)[0] == 3.0


@pytest.mark.parametrize("controlled", [False, True])
def test_halving_the_step_converges_at_fourth_order(robot, controlled):
    # The 5 s impulse response at integration steps h, h/2, h/4: RK4's error falls
    # 16-fold per halving, so successive differences must shrink by 16 (measured
    # 16.00); a first-order mistake (e.g. force evaluated on the wrong side of an
    # edge) would show a ratio near 2. The difference itself, the error of the 1 ms
    # run, is measured at 6e-11 m (6e-9 of the 10 mm peak); the bound is 1e-9 m.
    q0 = paper_initial_configuration(robot)
    ctrl = fc.JointPD(robot, q0[1:]) if controlled else None
    runs = [fc.simulate(robot, ctrl, duration=5.0, q0=q0, external_force=paper_impulse(),
                        integration_step=h) for h in (1e-3, 5e-4, 2.5e-4)]
    d1 = np.abs(runs[0].base_deflection - runs[1].base_deflection).max()
    d2 = np.abs(runs[1].base_deflection - runs[2].base_deflection).max()
    assert d1 < 1e-9
    assert 12.0 < d1 / d2 < 20.0


def test_two_dof_base_conserves_energy(tmp_path, rng):
    # Nothing in the simulator is specific to k = 1.
    path = tmp_path / "xy.urdf"
    path.write_text(xy_base_urdf_text())
    r = fc.load_robot(path, base_damping=0.0, joint_damping=0.0)
    q0, v0 = random_state(r, rng, speed=1.0)
    traj = fc.simulate(r, None, duration=10.0, q0=q0, v0=v0,
                       external_force=fc.Zero(2))
    assert traj.f_ext.shape == (len(traj), 2)
    E = _energy(r, traj)
    assert np.abs(E - E[0]).max() / E[0] < 1e-8


class _Recorder(fc.Controller):
    """Returns a torque that changes every call and records what it saw."""

    def __init__(self, robot):
        super().__init__(robot)
        self.seen = []

    def compute(self, t, state):
        self.seen.append((t, state.q.copy(), state.v.copy(), state.base_acceleration.copy()))
        return fc.ControlOutput(np.array([0.01 * np.sin(50 * t), -0.02, 0.0]),
                                {"t_seen": t, "tip": state.end_tip_position[:2]})


def test_controller_is_sampled_and_held(robot):
    q0 = paper_initial_configuration(robot)
    ctrl = _Recorder(robot)
    traj = fc.simulate(robot, ctrl, duration=0.2, q0=q0, external_force=paper_impulse(),
                       control_period=2e-3)
    times = np.array([s[0] for s in ctrl.seen])
    np.testing.assert_allclose(np.diff(times), 2e-3, atol=1e-15)
    np.testing.assert_allclose(traj.t, times)
    np.testing.assert_allclose(traj.signals["t_seen"], times)
    assert traj.signals["tip"].shape == (len(traj), 2)
    np.testing.assert_allclose(traj.tau[:, 0], 0.01 * np.sin(50 * times))


def test_measured_base_acceleration_is_the_previous_torques_result(robot):
    # At t_k the controller sees the base acceleration the plant has just before
    # t_k, under the torque of step k-1. Recompute it independently with numpy from
    # the state's H and c: H a = [f_ext; tau_{k-1}] - c - D v - K dx.
    q0 = paper_initial_configuration(robot)
    ctrl = _Recorder(robot)
    traj = fc.simulate(robot, ctrl, duration=1.2, q0=q0, external_force=paper_impulse())
    for i in (1, 500, 1001, 1030, 1100):
        s = robot.state(traj.q[i], traj.v[i])
        f_before = paper_impulse()(traj.t[i], side=-1)
        u = np.concatenate([f_before - robot.K_b @ s.base_deflection - robot.D_b @ s.base_velocity,
                            traj.tau[i - 1] - robot.D_m @ s.arm_velocity])
        a = np.linalg.solve(s.H, u - s.c)
        np.testing.assert_allclose(ctrl.seen[i][3], a[:1], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(traj.base_acceleration[i], a[:1], rtol=1e-10, atol=1e-12)


def test_plain_function_controller(robot):
    # A plain function is called at every control instant with (t, q, v, a) and its
    # return is the torque applied until the next instant: a constant torque on joint 1
    # from rest spins it up as the arm row of Eq. (1) says (H qdd = tau at rest, gravity
    # does no work in the plane), and the recorded tau is exactly what it returned.
    # A broken controller (a wrong sign, the wrong joint, tau not held) fails this.
    q0 = paper_initial_configuration(robot)
    calls = []

    def push_joint_1(t, q, v, a):
        calls.append(t)
        return np.array([0.01, 0.0, 0.0])

    traj = fc.simulate(robot, push_joint_1, duration=0.1, q0=q0)
    assert traj.completed and len(calls) == len(traj)
    np.testing.assert_allclose(calls, traj.t)
    np.testing.assert_array_equal(traj.tau, np.tile([0.01, 0.0, 0.0], (len(traj), 1)))
    # the motion is that of the constant torque: an adaptive integrator (scipy, 1e-12)
    # of the same equation of motion agrees to 1e-9 rad at the end (RK4 at 1 ms: 1e-12)
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    data = robot.model.createData()
    u = np.r_[0.0, 0.01, 0.0, 0.0]

    def f(t, y):
        q, v = y[:4], y[4:]
        load = u - robot.stiffness_matrix @ (q - robot.q_rest) - robot.damping_matrix @ v
        return np.r_[v, pin.aba(robot.model, data, q, v, load)]

    ref = solve_ivp(f, (0.0, 0.1), np.r_[q0, np.zeros(4)], rtol=1e-12, atol=1e-14).y[:, -1]
    np.testing.assert_allclose(np.r_[traj.q[-1], traj.v[-1]], ref, atol=1e-9)
    assert traj.v[-1, 1] > 0.0 and traj.q[-1, 1] - q0[1] > 1e-5  # joint 1 turns the right way


class _Unstable(fc.Controller):
    """Positive joint feedback: the arm runs away."""

    def compute(self, t, state):
        return fc.ControlOutput(50.0 * (state.q[1:] - np.deg2rad(45.0)) + 1e-3)


class _NaN(fc.Controller):
    def compute(self, t, state):
        return fc.ControlOutput(np.full(3, np.nan) if t >= 0.05 else np.zeros(3))


def test_a_run_that_blows_up_stops_and_says_why(robot):
    q0 = paper_initial_configuration(robot)
    traj = fc.simulate(robot, _Unstable(robot), duration=5.0, q0=q0,
                       bounds=fc.StateBounds(max_speed=100.0))
    assert traj.status == "diverged" and not traj.completed
    assert "speed of arm joint" in traj.message and "bound 100" in traj.message
    assert 0.0 < traj.stop_time < 5.0
    assert traj.t[-1] < traj.stop_time
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.v))
    with pytest.raises(fc.DivergedError, match="speed of arm joint"):
        fc.simulate(robot, _Unstable(robot), duration=5.0, q0=q0,
                    bounds=fc.StateBounds(max_speed=100.0), on_divergence="raise")


def test_a_non_finite_torque_is_reported(robot):
    traj = fc.simulate(robot, _NaN(robot), duration=1.0,
                       q0=paper_initial_configuration(robot))
    assert traj.status == "diverged"
    assert "non-finite torque" in traj.message
    # the controller returns NaN from t = 0.05 s on: the run stops at that step, not a
    # period later, and no NaN row reaches the arrays
    assert traj.stop_time == pytest.approx(0.05)
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.tau))


def test_base_deflection_bound(robot):
    q0 = paper_initial_configuration(robot)
    traj = fc.simulate(robot, None, duration=3.0, q0=q0, external_force=paper_impulse(30.0),
                       bounds=fc.StateBounds(max_base_deflection=0.05))
    assert traj.status == "diverged" and "base deflection of base_x" in traj.message


def test_trajectory_round_trips_through_npz(robot, tmp_path):
    q0 = paper_initial_configuration(robot)
    traj = fc.simulate(robot, _Recorder(robot), duration=0.05, q0=q0,
                       external_force=paper_impulse(), metadata={"note": "round trip"})
    path = traj.save(tmp_path / "run.npz")
    back = fc.Trajectory.load(path)
    for key in ("t", "q", "v", "tau", "f_ext", "base_acceleration", "base_deflection"):
        np.testing.assert_array_equal(back[key], traj[key])
    np.testing.assert_array_equal(back["tip"], traj.signals["tip"])
    assert back.metadata["note"] == "round trip"
    assert back.metadata["external_force"] == {"type": "Impulse", "magnitude": 3.0, "start": 1.0,
                                               "duration": 0.05, "direction": [1.0]}
    assert back.metadata["control_period"] == 1e-3
    assert back.status == "completed" and back.stop_time is None
    with pytest.raises(KeyError, match="neither"):
        back["nope"]
    with pytest.raises(fc.InputError, match="does not exist"):
        fc.Trajectory.load(tmp_path / "missing.npz")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"control_period": 0.0}, "control_period must be finite and > 0"),
        ({"control_period": -1e-3}, "control_period must be finite and > 0"),
        ({"duration": 0.0}, "duration must be finite and > 0"),
        ({"integration_step": np.nan}, "integration_step"),
        ({"q0": np.zeros(3)}, r"q \(configuration: 1 base \+ 3 arm coordinates\) must have "
                              r"shape \(4,\)"),
        ({"v0": [0.0, np.nan, 0.0, 0.0]}, "v0 .* must be finite"),
        ({"external_force": fc.Zero(2)}, "external_force has size 2, expected 1"),
        ({"on_divergence": "ignore"}, "on_divergence"),
    ],
)
def test_bad_simulation_input_is_a_clear_error(robot, kwargs, message):
    args = {"duration": 0.01, **kwargs}
    with pytest.raises(fc.InputError, match=message):
        fc.simulate(robot, None, **args)


def test_controller_with_wrong_torque_shape(robot):
    with pytest.raises(fc.InputError, match=r"torque of shape \(2,\), expected \(3,\)"):
        fc.simulate(robot, lambda t, q, v, a: np.zeros(2), duration=0.01)


def test_state_bounds_must_be_positive():
    with pytest.raises(fc.InputError, match="max_speed"):
        fc.StateBounds(max_speed=-1.0)


def test_continuous_joints_integrate_on_their_lie_group(tmp_path, rng):
    # Joint 3 made continuous: its configuration is (cos, sin) (nq = 5, nv = 4) and the
    # simulator steps through pin.integrate. The energy test must still hold, and the
    # configuration must stay on the unit circle.
    text = PAPER_URDF.read_text().replace(
        '<joint name="joint3" type="revolute">', '<joint name="joint3" type="continuous">')
    path = tmp_path / "continuous.urdf"
    path.write_text(text)
    r = fc.load_robot(path, base_damping=0.0, joint_damping=0.0)
    assert (r.nq, r.nv) == (5, 4) and not r.is_euclidean
    import pinocchio as pin

    q0 = pin.integrate(r.model, r.q_rest, np.array([0.01, 0.4, 0.5, 0.6]))
    v0 = rng.uniform(-1.0, 1.0, r.nv)
    traj = fc.simulate(r, None, duration=5.0, q0=q0, v0=v0)
    E = _energy(r, traj)
    assert np.abs(E - E[0]).max() / E[0] < 1e-8
    np.testing.assert_allclose(np.hypot(traj.q[:, 3], traj.q[:, 4]), 1.0, atol=1e-12)
