"""flexctrl.controllers.blocked_modes and PIVS's yield for a base mode on a 6-DOF mount:
where the VS rows outnumber the joints the held hand leaves, the damped least squares
realizes only a share of each base mode's damping; the end-tip yields for the slowest
such mode along a motion that leaves the other modes alone."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import scipy.optimize

import flexctrl as fc
from flexctrl.controllers import RigidArm, VSReachWarning, reference_for
from flexctrl.controllers.blocked_modes import (
    BaseModeReach,
    base_mode_reach,
    clean_yield_direction,
    realized_share,
)
from flexctrl.controllers.first_step import model_decay_rate
from flexctrl.errors import InputError
from flexctrl.sim.profiles import Impulse
from flexctrl.solvers import DampedLevel, ExactLevel, HierarchicalSolver, level_reach
from flexctrl.tasks import TaskRows, YieldingEndTipTask

from .conftest import arms_start, require_native_core

# the 6-DOF mount leaves directions out of VS's reach: every run here warns so (the
# warning itself is checked in test_pivs_yields_for_the_vertical_mode_on_a_6dof_mount)
pytestmark = pytest.mark.filterwarnings("ignore::flexctrl.controllers.VSReachWarning")


def _case(arm: str = "panda", mount: str = "6dof-heavy", seed: int = 0):
    return arms_start(arm, mount, seed)


@pytest.fixture(scope="module")
def panda_6dof():
    return _case()


def _first_step(controller, robot, q0):
    controller.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        controller(0.0, q0, np.zeros(robot.nv), None)


def test_realized_share_is_what_the_damped_level_solves():
    """rho against the hierarchical solver itself: a level of exact rows P above, the VS
    rows A below with the metric G^-1/2 and the reference G phi (the damping force of a
    base velocity along phi), damped by lambda; the realized modal force phi^T A qdd over
    the commanded phi^T G phi is rho, for random rows, metrics and shapes (seeded), at
    three dampings. The solver and the formula share nothing but the problem; 1e-9
    covers LAPACK round-off on these well-scaled 6 x 7 problems."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        n, m, p = 7, 6, 3
        P = rng.standard_normal((p, n))
        A = rng.standard_normal((m, n))
        L = rng.standard_normal((m, m))
        G = L @ L.T + 0.5 * np.eye(m)
        w, V = np.linalg.eigh(G)
        # a residual weight with W^T W = G^-1 that is not symmetric (a rotation times
        # G^-1/2): the same least squares, so the same share, through W^-T phi
        Q = np.linalg.qr(rng.standard_normal((m, m)))[0]
        metric = Q @ (V / np.sqrt(w)) @ V.T
        phi = rng.standard_normal(m)
        phi /= np.linalg.norm(phi)
        reach = level_reach(A, P, metric)
        for lam in (0.0, 0.3, 0.7):
            solver = HierarchicalSolver((ExactLevel(), DampedLevel(lam)))
            hand = TaskRows("hand", P, np.zeros(p), np.zeros(p))
            vs = TaskRows("vs", A, np.zeros(m), G @ phi, metric=metric)
            qdd = solver.solve([hand, vs], native=False).qdd
            direct = phi @ A @ qdd / (phi @ G @ phi)
            assert realized_share(phi, metric, reach, lam) == pytest.approx(direct, abs=1e-9)


def test_base_modes_are_the_base_on_the_rigid_arm(panda_6dof):
    """The modes' frequencies against an independent eigen-solve of Pinocchio's CRBA
    base block and the mount's K_b; their modal masses are phi^T H_b phi; with lambda so
    large that VS realizes nothing, each decay rate is the mount's own modal damping
    phi^T D_b phi / (2 m)."""
    robot, q0 = panda_6dof
    pivs = fc.PIVS(robot, directions="xyz")
    _first_step(pivs, robot, q0)
    state = robot.state(q0)
    H = pin.crba(robot.model, robot.model.createData(), q0)[:robot.k, :robot.k]
    expected = np.sort(np.sqrt(np.real(scipy.linalg.eigvals(robot.K_b, H))))
    axes = np.arange(robot.k)
    force = pivs.imposed_force
    modes = base_mode_reach(state, axes, force.G_b, force.metric(), pivs.vs_reach, 1e6)
    assert np.sort([m.frequency for m in modes]) == pytest.approx(expected, rel=1e-9)
    for m in modes:
        assert m.modal_mass == pytest.approx(m.shape @ H @ m.shape, rel=1e-9)
        own = m.shape @ robot.D_b @ m.shape / (2.0 * m.modal_mass)
        assert m.decay_rate == pytest.approx(own, rel=1e-6)
        assert m.realized_share < 1e-6
    rates = [m.decay_rate for m in modes]
    assert rates == sorted(rates)


