"""The command line refuses bad input at the boundary, before any work, in one line.

Each class of bad input is one parametrized test: an ``--out`` that cannot be written
(for every command that writes), option values refused at parse time, ``reproduce``
options that a figure would ignore, ``--urdf`` where no robot is loaded, and run files
that are not flexctrl runs. Errors of flexctrl return 2 with exactly one
``flexctrl: error: ...`` line on stderr; argparse errors exit with status 2 and name the
option. The work functions are replaced by ones that fail the test, so a check that
comes after the work shows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

import flexctrl as fc
import flexctrl.paper.compare
import flexctrl.paper.reproduction
import flexctrl.sim
import flexctrl.studies
import flexctrl.studies.runfile
from flexctrl.cli import build_parser, main


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``flexctrl argv``."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    """The single ``flexctrl: error:`` line of stderr (and nothing else)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexctrl: error: "), err
    return lines[0]


@pytest.fixture
def no_work(monkeypatch):
    """Every function that runs simulations fails the test if called."""
    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    for module, name in [(flexctrl.sim, "simulate"), (flexctrl.paper.reproduction, "reproduce"),
                         (flexctrl.paper.reproduction, "beta_max_map"),
                         (flexctrl.paper.reproduction, "push_map"),
                         (flexctrl.studies.runfile, "run_scenario"),
                         (flexctrl.studies, "run_sweep"),
                         (flexctrl.paper.compare, "run_comparison")]:
        monkeypatch.setattr(module, name, forbidden)


# ------------------------------------------------------- unwritable --out folders
WRITERS = {
    "simulate": ["simulate"],
    "reproduce": ["reproduce", "fig6"],
    "run": ["run", "panda-xyz"],
    "map": ["map", "push"],
    "sweep": ["sweep", "push"],
    "compare": ["compare"],
}
BAD_OUT = {
    "missing_parent_in_proc": ("/proc/flexctrl-x", "cannot be created"),
    "read_only_sys": ("/sys/flexctrl-x", "cannot be created"),
    "regular_file": (None, "exists and is not a folder"),
}


@pytest.mark.parametrize("kind", sorted(BAD_OUT))
@pytest.mark.parametrize("command", sorted(WRITERS))
def test_an_unwritable_out_is_refused_before_any_run(tmp_path, capsys, no_work, command, kind):
    folder, says = BAD_OUT[kind]
    if folder is None:
        folder = str(tmp_path / "a_file")
        Path(folder).write_text("not a folder")
    code, _, err = run([*WRITERS[command], "--out", folder], capsys)
    assert code == 2
    line = one_error_line(err)
    assert f"--out folder {folder!r}" in line and says in line


def test_a_read_only_folder_is_refused(tmp_path, capsys, no_work, monkeypatch):
    # Root writes into a 0o555 folder anyway (the tests run as root in CI), so the
    # refusal of the probe file is simulated: a folder where creating a file fails with
    # EACCES is refused as "not writable", before any work.
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    folder = tmp_path / "ro"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "NamedTemporaryFile", refuse)
    code, _, err = run(["simulate", "--out", str(folder)], capsys)
    assert code == 2 and "is not writable" in one_error_line(err)


# ------------------------------------------------------ refused at parse time
PARSE_ERRORS = [
    (["map", "push", "--workers", "-1"], "--workers", "positive integer"),
    (["map", "beta-max", "--workers", "0"], "--workers", "positive integer"),
    (["sweep", "push", "--workers", "0"], "--workers", "positive integer"),
    (["compare", "--workers", "two"], "--workers", "positive integer"),
    (["sweep", "push", "--limit", "0"], "--limit", "positive integer"),
    (["simulate", "--duration", "-1"], "--duration", "positive number"),
    (["simulate", "--duration", "nan"], "--duration", "finite"),
    (["simulate", "--kp", "-10"], "--kp", ">= 0"),
    (["simulate", "--kd", "inf"], "--kd", "finite"),
    (["simulate", "--impulse", "nan"], "--impulse", "finite"),
    (["reproduce", "fig6", "--beta-max", "-1"], "--beta-max", "positive number"),
    (["reproduce", "fig4", "--beta-max", "0"], "--beta-max", "positive number"),
    (["reproduce", "fig4", "--duration", "0"], "--duration", "positive number"),
    (["view", "fig6", "--exaggeration", "nan"], "--exaggeration", "finite"),
    (["--urdf", "robot.urdf", "reproduce"], "--urdf", "applies to info and simulate only"),
    (["--urdf", "robot.urdf", "map", "push"], "--urdf", "applies to info and simulate only"),
    (["reproduce", "--urdf", "robot.urdf"], "--urdf", "unrecognized"),
]


