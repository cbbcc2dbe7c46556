"""The mounted Panda's and UR5's dynamics against an independent engine, MuJoCo.

The MuJoCo models are built by ``flexctrl/sim/mujoco_plant.py`` from the arms' original URDFs
(MuJoCo's own URDF importer) plus the mount parameters of ``robot.spec``; nothing that
Pinocchio computed enters them. At seeded random states (q within the joint limits, the
base deflected by up to 5 cm / 0.05 rad, v uniform in [-1, 1]) we compare

* the joint-space inertia matrix: ``mj_fullM`` after ``mj_forward`` vs ``state.H``;
* the bias force (gravity + Coriolis/centrifugal): ``qfrc_bias`` vs ``state.c``;
* spring + damper: ``qfrc_passive`` vs ``-K (q - q_rest) - D v`` from flexctrl's
  ``stiffness_matrix`` / ``damping_matrix`` / ``q_rest``;

and, end to end, the free response (zero torque, gravity on) of ``fc.simulate`` against
MuJoCo's RK4 with the same step.

Tolerance of the state checks: 1e-8 relative to the norm of the compared matrix/vector
(the issue's requirement). Both engines evaluate exact closed forms of the same rigid-body
model in double precision; we measured at most 4e-16 relative on every case, so 1e-8
leaves round-off far behind while any modelling difference (a mass, a placement, an axis,
a sign: the mass of the Panda's hand alone is 2 % of the arm) is orders of magnitude above.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.sim.mujoco_coordinates import joint_names
from flexctrl.sim.mujoco_model import mounted_robot_model
from tests.mujoco_models import full_mass_matrix

SIX = ("x", "y", "z", "rx", "ry", "rz")
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
#: the prototype's Panda posture of issue 11 (rad)
PANDA_POSTURE = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
RTOL = 1e-8


def _panda(axes, **extra) -> fc.FlexibleBaseRobot:
    stiffness = [5e4 if a in "xyz" else 5e3 for a in axes]
    damping = [50.0 if a in "xyz" else 5.0 for a in axes]
    return fc.mount_on_compliant_base(
        "panda", axes=axes, base_mass=20.0, base_stiffness=stiffness,
        base_damping=damping, base_inertia=0.5 * np.eye(3), joint_damping=0.1,
        end_tip_frame="panda_hand_tcp", **({"locked_joints": PANDA_FINGERS} | extra))


def _ur5(axes) -> fc.FlexibleBaseRobot:
    # distinct values per axis and joint, a full base inertia and a tilted, offset mount:
    # a swapped axis, a transposed inertia or a mount read the wrong way round shows
    k = len(axes)
    mount = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.05, -0.02, 0.1]))
    return fc.mount_on_compliant_base(
        "ur5", axes=axes, base_mass=8.0,
        base_stiffness=[2e4, 3e4, 4e4, 2e3, 3e3, 4e3][:k],
        base_damping=[20.0, 30.0, 40.0, 2.0, 3.0, 4.0][:k],
        base_inertia=[[0.3, 0.01, 0.02], [0.01, 0.4, 0.03], [0.02, 0.03, 0.5]],
        joint_damping=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], end_tip_frame="tool0", mount=mount)


CASES = {
    "panda_xyz": lambda: _panda(("x", "y", "z")),
    "panda_6dof": lambda: _panda(SIX),
    # fingers welded open (0.02 m, 0.03 m): the locked position must reach both engines
    "panda_xyz_fingers_open": lambda: _panda(
        ("x", "y", "z"), locked_joints={PANDA_FINGERS[0]: 0.02, PANDA_FINGERS[1]: 0.03}),
    "ur5_xy": lambda: _ur5(("x", "y")),
    "ur5_6dof": lambda: _ur5(SIX),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request) -> tuple[fc.FlexibleBaseRobot, mujoco.MjModel]:
    robot = CASES[request.param]()
    return robot, mounted_robot_model(robot, timestep=1e-4)


def _random_state(robot: fc.FlexibleBaseRobot, rng: np.random.Generator):
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi)
    q[: robot.k] = rng.uniform(-0.05, 0.05, robot.k)
    return q, rng.uniform(-1.0, 1.0, robot.nv)


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_same_coordinates(case):
    """MuJoCo's qpos/qvel are flexctrl's q/v, coordinate by coordinate: base joints root
    first, then the arm's joints (fingers removed), all one-DOF so nq = nv."""
    robot, model = case
    assert model.nq == model.nv == robot.nq == robot.nv
    assert joint_names(model) == list(robot.model.names)[1:]
    one_dof = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    assert {int(t) for t in model.jnt_type} <= one_dof
    # nothing in the MuJoCo model adds a force flexctrl does not have
    assert not model.dof_armature.any() and not model.dof_frictionloss.any()
    assert not model.jnt_limited.any() and model.ngeom == 0