def test_the_clean_direction_is_the_constrained_least_squares_optimum():
    """a against scipy's SLSQP on the same problem: minimize the weighted pushes on the
    other modes (plus the regularization) with a unit push on the target. Seeded random
    rows; SLSQP converges to 1e-6 of the objective."""
    rng = np.random.default_rng(3)
    rows, n, m = 3, 7, 6
    J = rng.standard_normal((rows, n))
    A = rng.standard_normal((m, n))
    modes = [BaseModeReach(frequency=30.0 + i, shape=s / np.linalg.norm(s),
                           modal_mass=10.0 + i, realized_share=0.1 * i, decay_rate=float(i))
             for i, s in enumerate(rng.standard_normal((4, m)))]
    eps = 1e-3
    a, leakage = clean_yield_direction(J, A, modes, 0, eps)
    grads = [np.linalg.solve(J @ J.T, J @ (A.T @ (md.shape / np.sqrt(md.modal_mass))))
             for md in modes]
    weighted = [(1.0 - md.realized_share) * g for md, g in zip(modes[1:], grads[1:],
                                                                 strict=True)]
    Q = sum(np.outer(w, w) for w in weighted)
    scale = eps * max(np.trace(Q), grads[0] @ grads[0])

    def cost(x):
        return sum((w @ x) ** 2 for w in weighted) + scale * x @ x

    best = scipy.optimize.minimize(
        cost, np.ones(rows), method="SLSQP", tol=1e-14,
        constraints=[{"type": "eq", "fun": lambda x: grads[0] @ x - 1.0}])
    assert grads[0] @ a == pytest.approx(1.0, rel=1e-12)
    assert cost(a) <= best.fun * (1 + 1e-6) + 1e-15
    assert leakage == pytest.approx(max(abs(w @ a) for w in weighted), rel=1e-12)
    # one mode alone: nothing to leak into
    alone, none = clean_yield_direction(J, A, modes[:1], 0, eps)
    assert none == 0.0 and grads[0] @ alone == pytest.approx(1.0)


