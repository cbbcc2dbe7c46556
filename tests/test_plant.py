"""The plant interface and the sampled loop's rules (flexctrl/sim/plant.py).

The loop's four rules are checked on the interface: a :class:`Recorder` wraps any plant
and logs what the loop asks of it, and each rule is asserted on that log for flexctrl's
Pinocchio plant and for :class:`UnitMassPlant`, a plant written here whose motion has a
closed form (so the loop's output can be checked exactly, independently of RK4).
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper.scenarios import VSStudy, study_push
from flexctrl.sim.mujoco_plant import MujocoPlant
from flexctrl.sim.plant import PinocchioPlant, Plant
from flexctrl.sim.profiles import Impulse, PiecewiseConstant


class UnitMassPlant(Plant):
    """Every coordinate a free unit mass: :math:`\\dot v = [F_{ext}; \\tau]` (kg, N).

    With the torque held and a piecewise-constant force the motion over a piece is
    exact: :math:`q_1 = q_0 + v_0 h + a h^2 / 2`. The force is read once, at the
    piece's start from the right, which is exact for a force constant on the piece.
    """

    def __init__(self, robot: fc.FlexibleBaseRobot) -> None:
        self.robot = robot
        self.reset(robot.q_rest, np.zeros(robot.nv))

    def reset(self, q, v) -> None:
        self._q = np.array(q, dtype=float)
        self._v = np.array(v, dtype=float)
        self._q.flags.writeable = self._v.flags.writeable = False

    @property
    def q(self):
        return self._q

    @property
    def v(self):
        return self._v

    def acceleration(self, tau, f_ext):
        return np.concatenate((f_ext, tau))

    def integrate(self, t_start, t_end, tau, force) -> None:
        h = t_end - t_start
        a = self.acceleration(tau, force(t_start, 1))
        self.reset(self._q + self._v * h + 0.5 * a * h * h, self._v + a * h)


class Recorder(Plant):
    """Any plant, with a log of every call the loop makes."""

    def __init__(self, inner: Plant) -> None:
        self.inner, self.robot = inner, inner.robot
        self.calls: list[tuple] = []

    def reset(self, q, v) -> None:
        self.calls.append(("reset", np.array(q), np.array(v)))
        self.inner.reset(q, v)

    @property
    def q(self):
        return self.inner.q

    @property
    def v(self):
        return self.inner.v

    def acceleration(self, tau, f_ext):
        a = self.inner.acceleration(tau, f_ext)
        self.calls.append(("acceleration", np.array(tau), np.array(f_ext), a.copy()))
        return a

    def integrate(self, t_start, t_end, tau, force) -> None:
        self.calls.append(("integrate", t_start, t_end, np.array(tau)))
        self.inner.integrate(t_start, t_end, tau, force)

    def of(self, kind: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == kind]


class TimeTorque:
    """A controller whose torque names the instant it was computed at, and which
    remembers the base acceleration it was shown."""

    def __init__(self, n: int) -> None:
        self.n, self.seen = n, []

    def __call__(self, t, q, v, a):
        self.seen.append((t, np.array(a)))
        return np.full(self.n, 1.0 + 1000.0 * t)


@pytest.fixture(params=["unit-mass", "pinocchio", "mujoco"])
def make_plant(request):
    if request.param == "unit-mass":
        return UnitMassPlant
    if request.param == "mujoco":
        return MujocoPlant
    return lambda robot: PinocchioPlant(robot, 1e-3)


@pytest.fixture(scope="module")
def robot():
    return fc.paper.paper_robot()


def run(robot, plant, force, duration=0.03, controller=None):
    rec = Recorder(plant)
    ctrl = TimeTorque(robot.n) if controller is None else controller
    traj = fc.simulate(robot, ctrl, duration=duration, control_period=1e-3,
                       q0=robot.configuration([0.3, 1.2, -0.5]), external_force=force,
                       plant=rec)
    return traj, rec, ctrl


def test_rule1_control_instants_are_snapped_onto_force_edges(robot, make_plant):
    """An edge within 1e-9 periods of a control instant becomes that instant exactly,
    and the plant is never asked to cross it."""
    start = 0.01 + 4e-13  # 4e-10 periods after the 10th instant
    traj, rec, _ = run(robot, make_plant(robot), Impulse(1.0, start, 0.005))
    assert traj.t[10] == start
    assert all(not (a < start < b) for _, a, b, _ in rec.of("integrate"))


def test_rule2_torque_is_held_over_the_period_and_zero_before_the_first_call(
        robot, make_plant):
    traj, rec, _ = run(robot, make_plant(robot), None)
    first = rec.of("acceleration")[0]
    np.testing.assert_array_equal(first[1], np.zeros(robot.n))
    for _, a, b, tau in rec.of("integrate"):
        i = int(np.searchsorted(traj.t, a))
        assert traj.t[i] == a and traj.t[i + 1] == b  # one piece per period here
        np.testing.assert_array_equal(tau, np.full(robot.n, 1.0 + 1000.0 * a))
        np.testing.assert_array_equal(traj.tau[i], tau)


def test_rule3_a_period_is_cut_at_the_breakpoints_inside_it(robot, make_plant):
    force = PiecewiseConstant([0.0105, 0.0121, 0.0123], [[1.0], [-2.0], [0.0]])
    traj, rec, _ = run(robot, make_plant(robot), force)
    pieces = [(a, b) for _, a, b, _ in rec.of("integrate")]
    assert (traj.t[10], 0.0105) in pieces and (0.0105, traj.t[11]) in pieces
    assert {(traj.t[12], 0.0121), (0.0121, 0.0123), (0.0123, traj.t[13])} <= set(pieces)
    # the pieces tile the run without gap or overlap
    ends = np.array(pieces)
    np.testing.assert_array_equal(ends[1:, 0], ends[:-1, 1])
    assert ends[0, 0] == traj.t[0] and ends[-1, 1] == traj.t[-1]
    # and the torque is the same over every piece of a period
    taus = {a: tau[0] for _, a, _, tau in rec.of("integrate")}
    assert taus[0.0105] == taus[traj.t[10]] and taus[0.0121] == taus[0.0123] == taus[traj.t[12]]


def test_rule4_the_controller_sees_the_acceleration_at_the_forces_left_limit(
        robot, make_plant):
    """At an instant where the force switches on, the accelerometer still reads the
    force before the edge, under the torque held over the period that ends there."""
    force = Impulse(2.0, 0.01, 0.005)  # on at the 10th instant, off inside period 14
    traj, rec, ctrl = run(robot, make_plant(robot), force)
    accels = rec.of("acceleration")
    assert len(accels) == len(ctrl.seen) == len(traj.t)
    for i, ((t, seen), (_, tau, f, a)) in enumerate(zip(ctrl.seen, accels, strict=True)):
        np.testing.assert_array_equal(f, force(t, -1))
        held = np.zeros(robot.n) if i == 0 else np.full(robot.n, 1.0 + 1e3 * traj.t[i - 1])
        np.testing.assert_array_equal(tau, held)
        np.testing.assert_array_equal(seen, a[:robot.k])
        np.testing.assert_array_equal(traj.base_acceleration[i], a[:robot.k])
    assert force(0.01, -1)[0] == 0.0 and force(0.01, 1)[0] == 2.0  # the edge is real


def test_the_loop_on_an_exact_plant_matches_the_closed_form(robot):
    """Unit masses under held torques and a piecewise-constant push: the samples equal
    the closed-form motion (to round-off, 1e-12 over 30 pieces)."""
    force = PiecewiseConstant([0.0, 0.0105, 0.02], [[0.0], [3.0], [0.0]])
    traj, _, _ = run(robot, UnitMassPlant(robot), force)
    q = robot.configuration([0.3, 1.2, -0.5]).copy()
    v = np.zeros(robot.nv)
    edges = sorted({*traj.t, 0.0105, 0.02})
    for a, b in itertools.pairwise(edges):
        i = int(np.searchsorted(traj.t, a, side="right")) - 1
        acc = np.concatenate((force(a, 1), np.full(robot.n, 1.0 + 1000.0 * traj.t[i])))
        h = b - a
        q, v = q + v * h + 0.5 * acc * h * h, v + acc * h
        j = np.searchsorted(traj.t, b)
        if j < len(traj.t) and traj.t[j] == b:
            np.testing.assert_allclose(traj.q[j], q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(traj.v[j], v, rtol=0, atol=1e-12)


def test_pinocchio_plant_acceleration_solves_the_equation_of_motion(robot, rng):
    """Eq. (1) solved for v_dot with CRBA and RNEA by hand (independent of ABA):
    H v_dot = [f; tau] - c - K (q - q_rest) - D v, to 1e-10 relative."""
    plant = PinocchioPlant(robot)
    model, data = robot.model, robot.model.createData()
    for _ in range(5):
        q = robot.q_rest + rng.normal(0, 0.5, robot.nq)
        v = rng.normal(0, 1.0, robot.nv)
        tau, f = rng.normal(0, 2.0, robot.n), rng.normal(0, 5.0, robot.k)
        plant.reset(q, v)
        H = pin.crba(model, data, q)
        H = np.triu(H) + np.triu(H, 1).T
        c = pin.rnea(model, data, q, v, np.zeros(robot.nv))
        rhs = (np.concatenate((f, tau)) - c - robot.stiffness_matrix @ (q - robot.q_rest)
               - robot.damping_matrix @ v)
        expected = np.linalg.solve(H, rhs)
        np.testing.assert_allclose(plant.acceleration(tau, f), expected, rtol=1e-10,
                                   atol=1e-10 * np.abs(expected).max())


def test_the_plants_state_is_read_only(robot):
    plant = PinocchioPlant(robot)
    with pytest.raises(ValueError):
        plant.q[0] = 1.0
    with pytest.raises(ValueError):
        plant.v[0] = 1.0


def test_simulate_on_a_plant_object_equals_the_default(robot):
    study = VSStudy("PFVS", duration=0.2)
    ref = study.run(robot)
    ctrl = study.build_controller(robot)
    traj = fc.simulate(robot, ctrl, duration=0.2, q0=ref.q[0],
                       external_force=study_push(3.0),
                       plant=PinocchioPlant(robot, 1e-3))
    np.testing.assert_array_equal(traj.q, ref.q)
    assert traj.metadata["plant"]["type"] == "PinocchioPlant"


@pytest.mark.parametrize("plant, kwargs, message", [
    ("bullet", {}, "plant must be 'pinocchio', 'mujoco'"),
    (None, {"integration_step": 1e-4}, "integration_step belongs to the plant"),
])
def test_bad_plants_are_named(robot, plant, kwargs, message):
    plant = PinocchioPlant(robot) if plant is None else plant
    with pytest.raises(InputError, match=message):
        fc.simulate(robot, None, duration=0.01, plant=plant, **kwargs)


def test_a_plant_of_another_robot_is_refused(robot):
    other = fc.paper.paper_robot()
    with pytest.raises(InputError, match="the plant simulates"):
        fc.simulate(robot, None, duration=0.01, plant=PinocchioPlant(other))
