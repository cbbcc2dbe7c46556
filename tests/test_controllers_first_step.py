"""What a VS controller decides at a run's first state from its own loop
(flexctrl.controllers.first_step): the least-squares VS level's damping raised where
the loop would decay slower than without VS, and the end-tip's yield where the VS rows
exceed the joints it leaves by one."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.analysis import closed_loop_modes
from flexctrl.controllers import (
    DEFAULT_STABILIZING_DAMPINGS,
    DEFAULT_STABILIZING_SHARE,
    RigidArm,
    VSDampingWarning,
    VSReachWarning,
    reference_for,
)
from flexctrl.controllers.first_step import model_decay_rate, slowest_allowed
from flexctrl.errors import InputError
from flexctrl.sim.profiles import Impulse
from flexctrl.solvers import DampedLevel

from .conftest import arms_start

# the 6-DOF mount leaves directions out of VS's reach: every run here warns so
pytestmark = pytest.mark.filterwarnings("ignore::flexctrl.controllers.VSReachWarning")


@pytest.fixture(scope="module")
def ur10_far():
    """The UR10 on the heavy 6-DOF mount at a posture up to 0.6 rad from its documented
    one (the arms-far spec's seed 4): there PIVS's least-squares VS level at its own
    damping (0.7), with the hand held exactly, makes the loop grow, where the same stack
    without VS decays."""
    return arms_start("ur10", "6dof-heavy", 4, spread=0.6)


def _first_step(controller, robot, q0) -> list[warnings.WarningMessage]:
    controller.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller(0.0, q0, np.zeros(robot.nv), None)
    return [w for w in caught if not issubclass(w.category, VSReachWarning)]


def test_without_level_is_the_stack_without_vs(ur10_far):
    """model_decay_rate without the VS level is the loop of reference_for (the hand +
    posture stack without VS, built independently; the hand held exactly, as the raise
    sees it before any yield); the same linearization of the same equations, so equal
    to the round-off of the central differences (1e-6 relative)."""
    robot, q0 = ur10_far
    pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=None, stabilizing_dampings=())
    reference = reference_for(pivs)
    _first_step(pivs, robot, q0)
    _first_step(reference, robot, q0)
    state = robot.state(q0)
    without = model_decay_rate(pivs, state, 0.0, without_level=1)
    assert without == pytest.approx(model_decay_rate(reference, state, 0.0), rel=1e-6)


def test_a_loop_slower_than_without_vs_gets_a_larger_damping(ur10_far):
    """At the far UR10 start the held loop at 0.7 grows (the controller's model and the
    sampled loop of closed_loop_modes, on the simulator's plant, both say so); the first
    step raises the VS level's damping to the first of DEFAULT_STABILIZING_DAMPINGS whose
    loop decays at least half as fast as without VS (DEFAULT_STABILIZING_SHARE), warns,
    and the sampled loop of the run's controller then decays at least that fast beside
    the no-VS reference's (5 % below: the sampled and the continuous-time loops differ by
    about that, tests/test_controllers_blocked_modes.py)."""
    robot, q0 = ur10_far
    held = fc.PIVS(robot, directions="xyz", hand_tolerance=None, stabilizing_dampings=())
    reference = reference_for(held)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        assert not closed_loop_modes(robot, held, q0).stable
        ref_rate = closed_loop_modes(robot, reference, q0).modes[0].decay_rate
    assert ref_rate > 0
    pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=None)
    caught = _first_step(pivs, robot, q0)
    raised = pivs.raised_damping
    assert raised is not None and raised.damping_before == 0.7 and raised.reached
    share = DEFAULT_STABILIZING_SHARE
    assert raised.decay_before < 0 < share * raised.decay_without_vs <= raised.decay
    assert raised.damping in DEFAULT_STABILIZING_DAMPINGS
    below = [d for d in DEFAULT_STABILIZING_DAMPINGS if 0.7 < d < raised.damping]
    for d in below:  # each smaller candidate still decays slower than asked
        trial = fc.PIVS(robot, directions="xyz", hand_tolerance=None,
                        vs_method=DampedLevel(d), stabilizing_dampings=())
        _first_step(trial, robot, q0)
        rate = model_decay_rate(trial, robot.state(q0), 0.0)
        assert rate < share * raised.decay_without_vs
    assert pivs.solver.methods[1] == DampedLevel(raised.damping)
    assert [w.category for w in caught] == [VSDampingWarning]
    assert f"raised to {raised.damping:g}" in str(caught[0].message)
    assert "raised from DampedLevel(damping=0.7)" in repr(pivs)
    assert pivs.describe()["solver"]["raised_damping"]["damping"] == raised.damping
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSDampingWarning)
        rate = closed_loop_modes(robot, pivs, q0).modes[0].decay_rate
    assert rate >= 0.95 * share * ref_rate
    pivs.reset()  # a raise lasts one run: the next run decides anew
    assert pivs.raised_damping is None and pivs.solver.methods[1] == DampedLevel(0.7)


def test_with_the_raise_vs_beats_doing_nothing_where_it_grew(ur10_far):
    """A 50 N, 50 ms push along y at the far UR10 start: the late base spring energy
    (over [2.5, 4] s) of the default PIVS is below the no-VS reference's and the rigid
    arm's; without the raise (stabilizing_dampings=()) it was more than 100x above both
    (the yield's stroke saturates, and the hand held exactly grows)."""
    robot, q0 = ur10_far
    push = Impulse(50.0, 0.5, 0.05, direction=[0, 1.0, 0, 0, 0, 0])
    K = np.diag(robot.K_b).copy()

    def late(controller):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", VSDampingWarning)
            traj = fc.simulate(robot, controller, duration=4.0, q0=q0, external_force=push)
        assert traj.status == "completed"
        dx = traj.q[traj.t >= 2.5, :robot.k] - q0[:robot.k]
        return float(np.mean(0.5 * (dx**2) @ K))

    vs = late(fc.PIVS(robot, directions="xyz"))
    unraised = late(fc.PIVS(robot, directions="xyz", stabilizing_dampings=()))
    reference = late(reference_for(fc.PIVS(robot, directions="xyz")))
    rigid = late(RigidArm(robot))
    assert vs < min(reference, rigid)
    assert unraised > 100.0 * max(reference, rigid)


def test_no_raise_where_the_loop_already_decays_faster(panda_6dof):
    """The Panda on the 6-DOF mount at its documented posture: the held loop at 0.7
    decays faster than without VS, so nothing is raised, and nothing is warned (the
    damping left as built: vs_damping_choices=() turns its choice off)."""
    robot, q0 = panda_6dof
    pivs = fc.PIVS(robot, directions="xyz", vs_damping_choices=())
    assert _first_step(pivs, robot, q0) == []
    assert pivs.raised_damping is None and pivs.solver.methods[1] == DampedLevel(0.7)
    assert "raised_damping" not in pivs.describe()["solver"]


def test_one_row_beyond_keeps_the_blocked_yield_only_where_the_loop_gains(panda_6dof):
    """PFVS on the Panda's 6-DOF mount: the path task leaves 5 joints for 6 VS rows, one
    blocked direction; yielding toward the blocked directions makes the controller's
    loop grow there, so it is refused and the end-tip yields for a base mode."""
    robot, q0 = panda_6dof
    pfvs = fc.PFVS(robot)
    _first_step(pfvs, robot, q0)
    hand = pfvs.levels[0][0]
    assert hand.hand_yield is not None and hand.hand_yield.modal
    state = robot.state(q0)
    modal = model_decay_rate(pfvs, state, 0.0)
    hand.stop_yielding()
    held = model_decay_rate(pfvs, state, 0.0)
    blocked = [r for r in pfvs.vs_reach if r.index < pfvs.reach_threshold or
               hand.reaches_too_little(r.singular_value, r.index, 0.7)]
    assert hand.yield_toward(state, [r.functional for r in blocked],
                             [r.index for r in blocked]) is not None
    assert model_decay_rate(pfvs, state, 0.0) < held < modal


@pytest.mark.parametrize("bad", [(-1.0,), (2.0, 1.0), (1.0, 1.0), ("x",)])
def test_stabilizing_dampings_are_checked(panda_6dof, bad):
    robot, _ = panda_6dof
    with pytest.raises(InputError, match="stabilizing_dampings"):
        fc.PIVS(robot, directions="xyz", stabilizing_dampings=bad)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan")])
def test_stabilizing_share_is_checked(panda_6dof, bad):
    robot, _ = panda_6dof
    with pytest.raises(InputError, match="stabilizing_share"):
        fc.PFVS(robot, stabilizing_share=bad)


def test_the_share_asked_is_of_the_rate_without_vs_whatever_its_sign():
    # where the stack without VS decays, share of its rate; where it grows, as far
    # below it (an arm whose no-VS stack grows is not held to more than that)
    assert slowest_allowed(0.4, 0.5) == pytest.approx(0.2)
    assert slowest_allowed(-0.4, 0.5) == pytest.approx(-0.6)
    assert slowest_allowed(0.4, 1.0) == 0.4


@pytest.fixture(scope="module")
def panda_6dof():
    return arms_start("panda", "6dof-heavy", 0)


def test_a_yield_toward_blocked_directions_that_raises_the_base_response_is_refused():
    """The UR5 on a mount of rx, ry, rz only (5e3 N m/rad, 5 N m s/rad, 0.5 kg m^2): the
    VS rows fit in the 3 joints the hand leaves, and the weakest direction (reach index
    0.011) is blocked; yielding toward it would make the base respond more to impulses
    (blocked_modes.base_impulse_energy of the controller's linearized loop), slow the
    sampled loop of closed_loop_modes (2.5 against 7.4 1/s held exactly) and rang after
    a push, 28x above the no-VS stack's late energy. The first step refuses it; a 5 N m,
    50 ms torque about rx then ends below both references, and the sampled loop is the
    held one."""
    axes = ("rx", "ry", "rz")
    robot = fc.mount_on_compliant_base(
        "ur5", axes=axes, base_mass=20.0, base_stiffness=5e3, base_damping=5.0,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="tool0")
    q0 = robot.equilibrium(np.array([0.0, -1.2, 1.6, -1.97, -1.571, 0.0]))
    pivs = fc.PIVS(robot, directions="xyz")
    _first_step(pivs, robot, q0)
    assert pivs.end_tip.hand_yield is None
    held = fc.PIVS(robot, directions="xyz", hand_tolerance=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        ours = closed_loop_modes(robot, pivs, q0).modes[0].decay_rate
        assert ours == pytest.approx(closed_loop_modes(robot, held, q0).modes[0].decay_rate)
    push = Impulse(5.0, 0.5, 0.05, direction=[1.0, 0, 0])
    K = np.diag(robot.K_b).copy()

    def late(controller):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", VSReachWarning)
            traj = fc.simulate(robot, controller, duration=4.0, q0=q0, external_force=push)
        dx = traj.q[traj.t >= 2.5, :robot.k] - q0[:robot.k]
        return float(np.mean(0.5 * (dx**2) @ K))

    rigid = late(RigidArm(robot))
    assert late(fc.PIVS(robot, directions="xyz")) < min(
        rigid, late(reference_for(fc.PIVS(robot, directions="xyz"))))
    # PFVS there: the yield leaves the slowest rate as it is (a mode along the path) but
    # lets the base share slow motion (7 % more base response to impulses): refused too;
    # yielding, the same torque left the base in a limit cycle at 7 % of its peak energy
    pfvs = fc.PFVS(robot)
    _first_step(pfvs, robot, q0)
    assert pfvs.levels[0][0].hand_yield is None
    assert late(fc.PFVS(robot)) < min(rigid, late(reference_for(fc.PFVS(robot))))


def test_a_start_where_holding_the_hand_destabilizes_the_base_is_named():
    """The UR5 on the heavy 6-DOF mount with its elbow straight (q = [0, -pi/2, 0,
    -pi/2, 0, 0], a singular arm): holding the end-tip in the world makes the base grow,
    with VS (even at the largest stabilizing damping) and without it (the sampled loop
    of closed_loop_modes, the independent check). The first step says so
    (VSDampingWarning), and a 50 N push along x diverges as it says."""
    robot = fc.mount_on_compliant_base(
        "ur5", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="tool0")
    q0 = robot.equilibrium(np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]))
    pivs = fc.PIVS(robot, directions="xyz")
    caught = _first_step(pivs, robot, q0)
    assert any("the loop grows at this start" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert not closed_loop_modes(robot, reference_for(pivs), q0).stable
        traj = fc.simulate(robot, fc.PIVS(robot, directions="xyz"), duration=2.0, q0=q0,
                           external_force=Impulse(50.0, 0.5, 0.05,
                                                  direction=[1.0, 0, 0, 0, 0, 0]))
    assert traj.status == "diverged"


def test_the_first_steps_warnings_name_the_users_line(panda_6dof):
    """Raised deep inside the simulator's loop, the controller's first-step warning is
    attributed to the first frame outside flexctrl: here, this test's call of simulate
    (so the user sees their own line, and a filter on their module applies)."""
    robot, q0 = panda_6dof
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fc.simulate(robot, fc.PIVS(robot, directions="xyz"), duration=0.01, q0=q0)
    reach = [w for w in caught if issubclass(w.category, VSReachWarning)]
    assert reach and all(w.filename == __file__ for w in reach), [w.filename for w in reach]