def test_pivs_yields_for_the_vertical_mode_on_a_6dof_mount(panda_6dof):
    """The Panda on the 6-DOF mount, hand held in x, y and z: the self-motion cannot push
    the base vertically, and the damped least squares realizes 1 % of the vertical
    mode's damping; the end-tip yields for that mode (36.5 rad/s), with the closed loop's
    slowest mode (fc.analysis.closed_loop_modes) then decaying more than twice as fast
    as with the hand held exactly (0.79 -> 1.96 1/s), and stable. At the level's own
    damping 0.7 (vs_damping_choices=(): the yield, not the damping's choice, is checked)."""
    robot, q0 = panda_6dof
    pivs = fc.PIVS(robot, directions="xyz", vs_damping_choices=())
    assert isinstance(pivs.end_tip, YieldingEndTipTask)
    _first_step(pivs, robot, q0)
    y = pivs.end_tip.hand_yield
    assert y is not None and y.modal and y.hand_directions.shape == (3, 1)
    assert abs(y.base_directions[2, 0]) > 0.99  # the vertical mode
    assert y.reach_indices[0] < 0.05 and y.frequencies[0] == pytest.approx(36.5, abs=0.1)
    assert "for the base mode at 36.5 rad/s" in repr(pivs)
    pivs.reset()
    with pytest.warns(VSReachWarning, match=r"yields \(up to 0.9 mm\) for the base mode at "
                      r"36.5 rad/s \(mostly z\)"):
        pivs(0.0, q0, np.zeros(robot.nv), None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        held = fc.analysis.closed_loop_modes(
            robot, fc.PIVS(robot, directions="xyz", hand_tolerance=None,
                           vs_damping_choices=()), q0)
        yielding = fc.analysis.closed_loop_modes(robot, pivs, q0)
    assert held.stable and yielding.stable
    assert yielding.modes[0].decay_rate > 2.0 * held.modes[0].decay_rate


def test_a_vertical_push_is_damped_beside_doing_nothing(panda_6dof):
    """A 50 N, 50 ms push along z: the late base spring energy (over [2.5, 4] s) with the
    yield is at least 3x below the no-VS reference's and the rigid arm's (the arms issue's
    6-DOF bar) and below the hand held exactly, which misses it against the rigid arm;
    the hand stays within the tolerance (2 % for the barrier at 1 ms periods)."""
    robot, q0 = panda_6dof
    push = Impulse(50.0, 0.5, 0.05, direction=[0, 0, 1.0, 0, 0, 0])
    K = np.diag(robot.K_b).copy()

    def late(controller):
        traj = fc.simulate(robot, controller, duration=4.0, q0=q0, external_force=push)
        window = (traj.t >= 2.5) & (traj.t <= 4.0)
        dx = traj.q[window, :robot.k] - q0[:robot.k]
        return traj, float(np.mean(0.5 * (dx**2) @ K))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        _, held = late(fc.PIVS(robot, directions="xyz", hand_tolerance=None))
        traj, yielding = late(fc.PIVS(robot, directions="xyz"))
    _, reference = late(reference_for(fc.PIVS(robot, directions="xyz")))
    _, rigid = late(RigidArm(robot))
    assert 3.0 * yielding <= min(reference, rigid)
    assert yielding < held and 3.0 * held > rigid
    hand = np.linalg.norm(traj.signals["end_tip_error"], axis=1).max()
    assert hand <= 1.02 * fc.controllers.DEFAULT_HAND_TOLERANCE


def test_the_compiled_modal_yield_is_the_python_yield(panda_6dof):
    """The C++ step runs the same yield law on the mode's functional (stack.hpp's
    yielding end-tip with one direction): the same trajectory as the Python step to
    round-off through a push that reaches the stroke's limit: 1e-8 of each signal's
    range (Eigen's LU and SVD against LAPACK's, amplified where the barrier clips:
    measured 1.6e-9 at the 0.9 mm stroke, below 1e-9 at 0.7 mm)."""
    require_native_core()
    robot, q0 = panda_6dof
    push = Impulse(50.0, 0.5, 0.05, direction=[0, 0, 1.0, 0, 0, 0])
    fast, slow = fc.PIVS(robot, directions="xyz"), fc.PIVS(robot, directions="xyz")
    slow.compiled_step = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        runs = [fc.simulate(robot, c, duration=1.5, q0=q0, external_force=push)
                for c in (fast, slow)]
    assert fast._compiled is not None and slow._compiled is None
    assert fast.end_tip.compiled_spec()["kind"] == "yielding_end_tip"
    a, b = runs
    for x, y in ((a.q, b.q), (a.v, b.v), (a.tau, b.tau)):
        span = np.ptp(y, axis=0) + 1e-12
        assert np.max(np.abs(x - y) / span) < 1e-8


def test_a_yield_that_slows_the_loop_is_refused():
    """The Kinova Jaco2 on its 6-DOF mount, perturbed posture 1: the mode predicted
    slowest (53.8 rad/s) can only be pushed along a hand motion that drives the others,
    and yielding for it makes the loop grow (the sampled loop of
    fc.analysis.closed_loop_modes, the simulator's own: a decay rate of -4 1/s). The
    controller's own linearization refuses it: with one candidate the hand is held
    exactly; with the default two it yields for the next (25.7 rad/s), and the sampled
    loop decays faster than held exactly (1.58 -> 2.59 1/s)."""
    robot, q0 = arms_start("kinova", "6dof-light", 1)
    held = fc.analysis.closed_loop_modes(
        robot, fc.PIVS(robot, directions="xyz", hand_tolerance=None), q0).modes[0]
    one = fc.PIVS(robot, directions="xyz")
    one.end_tip.candidates = 1
    _first_step(one, robot, q0)
    assert one.end_tip.hand_yield is None
    pivs = fc.PIVS(robot, directions="xyz")
    assert pivs.end_tip.candidates == 2
    _first_step(pivs, robot, q0)
    y = pivs.end_tip.hand_yield
    assert y is not None and y.frequencies[0] == pytest.approx(25.7, abs=0.1)
    sampled = fc.analysis.closed_loop_modes(robot, pivs, q0)
    assert sampled.stable and sampled.modes[0].decay_rate > 1.5 * held.decay_rate


def test_the_model_linearization_is_the_sampled_loop(panda_6dof):
    """linearized_decay_rate (continuous time, the controller's model) against
    fc.analysis.closed_loop_modes (the sampled loop on the simulator's plant, 1 ms): the
    slowest decay rates agree to 5 % with the hand held exactly and yielding (the zero-
    order hold of a 1 ms period shifts a 40 rad/s mode's decay by a few percent)."""
    robot, q0 = panda_6dof
    for tolerance in (None, fc.controllers.DEFAULT_HAND_TOLERANCE):
        pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=tolerance)
        _first_step(pivs, robot, q0)
        model = model_decay_rate(pivs, robot.state(q0), 0.0)
        sampled = fc.analysis.closed_loop_modes(robot, pivs, q0).modes[0].decay_rate
        assert model == pytest.approx(sampled, rel=0.05)


