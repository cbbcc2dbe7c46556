"""Nothing is specific to the paper's robot: a UR5 from example-robot-data on a
compliant x-y base (k = 2, n = 6, a 3-D end-tip task, m = 3)."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.tasks import EndTipTask, ImposedForceTask

from .test_tasks import _along_motion


@pytest.fixture(scope="module")
def ur5():
    path, packages = fc.example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    return fc.mount_on_compliant_base(path, axes=("x", "y"), base_mass=5.0,
                                      base_stiffness=[2000.0, 3000.0], base_damping=5.0,
                                      joint_damping=0.5, end_tip_frame="tool0",
                                      package_dirs=[packages])


@pytest.fixture
def q0(ur5):
    q = ur5.q_rest.copy()
    q[2:] = [0.3, -1.0, 1.2, -0.5, 1.0, 0.2]
    return q


def test_the_ur5_loads_on_an_xy_base(ur5):
    assert (ur5.k, ur5.n) == (2, 6)
    np.testing.assert_allclose(ur5.base_axes, [[1, 0, 0], [0, 1, 0]])
    assert ur5.visual_model is not None and ur5.visual_model.ngeoms == 7
    assert ur5.base_mass > 5.0  # the UR5's own base link rides on the compliant base


def test_energy_with_gravity_is_conserved(ur5, q0, rng):
    # Gravity acts on this arm (potential energy -M g . c); without dampers and torque
    # kinetic + spring + gravity energy is constant. RK4 at 0.5 ms over 2 s: measured
    # 2e-9 relative; bound 1e-7.
    path, packages = fc.example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    lossless = fc.mount_on_compliant_base(path, axes=("x", "y"), base_mass=5.0,
                                          base_stiffness=[2000.0, 3000.0], base_damping=0.0,
                                          joint_damping=0.0, end_tip_frame="tool0",
                                          package_dirs=[packages])
    v0 = rng.uniform(-0.5, 0.5, lossless.nv)
    traj = fc.simulate(lossless, None, duration=2.0, q0=q0, v0=v0, integration_step=5e-4)
    E = np.array([lossless.state(q, v).total_energy for q, v in zip(traj.q, traj.v,
                                                                     strict=True)])
    assert np.ptp([lossless.state(q).potential_energy for q in traj.q[::200]]) > 1.0
    assert np.abs(E - E[0]).max() / abs(E[0]) < 1e-7


def test_tasks_are_exact_for_the_ur5(ur5, q0, rng):
    tip = EndTipTask([0.5, 0.3, 0.3], K_p=1.0, K_v=1.0, directions="xyz")
    force = ImposedForceTask(G_b=0.0, k=2)
    for _ in range(4):
        q = q0 + rng.normal(0.0, 0.3, ur5.nq)
        v = rng.normal(0.0, 1.0, ur5.nv)
        acc = rng.normal(0.0, 2.0, ur5.nv)
        s = ur5.state(q, v, base_acceleration=acc[:2])
        e, f = tip.evaluate(s, 0.0), force.evaluate(s, 0.0)
        np.testing.assert_allclose(e.rows @ acc[2:] + e.drift,
                                   _along_motion(ur5, q, v, acc, lambda st: st.end_tip_position),
                                   atol=5e-6)
        moment = _along_motion(ur5, q, v, acc, lambda st: st.arm_moment)
        np.testing.assert_allclose(f.rows @ acc[2:] + f.drift, moment, atol=5e-5)


def test_vibration_suppression_on_the_ur5(ur5, q0):
    # The paper's PIVS law (beta_max, no posture level, measured base acceleration)
    # with a 3-D end-tip task and a 2-D imposed-force task: 5 rows for 6 joints,
    # the Singularity-Consistent solver's wide (Gram) form. With g_b = 150 N s/m on
    # both base axes the push is damped out while the end-tip is held; without it
    # (g_b = 0) the base keeps ringing on its 5 N s/m dampers.
    x0 = ur5.state(q0).end_tip_position
    push = fc.Impulse(50.0, 0.5, 0.05, direction=(1.0, 0.5))
    runs = {g: fc.simulate(ur5, fc.PIVS.paper(ur5, x0, directions="xyz", g_b=[g, g],
                                                        beta_max=1e12),
                           duration=3.0, q0=q0, external_force=push) for g in (0.0, 150.0)}
    for traj in runs.values():
        assert traj.completed
        assert np.abs(traj.signals["end_tip_error"]).max() < 1e-5
    late = {g: np.abs(traj.base_deflection[traj.t > 2.0]).max() for g, traj in runs.items()}
    assert late[150.0] < 0.05 * late[0.0]
    # the logged singularity measure of the wide stack: sqrt(det(A A^T)), beta = 1/det(A A^T)
    traj = runs[150.0]
    np.testing.assert_allclose(traj.signals["beta"], 1.0 / traj.signals["det_A"] ** 2,
                               rtol=1e-6)