@pytest.mark.parametrize(("argv", "option", "says"), PARSE_ERRORS,
                         ids=[" ".join(a) for a, _, _ in PARSE_ERRORS])
def test_bad_option_values_are_refused_at_parse_time(capsys, no_work, argv, option, says):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    last = err.strip().splitlines()[-1]
    assert last.startswith("flexctrl") and "error:" in last and option in last and says in last


# ------------------------------------- reproduce options that would be ignored
IGNORED = [
    (["reproduce", "fig6", "--beta-max", "100"], "--beta-max does not apply to fig6"),
    (["reproduce", "fig4", "fig6", "--beta-max", "100"], "--beta-max does not apply to fig6"),
    (["reproduce", "fig7", "--duration", "3"], "--duration does not apply to fig7"),
    (["reproduce", "fig6", "--duration", "0.5"], "--duration 0.5 s ends before the push"),
    (["reproduce", "fig4", "--duration", "1.05"], "--duration 1.05 s ends before the push"),
]


@pytest.mark.parametrize(("argv", "says"), IGNORED, ids=[" ".join(a) for a, _ in IGNORED])
def test_reproduce_refuses_options_it_would_ignore(tmp_path, capsys, no_work, argv, says):
    code, _, err = run([*argv, "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and says in one_error_line(err)
    assert not (tmp_path / "r").exists()  # refused before the output folder was made


def test_reproduce_of_all_figures_says_where_an_option_does_not_apply(tmp_path, capsys,
                                                                      monkeypatch):
    seen = {}
    monkeypatch.setattr(flexctrl.paper.reproduction, "reproduce",
                        lambda names, out, html, **options: seen.update(options) or [])
    code, _, err = run(["reproduce", "--beta-max", "100", "--out", str(tmp_path)], capsys)
    assert code == 0 and seen["beta_max"] == 100.0  # it acts (beside the viewer's host)
    assert "--beta-max 100 applies to fig4, fig5, fig7 only, not to fig6" in err


# ------------------------------------------------------- robots and run files
def test_urdf_is_an_option_of_info_and_simulate(tmp_path, capsys):
    folder = tmp_path / "robot.urdf"
    folder.mkdir()
    for argv in (["info", "--urdf", str(folder)], ["--urdf", str(folder), "info"],
                 ["simulate", "--urdf", str(folder), "--out", str(tmp_path)]):
        code, _, err = run(argv, capsys)
        assert code == 2 and f"{str(folder)!r} is a directory" in one_error_line(err)
    code, out, _ = run(["info", "--urdf", str(fc.model.loaders.urdf_directory()
                                            / fc.model.loaders.PAPER_URDF_NAME)], capsys)
    assert code == 0 and "det A" in out


def test_a_bad_model_through_the_cli_is_one_line(tmp_path, capsys):
    text = (fc.model.loaders.urdf_directory() / fc.model.loaders.PAPER_URDF_NAME).read_text()
    path = tmp_path / "neg.urdf"
    path.write_text(text.replace('<mass value="0.4"/>', '<mass value="-0.4"/>'))
    code, _, err = run(["info", "--urdf", str(path)], capsys)
    assert code == 2 and "link 'base' has mass -0.4 kg" in one_error_line(err)


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    """A short saved run of the paper robot."""
    path = tmp_path_factory.mktemp("run") / "good.npz"
    fc.simulate(fc.paper.paper_robot(), None, duration=0.05).save(path)
    return path


def _rewrite(source: Path, target: Path, **changes) -> Path:
    with np.load(source) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(changes)
    np.savez(target, **arrays)
    return target


BAD_RUNS = {
    "truncated": lambda good, p: p.write_bytes(good.read_bytes()[:300]) and p,
    "empty": lambda good, p: p.write_bytes(b"") or p,
    "foreign": lambda good, p: np.savez(p, a=np.zeros(3)) or p,
    "bad_json": lambda good, p: _rewrite(good, p, metadata=np.array("{not json")),
    "missing": lambda good, p: p,
    "directory": lambda good, p: p.mkdir() or p,
}


@pytest.mark.parametrize("kind", sorted(BAD_RUNS))
def test_view_of_a_bad_run_file_is_one_line(tmp_path, capsys, good_run, kind):
    path = tmp_path / f"{kind}.npz"
    BAD_RUNS[kind](good_run, path)
    code, out, err = run(["view", str(path), "--no-wait"], capsys)
    assert code == 2 and "Meshcat" not in out
    assert str(path.name) in one_error_line(err)


def test_an_os_error_escaping_a_command_is_one_line(tmp_path, capsys, monkeypatch):
    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "fig6.npz"))

    monkeypatch.setattr(flexctrl.paper.reproduction, "reproduce", disk_full)
    code, _, err = run(["reproduce", "fig6", "--out", str(tmp_path)], capsys)
    assert code == 2
    assert one_error_line(err) == (f"flexctrl: error: {tmp_path / 'fig6.npz'}: "
                                   "No space left on device")