def test_candidates_is_checked(panda_6dof):
    robot, _ = panda_6dof
    force = fc.PIVS(robot, directions="xyz").imposed_force
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="candidates"):
            YieldingEndTipTask(force, 7e-4, candidates=bad)


def test_the_modal_yield_meets_its_stroke_softly():
    """The UR10 on its 6-DOF mount under PFVS, perturbed posture 1, a 5 N m torque about
    z for 50 ms: met at full damping (modal_fade=0) the yield's barrier rings with the
    base in a limit cycle (the base keeps about 1 % of its peak spring energy over
    [3, 4] s, no decay from 2 s on); with the default fade over the last 10 % of the
    stroke it decays (below 1e-5 of the peak). A sustained cycle is what this checks:
    the two differ by three orders of magnitude. The stroke is pinned at 0.7 mm, where
    this cycle was found (at the default 0.9 mm the faded run keeps 2.4e-5), and the VS
    damping at its own 0.7 (PFVS's first step chooses 0.5 on this start, where neither
    rings: 2.8e-8 of the peak without the fade)."""
    robot, q0 = arms_start("ur10", "6dof-heavy", 1)
    push = Impulse(5.0, 0.5, 0.05, direction=[0, 0, 0, 0, 0, 1.0])
    K = np.diag(robot.K_b)

    def energies(fade):
        pfvs = fc.PFVS(robot, hand_tolerance=7e-4, vs_damping_choices=())
        pfvs.levels[0][0].modal_fade = fade
        traj = fc.simulate(robot, pfvs, duration=4.0, q0=q0, external_force=push)
        energy = 0.5 * ((traj.q[:, :robot.k] - q0[:robot.k]) ** 2) @ K
        late = energy[traj.t >= 3.0].mean() / energy.max()
        middle = energy[(traj.t >= 2.0) & (traj.t < 3.0)].mean() / energy.max()
        return late, middle

    ringing, ringing_before = energies(0.0)
    assert ringing > 3e-3 and ringing > 0.5 * ringing_before  # it does not decay
    faded, _ = energies(fc.YieldingEndTipTask.__init__.__kwdefaults__["modal_fade"])
    assert faded < 1e-5


def test_no_modal_yield_with_a_desired_force_and_what_describe_says(panda_6dof):
    """A desired imposed force (its reference is not the damping alone) holds the hand
    exactly on the 6-DOF mount too; the printed stack then says it was decided. Where it
    yields, describe() records a modal yield and the decision's parameters."""
    robot, q0 = panda_6dof
    held = fc.PIVS(robot, directions="xyz", f_m_des=[1.0, 0, 0, 0, 0, 0])
    _first_step(held, robot, q0)
    assert held.end_tip.hand_yield is None
    assert "held exactly: the first step found nothing to yield for" in repr(held)
    pivs = fc.PIVS(robot, directions="xyz")
    _first_step(pivs, robot, q0)
    out = pivs.end_tip.describe()
    assert out["hand_yield"]["modal"] is True
    assert out["candidates"] == 2 and out["modal_fade"] == 0.1 and out["min_gain"] == 1e-3


