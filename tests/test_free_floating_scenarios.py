"""`flexctrl run` of the free-floating scenarios (issue 17): the shipped TOML files parse,
run beside the fixed-base baseline, save runs that load again (their spec rebuilds the
free-flyer robot) and draw their figure."""

from __future__ import annotations

import numpy as np

import flexctrl as fc
from flexctrl.cli import main
from flexctrl.robot_scenario import read_scenario, scenario_robot, shipped_scenarios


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
