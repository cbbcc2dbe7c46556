"""The command line: ``flexctrl info`` and ``flexctrl simulate``."""

from __future__ import annotations

import numpy as np

import flexctrl as fc
from flexctrl.cli import main


def test_info_prints_the_model_and_det_a(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    for text in ("base_x", "joint3", "191", "0.33", "0.05", "total mass 1.1400 kg", "det A"):
        assert text in out, text
    det = float(out.split("det A = det[J_e; h_bm] = ")[1].split()[0])
    assert abs(det) < 1e-12


def test_simulate_writes_npz_and_png(tmp_path, capsys):
    assert main(["simulate", "--controller", "free", "--duration", "1.5",
                 "--out", str(tmp_path)]) == 0
    traj = fc.Trajectory.load(tmp_path / "simulate_free.npz")
    assert traj.completed and traj.t[-1] == 1.5
    assert traj.base_deflection.max() > 5e-3  # the 0.15 N s push moves the base ~1 cm
    png = (tmp_path / "simulate_free.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "peak base deflection" in capsys.readouterr().out


def test_simulate_pd_holds_the_arm(tmp_path):
    assert main(["simulate", "--controller", "pd", "--duration", "3", "--out",
                 str(tmp_path)]) == 0
    traj = fc.Trajectory.load(tmp_path / "simulate_pd.npz")
    np.testing.assert_allclose(np.rad2deg(traj.arm_q()[-1]), [45, 45, 45], atol=0.2)


def test_simulate_on_mujoco_gives_the_same_response(tmp_path):
    """--plant mujoco: MuJoCo's RK4 at 0.1 ms against flexctrl's at 1 ms, the PD-held
    response to the push: the base deflections agree to 1e-9 m (the 1 ms RK4's own
    truncation error is about 1e-12 m, tests/test_mujoco_plant.py)."""
    runs = {}
    for plant in ("pinocchio", "mujoco"):
        out = tmp_path / plant
        assert main(["simulate", "--duration", "1.5", "--plant", plant, "--out", str(out)]) == 0
        runs[plant] = fc.Trajectory.load(out / "simulate_pd.npz")
    assert runs["mujoco"].metadata["plant"]["type"] == "MujocoPlant"
    np.testing.assert_allclose(runs["mujoco"].base_deflection, runs["pinocchio"].base_deflection,
                               rtol=0, atol=1e-9)


def test_cli_reports_bad_input_without_a_traceback(tmp_path, capsys):
    assert main(["--urdf", str(tmp_path / "missing.urdf"), "info"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["simulate", "--control-period", "0", "--out", str(tmp_path)]) == 2
    assert "control_period" in capsys.readouterr().err


def test_reproduce_writes_each_figure_with_its_data(tmp_path, capsys):
    assert main(["reproduce", "fig6", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| PFVS | yes |" in out and "settling time" in out
    traj = fc.Trajectory.load(tmp_path / "fig6.npz")
    with np.load(tmp_path / "fig6.npz") as f:
        keys = set(f.files)
    for key in ("t", "q", "v", "tau", "f_ext", "base_deflection", "end_tip_error", "det_A",
                "beta", "det_B", "metadata"):
        assert key in keys, key
    assert traj.metadata["study"]["controller"] == "PFVS"
    assert traj.metadata["study"]["beta_max"] == 1e4
    assert (tmp_path / "fig6.png").stat().st_size > 30_000
    assert "| controller |" in (tmp_path / "metrics.md").read_text()


def test_reproducing_one_figure_keeps_the_others_in_metrics_md(tmp_path, capsys):
    """metrics.md lists every figure whose files are in the folder: a later run of one
    figure updates its rows and keeps the others' (each figure's metrics are stored
    with its files, as JSON)."""
    assert main(["reproduce", "fig5", "--out", str(tmp_path)]) == 0
    assert main(["reproduce", "fig6", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    text = (tmp_path / "metrics.md").read_text()
    assert "| RLVS |" in text and "| PFVS |" in text and "| PIVS |" not in text
    assert main(["reproduce", "fig6", "--beta-max", "100", "--out", str(tmp_path)]) == 2
    (tmp_path / "fig5.metrics.json").write_text("not json")  # a broken file: that figure
    assert main(["reproduce", "fig6", "--out", str(tmp_path)]) == 0  # is left out, no crash
    assert "| RLVS |" not in (tmp_path / "metrics.md").read_text()


def test_reproduce_rejects_an_unknown_figure(tmp_path, capsys):
    assert main(["reproduce", "fig9", "--out", str(tmp_path)]) == 2
    assert "unknown figure(s) ['fig9']" in capsys.readouterr().err


def test_push_map_is_one_command_and_one_png(tmp_path, capsys):
    assert main(["map", "push", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "map_push.png").stat().st_size > 20_000
    rows = dict(line.split(": ", 1) for line in out.splitlines() if ": " in line
                and line.split(":")[0] in ("PIVS", "RLVS", "PFVS"))
    assert rows["PFVS"].split() == ["ok"] * 12  # PFVS survives every push


def test_beta_max_map_library_call(tmp_path):
    from flexctrl.paper.reproduction import beta_max_map

    path, results = beta_max_map(tmp_path, values=[30.0, 1e4], controllers=("PIVS",),
                                 duration=3.0, workers=1)
    assert path.exists()
    assert [m.bounded for m in results["PIVS"]] == [True, False]


def test_reproduce_fig7_writes_the_three_runs(tmp_path, capsys):
    assert main(["reproduce", "fig7", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Sec. 5.2 (Fig. 7)" in out and "| planned f_m_des, switch at 4 s | yes | 4.000 |" in out
    for suffix in ("", "_auto", "_literal"):
        assert (tmp_path / f"fig7{suffix}.png").stat().st_size > 50_000
        traj = fc.Trajectory.load(tmp_path / f"fig7{suffix}.npz")
        for key in ("det_A", "det_B", "phase", "f_m_des", "end_tip", "arm_com", "arm_moment"):
            assert key in traj.signals, key
        assert "report" in traj.metadata
    literal = fc.Trajectory.load(tmp_path / "fig7_literal.npz")
    assert literal.status == "diverged" and "det B fell" in literal.metadata["report"]


def test_view_serves_a_saved_run_and_writes_html(tmp_path, capsys):
    assert main(["reproduce", "fig6", "--out", str(tmp_path)]) == 0
    html = tmp_path / "fig6.html"
    assert main(["view", "fig6", "--results", str(tmp_path), "--no-wait",
                 "--html", str(html)]) == 0
    out = capsys.readouterr().out
    # --no-wait stops the server at once: it prints no URL of a server that is gone
    assert "http://" not in out and "--no-wait" in out
    assert html.stat().st_size > 500_000
    assert main(["view", "fig9", "--results", str(tmp_path), "--no-wait"]) == 2
    assert "unknown run 'fig9'" in capsys.readouterr().err
