"""YieldingEndTipTask and PIVS's hand_tolerance: where the held end-tip blocks a base
direction, the end-tip yields by at most the tolerance along the direction that reaches
it, and the blocked mode is damped; elsewhere the task is the plain end-tip task."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.controllers import RigidArm, VSReachWarning, reference_for
from flexctrl.errors import InputError
from flexctrl.sim.profiles import Impulse
from flexctrl.studies import arms_run
from flexctrl.tasks import EndTipTask, ImposedForceTask, YieldingEndTipTask

from .conftest import arms_start, require_native_core


def native_available() -> bool:
    from flexctrl import native

    return native.load() is not None


def _case(arm: str = "panda", mount: str = "xyz-heavy", seed: int = 0):
    return arms_start(arm, mount, seed)


@pytest.fixture(scope="module")
def panda_xyz():
    """The Panda on the arms spec's x-y-z heavy mount at its documented posture: with
    the hand held, base direction -0.45 x + 0.89 z has reach index 0.006."""
    return _case()


def _first_step(controller, robot, q0):
    """A run's first step, as the simulator calls it (the state with the controller's
    own base acceleration: predicted by default); the reach warnings it raised."""
    controller.reset()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller(0.0, q0, np.zeros(robot.nv), None)
    return [w for w in caught if issubclass(w.category, VSReachWarning)]


def _predicted(robot, q0):
    return robot.state(q0, None, "predicted")


def test_yields_toward_the_blocked_base_direction(panda_xyz):
    """At the first state the task finds the direction the held hand blocks (the same
    reach the controller computes) and the hand direction that reaches it; the coupling
    mass is checked against Pinocchio's RNEA: the base force the arm's acceleration
    J_e^+ u asks for, along the blocked direction."""
    robot, q0 = panda_xyz
    pivs = fc.PIVS(robot, directions="xyz")
    assert isinstance(pivs.end_tip, YieldingEndTipTask)
    assert not _first_step(pivs, robot, q0)  # the blocked direction is handled
    y = pivs.end_tip.hand_yield
    assert y is not None and y.reach_indices.shape == (1,) and y.reach_indices[0] < 0.05
    assert y.reach_indices[0] == pivs.vs_reach[0].index
    # the base force an arm acceleration imposes, from RNEA at zero velocity: the base
    # rows of RNEA(q, 0, [0, qdd]) - RNEA(q, 0, 0) = H_bm qdd (Eq. (3), gravity cancels)
    state = _predicted(robot, q0)
    J = pivs.end_tip.rows(state)  # the generalized rows J_e + J_eb G the step used
    u = y.hand_directions[:, 0]
    qdd = np.linalg.pinv(J) @ u  # unit end-tip acceleration along u
    model, data = robot.model, robot.model.createData()
    v0 = np.zeros(robot.nv)
    a = np.concatenate((np.zeros(robot.k), qdd))  # the base held: its rows are H_bm qdd
    tau = pin.rnea(model, data, q0, v0, a) - pin.rnea(model, data, q0, v0, np.zeros(robot.nv))
    base_force = tau[:robot.k]
    delta = y.base_directions[:, 0]
    m_e = float(y.coupling_mass[0, 0])
    assert float(delta @ base_force) == pytest.approx(m_e, rel=1e-9)
    assert m_e > 1.0  # kg: the hand's motion reaches what its self-motion cannot
    # what the self-motion (hand held) reaches along it is the reach index's share
    Vt = np.linalg.svd(J)[2]
    Z = Vt[3:].T
    reach = np.linalg.norm(delta @ state.H_bm @ Z)
    assert reach < 0.05 * np.linalg.norm(state.H_bm, 2)
    # the mode frequency: the Rayleigh quotient of the static shape, near sqrt(K/M)
    assert 20.0 < y.frequencies[0] < 60.0


def test_plain_end_tip_task_where_nothing_is_blocked(panda_xyz):
    """Until it is told to yield (a PIVS with reach_threshold=0 never checks), the
    task's rows, drift and reference are the plain EndTipTask's bit for bit, and it
    compiles as one; so does PIVS with reach_threshold=0."""
    robot, q0 = panda_xyz
    pivs = fc.PIVS(robot, directions="xyz", reach_threshold=0.0)
    _first_step(pivs, robot, q0)
    assert isinstance(pivs.end_tip, YieldingEndTipTask) and pivs.end_tip.hand_yield is None
    if native_available():
        assert pivs.compile() is not None
    force = ImposedForceTask(None, k=robot.k, static_load="initial", damping_ratio=1.0)
    task = YieldingEndTipTask(force, 5e-4)
    plain = EndTipTask(None, 4e4, 3e2, directions="xyz")
    rng = np.random.default_rng(3)
    state0 = robot.state(q0)
    task.evaluate(state0, 0.0), plain.evaluate(state0, 0.0)
    assert task.hand_yield is None
    for _ in range(3):
        v = rng.normal(scale=0.1, size=robot.nv)
        q = pin.integrate(robot.model, q0, rng.normal(scale=0.01, size=robot.nv))
        s = robot.state(q, v)
        a, b = task.evaluate(s, 0.1), plain.evaluate(s, 0.1)
        for x, y in zip(a[1:5], b[1:5], strict=True):
            np.testing.assert_array_equal(x, y)
    assert task.compiled_spec()["kind"] == "end_tip"


def test_hand_stays_within_the_tolerance_and_the_blocked_mode_is_damped(panda_xyz):
    """A 50 N, 50 ms push along z (the blocked direction's axis): held exactly
    (hand_tolerance=None) the base keeps 9 % of its peak spring energy from 1.5 s after
    the push, about the mount's own damping; yielding, the energy falls below the arms
    issue's 0.04 % (2 % in amplitude), with the hand within the tolerance. Two
    tolerances, so the bound follows the argument. The barrier acts at 1 ms periods
    with the hand's 200 rad/s gains: 2 % overshoot allowed."""
    robot, q0 = panda_xyz
    push = Impulse(50.0, 0.5, 0.05, direction=[0.0, 0.0, 1.0])
    K = np.diag(robot.K_b).copy()

    def run(controller):
        return fc.simulate(robot, controller, duration=3.0, q0=q0, external_force=push)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        held = run(fc.PIVS(robot, directions="xyz", hand_tolerance=None))
    reference = run(reference_for(fc.PIVS(robot, directions="xyz")))
    rigid = run(RigidArm(robot))
    fraction = {}
    for tol in (5e-4, 2e-4):
        traj = run(fc.PIVS(robot, directions="xyz", hand_tolerance=tol))
        hand = np.linalg.norm(traj.signals["end_tip_error"], axis=1).max()
        assert hand <= 1.02 * tol
        assert hand >= 0.5 * tol  # it does use the stroke: the push needs it
        fraction[tol] = arms_run.energy_fraction(traj, K, 0.5, 2.05)
    f_held = arms_run.energy_fraction(held, K, 0.5, 2.05)
    assert fraction[5e-4] < 4e-4 < 1e-2 < f_held
    assert fraction[2e-4] < f_held  # a shorter stroke damps less, but still damps
    for other in (reference, rigid):  # doing nothing keeps the vibration
        assert arms_run.energy_fraction(other, K, 0.5, 2.05) > 1e-2


def test_closed_loop_modes_before_and_after(panda_xyz):
    """The linearized loop (fc.analysis.closed_loop_modes): held exactly, the blocked
    base mode keeps the mount's damping ratio (about 0.02); yielding (the linear regime,
    the full VS damping), every mode with a base share of at least 5 % has a damping
    ratio above 0.5, and the loop is stable."""
    robot, q0 = panda_xyz
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        held = fc.analysis.closed_loop_modes(
            robot, fc.PIVS(robot, directions="xyz", hand_tolerance=None), q0)
    slow = held.slowest_base_mode()
    assert slow.damping_ratio < 0.03 and slow.base_share > 0.9
    yielding = fc.analysis.closed_loop_modes(robot, fc.PIVS(robot, directions="xyz"), q0)
    assert yielding.stable
    base = [m for m in yielding.modes if m.base_share >= 0.05]
    assert base and min(m.damping_ratio for m in base) > 0.5


def test_held_exactly_still_warns(panda_xyz):
    robot, q0 = panda_xyz
    pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=None)
    assert type(pivs.end_tip) is EndTipTask
    caught = _first_step(pivs, robot, q0)
    assert len(caught) == 1 and "reach index 0.00609" in str(caught[0].message)


