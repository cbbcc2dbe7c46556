"""Robot sweeps: any arm on a compliant mount, the VS run beside its references, one
engine with the paper robot's sweeps (flexctrl.studies.arms, flexctrl.studies.kinds)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper import sweeps as scenario
from flexctrl.paper.sweeps import COLUMNS, PAPER, row_key
from flexctrl.studies import load_spec, parse_spec, read_rows, run_sweep
from flexctrl.studies.arms import ARMS, MOUNTS, OUTCOME_COLUMNS, complete
from flexctrl.studies.arms_run import (
    arm_configuration,
    build_robot,
    energy_fraction,
    posture_angles,
)
from flexctrl.studies.arms_table import arms_table
from flexctrl.studies.kinds import ROBOT

#: 1.0 s runs, the push at 0.5 s for 50 ms: late window [0.65, 1.0] s, energy fraction
#: over t >= 0.85 s. Two arms, one posture, one push, PIVS: 2 rows of 3 runs.
TWO_ARMS = {
    "sweep": {"name": "two-arms"},
    "fixed": {"mount": "xyz-heavy", "duration": 1.0, "late_start": 0.1, "late_end": 0.45,
              "energy_after": 0.3},
    "grid": {"arm": ["panda", "ur10"]},
}


def test_a_spec_that_sets_arm_is_a_robot_study_and_a_paper_spec_is_unchanged():
    # the kind follows from the spec; the paper's columns, keys and runs are the
    # former ones (a paper results.csv written before resumes)
    assert parse_spec(TWO_ARMS).scenario == "robot"
    assert parse_spec({"sweep": {"name": "r", "scenario": "robot"}}).runs()[0]["arm"] == "panda"
    paper = parse_spec({"sweep": {"name": "p"}, "grid": {"push": [1.0, 2.0]}})
    assert paper.scenario == "paper" and paper.kind is PAPER
    assert COLUMNS == ("key", *scenario.PARAMETERS, *scenario.OUTCOME_COLUMNS)
    assert COLUMNS[:3] == ("key", "controller", "K_p") and COLUMNS[-1] == "message"
    assert row_key(paper.runs()[0]) == "92eed8f9f04994fc"  # the key before robot studies
    assert len(load_spec("push").runs()) == 36 and load_spec("push").scenario == "paper"
    with pytest.raises(InputError, match=r"sweep\.scenario: unknown scenario 'robots'"):
        parse_spec({"sweep": {"name": "r", "scenario": "robots"}}, "s.toml")


def test_the_shipped_arms_spec():
    # 4 arms x (3 + 4 push axes) x 2 controllers x 3 postures; heavy mounts for the
    # arms above 10 kg, the light ones with a quarter of the push for the Kinova
    spec = load_spec("arms")
    runs = spec.runs()
    assert spec.scenario == "robot" and len(runs) == 4 * 7 * 2 * 3
    assert {r["arm"] for r in runs} == {"panda", "ur10", "kinova", "xarm7"}
    assert {(r["arm"], r["mount"]) for r in runs if r["mount"].endswith("light")} == {
        ("kinova", "xyz-light"), ("kinova", "6dof-light")}
    assert {r["push"] for r in runs if r["arm"] == "kinova"} == {12.5}
    assert {r["push_axis"] for r in runs if r["mount"].startswith("6dof")} == {"x", "y", "z",
                                                                              "rz"}
    assert all(r["duration"] == 4.0 and r["push_start"] + r["push_duration"]
               + r["late_end"] == pytest.approx(4.0) for r in runs)
    light, heavy = MOUNTS["6dof-light"], MOUNTS["6dof-heavy"]
    for field in ("base_mass", "stiffness", "rotational_stiffness", "damping",
                  "rotational_damping", "inertia"):
        assert getattr(light, field) == pytest.approx(getattr(heavy, field) / 4), field


def test_the_shipped_spec_of_further_arms():
    # the other four arms of ARMS, on the same mounts, pushes and postures: the two
    # above 10 kg on the heavy mounts, the two below on the light ones
    runs = load_spec("arms-more").runs()
    assert len(runs) == 4 * 7 * 2 * 3
    assert {r["arm"] for r in runs} | {r["arm"] for r in load_spec("arms").runs()} == set(ARMS)
    assert {(r["arm"], r["mount"]) for r in runs if r["mount"].endswith("light")} == {
        (a, f"{m}-light") for a in ("z1", "so100") for m in ("xyz", "6dof")}
    assert {r["push"] for r in runs if r["mount"].endswith("light")} == {12.5}
    assert {r["push"] for r in runs if r["mount"].endswith("heavy")} == {50.0}


def test_the_shipped_spec_of_far_postures():
    # every arm of ARMS, x-y-z and 6-DOF, postures up to 0.6 rad off (seeds 3 and 4)
    runs = load_spec("arms-far").runs()
    assert len(runs) == 8 * 7 * 2 * 2 and {r["arm"] for r in runs} == set(ARMS)
    assert {r["posture_seed"] for r in runs} == {3, 4}
    assert {r["posture_spread"] for r in runs} == {0.6}
    more = {(r["arm"], r["mount"], r["push"]) for r in load_spec("arms-more").runs()}
    more |= {(r["arm"], r["mount"], r["push"]) for r in load_spec("arms").runs()}
    assert {(r["arm"], r["mount"], r["push"]) for r in runs} == more


def _row_check(row):
    assert row["status"] == row["status_reference"] == row["status_rigid"] == "completed"
    for axis in ("x", "y", "z"):
        for run in ("", "_reference", "_rigid"):
            assert row[f"late_rms{run}_{axis}"] > 0
    for axis in ("rx", "ry", "rz"):  # not axes of the x-y-z mount: empty cells
        assert row[f"late_rms_{axis}"] is None and row[f"energy_share_{axis}"] is None
    assert sum(row[f"energy_share_{a}"] for a in "xyz") == pytest.approx(1.0)
    assert row["energy_share_x"] > 0.9  # pushed along x
    assert 0 < row["max_hand_error"] < 0.01
    assert 0 < row["energy_fraction_rigid"] < 1


def test_a_robot_sweep_writes_its_rows_and_resumes(tmp_path):
    # one row, then the other on a restart, then nothing: every column, no row twice,
    # the finished file in spec order
    spec = parse_spec(TWO_ARMS)
    first = run_sweep(spec, tmp_path, workers=1, progress=False, limit=1)
    assert first.ran == 1 and not first.complete
    second = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert second.ran == 1 and second.skipped == 1 and second.complete
    text = second.path.read_text()
    assert text.splitlines()[0].split(",") == list(ROBOT.columns)
    assert set(OUTCOME_COLUMNS) <= set(ROBOT.columns)
    rows = read_rows(second.path)
    assert [r["arm"] for r in rows] == ["panda", "ur10"]
    assert len({r["key"] for r in rows}) == 2
    for row in rows:
        _row_check(row)
    again = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert again.ran == 0 and second.path.read_text() == text
    with pytest.raises(InputError, match="other columns"):
        read_rows(second.path, PAPER)


def test_a_row_is_the_vs_run_and_the_rigid_arm_on_the_readmes_robot(tmp_path):
    # the row's late RMS are those of runs built here by hand: the Panda on the x-y-z
    # mount of tests/test_your_robot.py, PIVS (directions xyz) and RigidArm, the same
    # push and equilibrium start (to 1e-9: the same floats)
    from flexctrl.studies.arms_run import run_row

    row = run_row({**TWO_ARMS["fixed"], "arm": "panda"})
    robot = fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z"), base_mass=20.0, base_stiffness=5e4, base_damping=50.0,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q0 = robot.equilibrium(list(ARMS["panda"].posture))
    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0.0, 0.0])

    def late_rms(controller):
        traj = fc.simulate(robot, controller, duration=1.0, q0=q0, external_force=push)
        w = (traj.t >= 0.65) & (traj.t <= 1.0)
        dev = traj.base_deflection[w] - traj.base_deflection[0]
        return np.sqrt(np.mean(dev**2, axis=0))

    np.testing.assert_allclose([row[f"late_rms_{a}"] for a in "xyz"],
                               late_rms(fc.PIVS(robot, directions="xyz")), rtol=1e-9)
    np.testing.assert_allclose([row[f"late_rms_rigid_{a}"] for a in "xyz"],
                               late_rms(fc.RigidArm(robot)), rtol=1e-9)


def test_energy_fraction_is_the_late_peak_over_the_post_push_peak():
    # 0.5 K x^2 of a decaying oscillation: the fraction is the energy envelope's ratio
    t = np.linspace(0.0, 3.0, 30001)
    x = np.where(t >= 0.5, 0.01 * np.exp(-(t - 0.5)) * np.sin(2 * np.pi * 10 * (t - 0.5)), 0.0)
    traj = SimpleNamespace(t=t, base_deflection=np.stack([x, 0 * x], axis=1))
    got = energy_fraction(traj, np.array([100.0, 1.0]), push_start=0.5, after=2.0)
    assert got == pytest.approx(np.exp(-2 * 1.5), rel=0.05)
    stopped = SimpleNamespace(t=t[t < 1.0], base_deflection=traj.base_deflection[t < 1.0])
    assert energy_fraction(stopped, np.array([100.0, 1.0]), 0.5, 2.0) is None


def test_postures_documented_seeded_and_continuous_joints():
    # seed 0: the documented posture; seeds >= 1: within +-spread of it (and the
    # joint limits), reproducible, different per seed. The Kinova's continuous joints
    # become (cos, sin) pairs in the configuration.
    p = complete({"arm": "kinova", "mount": "xyz-light"})
    robot = build_robot(p)
    doc = posture_angles(robot, p)
    np.testing.assert_array_equal(doc, ARMS["kinova"].posture)
    a = posture_angles(robot, {**p, "posture_seed": 1})
    b = posture_angles(robot, {**p, "posture_seed": 2})
    assert np.all(np.abs(a - doc) <= 0.3) and np.any(np.abs(a - doc) > 0.1)
    np.testing.assert_array_equal(a, posture_angles(robot, {**p, "posture_seed": 1}))
    assert not np.allclose(a, b)
    q = arm_configuration(robot, doc)
    assert q.size == robot.nq - robot.k == robot.n + 3  # joints 1, 4, 6 continuous
    assert q[:2] == pytest.approx([math.cos(0.0), math.sin(0.0)])
    assert q[2] == pytest.approx(2.9)


@pytest.mark.parametrize("table, message", [
    ({"fixed": {"arm": "pandaa"}}, "parameter 'arm': unknown arm 'pandaa'"),
    ({"grid": {"mount": ["xyz-heavy", "xyz-heavyy"]}},
     "grid.mount: parameter 'mount': unknown mount 'xyz-heavyy'"),
    ({"fixed": {"arm": "ur10", "posture_spread": -0.1}},
     "fixed.posture_spread: parameter 'posture_spread' must be >= 0"),
    ({"fixed": {"arm": "ur10", "push_axis": "rz"}},
     "parameter 'push_axis': 'rz' is not an axis of mount 'xyz-heavy'"),
    ({"fixed": {"arm": "ur10", "duration": 1.0}}, "the late window would start at 2.5 s"),
    ({"fixed": {"arm": "nowhere/arm.urdf", "posture": "neutral"}}, "unknown arm"),
    ({"fixed": {"arm": "ur10", "controller": "RLM"}}, "'controller' must be one of PIVS"),
    ({"fixed": {"arm": "ur10", "beta_max": 1.0}}, "unknown parameter 'beta_max'"),
])
def test_bad_robot_specs_name_the_file_and_key(table, message):
    with pytest.raises(InputError) as exc:
        parse_spec({"sweep": {"name": "bad"}, **table}, "bad.toml")
    assert message in str(exc.value) and "bad.toml" in str(exc.value)


def test_cli_refuses_a_bad_robot_spec_before_any_run_and_prints_the_table(tmp_path, capsys):
    # a bad key: exit 2, one line naming the file and the key, no results file; a good
    # spec: the rows, then --table prints and writes the Markdown table from them
    from flexctrl.cli import main

    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nname = "bad"\n[fixed]\narm = "ur10"\nposture_spread = -0.3\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "posture_spread" in err and str(spec) in err and ">= 0" in err
    assert not (out / "results.csv").exists()
    spec.write_text('[sweep]\nname = "one"\n[fixed]\narm = "panda"\nduration = 1.0\n'
                    'late_start = 0.1\nlate_end = 0.45\nenergy_after = 0.3\n')
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "1 of 1 runs" in printed and "1 with all three runs completed" in printed
    assert "| Panda | xyz-heavy | PIVS | 1/1 |" in printed
    assert main(["sweep", str(spec), "--out", str(out), "--table"]) == 0
    table = (out / "one.md").read_text()
    assert table.startswith("| arm | mount | controller | completed |")
    assert "| Panda | xyz-heavy | PIVS | 1/1 |" in capsys.readouterr().out
    assert main(["sweep", "push", "--out", str(out), "--table"]) == 2
    assert "paper-robot sweep" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "-h"])
    sweep_help = " ".join(capsys.readouterr().out.split())
    assert "the paper's robot" in sweep_help and "any arm on a compliant mount" in sweep_help


def test_the_table_reports_medians_and_worst_cases():
    # per arm, mount and controller: completed count, worst hand error in mm, median
    # ratios per axis over the completed cases that move it, growing references,
    # worst energy fractions
    def row(vs, ref, rigid, err, frac, status="completed", growing=0):
        r = dict.fromkeys(ROBOT.columns)
        r.update(arm="ur10", mount="xyz-heavy", controller="PFVS", status=status,
                 status_reference="completed", status_rigid="completed", max_hand_error=err,
                 energy_fraction=frac, energy_fraction_rigid=0.5, growing_reference=growing)
        for a, share in zip("xyz", (0.9, 0.01, 0.09), strict=True):
            r.update({f"late_rms_{a}": vs, f"late_rms_reference_{a}": ref,
                      f"late_rms_rigid_{a}": rigid, f"energy_share_{a}": share})
        return r

    rows = [row(1.0, 2.0, 3.0, 1e-3, 0.1), row(1.0, 4.0, 9.0, 2e-3, 0.3, growing=1),
            row(1.0, 6.0, 6.0, 5e-3, 0.2), row(1.0, 100.0, 100.0, 9e-3, 0.9, "diverged")]
    table = arms_table(rows)
    # y carries 1 % of the rigid run's late energy: not compared ("-")
    assert table.splitlines()[2] == ("| UR10 | xyz-heavy | PFVS | 3/4 | 9 | 4, 6 | - | 4, 6 "
                                     "| 1 | 0.9 (0.5) |")
    assert "| 4, 6 | 4, 6 | 4, 6 |" in arms_table(rows, min_share=0.0)