def test_dynamics_match_mujoco(case):
    """H, bias (gravity + Coriolis) and spring + damper forces agree to 1e-8 relative at
    six seeded random states (see the module docstring for the tolerance)."""
    robot, model = case
    data = mujoco.MjData(model)
    rng = np.random.default_rng(20260611)
    worst = np.zeros(3)
    for _ in range(6):
        q, v = _random_state(robot, rng)
        data.qpos[:] = q
        data.qvel[:] = v
        mujoco.mj_forward(model, data)
        state = robot.state(q, v)
        passive = (-(robot.stiffness_matrix @ (q - robot.q_rest))
                   - robot.damping_matrix @ v)
        errors = [_relative(full_mass_matrix(model, data), state.H),
                  _relative(data.qfrc_bias, state.c),
                  _relative(data.qfrc_passive, passive)]
        worst = np.maximum(worst, errors)
        assert errors[0] < RTOL, f"mass matrix differs by {errors[0]:.2e} relative"
        assert errors[1] < RTOL, f"bias force differs by {errors[1]:.2e} relative"
        assert errors[2] < RTOL, f"passive force differs by {errors[2]:.2e} relative"
    print(f"{robot.name}: worst relative difference H {worst[0]:.1e}, c {worst[1]:.1e}, "
          f"spring+damper {worst[2]:.1e}")


def test_free_response_matches_mujoco_rk4(case):
    """Zero torque for 0.2 s from the static equilibrium of the prototype's posture (the
    Panda) or the UR5 at rest, with a random initial velocity: flexctrl's simulator and
    MuJoCo's RK4 at the same 1e-4 s step, compared at every 1 ms sample.

    Tolerance 1e-11 (m, rad and m/s, rad/s): both are the classical RK4 with the same
    step on the same ODE, so they differ by round-off only; we measured at most 9e-16 in
    q and 2e-14 in v. 1e-11 lies below the RK4 truncation error at this step (the
    difference between steps 1e-4 and 5e-5 s: 1e-12 in q, 6e-11 in v for the Panda), so
    a different integration (another step, a missing stage, a force held over the step)
    fails, while the arm moves by up to 0.7 rad (checked) as it falls under gravity."""
    robot, model = case
    rng = np.random.default_rng(7)
    arm_q = (PANDA_POSTURE if robot.n == 7
             else [0.0, -1.2, 1.0, -0.5, 1.2, 0.3])
    q0 = robot.equilibrium(arm_q)
    v0 = rng.uniform(-0.5, 0.5, robot.nv)
    traj = fc.simulate(robot, None, duration=0.2, q0=q0, v0=v0, control_period=1e-3,
                       integration_step=1e-4)
    assert traj.status == "completed", traj.message

    data = mujoco.MjData(model)
    data.qpos[:] = q0
    data.qvel[:] = v0
    q, v = [data.qpos.copy()], [data.qvel.copy()]
    for _ in range(len(traj.t) - 1):
        mujoco.mj_step(model, data, nstep=10)
        q.append(data.qpos.copy())
        v.append(data.qvel.copy())
    q, v = np.array(q), np.array(v)
    assert data.time == pytest.approx(traj.t[-1] - traj.t[0], abs=1e-12)
    assert np.ptp(q[:, robot.k:], axis=0).max() > 0.05  # the arm really moves
    assert np.ptp(q[:, : robot.k], axis=0).max() > 1e-4  # and so does the base
    dq, dv = np.abs(traj.q - q).max(), np.abs(traj.v - v).max()
    print(f"{robot.name}: free response max |dq| {dq:.1e}, max |dv| {dv:.1e}")
    assert dq < 1e-11 and dv < 1e-11, (dq, dv)