def test_where_the_end_tip_may_yield(panda_xyz):
    """Only a hand held at a point in x, y and z without an orientation task yields (on
    the 6-DOF mount too, for a base mode: tests/test_controllers_blocked_modes.py), and
    never under RLVS (its end-tip is below VS)."""
    robot, _ = panda_xyz
    assert type(fc.PIVS(robot, directions="xy").end_tip) is EndTipTask
    assert type(fc.PIVS(robot, directions="xyz", orientation=True).end_tip) is EndTipTask
    assert type(fc.RLVS(robot, directions="xyz").end_tip) is EndTipTask
    six, _ = _case(mount="6dof-heavy")
    assert type(fc.PIVS(six, directions="xyz").end_tip) is YieldingEndTipTask


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_tolerance_is_refused(panda_xyz, bad):
    robot, _ = panda_xyz
    with pytest.raises(InputError, match="hand_tolerance"):
        fc.PIVS(robot, directions="xyz", hand_tolerance=bad)


def test_task_arguments_are_checked(panda_xyz):
    robot, _ = panda_xyz
    force = ImposedForceTask(None, k=robot.k, damping_ratio=1.0)
    with pytest.raises(InputError, match="tolerance"):
        YieldingEndTipTask(force, -1.0)
    with pytest.raises(InputError, match="margin"):
        YieldingEndTipTask(force, 1e-3, margin=1.5)
    with pytest.raises(InputError, match="ImposedForceTask"):
        YieldingEndTipTask(EndTipTask(None, 1.0, 1.0), 1e-3)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="moving target"):
        YieldingEndTipTask(force, 1e-3, fc.tasks.QuinticSegment(
            np.zeros(3), np.ones(3), 0.0, 1.0))


