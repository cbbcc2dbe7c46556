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
from flexctrl.controllers import EndTipReachWarning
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
    about 100x the one along the next direction (0.60 / 0.0058; asserted at 10x). PIVS, the
    end-tip first, does not warn."""
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    with pytest.warns(EndTipReachWarning) as record:
        rlvs = _first_step(fc.RLVS(robot), robot, q0)
    text = str(record.pop(EndTipReachWarning).message)
    assert text.startswith("RLVS on 'panda_on_xyz_base': below the VS level, end_tip held")
    assert "-0.07 world x +1.00 world z: reach index 0.00576" in text
    weakest, *others = end_tip_reach(rlvs)
    assert weakest.index < 0.05 < min(r.index for r in others)
    done, slot = rlvs._done, rlvs._slot
    J = done[slot[rlvs.end_tip]].rows
    Z = scipy.linalg.null_space(done[slot[rlvs.imposed_force]].rows)
    norms = np.linalg.norm(J, axis=1)
    JZ = (J / norms[:, None]) @ Z

    def least_acceleration(r):  # the direction in the rows' normalized coordinates
        u = r.direction / norms
        return np.linalg.norm(np.linalg.pinv(JZ) @ (u / np.linalg.norm(u)))

    needed = [least_acceleration(r) for r in (weakest, *others)]
    full = np.linalg.svd(J / norms[:, None], compute_uv=False)[0]
    assert needed[0] == pytest.approx(1.0 / (weakest.index * full), rel=1e-6)
    assert needed[0] > 10.0 * max(needed[1:])
    with warnings.catch_warnings():
        warnings.simplefilter("error", EndTipReachWarning)
        _first_step(fc.PIVS(robot, directions="xyz"), robot, q0)


def test_the_warning_reads_the_end_tip_directions_and_the_threshold():
    """The same start: with the end-tip held along world x and z only, its direction is
    mapped through the task's selection to the world (-0.07 x +1.00 z at index 0.0249);
    along y and z the end-tip stays in reach (0.104: no warning). reach_threshold is the
    cut-off: 0.005 leaves the x-y-z end-tip's 0.00576 alone, 0.01 warns. With the
    orientation held too the level has 6 rows for the 4 joints VS leaves: two directions
    at index 0, named over the position's and the orientation's world axes."""
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    with pytest.warns(EndTipReachWarning, match=r"-0\.07 world x \+1\.00 world z: reach "
                      r"index 0\.0249"):
        _first_step(fc.RLVS(robot, directions="xz"), robot, q0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", EndTipReachWarning)
        _first_step(fc.RLVS(robot, directions="yz"), robot, q0)
        _first_step(fc.RLVS(robot, reach_threshold=0.005), robot, q0)
    with pytest.warns(EndTipReachWarning, match="reach index 0.00576"):
        _first_step(fc.RLVS(robot, reach_threshold=0.01), robot, q0)
    with pytest.warns(EndTipReachWarning) as record:
        oriented = _first_step(fc.RLVS(robot, orientation=True), robot, q0)
    text = str(record.pop(EndTipReachWarning).message)
    assert "end_tip+end_tip_orientation held exactly" in text
    assert text.count("reach index 0;") + text.count("reach index 0,") == 2
    assert "world r" in text
    assert [r.index for r in end_tip_reach(oriented)][:2] == pytest.approx([0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("axes", [("x",), ("z",), ("x", "y")])
def test_the_warned_start_diverges_and_starts_it_is_silent_at_settle(axes):
    """What the warning predicts, in runs. The start above, pushed by the arms spec's 50 N
    along x for 50 ms from 0.5 s, diverges within 0.5 s of the push's end (the arm's
    speed leaves its bound; measured at 0.857 s), and without the push the same run
    completes its 4 s: the push, not the start, sets it off. The same Panda, posture and
    push on a mount of x alone, z alone or x and y (VS's rows leave the end-tip every
    direction) raise no EndTipReachWarning, complete, and end more than 100x below the
    rigid arm's late base energy (measured 1070x, 1340x, 1070x)."""
    push = Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EndTipReachWarning)
        warned = fc.simulate(robot, fc.RLVS(robot), duration=4.0, q0=q0, external_force=push)
        calm = fc.simulate(robot, fc.RLVS(robot), duration=4.0, q0=q0)
    assert warned.status == "diverged" and 0.55 < warned.t[-1] < 1.05
    assert "speed of arm joint" in warned.message
    assert calm.status == "completed"
    other = _panda_on(axes)
    q1 = other.equilibrium(ARM)
    push1 = Impulse(50.0, 0.5, 0.05, direction=np.eye(len(axes))[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", EndTipReachWarning)
        silent = fc.simulate(other, fc.RLVS(other), duration=4.0, q0=q1, external_force=push1)
    rigid = fc.simulate(other, fc.RigidArm(other), duration=4.0, q0=q1, external_force=push1)
    assert silent.status == "completed"
    K = np.diag(other.K_b).copy()
    late = fc.compare_runs(silent, rigid, window=(2.5, 4.0), stiffness=K)
    assert late.late_energy_reference / late.late_energy > 100.0


def test_which_levels_the_check_reads():
    """Only a level below VS that holds an end-tip task exactly: not the end-tip first
    (PIVS), not a PFVS whose measured end-tip is outside its stack (its path task is
    first), not an end-tip level solved by a DampedLevel, and nothing before a run's
    first step; but a path-following task held below VS in a stack built by hand is read
    (its two normal rows: along y, the path's normals x and z, one at index 0.0249)."""
    robot, q0 = arms_start("panda", "xyz-heavy", 0)
    assert end_tip_reach(_first_step(fc.PIVS(robot, directions="xyz"), robot, q0)) == ()
    pfvs = _first_step(fc.PFVS(robot), robot, q0)
    assert pfvs.end_tip not in pfvs.tasks and end_tip_reach(pfvs) == ()
    assert end_tip_reach(fc.RLVS(robot)) == ()
    damped = fc.RLVS(robot)
    methods = list(damped.solver.methods)
    methods[1] = fc.DampedLevel(0.05)
    damped.solver = damped._solver = fc.HierarchicalSolver(tuple(methods), damped.solver.rcond)
    assert end_tip_reach(_first_step(damped, robot, q0)) == ()
    rlvs = fc.RLVS(robot)
    path = fc.PathFollowingTask(None, (0.0, 1.0, 0.0), 100.0, 20.0, plane="xyz")
    stack = fc.VSController(robot, [fc.Level(rlvs.imposed_force, fc.DampedLevel(0.3)),
                                    fc.Level(path)], end_tip=path,
                            imposed_force=rlvs.imposed_force, name="by hand",
                            base_acceleration="predicted")
    with pytest.warns(EndTipReachWarning, match="path_following held exactly"):
        _first_step(stack, robot, q0)
    reach = end_tip_reach(stack)
    assert len(reach) == 2 and reach[0].index == pytest.approx(0.0249, abs=5e-5)
