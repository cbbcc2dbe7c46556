"""`flexctrl run` of the free-floating scenarios (issue 17): the shipped TOML files parse,
run beside the fixed-base baseline, save runs that load again (their spec rebuilds the
free-flyer robot) and draw their figure."""

from __future__ import annotations

import numpy as np

import flexctrl as fc
from flexctrl.cli import main
from flexctrl.studies.runfile import read_scenario, scenario_robot, shipped_scenarios


def test_the_free_floating_scenarios_are_shipped_and_parse():
    """Both scenarios are shipped; their robots are free-floating (no spring, no gravity)."""
    assert {"satellite-panda", "planar-free-floating"} <= set(shipped_scenarios())
    for name, n in (("satellite-panda", 7), ("planar-free-floating", 4)):
        robot = scenario_robot(read_scenario(name))
        assert robot.free_floating and robot.n == n
        assert np.all(robot.model.gravity.linear == 0.0)


def test_flexctrl_run_of_the_planar_benchmark(tmp_path, capsys):
    """`flexctrl run planar-free-floating`: both runs complete, the run file reloads as a
    free-flyer trajectory (7 base coordinates in q, 6 in v), its robot rebuilds from the
    saved spec, and the figure is written."""
    assert main(["run", "planar-free-floating", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "GeneralizedJacobian: completed" in out and "FixedBaseJacobian: completed" in out
    traj = fc.Trajectory.load(tmp_path / "planar_free_floating.npz")
    assert traj.q.shape[1] == 11 and traj.v.shape[1] == 10 and traj.k == 6
    assert traj.arm_q().shape == (len(traj), 4)
    robot = fc.robot_from_spec(traj.metadata["robot_spec"])
    assert robot.free_floating
    assert (tmp_path / "planar_free_floating.png").stat().st_size > 10_000


def test_meshcat_animates_a_free_floating_run(tmp_path):
    """Meshcat draws a free-flyer run: each frame places the end body where Pinocchio puts
    it for the sampled configuration, the base pose exaggerated along the group (the
    twist from the start, times 3, applied by pin.integrate); a saved run exports to a
    self-contained HTML page."""
    import pinocchio as pin

    from flexctrl.controllers.free_floating import GeneralizedJacobianControl
    from flexctrl.model import free_floating as ff
    from flexctrl.views.meshcat import MeshcatView, export_html

    robot = ff.planar_benchmark()
    q0 = robot.configuration([0.3, 0.6, 0.6, 0.6])
    traj = fc.simulate(robot, GeneralizedJacobianControl(robot, (-0.2, 0.0, 0.0), 1.0),
                       duration=1.0, control_period=1e-3, q0=q0)
    view = MeshcatView(robot)
    try:
        anim = view.animate(traj, exaggeration=3.0, fps=10.0, play=False)
        node = next(p for p in anim.clips if str(p.lower()).endswith("end_effector_0"))
        track = anim.clips[node].tracks["position"]
        data = robot.model.createData()
        for frame, value in zip(track.frames[::3], track.values[::3], strict=True):
            i = int(np.searchsorted(traj.t, frame / 10.0 - 1e-12))
            twist = pin.difference(robot.model, traj.q[0], traj.q[i])
            twist[6:] = 0.0
            q = traj.q[i].copy()
            q[:7] = pin.integrate(robot.model, traj.q[0], 3.0 * twist)[:7]
            pin.framesForwardKinematics(robot.model, data, q)
            fid = robot.model.getFrameId("end_effector")
            np.testing.assert_allclose(value, data.oMf[fid].translation, atol=1e-9)
    finally:
        view.close()
    html = export_html(traj.save(tmp_path / "run.npz"), tmp_path / "run.html")
    assert html.stat().st_size > 500_000


def test_write_urdf_refuses_a_free_flyer_mount(tmp_path):
    """A mounted free-flyer base has no URDF export (yet): a clear error, no file; a URDF
    robot with a floating joint is its own file and is written as it is."""
    import pytest

    from flexctrl.errors import ModelError
    from flexctrl.model import free_floating as ff

    with pytest.raises(ModelError, match="free-flyer"):
        fc.write_urdf(ff.satellite_panda(), tmp_path / "sat.urdf")
    assert not (tmp_path / "sat.urdf").exists()
    written = fc.write_urdf(ff.planar_benchmark(), tmp_path / "planar.urdf")
    assert fc.load_robot(written).free_floating
