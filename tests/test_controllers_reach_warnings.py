"""What a VS controller's first step says about reach (flexctrl.controllers.reach_warnings):
below a VS level that comes first (RLVS), an end-tip direction the motion VS leaves can
hardly move is named with its reach index, the warning is silent where the end-tip can be
held, and the runs bear it out: the warned start diverges under the arms spec's push, the
silent one settles."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg

import flexctrl as fc
from flexctrl.controllers import EndTipReachWarning, VSReachWarning
from flexctrl.controllers.reach_warnings import end_tip_reach
from flexctrl.sim.profiles import Impulse

from .conftest import arms_start

ARM = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


def _first_step(controller, robot, q0):
    controller.reset()
    controller(0.0, q0, np.zeros(robot.nv), None)
    return controller


def _panda_on(axes):
    return fc.mount_on_compliant_base(
        "panda", axes=axes, base_mass=20.0, base_stiffness=[5e4] * len(axes),
        base_damping=[50.0] * len(axes), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


def test_rlvs_names_the_end_tip_direction_vs_leaves_out_of_reach():
    """The Panda on the arms spec's heavy x-y-z mount, documented posture: RLVS's VS level
    (3 rows) comes first, and in what it leaves the end-tip can hardly move along about
    world z (reach index 0.0058). The warning names the direction and the index; the index
    is checked against its meaning, computed here with scipy's null space: the least joint
    acceleration that moves the end-tip (its rows each of unit length) by a unit along that
    direction without changing the VS rows is 1/(index sigma_max) (to 1e-6: SVD round-off),
    more than 10x the one along any other direction.
    PIVS, the end-tip first, does not warn."""
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    with pytest.warns(EndTipReachWarning, match=r"\+1\.00 z: reach index 0\.00576") as record:
        rlvs = _first_step(fc.RLVS(robot), robot, q0)
    assert "RLVS on 'panda_on_xyz_base'" in str(record[0].message)
    weakest, *others = end_tip_reach(rlvs)
    assert weakest.index < 0.05 < min(r.index for r in others)
    done, slot = rlvs._done, rlvs._slot
    J = done[slot[rlvs.end_tip]].rows
    Z = scipy.linalg.null_space(done[slot[rlvs.imposed_force]].rows)
    norms = np.linalg.norm(J, axis=1)
    JZ = (J / norms[:, None]) @ Z
    def effort(r):  # the direction in the rows' normalized coordinates (W d, W = 1/norms)
        u = r.direction / norms
        return np.linalg.norm(np.linalg.pinv(JZ) @ (u / np.linalg.norm(u)))

    effort = [effort(r) for r in (weakest, *others)]
    full = np.linalg.svd(J / norms[:, None], compute_uv=False)[0]
    assert effort[0] == pytest.approx(1.0 / (weakest.index * full), rel=1e-6)
    assert effort[0] > 10.0 * max(effort[1:])
    with warnings.catch_warnings():
        warnings.simplefilter("error", EndTipReachWarning)
        _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)


def test_the_warned_start_diverges_and_a_start_it_is_silent_at_settles():
    """What the warning predicts, in runs: the start above under the arms spec's 50 N push
    along x for 50 ms diverges (the arm's speed leaves its bound within 0.5 s of the
    push), while the same Panda, posture and push on a mount of x alone (VS's one row
    leaves the end-tip every direction) raises no EndTipReachWarning, completes, and ends
    more than 100x below the rigid arm's late base energy (measured 1070x)."""
    push = Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EndTipReachWarning)
        warned = fc.simulate(robot, fc.RLVS(robot), duration=4.0, q0=q0, external_force=push)
    assert warned.status == "diverged" and warned.t[-1] < 1.1
    one = _panda_on(("x",))
    q1 = one.equilibrium(ARM)
    push1 = Impulse(50.0, 0.5, 0.05, direction=[1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", EndTipReachWarning)
        warnings.simplefilter("ignore", VSReachWarning)
        silent = fc.simulate(one, fc.RLVS(one), duration=4.0, q0=q1, external_force=push1)
    rigid = fc.simulate(one, fc.RigidArm(one), duration=4.0, q0=q1, external_force=push1)
    assert silent.status == "completed"
    late = fc.compare_runs(silent, rigid, window=(2.5, 4.0), stiffness=np.diag(one.K_b).copy())
    assert late.late_energy_reference / late.late_energy > 100.0


def test_no_end_tip_reach_without_an_exact_end_tip_level_below_vs():
    """The check reads only an end-tip held exactly below VS: the end-tip first (PIVS,
    PFVS) or below a damped level, and a stack whose end-tip is not in it, give none."""
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    for controller in (fc.PIVS(robot, directions="xyz"), fc.PFVS(robot)):
        assert end_tip_reach(_first_step(controller, robot, q0)) == ()
    damped = fc.RLVS(robot)
    methods = list(damped.solver.methods)
    methods[1] = fc.DampedLevel(0.05)
    damped.solver = damped._solver = fc.HierarchicalSolver(tuple(methods), damped.solver.rcond)
    assert end_tip_reach(_first_step(damped, robot, q0)) == ()
