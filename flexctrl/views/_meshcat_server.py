"""Meshcat's web + ZeroMQ bridge, bound to one address and tied to its parent.

:class:`flexctrl.viz.MeshcatView` runs this file as a child process (by its path, so
the child imports meshcat, tornado and zmq but not flexctrl and Pinocchio)::

    python -u .../flexctrl/_meshcat_server.py --host 127.0.0.1 --parent-pid 1234

meshcat 0.3.2's own ``meshcat.servers.zmqserver`` calls tornado's ``app.listen(port)``
with no address, i.e. it listens on every interface (0.0.0.0 and ::). Here the web
server listens on ``--host`` only, and the ZeroMQ socket (which takes commands, e.g.
"send me the whole scene") always on ``tcp://127.0.0.1``: only the parent talks to it.

The child prints ``zmq_url=...`` and ``web_url=...`` (one line each) once both are
listening, then sends its stdout and stderr to the null device. It exits when

- its stdin reaches end of file: the parent closed the pipe, or died (the kernel
  closes a dead process's descriptors, whatever killed it);
- its parent pid changes (the parent died and the child was re-parented; this also
  covers a parent that forked after starting the child, so that a copy of the pipe
  stays open elsewhere), checked every ``--poll`` seconds;
- it gets SIGTERM, SIGINT or SIGHUP.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Any

#: Address the web server listens on unless asked otherwise: this machine only.
DEFAULT_HOST = "127.0.0.1"

#: Period of the check that the parent is still alive, s (a fallback: the end of
#: file on stdin stops the server at once).
PARENT_POLL_PERIOD = 0.5

#: Address of the ZeroMQ command socket: this machine only, whatever ``--host`` is.
ZMQ_HOST = "127.0.0.1"


def _parent_gone(parent_pid: int) -> bool:
    """True if this process no longer has ``parent_pid`` as its parent."""
    return os.getppid() != parent_pid


def _url_host(host: str) -> str:
    """``host`` as written in a URL (IPv6 addresses in brackets)."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def main(argv: list[str] | None = None) -> int:
    """Serve until the parent goes away or a signal arrives; the exit status (0)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address the web server listens on (default {DEFAULT_HOST})")
    parser.add_argument("--port", type=int, default=None,
                        help="web server port (default: the first free one from 7000)")
    parser.add_argument("--parent-pid", type=int, required=True,
                        help="exit as soon as this process is no longer the parent")
    parser.add_argument("--poll", type=float, default=PARENT_POLL_PERIOD,
                        help=f"parent check period, s (default {PARENT_POLL_PERIOD})")
    args = parser.parse_args(argv)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.default_int_handler)  # unwind like Ctrl-C
    if _parent_gone(args.parent_pid):
        return 0
    try:
        return _serve(args)
    except KeyboardInterrupt:
        return 0


def _serve(args: argparse.Namespace) -> int:
    """Bind, print the URLs, run the event loop until told to stop."""
    import tornado.ioloop
    import tornado.web
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    web_host = args.host

    class BoundApplication(tornado.web.Application):
        """meshcat's application, listening on ``web_host`` only."""

        def listen(self, port: int, address: str | None = None,  # type: ignore[override]
                   **kwargs: Any) -> object:
            """Listen on ``port`` of ``web_host`` (``address`` is ignored)."""
            return super().listen(port, address=web_host, **kwargs)

    class BoundBridge(ZMQWebSocketBridge):
        """meshcat's bridge with its ZeroMQ socket on ``ZMQ_HOST`` and its web server
        on ``web_host``."""

        def make_app(self) -> tornado.web.Application:
            plain = super().make_app()
            return BoundApplication(plain.wildcard_router.rules)

    if _parent_gone(args.parent_pid):  # it died while we imported
        return 0
    bridge = BoundBridge(host=ZMQ_HOST, port=args.port)
    bridge.web_url = f"http://{_url_host(web_host)}:{bridge.fileserver_port}/static/"
    loop = tornado.ioloop.IOLoop.current()
    stdin = sys.stdin.fileno()

    def on_stdin(fd: int, events: int) -> None:
        if not os.read(fd, 4096):  # end of file: the parent is gone or closed the pipe
            loop.stop()

    def check_parent() -> None:
        if _parent_gone(args.parent_pid):
            loop.stop()

    loop.add_handler(stdin, on_stdin, tornado.ioloop.IOLoop.READ | tornado.ioloop.IOLoop.ERROR)
    tornado.ioloop.PeriodicCallback(check_parent, 1e3 * args.poll).start()
    # one write, both lines whole: the parent stops reading once it has them
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    # the parent stops reading now: later output (meshcat logs every browser that
    # connects) must neither block on a full pipe nor fail on a closed one
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)
    loop.start()
    return 0


if __name__ == "__main__":
    # run by path: the folder of this file (flexctrl/) must not shadow other modules
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != here]
    sys.exit(main())
