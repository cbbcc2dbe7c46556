"""Where a sweep's runs execute: in this process, on a local process pool whose
workers die with this process, or on a Dask cluster (a scheduler address, or a
``LocalCluster`` on 127.0.0.1); and the checks of ``workers`` and ``scheduler`` done
before any run (the address's form, then whether a Dask scheduler answers there).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import struct
import sys
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ..errors import InputError


def _serial(func, items: list) -> Iterator:
    for item in items:
        yield func(item)


def _die_with_parent(parent: int) -> None:
    """A pool worker's initializer: on Linux, ask the kernel for SIGKILL when the
    process that started it dies (whatever killed it: kill -9 included), then exit at
    once if it is already gone (it died before the request took effect)."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)
    for fd in _HELD_LOCKS:  # the parent's sweep lock: only the parent holds it
        with contextlib.suppress(OSError):
            os.close(fd)


#: Descriptors of the sweep locks this process holds (closed in forked workers).
_HELD_LOCKS: set[int] = set()


def _pool(func, items: list, workers: int) -> Iterator:
    """``func`` over ``items`` on a process pool, results as they finish. Its workers
    die with this process (:func:`_die_with_parent`); when the sweep stops early (an
    error, Ctrl-C, SIGTERM, SIGHUP) they are terminated at once, not waited for."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent,
                               initargs=(os.getpid(),))
    pending = set()
    try:
        pending = {pool.submit(func, item) for item in items}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(5.0)
        raise
    pool.shutdown()


#: How long connecting to a Dask scheduler, and its greeting, may take, s.
SCHEDULER_TIMEOUT = 5.0
#: A scheduler address: ``tcp://host:port``, ``tls://host:port`` or ``host:port``.
_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.-]*):"
                      r"(\d{1,5})")


def check_scheduler(scheduler: str | None) -> tuple[str, int] | None:
    """``scheduler`` checked for its form: None, ``"local"`` (both give None) or an
    address ``tcp://host:port`` / ``tls://host:port`` / ``host:port`` (its host and
    port); anything else is an :class:`InputError` naming it and the forms."""
    if scheduler is None or scheduler == "local":
        return None
    forms = "'local', or a Dask scheduler address such as tcp://10.0.0.5:8786"
    if not isinstance(scheduler, str):
        raise InputError(f"--scheduler must be {forms}, got {scheduler!r}")
    if scheduler.strip().lower() == "local":
        raise InputError(f"--scheduler {scheduler!r}: write 'local' (lower case, no spaces) "
                         f"for a LocalCluster")
    match = _ADDRESS.fullmatch(scheduler)
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise InputError(f"--scheduler {scheduler!r} is not a Dask scheduler address: "
                         f"expected {forms}")
    return match.group(2).strip("[]"), int(match.group(3))


def probe_scheduler(scheduler: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Connect to ``scheduler`` (a checked address) within ``timeout`` s and read its
    greeting: a Dask scheduler speaks first (the length of its handshake message, a
    small number). An :class:`InputError` says what is there instead: nothing (refused,
    unreachable, timed out), a server that waits for the client to speak (e.g. a web
    server) or one that sends something else (its first bytes)."""
    address = check_scheduler(scheduler)
    if address is None:
        raise InputError(f"--scheduler {scheduler!r} is not an address to probe")
    host, port = address
    where = f"--scheduler {scheduler!r}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise InputError(f"{where}: no answer from {host}:{port} within {timeout:g} s") \
            from None
    except OSError as exc:
        raise InputError(f"{where}: cannot connect to {host}:{port}: "
                         f"{exc.strerror or exc}") from None
    if scheduler.startswith("tls://"):  # the greeting is encrypted: connecting must do
        sock.close()
        return
    with sock:
        data = b""
        deadline = time.monotonic() + timeout
        try:
            while len(data) < 8 and time.monotonic() < deadline:
                sock.settimeout(max(deadline - time.monotonic(), 1e-3))
                chunk = sock.recv(8 - len(data))
                if not chunk:
                    break
                data += chunk
        except TimeoutError:
            pass
        except OSError as exc:
            raise InputError(f"{where}: the connection to {host}:{port} failed: "
                             f"{exc.strerror or exc}") from None
    if not data:
        raise InputError(f"{where}: the server at {host}:{port} accepted the connection but "
                         f"sent nothing within {timeout:g} s, as a web server does: not a "
                         f"Dask scheduler")
    if len(data) < 8 or not 0 < struct.unpack("<Q", data)[0] < 2**24:
        raise InputError(f"{where}: the server at {host}:{port} is not a Dask scheduler: it "
                         f"greeted with {data!r}")


def _max_workers() -> int:
    return os.cpu_count() or 1


def check_workers(workers: int | None, what: str = "workers") -> int | None:
    """``workers`` checked (a whole number >= 1, or None) and capped at the number of
    cores, saying so on stderr: more processes than cores only add memory."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"{what} must be a whole number >= 1, got {workers!r}")
    cap = _max_workers()
    if workers > cap:
        print(f"flexctrl: note: {what} = {workers} is more than this machine's {cap} "
              f"core(s); using {cap}", file=sys.stderr)
        return cap
    return workers


@contextlib.contextmanager
def dask_client(scheduler: str, workers: int | None = None):
    """A ``dask.distributed.Client``: to the scheduler at ``scheduler`` (an address
    such as ``tcp://10.0.0.5:8786``), or, for ``"local"``, to a new ``LocalCluster``
    of ``workers`` single-threaded worker processes bound to 127.0.0.1 (no
    dashboard). The client, and a cluster it started, are closed on exit, whatever
    happens."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'flexctrl[studies]' "
                         "(dask[distributed])") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            probe_scheduler(scheduler)
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {scheduler!r}: Dask could not connect: "
                                 f"{exc}") from None
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _dask(func, items: list, client) -> Iterator:
    from dask.distributed import as_completed

    futures = [client.submit(func, item, pure=False) for item in items]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel([f for f in futures if not f.done()])

