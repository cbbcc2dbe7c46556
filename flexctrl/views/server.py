"""The Meshcat server a view owns: a child process running :mod:`._meshcat_server`
(meshcat's web + ZeroMQ bridge bound to one address, tied to this process), started
and stopped here, and :class:`ServerWindow`, the window a ``meshcat.Visualizer``
sends its commands through, which owns that process, its socket and its pipes."""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import meshcat
import zmq
from meshcat.visualizer import ViewerWindow

from ..errors import FlexctrlError
from ._meshcat_server import DEFAULT_HOST

#: How long a new Meshcat server may take to print its URLs, s.
STARTUP_TIMEOUT = 30.0
#: How long a stopped server may take to exit after SIGTERM before it gets SIGKILL, s.
STOP_TIMEOUT = 5.0
#: The launcher run as the server process (meshcat's bridge bound to one address).
SERVER_SCRIPT = Path(__file__).with_name("_meshcat_server.py")


class ServerError(FlexctrlError, RuntimeError):
    """A Meshcat server that did not start, or a view whose server is stopped."""


def _start_server(host: str, timeout: float) -> tuple[subprocess.Popen, str, str]:
    """Start :data:`SERVER_SCRIPT` listening on ``host``; the process, its ZeroMQ URL and
    its web URL, read from its first two lines within ``timeout`` s.

    The child runs in a session of its own (so a Ctrl-C meant for a notebook cell
    does not stop it) and watches its stdin: the write end stays open here, and the
    kernel closes it when this process dies, however, so the child exits with us.
    """
    env = dict(os.environ)
    meshcat_home = str(Path(meshcat.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (meshcat_home, env.get("PYTHONPATH")) if p)
    cmd = [sys.executable, "-u", str(SERVER_SCRIPT), "--host", host,
           "--parent-pid", str(os.getpid())]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        assert proc.stdout is not None
        fd = proc.stdout.fileno()
        urls: dict[str, str] = {}
        output = b""
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while not {"zmq_url", "web_url"} <= urls.keys():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not sel.select(remaining):
                    raise ServerError(f"the Meshcat server did not start within {timeout:g} s: "
                                      f"{output.decode(errors='replace').strip()!r}")
                chunk = os.read(fd, 65536)
                if not chunk:
                    proc.wait()
                    raise ServerError(f"the Meshcat server exited (status {proc.returncode}) "
                                      f"before it served: "
                                      f"{output.decode(errors='replace').strip()!r}")
                output += chunk
                whole = output[:output.rfind(b"\n") + 1]  # only lines already ended
                for line in whole.decode(errors="replace").splitlines():
                    key, _, value = line.partition("=")
                    if key in ("zmq_url", "web_url") and value:
                        urls[key] = value
        proc.stdout.close()  # the child sends the rest of its output to the null device
        return proc, urls["zmq_url"], urls["web_url"]
    except BaseException:
        _stop_server(proc)
        raise


def _stop_server(proc: subprocess.Popen) -> None:
    """Stop a server started by :func:`_start_server` and release its pipes: close
    its stdin (it exits on end of file), SIGTERM to its process group, SIGKILL after
    :data:`STOP_TIMEOUT` s, then reap it."""
    if proc.stdin is not None:
        proc.stdin.close()
    if proc.poll() is None:  # not reaped: its pid (= its group's id) is still its own
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            proc.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


class ServerWindow(ViewerWindow):
    """A meshcat window (what a ``meshcat.Visualizer`` sends its commands through)
    that owns what it opens: its ZeroMQ context and REQ socket and, unless it
    connects to ``zmq_url``, the server process it starts. :meth:`close` releases
    them all; meshcat's own window leaks its sockets and the server's pipes.

    Args:
        host: address the new server's web page listens on (its ZeroMQ socket is
            always on 127.0.0.1).
        zmq_url: connect to this running server instead of starting one.
        timeout: how long starting (or asking a running server for its URL) may
            take, s.
    """

    def __init__(self, host: str = DEFAULT_HOST, zmq_url: str | None = None,
                 timeout: float = STARTUP_TIMEOUT) -> None:
        self.context = zmq.Context()
        self.zmq_socket: zmq.Socket | None = None
        self.server_proc: subprocess.Popen | None = None
        self.closed = False
        try:
            if zmq_url is None:
                self.server_proc, self.zmq_url, self.web_url = _start_server(host, timeout)
                self.connect_zmq()
            else:
                self.zmq_url = zmq_url
                self.connect_zmq()
                socket = self.zmq_socket
                assert socket is not None, "connect_zmq opened it"
                socket.send(b"url")
                if not socket.poll(1e3 * timeout):
                    raise ServerError(f"no Meshcat server answered at {zmq_url} within "
                                      f"{timeout:g} s")
                self.web_url = socket.recv().decode("utf-8")
                self.connect_zmq()  # meshcat does so too: the bridge wants a fresh peer
        except BaseException:
            self.close()
            raise

    def connect_zmq(self) -> None:
        """A new REQ socket to the server (the previous one is closed)."""
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def close(self) -> None:
        """Close the socket and the context, stop the server (if this window started
        it) and release its pipes; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
        self.context.term()
        if self.server_proc is not None:
            _stop_server(self.server_proc)
