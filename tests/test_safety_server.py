"""The Meshcat server flexctrl starts: where it listens, and that nothing outlives it.

Each server is a ``flexctrl/_meshcat_server.py`` child started with ``--parent-pid
<pid>``, which marks it: the tests find a command's servers by scanning /proc for
that command line. Listening sockets are read from /proc/net/tcp and /proc/net/tcp6
and matched, by inode, with the descriptors of the server process. Every server here
listens on the loopback interface only (127.0.0.1, and 127.0.0.2 for ``--host``).
"""

from __future__ import annotations

import gc
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import flexctrl as fc
from flexctrl.cli import main
from flexctrl.views.meshcat import MeshcatView, export_html
from flexctrl.views.server import SERVER_SCRIPT, ServerError

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").is_file(),
                                reason="needs Linux /proc")

#: Longest wait for a command to print a line, start or stop a server, s.
DEADLINE = 60.0
#: Poll period of the bounded waits, s.
POLL = 0.05
#: Host of the --host test: loopback, yet not the default.
OTHER_LOOPBACK = "127.0.0.2"


# ----------------------------------------------------------------- /proc helpers
def _address(hex_address: str) -> tuple[str, int]:
    """``(ip, port)`` of a /proc/net/tcp{,6} ``local_address`` field."""
    ip_hex, port_hex = hex_address.split(":")
    raw = bytes.fromhex(ip_hex)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1]), int(port_hex, 16)
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))  # host-order words
    return socket.inet_ntop(socket.AF_INET6, words), int(port_hex, 16)


def listening() -> dict[str, tuple[str, int]]:
    """Every listening TCP socket on this machine: inode -> (ip, port)."""
    out = {}
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.is_file():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A":  # TCP_LISTEN
                out[fields[9]] = _address(fields[1])
    return out


def socket_inodes(pid: int) -> set[str]:
    """Inodes of the sockets process ``pid`` holds (empty once it is gone)."""
    inodes = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return inodes
    for fd in fds:
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[len("socket:["):-1])
    return inodes


def server_sockets(pid: int) -> dict[str, tuple[str, int]]:
    """The listening sockets of process ``pid``: inode -> (ip, port)."""
    mine = socket_inodes(pid)
    return {inode: addr for inode, addr in listening().items() if inode in mine}


def servers_of(parent_pid: int) -> list[int]:
    """Live (not zombie) Meshcat server processes started by ``parent_pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            state = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if (str(SERVER_SCRIPT).encode() in argv and state != "Z"
                and argv[argv.index(b"--parent-pid") + 1] == str(parent_pid).encode()):
            found.append(int(entry))
    return found


def wait_until(condition, what: str, timeout: float = DEADLINE):
    """Poll ``condition()`` until it is truthy (returned) or fail after ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(POLL)
    pytest.fail(f"timed out after {timeout:g} s waiting for {what}")


def gone(pid: int) -> bool:
    """Whether ``pid`` has exited (a zombie counts as exited)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


# ------------------------------------------------------------------- commands
@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A results folder holding fig6.npz (PFVS, Fig. 6)."""
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "fig6", "--out", str(out)]) == 0
    assert (out / "fig6.npz").is_file()
    return out