def test_the_blocked_functional_is_what_the_null_space_cannot_move(panda_xyz):
    """The blocked direction is a base-force functional delta with delta^T H_bm Z ~ 0 on
    the hand's null space Z, with the imposed-force task's metric (G_b^-1/2) and without
    one (a singular G_b: level_reach then normalizes the rows, and so must the yield):
    checked directly, not through level_reach's formula."""
    robot, q0 = panda_xyz
    state = _predicted(robot, q0)
    for g_b in (None, [2687.0, 0.0, 2687.0]):
        pivs = fc.PIVS(robot, directions="xyz", g_b=g_b)
        _first_step(pivs, robot, q0)
        y = pivs.end_tip.hand_yield
        assert y is not None, g_b
        delta = y.base_directions[:, 0]
        J = pivs.end_tip.rows(state)
        Z = np.linalg.svd(J)[2][3:].T
        A = pivs.imposed_force.rows(state)
        scale = np.linalg.norm(A, axis=1).max()
        # the self-motion's reach along delta, per unit joint acceleration, against the
        # arm's strongest: the blocked direction's index (below 0.05) or less
        assert np.linalg.norm(delta @ A @ Z) < 0.05 * scale, g_b


def test_the_compiled_yield_is_the_python_yield(panda_xyz):
    """The C++ step's yielding end-tip task (stack.hpp) against the Python task, through
    a push that saturates the stroke (the scale and the barrier both act): the same
    trajectory to round-off (Eigen's LU and SVD instead of LAPACK's: 1e-9 of each
    signal's range over the run), and the compiled step does run."""
    require_native_core()
    robot, q0 = panda_xyz
    push = Impulse(50.0, 0.5, 0.05, direction=[0.0, 0.0, 1.0])
    fast, slow = fc.PIVS(robot, directions="xyz"), fc.PIVS(robot, directions="xyz")
    slow.compiled_step = False
    runs = [fc.simulate(robot, c, duration=1.5, q0=q0, external_force=push)
            for c in (fast, slow)]
    assert fast._compiled is not None and slow._compiled is None
    assert fast.end_tip.compiled_spec()["kind"] == "yielding_end_tip"
    a, b = runs
    hand = np.linalg.norm(a.signals["end_tip_error"], axis=1).max()
    tolerance = fc.controllers.DEFAULT_HAND_TOLERANCE
    assert hand > 0.9 * 0.7 * tolerance  # the stroke's limit (margin 0.7) was reached
    for x, y in ((a.q, b.q), (a.v, b.v), (a.tau, b.tau)):
        span = np.ptp(y, axis=0) + 1e-12
        assert np.max(np.abs(x - y) / span) < 1e-9


def test_two_blocked_directions_share_the_hand(panda_xyz):
    """Given the two weakest VS directions, the hand yields in the plane that reaches
    both (a 2 x 2 coupling mass); under a push along x the run (compiled where the core
    is) keeps the hand within the tolerance and completes with the base damped (the
    energy fraction below the held-exactly run's)."""
    robot, q0 = panda_xyz
    K = np.diag(robot.K_b).copy()
    first = fc.PIVS(robot, directions="xyz")
    _first_step(first, robot, q0)
    # a threshold between the second and the third direction's index: two are blocked
    threshold = 0.5 * (first.vs_reach[1].index + first.vs_reach[2].index)
    push = Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    pivs = fc.PIVS(robot, directions="xyz", reach_threshold=threshold)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        traj = fc.simulate(robot, pivs, duration=3.0, q0=q0, external_force=push)
        held = fc.simulate(robot, fc.PIVS(robot, directions="xyz", hand_tolerance=None),
                           duration=3.0, q0=q0, external_force=push)
    y = pivs.end_tip.hand_yield  # what the run decided at its first step
    assert y is not None and y.hand_directions.shape == (3, 2)
    np.testing.assert_allclose(y.hand_directions.T @ y.hand_directions, np.eye(2), atol=1e-12)
    assert np.linalg.cond(y.coupling_mass) < 20.0
    assert traj.completed
    # within the tolerance (0.9 mm by default): each direction by 0.9 / sqrt(2) mm
    hand = np.linalg.norm(traj.signals["end_tip_error"], axis=1).max()
    assert hand <= 1.01 * fc.controllers.DEFAULT_HAND_TOLERANCE
    assert arms_run.energy_fraction(traj, K, 0.5, 2.05) < \
        arms_run.energy_fraction(held, K, 0.5, 2.05)