# ------------------------------------------------------------- short runs
def test_simulate_shorter_than_the_push_reports_instead_of_crashing(tmp_path, capsys):
    code, out, _ = run(["simulate", "--duration", "0.5", "--out", str(tmp_path)], capsys)
    assert code == 0 and "push at t = 1 s not reached (the run ends at 0.5 s)" in out
    assert fc.Trajectory.load(tmp_path / "simulate_pd.npz").t[-1] == pytest.approx(0.5)


# -------------------------------------------------------------------- help
def test_version(capsys):
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.strip() == f"flexctrl {fc.__version__}"


def test_top_level_help_is_plain_and_lists_every_command(capsys):
    code, out, _ = run(["-h"], capsys)
    assert code == 0 and "``" not in out and ":func:" not in out
    for command in ("info", "simulate", "reproduce", "view", "run", "map", "sweep", "compare"):
        assert f"\n    {command} " in out, command


def test_map_help_names_its_files_and_ranges(capsys):
    code, out, _ = run(["map", "-h"], capsys)
    assert code == 0
    for text in ("OUT/map_beta_max.png", "OUT/map_push.png", "1e1 to 1e5", "17 values",
                 "+/- 0.5, 1, 2, 3, 4.5, 6 N", "PIVS, RLVS and PFVS", "8 s", "6 s"):
        assert text in " ".join(out.split()), text


def test_every_option_of_every_command_has_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, command in sub.choices.items():
        assert command.description, name
        for action in command._actions:
            assert action.help, f"{name} {action.dest}"
            if action.default not in (None, False, argparse.SUPPRESS) \
                    and action.option_strings:  # an option with a default says it
                assert "default" in action.help, f"{name} {action.dest}"
    simulate = " ".join(sub.choices["simulate"].format_help().split())
    for text in ("simulated time, s (default: 5.0)", "N m/rad (default: 10.0)",
                 "(default: results)", "OUT/simulate_<controller>.npz"):
        assert text in simulate, text


# ------------------------------------------------------------ interrupted commands
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_command_says_so_in_one_line(tmp_path, sig):
    # Ctrl-C or SIGTERM in the middle of a long command (the push map, serial: about
    # 17 s) ends it with one line and status 130, never a traceback.
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "flexctrl.cli", "map", "push", "--workers",
                             "1", "--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        time.sleep(4.0)  # imports done, runs under way
        assert proc.poll() is None, "the map finished before the signal: use a longer one"
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert "flexctrl: interrupted" in err and "Traceback" not in err
