"""Sweeps: specs, perturbations, the CSV rows, restart, and the three executors."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.errors import InputError
from flexctrl.paper.laws import PAPER_BETA_MAX, PAPER_G_B, PAPER_K_P, PAPER_K_V
from flexctrl.paper.scenarios import VSStudy
from flexctrl.paper.sweeps import COLUMNS, row_key, simulate_run
from flexctrl.studies import (
    Perturbed,
    load_spec,
    parse_spec,
    perturbed_robot,
    read_rows,
    run_sweep,
    shipped_specs,
)

#: A small sweep: 4 runs of 1.3 s (the push at 1 s, 0.3 s after it), ~0.1 s each.
SMALL = {
    "sweep": {"name": "small", "title": "test"},
    "fixed": {"duration": 1.3},
    "grid": {"controller": ["PFVS", "VSOFF"], "push": [-2.0, 3.0]},
    "plot": {"x": "push", "y": "controller"},
}


@pytest.fixture(scope="module")
def robot():
    return fc.paper.paper_robot()


def test_shipped_specs_parse_and_expand():
    # every shipped spec is valid; the two former maps have their former runs
    assert {"push", "beta-max"} <= set(shipped_specs())
    for name in shipped_specs():
        assert load_spec(name).runs(), name
    beta = load_spec("beta-max").runs()
    assert len(beta) == 34 and beta[0]["beta_max"] == 10.0 and beta[-1]["beta_max"] == 1e5
    assert len(load_spec("push").runs()) == 36


@pytest.mark.parametrize("data, message", [
    ({"sweep": {"name": "x"}, "grid": {"pushh": [1.0]}}, "unknown parameter 'pushh'"),
    ({"sweep": {"name": "x"}, "grid": {"push": ["3 N"]}}, "'push' must be a number"),
    ({"sweep": {"name": "x"}, "fixed": {"delay": 1.5}}, "'delay' must be a whole number"),
    ({"sweep": {"name": "x"}, "grid": {"controller": ["PID"]}}, "must be one of PIVS"),
    ({"sweep": {"name": "x"}, "grids": {}}, "unknown table(s) ['grids']"),
    ({"grid": {}}, "needs [sweep] with a name"),
    ({"sweep": {"name": "x"}, "grid": {"push": 3.0}}, "grid.push: expected a non-empty list"),
    ({"sweep": {"name": "x"}, "grid": {"beta_max": {"logspace": [1, 2]}}}, "logspace takes"),
    ({"sweep": {"name": "x"}, "plot": {"x": "pus"}}, "plot.x: unknown parameter 'pus'"),
    ({"sweep": {"name": "x"}, "random": {"samples": 2, "ranges": {"controller": [0, 1]}}},
     "only float parameters"),
])
def test_bad_specs_name_the_problem(data, message):
    # each malformed spec raises an InputError whose text names the culprit
    with pytest.raises(InputError) as exc:
        parse_spec(data, "bad.toml")
    assert message in str(exc.value) and "bad.toml" in str(exc.value)


def test_grid_cases_and_random_samples_expand_in_order():
    spec = parse_spec({"sweep": {"name": "r"}, "grid": {"push": [1.0, 2.0]},
                       "cases": [{"controller": "PIVS", "beta_max": 100.0},
                                 {"controller": "PFVS"}],
                       "random": {"samples": 3, "seed": 7,
                                  "ranges": {"accel_noise": {"low": 1e-3, "high": 1.0,
                                                             "log": True}}}})
    runs = spec.runs()
    assert len(runs) == 2 * 2 * 3
    assert [r["controller"] for r in runs[:6]] == ["PIVS"] * 6
    assert runs[0]["beta_max"] == 100.0 and runs[6]["beta_max"] == PAPER_BETA_MAX
    assert [r["seed"] for r in runs[:3]] == [0, 1, 2]
    noise = [r["accel_noise"] for r in runs[:3]]
    assert all(1e-3 <= n <= 1.0 for n in noise) and len(set(noise)) == 3
    # seeded: the same spec gives the same samples
    assert spec.runs() == parse_spec({"sweep": {"name": "r"}, "grid": {"push": [1.0, 2.0]},
                                      "cases": [{"controller": "PIVS", "beta_max": 100.0},
                                                {"controller": "PFVS"}],
                                      "random": {"samples": 3, "seed": 7, "ranges": {
                                          "accel_noise": {"low": 1e-3, "high": 1.0,
                                                          "log": True}}}}).runs()
    assert len({row_key(r) for r in runs}) == len(runs)


def test_nominal_sweep_run_is_the_paper_study_bit_for_bit():
    # the sweep's run of the paper's parameters goes through the same code as
    # VSStudy.run: identical floats, not just close ones
    ref = VSStudy("PIVS", duration=1.5, beta_max=100.0).run()
    got = simulate_run({"controller": "PIVS", "duration": 1.5, "beta_max": 100.0})
    np.testing.assert_array_equal(got.q, ref.q)
    np.testing.assert_array_equal(got.tau, ref.tau)


class Recorder:
    """A controller that records what it is given and returns a known torque."""

    def __init__(self):
        self.calls = []

    def reset(self):
        self.calls = []

    def __call__(self, t, q, v, a):
        self.calls.append((t, v.copy(), a.copy()))
        return fc.ControlOutput(np.array([t, -t, 1000.0 * t]), {"x": t})


def test_zero_perturbation_reproduces_the_nominal_run_exactly(robot):
    # Perturbed with noise 0, bias 0, delay 0, no limit must not touch a single bit
    q0 = fc.paper.scenarios.paper_initial_configuration(robot)
    x0 = robot.state(q0).end_tip_position

    def run(wrap):
        c = fc.PFVS(robot, x0, K_p=PAPER_K_P, K_v=PAPER_K_V, g_b=PAPER_G_B)
        return fc.simulate(robot, Perturbed(c, seed=5) if wrap else c, duration=1.3, q0=q0,
                           external_force=fc.paper.scenarios.study_push(3.0))

    a, b = run(False), run(True)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)


def test_noise_is_seeded_and_perturbs_only_the_measurements(robot):
    # noise on the base acceleration and the arm joint velocities only, of the given
    # std (sample std of 1000 draws within 10 %), the same for the same seed
    def measured(**kw):
        rec = Recorder()
        fc.simulate(robot, Perturbed(rec, **kw), duration=1.0,
                    q0=fc.paper.scenarios.paper_initial_configuration(robot))
        return rec

    clean = measured()
    noisy = measured(accel_noise=0.1, velocity_noise=0.01, seed=3)
    again = measured(accel_noise=0.1, velocity_noise=0.01, seed=3)
    other = measured(accel_noise=0.1, velocity_noise=0.01, seed=4)
    da = np.array([n[2] - c[2] for n, c in zip(noisy.calls, clean.calls, strict=True)])
    dv = np.array([n[1] - c[1] for n, c in zip(noisy.calls, clean.calls, strict=True)])
    assert np.std(da) == pytest.approx(0.1, rel=0.1)
    assert np.std(dv[:, 1:]) == pytest.approx(0.01, rel=0.1)
    assert not dv[:, 0].any()  # the base velocity is not a joint velocity
    assert [c[2].tolist() for c in noisy.calls] == [c[2].tolist() for c in again.calls]
    assert [c[2].tolist() for c in noisy.calls] != [c[2].tolist() for c in other.calls]
    biased = measured(accel_bias=0.5, velocity_bias=0.02)
    db = np.array([n[2] - c[2] for n, c in zip(biased.calls, clean.calls, strict=True)])
    np.testing.assert_allclose(db, 0.5, rtol=1e-12)


def test_delay_and_torque_limit(robot):
    # the torque applied at call i is the command of call i - delay (zero before), then
    # clipped at the limit; the command itself is logged as tau_command
    rec = Recorder()
    traj = fc.simulate(robot, Perturbed(rec, delay=3, torque_limit=0.5), duration=0.01,
                       q0=fc.paper.scenarios.paper_initial_configuration(robot))
    t = traj.t
    expected = np.zeros((t.size, 3))
    expected[3:] = np.stack([t[:-3], -t[:-3], 1000.0 * t[:-3]], axis=1)
    np.testing.assert_array_equal(traj.tau, np.clip(expected, -0.5, 0.5))
    np.testing.assert_array_equal(traj.signals["tau_command"][:, 2], 1000.0 * t)
    with pytest.raises(InputError, match="delay"):
        Perturbed(rec, delay=1.5)
    with pytest.raises(InputError, match="torque_limit"):
        Perturbed(rec, torque_limit=0.0)


def test_model_error_scales_the_controller_model_only(robot):
    # masses and inertias of the arm, K_b, D_b change by their factors in the copy;
    # the base mass and the nominal robot stay as they were
    m = perturbed_robot(robot, mass_scale=1.2, stiffness_scale=0.8, damping_scale=1.5)
    assert m.arm_mass == pytest.approx(1.2 * robot.arm_mass, rel=1e-12)
    assert m.base_mass == pytest.approx(robot.base_mass, rel=1e-12)
    assert m.K_b[0, 0] == pytest.approx(0.8 * 191.0) and m.D_b[0, 0] == pytest.approx(1.5 * 0.33)
    assert robot.arm_mass == pytest.approx(0.74) and robot.K_b[0, 0] == 191.0
    q = robot.configuration(np.deg2rad([30.0, 60.0, -40.0]))
    np.testing.assert_allclose(m.state(q).H_bm, 1.2 * robot.state(q).H_bm, rtol=1e-12)
    j = robot.arm_joint_ids[0]
    assert m.model.inertias[j].inertia[2, 2] == pytest.approx(
        1.2 * robot.model.inertias[j].inertia[2, 2])
    assert perturbed_robot(robot) is robot
    with pytest.raises(InputError, match="mass_scale"):
        perturbed_robot(robot, mass_scale=0.0)


def test_model_error_changes_the_run_as_it_should():
    # a mass error changes the controller's torque (computed torque on a wrong model);
    # a stiffness error does not: no controller law reads K_b (the base acceleration
    # is measured), so the run is bit for bit the nominal one
    base = {"controller": "PFVS", "duration": 1.3}
    nominal = simulate_run(base)
    stiff = simulate_run({**base, "stiffness_scale": 1.2})
    heavy = simulate_run({**base, "mass_scale": 1.2})
    np.testing.assert_array_equal(stiff.q, nominal.q)
    assert np.abs(heavy.tau - nominal.tau).max() > 1e-3
    assert heavy.metadata["sweep_parameters"]["mass_scale"] == 1.2


def rows_by_key(path):
    rows = read_rows(path)
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)), "a row was written twice"
    return {r["key"]: r for r in rows}


def test_sweep_rows_identical_serially_on_the_pool_and_on_dask(tmp_path):
    # The same spec run serially, on a 2-process pool and on a real Dask LocalCluster
    # (two worker processes on 127.0.0.1, started and closed by run_sweep) gives the
    # same finished file byte for byte (rows in spec order, floats exact).
    spec = parse_spec(SMALL)
    serial = run_sweep(spec, tmp_path / "serial", workers=1, progress=False)
    pool = run_sweep(spec, tmp_path / "pool", workers=2, progress=False)
    dask = run_sweep(spec, tmp_path / "dask", workers=2, scheduler="local", progress=False)
    assert serial.complete and serial.ran == 4
    text = serial.path.read_text()
    assert pool.path.read_text() == text
    assert dask.path.read_text() == text
    assert text.splitlines()[0].split(",") == list(COLUMNS)
    outcome = {(r["controller"], r["push"]): r for r in serial.rows}
    assert outcome[("PFVS", 3.0)]["bounded"] == 1
    assert outcome[("PFVS", 3.0)]["peak_deflection"] > 1e-3


def test_dask_cluster_is_closed_after_a_failing_run(tmp_path):
    # a run that raises inside a Dask worker propagates, and the cluster is closed
    # (no worker process is left: the test would hang or leak otherwise)
    import multiprocessing

    before = len(multiprocessing.active_children())
    with pytest.raises(ZeroDivisionError):
        run_sweep(parse_spec(SMALL), tmp_path, workers=1, scheduler="local",
                  progress=False, func=_fails)
    assert len(multiprocessing.active_children()) <= before


def _fails(params):
    return 1 / 0


def test_restarted_sweep_writes_no_row_twice_and_loses_none(tmp_path):
    # interrupt after 1 row (limit), then after 2 more with a torn line appended (as a
    # kill during a write leaves it), then finish: same final file as one run
    spec = parse_spec(SMALL)
    whole = run_sweep(spec, tmp_path / "whole", workers=1, progress=False)
    out = tmp_path / "restarted"
    first = run_sweep(spec, out, workers=1, progress=False, limit=1)
    assert first.ran == 1 and not first.complete
    second = run_sweep(spec, out, workers=2, progress=False, limit=2)
    assert second.ran == 2 and second.skipped == 1
    with open(out / "results.csv", "a") as f:
        f.write("deadbeef,PFVS,40000.0,30")  # torn last line, no newline
    seen = []
    third = run_sweep(spec, out, workers=1, progress=False, on_row=seen.append)
    assert third.ran == 1 and third.skipped == 3 and third.complete
    assert len(seen) == 1
    assert rows_by_key(out / "results.csv").keys() == rows_by_key(whole.path).keys()
    assert (out / "results.csv").read_text() == whole.path.read_text()
    again = run_sweep(spec, out, workers=1, progress=False)
    assert again.ran == 0 and (out / "results.csv").read_text() == whole.path.read_text()


def test_sweep_map_png(tmp_path):
    # the map of a finished sweep is a PNG named after the spec
    from flexctrl.paper.maps import save_map

    spec = parse_spec(SMALL)
    res = run_sweep(spec, tmp_path, workers=1, progress=False)
    png = save_map(spec, res.rows, tmp_path)
    assert png.name == "small.png" and png.read_bytes()[:4] == b"\x89PNG"
    assert png.stat().st_size > 10_000


def test_cli_sweep_runs_a_spec_file_resumes_and_reports_bad_input(tmp_path, capsys):
    # `flexctrl sweep FILE --out DIR`: CSV, map PNG, a tqdm bar on stderr (runs, run/s);
    # the same command again runs nothing; a bad spec is one line on stderr, exit 2
    from flexctrl.cli import main

    spec = tmp_path / "small.toml"
    spec.write_text('[sweep]\nname = "small"\n[fixed]\nduration = 1.3\n'
                    '[grid]\ncontroller = ["PFVS", "VSOFF"]\npush = [-2.0, 3.0]\n'
                    '[plot]\nx = "push"\ny = "controller"\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert "4 of 4 runs" in captured.out and "small.png" in captured.out
    assert "4/4" in captured.err and "run/s" in captured.err
    assert (out / "small.png").stat().st_size > 10_000
    assert main(["sweep", str(spec), "--out", str(out), "--no-progress"]) == 0
    assert "(0 run now, 4 already there" in capsys.readouterr().out
    spec.write_text('[sweep]\nname = "bad"\n[grid]\ncontroler = ["PFVS"]\n')
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    assert "unknown parameter 'controler'" in capsys.readouterr().err
    assert main(["sweep", "no-such-spec", "--out", str(out)]) == 2
    assert "shipped: beta-max" in capsys.readouterr().err


def test_comparison_tables_report_what_the_rows_say():
    # the summary's threshold ranges are the contiguous runs of bounded thresholds, and
    # the push table counts the held pushes per direction
    from flexctrl.paper.compare import push_table, threshold_table
    from flexctrl.paper.sweeps import complete

    def row(**kw):
        bounded = kw.pop("bounded")
        return {**complete(kw), "bounded": bounded, "settling_time": 0.5 if bounded else None,
                "stop_time": None if bounded else 1.1}

    rows = [row(controller="VSOFF", threshold=t, push=3.0, bounded=b)
            for t, b in [(1e-6, 0), (1e-5, 1), (1e-4, 1), (1e-3, 0), (1e-2, 1)]]
    table = threshold_table(rows)
    assert "| VS off [7] | 1 | +3 | 1e-05 to 0.0001, 0.01 | 5 |" in table
    rows = [row(controller="PFVS", push=p, bounded=int(p < 0 or p == 1.0))
            for p in (-2.0, -1.0, 1.0, 2.0)]
    table = push_table(rows)
    assert "| PFVS (15) | all (2/2) | 1 N (1/2) | 0.5 | 1.1 |" in table