def test_a_hard_push_meets_the_barrier(panda_xyz):
    """A 500 N push (ten times the study's) along z: the scale alone would not keep the
    hand within the stroke, the barrier (critically damped, with the hand's stiffness)
    does once the push is over (from 50 ms after it): along the yield direction within
    1 % of the tolerance (measured: 0.13 %; an underdamped barrier, with the hand's own
    K_v, went 0.5 % over, and 8.7 % during the push against 6.0 %). While the push
    acts the controller does not know it (the predicted base acceleration leaves it
    out), and the hand is pushed off its reference as a hand held exactly is: the
    excursion beyond the bound is at most twice the held-exactly run's error."""
    robot, q0 = panda_xyz
    push = Impulse(500.0, 0.5, 0.05, direction=[0.0, 0.0, 1.0])
    pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=5e-4)
    traj = fc.simulate(robot, pivs, duration=1.5, q0=q0, external_force=push)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        held = fc.simulate(robot, fc.PIVS(robot, directions="xyz", hand_tolerance=None),
                           duration=1.5, q0=q0, external_force=push)
    assert traj.completed and held.completed
    along = np.abs(traj.signals["end_tip_error"] @ pivs.end_tip.hand_yield.hand_directions)
    after = traj.t >= 0.6  # ten of the barrier loop's 5 ms time constants after the push
    assert 0.9 * 5e-4 < along[after].max() <= 1.01 * 5e-4
    pushed = np.linalg.norm(held.signals["end_tip_error"], axis=1).max()
    assert along.max() <= 5e-4 + 2.0 * pushed


def test_pfvs_yields_normal_to_its_path(panda_xyz):
    """PFVS on the Panda's x-y-z mount: with the path's normals (y, z) held, the VS
    level reaches a base direction by less than half of its damping, so the end-tip
    yields within the path's normal plane (the y-z plane for a path along x); a push
    along z is damped below the issue's 0.04 % while PFVS held exactly keeps more."""
    robot, q0 = panda_xyz
    pfvs = fc.PFVS(robot)
    assert isinstance(pfvs.tasks[0], fc.tasks.YieldingPathFollowingTask)
    _first_step(pfvs, robot, q0)
    y = pfvs.tasks[0].hand_yield
    assert y is not None
    np.testing.assert_allclose(y.hand_directions[0], 0.0, atol=1e-12)  # nothing along x
    K = np.diag(robot.K_b).copy()
    push = Impulse(50.0, 0.5, 0.05, direction=[0.0, 0.0, 1.0])
    runs = [fc.simulate(robot, c, duration=3.0, q0=q0, external_force=push)
            for c in (fc.PFVS(robot), fc.PFVS(robot, hand_tolerance=None))]
    yielding, held = (arms_run.energy_fraction(r, K, 0.5, 2.05) for r in runs)
    assert yielding < 4e-4 and yielding < held
    normal = runs[0].signals["end_tip_error"][:, 1:]  # from the path point: y, z
    assert np.linalg.norm(normal, axis=1).max() <= 1.01 * fc.controllers.DEFAULT_HAND_TOLERANCE


def test_no_yield_with_a_desired_force_or_base_velocity(panda_xyz):
    """With F_m^des or V_b^des the imposed-force task's reference is not the damping
    alone, which is what the yield realizes: the hand is then held exactly (and the
    reach warning says so)."""
    robot, q0 = panda_xyz
    for kwargs in ({"f_m_des": [1.0, 0.0, 0.0]}, {"v_b_des": [0.0, 0.0, 1e-3]}):
        pivs = fc.PIVS(robot, directions="xyz", **kwargs)
        assert len(_first_step(pivs, robot, q0)) == 1
        assert pivs.end_tip.hand_yield is None


def test_the_printed_stack_says_what_the_hand_may_do_and_does(panda_xyz):
    """print(controller): before a run, that the hand may yield and by how much; after
    its first step, along which world direction and for which reach index."""
    robot, q0 = panda_xyz
    pivs = fc.PIVS(robot, directions="xyz", hand_tolerance=4e-4)
    assert "yields up to 0.4 mm where it blocks VS" in repr(pivs)
    _first_step(pivs, robot, q0)
    text = repr(pivs)
    u = pivs.end_tip.hand_yield.hand_directions[:, 0]
    assert f"yields up to 0.4 mm along [{u[0]:+.2f}, {u[1]:+.2f}, {u[2]:+.2f}]" in text
    assert "reach index 0.00609" in text
    assert "yields" not in repr(fc.PIVS(robot, directions="xyz", hand_tolerance=None))
