"""Issue 19: what replaces a file, who may write a sweep folder, signals at start-up,
workers that die with their parent, specs checked whole before the first run, Dask
addresses, booleans, structure of input files, files a run file may open, and the wording
of pushes the run does not see.

Tests that start processes bound every wait and kill what they started.
"""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import flexctrl as fc
from flexctrl._atomic import write_text_atomically
from flexctrl.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
#: Longest wait for a subprocess of a test, s.
DEADLINE = 60.0


def wait_until(condition, what: str, timeout: float = DEADLINE, poll: float = 0.05):
    """Poll ``condition`` until it is truthy (its value) or fail after ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    pytest.fail(f"timed out after {timeout:g} s waiting for {what}")


def alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid``, from /proc."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid:
            out.append(int(entry))
    return out


def cli(*argv: str, **kwargs) -> subprocess.Popen:
    """``python -m flexctrl.cli ARGV`` of this worktree, in a session of its own."""
    return subprocess.Popen([sys.executable, "-m", "flexctrl.cli", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kwargs)


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL to a :func:`cli` process's group, then reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate(timeout=DEADLINE)


# ------------------------------------------------------- 1. what a write replaces
@pytest.mark.skipif(os.geteuid() != 0, reason="mknod of a character device needs root")
def test_a_write_onto_a_device_or_fifo_is_refused_and_the_node_stays(tmp_path):
    null = tmp_path / "mynull"
    os.mknod(null, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    fifo = tmp_path / "myfifo"
    os.mkfifo(fifo)
    robot = fc.paper.paper_robot()
    for node, kind, check in ((null, "character device", stat.S_ISCHR),
                              (fifo, "FIFO", stat.S_ISFIFO)):
        with pytest.raises(InputError, match=rf"{node}.*is a {kind}"):
            fc.write_urdf(robot, node)
        with pytest.raises(InputError, match=rf"{node}.*is a {kind}"):
            write_text_atomically(node, "x")
        assert check(os.lstat(node).st_mode), f"{node} was replaced"
    link = tmp_path / "to-null.html"
    link.symlink_to(null)
    with pytest.raises(InputError, match=r"to-null.html.*through the link.*mynull"):
        write_text_atomically(link, "x")
    assert stat.S_ISCHR(os.lstat(null).st_mode) and link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["myfifo", "mynull", "to-null.html"]


def test_a_write_through_a_symlink_keeps_the_link_and_writes_its_target(tmp_path):
    target = tmp_path / "data" / "robot.urdf"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.urdf"
    link.symlink_to(target)
    fc.write_urdf(fc.paper.paper_robot(), link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert "<robot" in target.read_text()
    assert not [p for p in target.parent.iterdir() if p.name.endswith(".part")]


def test_cli_view_refuses_an_html_fifo_before_any_work(tmp_path, capsys):
    from flexctrl.cli import main

    fifo = tmp_path / "page.html"
    os.mkfifo(fifo)
    assert main(["view", str(tmp_path / "missing.npz"), "--html", str(fifo)]) == 2
    err = capsys.readouterr().err
    assert "--html file" in err and str(fifo) in err and "FIFO" in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


# ------------------------------------------- 11b. temporaries a kill -9 left behind
def test_a_temporary_file_a_killed_save_left_is_removed_by_the_next_save(tmp_path):
    target = tmp_path / "run.npz"
    code = ("import os, sys; from flexctrl._atomic import atomic_path\n"
            f"with atomic_path({str(target)!r}) as tmp:\n"
            "    open(tmp, 'wb').write(b'half'); os.kill(os.getpid(), 9)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=DEADLINE)
    assert proc.returncode == -signal.SIGKILL
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(".run.npz.") and left[0].endswith(".part")
    other = tmp_path / ".other.npz.1.abcdefgh.part"  # another target's: not ours to remove
    other.write_text("x")
    live = tmp_path / f".run.npz.{os.getppid()}.abcdefgh.part"  # a live writer's: kept
    live.write_text("x")
    write_text_atomically(target, "whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([other.name, live.name,
                                                                 "run.npz"])


# ------------------------------------------------------- 2. one sweep per folder
SMALL_SPEC = """\
[sweep]
name = "small"
[fixed]
duration = {duration}
[grid]
controller = ["PIVS", "RLVS"]
push = [1.0, 2.0]
"""


def _small_spec(tmp_path: Path, duration: float = 1.2) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SPEC.format(duration=duration))
    return path


def fake_row(params: dict) -> dict:
    """A run's row without simulating (a top-level function, for the pool)."""
    from flexctrl.paper.sweeps import OUTCOME_COLUMNS, complete, row_key

    p = complete(params)
    return {"key": row_key(p), **p, **dict.fromkeys(OUTCOME_COLUMNS, 0),
            "status": "completed", "message": ""}