class Command:
    """``flexctrl ARGS`` in a session of its own (so that a signal to its group acts as
    a terminal's Ctrl-C does), its output read without blocking."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "flexctrl.cli", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.pid = self.proc.pid
        self.output = b""

    def read_until(self, marker: str) -> str:
        """The output up to and including ``marker``, within :data:`DEADLINE` s."""
        fd = self.proc.stdout.fileno()
        end = time.monotonic() + DEADLINE
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while marker.encode() not in self.output:
                if time.monotonic() > end:
                    pytest.fail(f"no {marker!r} within {DEADLINE:g} s: {self.text}")
                if sel.select(POLL):
                    chunk = os.read(fd, 65536)
                    if not chunk:
                        pytest.fail(f"the command ended before {marker!r}: {self.text}")
                    self.output += chunk
        return self.text

    @property
    def text(self) -> str:
        return self.output.decode(errors="replace")

    def finish(self) -> tuple[int, str]:
        """Exit status and whole output (the command is killed if it hangs)."""
        try:
            rest, _ = self.proc.communicate(timeout=DEADLINE)
        except subprocess.TimeoutExpired:
            os.killpg(self.pid, signal.SIGKILL)
            rest, _ = self.proc.communicate()
            pytest.fail(f"the command did not exit: {self.text}")
        self.output += rest
        return self.proc.returncode, self.text

    def __enter__(self) -> Command:
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self.proc.poll() is None:  # a failed test: leave nothing behind
            os.killpg(self.pid, signal.SIGKILL)
            self.proc.communicate()


def assert_all_stopped(parent_pid: int, servers: list[int], inodes: set[str]) -> None:
    """No server of ``parent_pid`` left, the given servers exited and the listening
    sockets ``inodes`` closed (bounded waits)."""
    wait_until(lambda: all(gone(pid) for pid in servers), "the server to exit")
    wait_until(lambda: not servers_of(parent_pid), "no server of the command left")
    wait_until(lambda: not inodes & listening().keys(), "the server's ports to close")


# --------------------------------------------------------------------- tests
def test_a_live_view_listens_on_loopback_only():
    with MeshcatView(fc.paper.paper_robot()) as view:
        pid = view._window.server_proc.pid
        sockets = server_sockets(pid)
        web_port = int(view.url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(view._window.zmq_url.rsplit(":", 1)[1])
        assert view.url.startswith("http://127.0.0.1:")
        assert sorted(port for _, port in sockets.values()) == sorted([web_port, zmq_port])
        assert {ip for ip, _ in sockets.values()} == {"127.0.0.1"}, sockets  # no 0.0.0.0, ::
        inodes = set(sockets)
    assert gone(pid) and not inodes & listening().keys()
    with pytest.raises(ServerError, match="stopped"):
        view.url  # noqa: B018  (a stopped server's URL is not given out)
    assert not view.serving


def test_twenty_views_leave_the_open_files_as_they_were():
    robot = fc.paper.paper_robot()
    fds = lambda: len(os.listdir("/proc/self/fd"))  # noqa: E731
    before = fds()
    for _ in range(20):
        with MeshcatView(robot) as view:
            assert fds() > before  # the count sees the view's socket and pipe
            pid = view._window.server_proc.pid
        assert gone(pid)
    assert fds() == before
    assert not servers_of(os.getpid())


def test_a_collected_view_stops_its_server():
    view = MeshcatView(fc.paper.paper_robot())
    pid = view._window.server_proc.pid
    del view
    gc.collect()
    assert gone(pid)


def test_save_html_is_atomic(tmp_path):
    class NoSpace(str):
        def encode(self, *args, **kwargs):
            raise OSError(28, "No space left on device")

    target = tmp_path / "scene.html"
    with MeshcatView(fc.paper.paper_robot()) as view:
        assert view.save_html(target) == target
        good = target.read_text()
        view.html = lambda: NoSpace(good)
        with pytest.raises(OSError, match="No space"):
            view.save_html(target)
    assert target.read_text() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.html"]


def test_no_wait_and_export_html_print_no_url(results, tmp_path, capsys):
    npz = results / "fig6.npz"
    assert main(["view", str(npz), "--no-wait", "--html", str(tmp_path / "a.html")]) == 0
    out = capsys.readouterr().out
    assert "http://" not in out and "stopping the Meshcat server" in out
    export_html(npz, tmp_path / "b.html")
    assert "http://" not in capsys.readouterr().out
    assert (tmp_path / "b.html").stat().st_size > 100_000
    assert not servers_of(os.getpid())


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_while_serving_leaves_no_server(results, sig):
    with Command("view", "fig6", "--results", str(results)) as cmd:
        out = cmd.read_until("serving")
        assert "Meshcat: http://127.0.0.1:" in out
        [server] = servers_of(cmd.pid)
        sockets = server_sockets(server)
        assert len(sockets) == 2 and {ip for ip, _ in sockets.values()} == {"127.0.0.1"}
        port = int(out.split("Meshcat: http://127.0.0.1:")[1].split("/")[0])
        assert port in {p for _, p in sockets.values()}
        os.killpg(cmd.pid, sig)  # as a terminal's Ctrl-C does: the whole group
        status, out = cmd.finish()
        assert status == 0, out  # stopping is how serving ends
        assert_all_stopped(cmd.pid, [server], set(sockets))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_while_the_server_starts_leaves_no_server(results, sig):
    with Command("view", str(results / "fig6.npz")) as cmd:
        # the moment the child exists, it is still importing meshcat: not listening
        [server] = wait_until(lambda: servers_of(cmd.pid), "the server process to start")
        os.kill(cmd.pid, sig)
        status, out = cmd.finish()
        assert status == 128 + sig and "interrupted" in out, out
        assert "http://" not in out
        wait_until(lambda: gone(server), "the server to exit")
        assert not servers_of(cmd.pid)


def test_host_reaches_the_bind_and_a_killed_command_takes_its_server_along(results):
    with Command("view", str(results / "fig6.npz"), "--host", OTHER_LOOPBACK) as cmd:
        out = cmd.read_until("press Ctrl-C")  # (the warning itself says "serving")
        assert f"http://{OTHER_LOOPBACK}:" in out and "warning" in out
        [server] = servers_of(cmd.pid)
        sockets = server_sockets(server)
        # the web page on --host, the command socket on 127.0.0.1 whatever --host is
        assert sorted(ip for ip, _ in sockets.values()) == ["127.0.0.1", OTHER_LOOPBACK]
        cmd.proc.kill()  # SIGKILL: no handler runs; the server sees its stdin close
        cmd.proc.wait()
        assert_all_stopped(cmd.pid, [server], set(sockets))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_reproduce_html_leaves_no_server(tmp_path, sig):
    with Command("reproduce", "fig6", "--html", "--out", str(tmp_path)) as cmd:
        [server] = wait_until(lambda: servers_of(cmd.pid), "the HTML export's server")
        os.kill(cmd.pid, sig)
        status, out = cmd.finish()
        assert status == 130 and "interrupted" in out and "Traceback" not in out, out
        wait_until(lambda: gone(server), "the server to exit")
        assert not servers_of(cmd.pid)
        assert not (tmp_path / "fig6.html").exists()  # interrupted: no partial file


def test_the_host_option_is_documented():
    from flexctrl.cli import build_parser

    parser = build_parser()
    for command in ("view", "reproduce"):
        sub = parser._subparsers._group_actions[0].choices[command]
        [host] = [a for a in sub._actions if "--host" in a.option_strings]
        assert host.default == "127.0.0.1" and "WARNING" in host.help
