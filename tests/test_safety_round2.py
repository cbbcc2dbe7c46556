"""Issue 19: what replaces a file, who may write a sweep folder, signals at start-up,
workers that die with their parent, a cache that verifies what it loads, specs checked
whole before the first run, Dask addresses, booleans, structure of input files, files a
run file may open, and the wording of pushes the run does not see.

Tests that start processes bound every wait and kill what they started.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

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
    robot = fc.paper_robot()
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
    fc.write_urdf(fc.paper_robot(), link)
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
    old = time.time() - 10
    os.utime(tmp_path / left[0], (old, old))
    os.utime(other, (old, old))
    write_text_atomically(target, "whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.npz.1.abcdefgh.part",
                                                          "run.npz"]
