"""Your robot from a TOML scenario, and on the command line (``flexctrl run``)."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.cli import main
from flexctrl.errors import InputError
from flexctrl.studies.runfile import read_scenario, run_scenario, shipped_scenarios

SMALL = """
[robot]
arm = "panda"
axes = ["x", "y", "z"]
base_mass = 20.0
base_stiffness = 5e4
base_damping = 50.0
joint_damping = 0.1
end_tip_frame = "panda_hand_tcp"
locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]

[start]
arm_q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

[push]
magnitude = 50.0
start = 0.1
duration = 0.05
direction = [1.0, 0.0, 0.0]

[controller]
type = "PIVS"
directions = "xyz"

[run]
duration = 0.4
"""


def test_the_shipped_scenarios_parse():
    assert {"panda-6dof", "panda-xyz"} <= set(shipped_scenarios())
    for name in ("panda-6dof", "panda-xyz"):
        scenario = read_scenario(name)
        assert scenario["controller"]["type"] == "PIVS"


def test_a_scenario_runs_the_robot_it_names(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(SMALL)
    traj = run_scenario(read_scenario(path))
    assert traj.completed and traj.metadata["robot_spec"]["arm"] == "panda"
    # started at the static equilibrium: before the push the base does not move
    before = traj.t < 0.1
    assert np.abs(traj.base_deflection[before] - traj.base_deflection[0]).max() < 1e-12
    assert traj.base_deflection[0, 2] < -5e-3  # the z spring carries the weight
    assert np.abs(traj.base_deflection[~before] - traj.base_deflection[0]).max() > 1e-4


@pytest.mark.parametrize(("edit", "culprit"), [
    (("[run]", "[runs]"), "runs"),
    (("base_mass", "base_masss"), "base_masss"),
    (('type = "PIVS"', 'type = "LQR"'), "LQR"),
    (("duration = 0.4", "duration = 0.4\nspeed = 1"), "speed"),
    (('arm = "panda"', 'arm = "panda'), "not valid TOML"),
    (('directions = "xyz"', 'directions = "xyz"\ngain = 3.0'), r"gain.*\[controller\]"),
    (("magnitude = 50.0", ""), r"\[push\] needs \['magnitude'\]"),
])
def test_a_bad_scenario_is_refused_naming_the_culprit(tmp_path, edit, culprit):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace(*edit))
    with pytest.raises(InputError, match=culprit):
        read_scenario(path)


def test_a_push_direction_of_the_wrong_length_names_it(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace("direction = [1.0, 0.0, 0.0]", "direction = [1.0, 0.0]"))
    with pytest.raises(InputError, match=r"\[push\] direction has 2 values.*k = 3"):
        run_scenario(read_scenario(path))


def test_flexctrl_run_writes_the_run_and_its_figure(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(SMALL)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "completed" in out and "peak base deviation" in out
    traj = fc.Trajectory.load(tmp_path / "out" / "mine.npz")
    assert traj.k == 3 and traj.n == 7
    assert (tmp_path / "out" / "mine.png").stat().st_size > 10_000
    assert main(["run", str(tmp_path / "missing.toml")]) == 2


def test_every_key_a_scenario_may_hold_has_a_type_in_the_schema():
    # the keys a table accepts and the types they may hold are two tables: a key
    # accepted but missing from SCHEMA would be refused as "cannot be given in a file"
    from flexctrl.studies import runfile as rs

    assert rs._MOUNT_KEYS | rs._URDF_KEYS <= set(rs.SCHEMA["robot"])
    for table, keys in rs._KEYS.items():
        assert keys <= set(rs.SCHEMA[table]), table