def test_one_row_beyond_the_joints_left_yields_toward_its_one_blocked_direction():
    """A 5-joint arm (the UR5, its last wrist joint locked) on the heavy x-y-z mount: the
    hand leaves 2 joints for 3 VS rows, so exactly one base direction is out of reach
    (the projected rows' one zero singular value: unique, unlike two or more, whose
    basis is arbitrary). The end-tip yields toward the blocked directions, that one
    first (the x-y-z rule, not for a mode: its linearized loop gains). A 50 N, 50 ms
    push along x: every axis carrying 5 % of the reference's late spring energy (the
    mount's stiffnesses are equal, so a share of RMS^2) ends at least 10x below the no-VS
    reference and the rigid arm (the arms issue's x-y-z bar; yielding for a mode here
    left x at 1/8 of the reference), with the hand within the tolerance (2 % for the
    barrier at 1 ms)."""
    axes = ("x", "y", "z")
    robot = fc.mount_on_compliant_base(
        "ur5", axes=axes, base_mass=20.0, base_stiffness=5e4, base_damping=50.0,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="tool0",
        locked_joints=["wrist_3_joint"])
    assert robot.n == 5
    q0 = robot.equilibrium(np.array([0.0, -1.2, 1.6, -1.97, -1.571]))
    pivs = fc.PIVS(robot, directions="xyz")
    _first_step(pivs, robot, q0)
    hand = pivs.end_tip
    assert isinstance(hand, YieldingEndTipTask) and hand.hand_yield is not None
    assert not hand.hand_yield.modal
    blocked = [r for r in pivs.vs_reach if r.index < 1e-9]
    assert len(blocked) == 1 and pivs.vs_reach[1].index > 1e-3
    # the weakest first: the one blocked direction leads what the end-tip yields toward
    delta = blocked[0].functional / np.linalg.norm(blocked[0].functional)
    assert abs(abs(delta @ hand.hand_yield.base_directions[:, 0]) - 1.0) < 1e-9

    push = Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0])

    def late(controller):
        traj = fc.simulate(robot, controller, duration=4.0, q0=q0, external_force=push)
        window = traj.t >= 2.5
        return traj, np.sqrt(np.mean((traj.q[window, :3] - q0[:3]) ** 2, axis=0))

    traj, vs = late(fc.PIVS(robot, directions="xyz"))
    for reference in (reference_for(fc.PIVS(robot, directions="xyz")), RigidArm(robot)):
        _, base = late(reference)
        significant = base**2 >= 0.05 * np.sum(base**2)
        assert np.all(10.0 * vs[significant] <= base[significant])
    hand_error = np.linalg.norm(traj.signals["end_tip_error"], axis=1).max()
    assert hand_error <= 1.02 * fc.controllers.DEFAULT_HAND_TOLERANCE


def test_base_impulse_energy_is_the_closed_form_of_a_damped_spring():
    """One base axis alone (nv = k = 1): m x'' + c x' + k x = 0 after a unit impulse,
    x(0) = 0, x'(0) = 1/m, has int x^2 dt = (1/m)^2 / (4 zeta omega^3) (omega^2 = k/m,
    2 zeta omega = c/m), so the integrated spring energy is k/2 of that; the Lyapunov
    solve must give it to round-off (1e-10 relative), and infinity for a loop that
    does not decay (c = 0)."""
    from types import SimpleNamespace

    from flexctrl.controllers.blocked_modes import base_impulse_energy
    for m, k, c in ((2.0, 50.0, 3.0), (20.0, 5e4, 50.0), (0.5, 1e3, 40.0)):
        robot = SimpleNamespace(nv=1, k=1, K_b=np.array([[k]]))
        state = SimpleNamespace(robot=robot, H=np.array([[m]]))
        A = np.array([[0.0, 1.0], [-k / m, -c / m]])
        omega, zeta = np.sqrt(k / m), c / (2.0 * np.sqrt(k * m))
        expected = 0.5 * k * (1.0 / m) ** 2 / (4.0 * zeta * omega**3)
        assert base_impulse_energy(A, state) == pytest.approx(expected, rel=1e-10)
    A = np.array([[0.0, 1.0], [-25.0, 0.0]])
    assert base_impulse_energy(A, state) == float("inf")