def test_a_second_sweep_on_a_held_folder_is_refused_naming_it_and_the_pid(tmp_path, capsys):
    from flexctrl.cli import main
    from flexctrl.studies import run_sweep

    out = tmp_path / "out"
    out.mkdir()
    code = ("import sys, time; from pathlib import Path\n"
            "from flexctrl.studies.engine import folder_lock\n"
            f"with folder_lock(Path({str(out)!r})):\n"
            "    print('held', flush=True); time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match=rf"{out}.*in use by another sweep "
                                             rf"\(PID {holder.pid}\)"):
            run_sweep(_small_spec(tmp_path), out, workers=1, progress=False, func=fake_row)
        assert main(["sweep", str(_small_spec(tmp_path)), "--out", str(out), "--workers", "1",
                     "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert str(out) in err and f"PID {holder.pid}" in err
        assert not (out / "results.csv").exists()  # refused before any work
    finally:
        holder.kill()
        holder.communicate(timeout=DEADLINE)
    # the kernel dropped the dead holder's lock: the folder is free again
    res = run_sweep(_small_spec(tmp_path), out, workers=1, progress=False, func=fake_row)
    assert res.complete and len(res.rows) == 4


# ------------------------------------------- 3. no signal lost during view start-up
@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    from flexctrl.paper.scenarios import paper_initial_configuration

    robot = fc.paper.paper_robot()
    traj = fc.simulate(robot, None, duration=0.1, q0=paper_initial_configuration(robot))
    return traj.save(tmp_path_factory.mktemp("view") / "run.npz")


def servers_of(pid: int) -> list[int]:
    """Meshcat server processes started by process ``pid`` (marked by --parent-pid)."""
    mark = f"--parent-pid\0{pid}\0".encode()
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if mark in f.read():
                        out.append(int(entry))
            except OSError:
                continue
    return out


#: When to send SIGINT: after a delay (s), or when the child's -X importtime output
#: (stderr) or its stdout shows a line with this text: inside trimesh's imports
#: (which catch BaseException), after them, and while serving.
MOMENTS = [0.3, 1.5, "trimesh.util", "trimesh.voxel", "viser_visualizer", "serving"]


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("moment", MOMENTS, ids=str)
def test_sigint_at_any_moment_of_view_start_up_stops_it_and_leaves_nothing(short_run, moment):
    import threading

    proc = subprocess.Popen(
        [sys.executable, "-X", "importtime", "-m", "flexctrl.cli", "view", str(short_run)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    seen = threading.Event()
    servers: set[int] = set()

    def watch(stream) -> None:
        for line in stream:
            if isinstance(moment, str) and moment in line:
                seen.set()

    readers = [threading.Thread(target=watch, args=(s,), daemon=True)
               for s in (proc.stdout, proc.stderr)]
    for r in readers:
        r.start()
    try:
        if isinstance(moment, str):
            assert seen.wait(DEADLINE), f"the view never printed {moment!r}"
        else:
            time.sleep(moment)
        servers.update(servers_of(proc.pid))
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
        try:
            status = proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            pytest.fail(f"SIGINT at {moment!r} was lost: the view still runs after 10 s")
        assert time.monotonic() - start < 10.0
        assert status in (0, 130, -signal.SIGINT), status
        wait_until(lambda: not any(alive(p) for p in servers | set(servers_of(proc.pid))),
                   "the Meshcat server to exit", timeout=10.0)
    finally:
        kill_group(proc) if proc.poll() is None else None
        for p in servers:
            if alive(p):
                os.kill(p, signal.SIGKILL)
        for r in readers:
            r.join(timeout=5)


# ------------------------------------------------- 4. workers die with the sweep
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGHUP"])
def test_a_killed_sweep_leaves_no_worker_behind(tmp_path, sig):
    spec = _small_spec(tmp_path, duration=6.0)
    proc = cli("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2",
               "--no-progress")
    workers: list[int] = []
    try:
        workers = wait_until(lambda: (lambda c: c if len(c) >= 2 else None)(
            children_of(proc.pid)), "two pool workers")
        os.kill(proc.pid, getattr(signal, sig))
        proc.wait(timeout=DEADLINE)
        wait_until(lambda: not any(alive(w) for w in workers), f"workers {workers} to die",
                   timeout=5.0)
        if sig == "SIGHUP":
            assert proc.returncode == 130
    finally:
        for w in workers:
            if alive(w):
                os.kill(w, signal.SIGKILL)
        kill_group(proc)


# ---------------------------------------------------- 7. what --scheduler may be
@pytest.mark.parametrize("address", ["bogus", "LOCAL", "", " local", "http://127.0.0.1:8787",
                                     "tcp://127.0.0.1", "tcp://127.0.0.1:99999"])
def test_a_scheduler_that_is_no_address_is_refused_naming_it(tmp_path, address):
    from flexctrl.studies import run_sweep

    with pytest.raises(InputError, match=r"--scheduler " + repr(address).replace("\\", "\\\\")
                       .replace(".", r"\.").replace("(", r"\(")):
        run_sweep(_small_spec(tmp_path), tmp_path / "out", scheduler=address, progress=False,
                  func=fake_row)
    assert not (tmp_path / "out").exists()  # refused before any work


def test_a_web_server_or_nothing_at_the_scheduler_address_is_named_within_seconds(tmp_path,
                                                                                capsys):
    import http.server
    import socket
    import threading

    from flexctrl.cli import main

    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    server.timeout = 1.0
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1},
                              daemon=True)
    thread.start()
    try:
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        start = time.monotonic()
        assert main(["sweep", str(_small_spec(tmp_path)), "--out", str(tmp_path / "a"),
                     "--scheduler", address, "--no-progress"]) == 2
        assert time.monotonic() - start < 20.0
        err = capsys.readouterr().err
        assert address in err and "not a Dask scheduler" in err and "memory" not in err
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    assert main(["sweep", str(_small_spec(tmp_path)), "--out", str(tmp_path / "b"),
                 "--scheduler", f"127.0.0.1:{free}", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"127.0.0.1:{free}" in err and "cannot connect" in err


# ------------------------------------- 6. specs checked whole, counted, before any run
BAD_SPECS = {
    "a million grid values": ("[grid]\npush = { linspace = [0, 1, 1000000] }",
                              r"1000000 runs, more than the limit of 10000.*--max-runs"),
    "a hundred million samples": ("[random]\nsamples = 100000000",
                                  r"random.samples = 100000000 gives 100000000 runs"),
    "a negative push duration": ("[grid]\npush_duration = [0.05, -0.05]",
                                 r"grid.push_duration.*'push_duration' must be finite and > 0, "
                                 r"got -0.05"),
    "an infinite push": ("[grid]\npush = [1.0, inf]", r"grid.push.*'push' must be finite"),
    "a negative seed": ("[fixed]\nseed = -1", r"fixed.seed.*'seed' must be.*>= 0.*got -1"),
    "an overflowing logspace": ("[grid]\nK_p = { logspace = [1, 400, 3] }",
                                r"grid.K_p \(logspace\).*got inf"),
    "a run of 1e9 control periods": ("[fixed]\nduration = 1e4\ncontrol_period = 1e-5",
                                     r"1e\+09 control periods, more than 10000000"),
}


@pytest.mark.parametrize("kind", sorted(BAD_SPECS))
def test_a_spec_out_of_range_or_too_big_is_refused_before_any_run(tmp_path, kind, monkeypatch):
    from flexctrl.studies import engine, run_sweep

    body, says = BAD_SPECS[kind]
    spec = tmp_path / "bad.toml"
    spec.write_text(f'[sweep]\nname = "bad"\n{body}\n')
    ran = []
    monkeypatch.setattr(engine, "read_rows", lambda path: ran.append(path) or [])
    start = time.monotonic()
    with pytest.raises(InputError, match=says) as info:
        run_sweep(spec, tmp_path / "out", workers=1, progress=False, func=fake_row)
    assert str(spec) in str(info.value)
    assert time.monotonic() - start < 5.0 and not ran


def test_a_big_spec_runs_with_an_explicit_limit_and_workers_are_capped(tmp_path, capsys):
    from flexctrl.studies import load_spec, run_sweep

    spec = tmp_path / "big.toml"
    spec.write_text('[sweep]\nname = "big"\n[grid]\npush = { linspace = [0, 1, 12000] }\n')
    with pytest.raises(InputError, match="12000 runs"):
        load_spec(spec)
    assert load_spec(spec, max_runs=12000).count == 12000
    res = run_sweep(_small_spec(tmp_path), tmp_path / "out", workers=os.cpu_count() + 1000,
                    progress=False, func=fake_row)
    assert res.complete
    err = capsys.readouterr().err
    assert f"workers = {os.cpu_count() + 1000} is more than" in err
    assert f"using {os.cpu_count()}" in err


# ------------------------------------------------- 8. booleans are not numbers
def _scenario(tmp_path: Path, replace: dict[str, str] | None = None, add: str = "") -> Path:
    """panda-xyz's scenario with lines replaced (by their key) or added to a table."""
    text = (ROOT / "flexctrl" / "robots" / "panda_xyz.toml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        lines.append(f"{key} = {replace[key]}" if replace and key in replace and "=" in line
                     else line)
    path = tmp_path / "scenario.toml"
    path.write_text("\n".join(lines) + "\n" + add)
    return path


@pytest.mark.parametrize(("key", "value", "says"), [
    ("torque_limits", "true", r"\[run\] torque_limits must be \"urdf\", a number"),
    ("duration", "true", r"\[(run|push)\] duration must be a number, got True"),
    ("equilibrium", '"no"', r"\[start\] equilibrium must be true or false, got 'no'"),
    ("base_mass", "true", r"\[robot\] base_mass must be a number, got True"),
])
def test_a_bool_for_a_number_or_a_string_for_a_bool_is_refused_in_a_scenario(tmp_path, key,
                                                                              value, says):
    from flexctrl.studies.runfile import read_scenario

    path = _scenario(tmp_path, {key: value})
    if key == "torque_limits":
        path.write_text(path.read_text().replace("[run]\n", "[run]\ntorque_limits = true\n"))
    with pytest.raises(InputError, match=says) as info:
        read_scenario(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("value", [True, np.True_, np.array([True, False, True]), [1.0, True]])
def test_the_api_number_checks_refuse_booleans(value):
    from flexctrl import _checks

    robot = fc.paper.paper_robot()
    with pytest.raises(InputError, match="base_mass must be a number, not a boolean"):
        fc.mount_on_compliant_base("panda", base_mass=value if np.ndim(value) == 0 else True,
                                   base_stiffness=1e4, end_tip_frame="panda_hand",
                                   locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    size = 1 if np.ndim(value) == 0 else len(value)
    with pytest.raises(InputError, match="arm_q must be a number, not a boolean"):
        _checks.vector(value, size, "arm_q")
    with pytest.raises(InputError, match="torque_limits must be a number, not a boolean"):
        fc.simulate(robot, None, duration=0.01, torque_limits=value)
    with pytest.raises(InputError, match="duration must be a number, not a boolean"):
        fc.simulate(robot, None, duration=True)


# ------------------------------ 9. files checked whole; a failed run draws its figure
SCENARIO_MISTAKES = {
    "push as a scalar": ("push = 5\n", r"\[push\] must be a table.*push = 5"),
    "controller as a string": ('controller = "PIVS"\n',
                               r"\[controller\] must be a table.*controller = 'PIVS'"),
    "a list for a number": ({"base_mass": "[20.0]"}, r"base_mass must be a number, got \[20.0\]"),
    "a string for a number": ({"magnitude": '"50"'}, r"magnitude must be a number, got '50'"),
    "torque limits as a table": ("torque_limits = { a = 1 }\n",
                                 r"torque_limits must be.*got \{'a': 1\}"),
    "a number for a posture": ("posture = 5\n", r"\[controller\] posture must be a string"),
    "a controller type list": ({"type": "[1]"}, r"\[controller\] type must be one of"),
    "a table for a vector": ({"arm_q": "{ a = 1 }"}, r"arm_q must be a list of numbers"),
    "a zero push direction": ({"direction": "[0.0, 0.0, 0.0]"},
                              r"\[push\] direction \[0.0, 0.0, 0.0\] is zero"),
    "deep nesting": ("deep = " + "[" * 3000 + "]" * 3000 + "\n", r"too deeply|not valid TOML"),
    "binary": (None, r"not valid TOML"),
}


@pytest.mark.parametrize("kind", sorted(SCENARIO_MISTAKES))
def test_scenario_mistakes_are_one_error_naming_the_file_and_key(tmp_path, capsys, kind):
    from flexctrl.cli import main

    change, says = SCENARIO_MISTAKES[kind]
    if change is None:
        path = tmp_path / "scenario.toml"
        path.write_bytes(bytes(range(256)) * 4)
    elif isinstance(change, dict):
        path = _scenario(tmp_path, change)
    else:  # a line at the top (a table given as a scalar) or in [controller]/[run]
        path = _scenario(tmp_path)
        text = path.read_text()
        if change.startswith(("posture", "torque_limits")):
            table = "[controller]\n" if change.startswith("posture") else "[run]\n"
            text = text.replace(table, table + change)
        else:
            table = "[" + change.split("=")[0].strip() + "]"
            if table in text:  # drop the real table: the scalar takes its place
                start = text.index(table)
                end = text.find("\n[", start + 1)
                text = text[:start] + (text[end + 1:] if end >= 0 else "")
            text = change + text
        path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexctrl: error: ") and err.count("\n") == 1, err
    assert str(path) in err
    assert re.search(says, err), err
    assert not (tmp_path / "out" / "scenario.npz").exists()


def test_a_run_that_fails_at_its_start_draws_a_figure_and_says_so(tmp_path, capsys,
                                                                   monkeypatch):
    from flexctrl.cli import main
    from flexctrl.controllers.vs import VSController

    # a controller whose first step fails (what the constructors check no longer
    # reaches a run: a posture of another size is refused at construction)
    def fails(self, t, state):
        raise InputError("the posture task cannot be met at this start (injected)")

    monkeypatch.setattr(VSController, "compute", fails)
    path = _scenario(tmp_path, {"duration": "0.2"})
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 1
    out = capsys.readouterr().out
    assert "posture" in out and "no sample simulated" in out
    assert "peak base deviation" not in out and "nothing to play" in out
    assert (tmp_path / "out" / "scenario.png").stat().st_size > 0
    assert main(["view", str(tmp_path / "out" / "scenario.npz"), "--no-wait"]) == 2
    assert "holds no samples" in capsys.readouterr().err


SPEC_MISTAKES = {
    "plot.y a number": ("[plot]\ny = 5", r"plot.y must be a parameter's name or a list"),
    "grid a scalar": ("grid = 5", r"\[grid\] must be a table, got 5"),
    "a list for a number": ("[fixed]\npush = [1.0]", r"fixed.push.*must be a number"),
    "a string for a number": ("[fixed]\npush = \"3\"", r"fixed.push.*must be a number"),
    "log not a bool": ("[random]\nsamples = 2\n[random.ranges]\n"
                       "mass_scale = { low = 0.5, high = 1.0, log = \"no\" }",
                       r"random.ranges.mass_scale.log must be true or false"),
    "title a number": ("", r"sweep.title must be a string"),
}


@pytest.mark.parametrize("kind", sorted(SPEC_MISTAKES))
def test_sweep_spec_mistakes_are_one_error_naming_the_file(tmp_path, capsys, kind):
    from flexctrl.cli import main

    body, says = SPEC_MISTAKES[kind]
    title = "title = 5\n" if kind == "title a number" else ""
    path = tmp_path / "spec.toml"
    path.write_text(f'{body if body.startswith("grid") else ""}\n[sweep]\nname = "s"\n{title}'
                    f'{"" if body.startswith("grid") else body}\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err, err
    assert re.search(says, err), err


def test_a_binary_spec_and_a_results_csv_with_a_bad_line_are_one_error(tmp_path, capsys):
    from flexctrl.cli import main
    from flexctrl.paper.sweeps import COLUMNS

    spec = tmp_path / "spec.toml"
    spec.write_bytes(b"\x7fELF\x02\x01\x01\x00" + bytes(range(256)))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(spec) in err and "not UTF-8 text" in err
    for name, line in (("long", "x" * 200_000), ("binary", "\x00\xff\xfe")):
        out = tmp_path / name
        out.mkdir()
        results = out / "results.csv"
        results.write_bytes((",".join(COLUMNS) + "\n").encode()
                            + line.encode("latin-1") + b"\n")
        assert main(["sweep", str(_small_spec(tmp_path)), "--out", str(out),
                     "--no-progress", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(results) in err and "line 2" in err, err


# ------------------------------------------- 10. the files a run file may open
def _run_file_with_spec(tmp_path: Path, good_run: Path, spec) -> Path:
    import io
    import json
    import zipfile

    target = tmp_path / "crafted.npz"
    with zipfile.ZipFile(good_run) as zin, zipfile.ZipFile(target, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "metadata.npy":
                meta = json.loads(str(np.lib.format.read_array(io.BytesIO(data))))
                meta["robot_spec"] = spec
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.array(json.dumps(meta)))
                data = buf.getvalue()
            zout.writestr(info.filename, data)
    return target


def test_a_run_file_cannot_make_view_open_other_files(tmp_path, short_run, capsys,
                                                      monkeypatch):
    from flexctrl.cli import main
    from flexctrl.model import loaders

    opened = []
    monkeypatch.setattr(loaders, "_read_urdf", lambda p: opened.append(p) or 1 / 0)
    paper = (ROOT / "urdf" / "flexible_base_3link.urdf").read_text()
    urdf = tmp_path / "robot" / "arm.urdf"
    urdf.parent.mkdir()
    bad_mesh = paper.replace("<visual>", '<visual><geometry><mesh filename="/etc/shadow"/>'
                             "</geometry></visual><visual>", 1)
    outside = paper.replace("<visual>", '<visual><geometry><mesh filename="../../x.stl"/>'
                            "</geometry></visual><visual>", 1)
    cases = {
        "/proc/self/environ": ({"kind": "urdf", "urdf": "/proc/self/environ"},
                               r"'/proc/self/environ' is not a .urdf file"),
        "a mesh with no mesh suffix": ({"kind": "urdf", "urdf": str(urdf)},
                                       r"names '/etc/shadow' as a mesh"),
        "a mesh outside": ({"kind": "urdf", "urdf": str(urdf)},
                           r"names the mesh '../../x.stl'.*outside its folder"),
        "a link to a non-urdf": ({"kind": "mount", "arm": str(tmp_path / "link.urdf")},
                                 r"link.urdf' is not a .urdf file"),
    }
    (tmp_path / "link.urdf").symlink_to("/etc/hostname")
    for kind, (spec, says) in cases.items():
        if kind == "a mesh with no mesh suffix":
            urdf.write_text(bad_mesh)
        elif kind == "a mesh outside":
            urdf.write_text(outside)
        run = _run_file_with_spec(tmp_path, short_run, spec)
        assert main(["view", str(run), "--no-wait"]) == 2, kind
        err = capsys.readouterr().err
        assert re.search(says, err) and str(run) in err, (kind, err)
    assert not opened  # refused before anything was read


# ------------------------------------- 11a. a push the run does not see is not reported
def test_a_push_outside_the_run_or_with_a_zero_direction_is_not_reported_as_one(tmp_path,
                                                                                capsys):
    from flexctrl.cli import main
    from flexctrl.sim.profiles import Impulse

    with pytest.raises(InputError, match=r"impulse direction \[0.0, 0.0\] is zero"):
        Impulse(3.0, 1.0, 0.05, direction=[0.0, 0.0])
    path = _scenario(tmp_path, {"start": "5.0", "duration": "0.2"})
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "no push in the run: the push at t = 5 s is outside the run" in out
    assert "peak base deviation" not in out
