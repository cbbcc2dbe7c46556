"""Run a sweep: every parameter set of a spec, one CSV row each, on a process pool or
a Dask cluster, with a progress bar, restartable.

* Rows are appended to ``DIR/results.csv`` (and flushed) as each run finishes, keyed
  by :func:`~flexctrl.studies.scenario.row_key`; a restarted sweep with the same
  ``out`` skips the keys already there (a torn last line is dropped and re-run).
* When every run is done the file is rewritten in spec order, so the finished
  file is the same whichever executor ran it and in whatever order runs finished.
* Values are written losslessly (floats as their shortest round-trip repr).
* The columns are the spec's scenario kind's (:mod:`~flexctrl.studies.kinds`): the
  paper robot's (:data:`COLUMNS`) or the robot study's.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
import signal
import socket
import struct
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from .._atomic import atomic_path
from ..errors import InputError
from .kinds import DEFAULT_KIND, ScenarioKind, all_kinds, kind_of
from .spec import SweepSpec, load_spec

RESULTS_NAME = "results.csv"


def format_value(value) -> str:
    """A CSV cell: '' for None, the shortest round-trip repr for floats."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_value(column: str, text: str, scenario: ScenarioKind | None = None):
    """A CSV cell back as the parameter's or outcome's type (of ``scenario``'s columns)."""
    if text == "":
        return None
    if scenario is None:
        scenario = kind_of(DEFAULT_KIND)
    if column in scenario.parameters:
        kind = scenario.parameters[column].kind
        return text if kind is str else kind(float(text)) if kind is int else float(text)
    if column in scenario.str_outcomes or column == "key":
        return text
    if column in scenario.int_outcomes:
        return int(text)
    return float(text)


def read_rows(path: Path, scenario: ScenarioKind | None = None) -> list[dict]:
    """The complete rows of a results file (typed); a torn or malformed row (an
    interrupted write) is left out. ``scenario``: the kind whose columns the file must
    have (None: whichever kind's header it has)."""
    if not path.exists():
        return []
    if not path.is_file():
        raise InputError(f"results file {str(path)!r} is not a regular file")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError(f"results file {str(path)!r} line {line} is not text (binary data at "
                         f"byte {exc.start}): not a file flexctrl wrote; move it away or "
                         f"choose another --out") from None
    rows = []
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader, None)
        if header is None:
            return []
        kinds = [scenario] if scenario is not None else all_kinds()
        scenario = next((k for k in kinds if tuple(header) == k.columns), None)
        if scenario is None:
            which = f" for {kinds[0].name} sweeps" if len(kinds) == 1 else ""
            raise InputError(f"{path} has other columns than this version of flexctrl "
                             f"writes{which}; move it away or choose another --out")
        columns = scenario.columns
        complete_text = text.endswith("\n")
        lines = list(reader)
    except csv.Error as exc:
        raise InputError(f"results file {str(path)!r} line {reader.line_num} is not a results "
                         f"row ({exc}): not a file flexctrl wrote; move it away or choose "
                         f"another --out") from None
    for i, cells in enumerate(lines):
        if len(cells) != len(columns) or (i == len(lines) - 1 and not complete_text):
            continue
        try:
            rows.append({c: parse_value(c, v, scenario)
                         for c, v in zip(columns, cells, strict=True)})
        except ValueError:
            continue
    return rows


def write_rows(path: Path, rows: Iterable[dict], scenario: ScenarioKind | None = None) -> None:
    """Write a complete results file atomically (header and rows, ``scenario``'s
    columns): a temporary file of its own in the same folder, flushed, then renamed
    into place."""
    columns = (scenario or kind_of(DEFAULT_KIND)).columns
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            w.writerow([format_value(row[c]) for c in columns])


# ------------------------------------------------------------------ executors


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
    host, port = check_scheduler(scheduler)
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


# ------------------------------------------------------------------ the sweep


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        spec: the spec.
        path: the results CSV.
        rows: every row of the spec that is in the file (spec order).
        ran: how many runs this call executed.
        skipped: how many were already in the file.
        complete: whether every run of the spec is in the file.
    """

    spec: SweepSpec
    path: Path
    rows: list[dict]
    ran: int
    skipped: int
    complete: bool


def run_sweep(spec: SweepSpec | str | Path, out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              limit: int | None = None, max_runs: int | None = None,
              on_row: Callable[[dict], None] | None = None,
              func: Callable[[dict], dict] | None = None) -> SweepResult:
    """Run the runs of ``spec`` that ``out/results.csv`` does not hold yet.

    Args:
        spec: a :class:`SweepSpec`, a TOML path or a shipped spec's name.
        out: output folder (created).
        workers: processes of the local pool (default: all cores; 1: serial, in this
            process), or of a ``LocalCluster``.
        scheduler: None (local process pool), ``"local"`` (a Dask ``LocalCluster``
            on 127.0.0.1) or a Dask scheduler address.
        progress: show a tqdm progress bar on stderr.
        limit: stop after this many new rows (None: all) - for budgets and tests;
            the rest runs on the next call.
        max_runs: the most runs a spec given by name or path may have (default: its
            ``[sweep] max_runs``, else :data:`~flexctrl.studies.spec.MAX_RUNS`).
        on_row: called with each new row once it is written.
        func: what runs one parameter set (a picklable top-level function; None:
            the spec's scenario's ``run_row``).

    Returns:
        A :class:`SweepResult`.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec, max_runs=max_runs)
    workers = check_workers(workers)
    check_scheduler(scheduler)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                              or limit < 0):
        raise InputError(f"limit must be a whole number >= 0, got {limit!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        return _run_sweep(spec, out, workers, scheduler, progress, limit, on_row, func)


LOCK_NAME = ".sweep.lock"


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out``'s sweep lock (an exclusive ``flock`` on ``out/.sweep.lock``, which
    holds the holder's PID) for the block: one sweep writes a folder at a time. A
    folder another sweep holds is an :class:`InputError` naming it and that PID. The
    kernel releases the lock when the holder dies, however it dies."""
    import fcntl

    path = out / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise InputError(f"cannot open the lock file {str(path)!r} of the sweep folder: "
                         f"{exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            by = f" (PID {holder})" if holder.isdigit() else ""
            raise InputError(f"sweep folder {str(out)!r} is in use by another sweep{by}: "
                             f"wait for it to finish, or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD_LOCKS.add(fd)
        try:
            yield
        finally:
            _HELD_LOCKS.discard(fd)
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock


def _run_sweep(spec: SweepSpec, out: Path, workers, scheduler, progress, limit, on_row,
               func) -> SweepResult:
    """:func:`run_sweep` once ``out`` is locked."""
    path = out / RESULTS_NAME
    kind = spec.kind
    func = kind.run_row if func is None else func
    columns = kind.columns
    runs = spec.runs()
    keys = [kind.row_key(p) for p in runs]
    if len(set(keys)) != len(keys):
        dup = len(keys) - len(set(keys))
        raise InputError(f"spec {spec.name!r} lists {dup} run(s) twice (identical parameters)")
    existing = {r["key"]: r for r in read_rows(path, kind)}
    write_rows(path, existing.values(), kind)  # drops a torn last line before appending
    todo = [p for p, k in zip(runs, keys, strict=True) if k not in existing]
    skipped = len(runs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    ran = 0
    bar = _progress(len(runs), skipped, spec.name, progress)
    try:
        with contextlib.ExitStack() as stack:
            if not todo:
                results: Iterator = iter(())
            elif scheduler is not None:
                client = stack.enter_context(dask_client(scheduler, workers))
                results = _dask(func, todo, client)
            else:
                n = workers or os.cpu_count() or 1
                results = (_serial(func, todo) if n == 1 or len(todo) == 1
                           else _pool(func, todo, min(n, len(todo))))
            with open(path, "a", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                for row in results:
                    w.writerow([format_value(row[c]) for c in columns])
                    f.flush()
                    existing[row["key"]] = row
                    ran += 1
                    bar.update(1)
                    if on_row is not None:
                        on_row(row)
            if hasattr(results, "close"):
                results.close()
    finally:
        bar.close()
    rows = [existing[k] for k in keys if k in existing]
    complete = len(rows) == len(runs)
    if complete:
        others = [r for k, r in existing.items() if k not in set(keys)]
        write_rows(path, rows + others, kind)
    return SweepResult(spec, path, rows, ran, skipped, complete)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, initial: int, name: str, enabled: bool):
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        print(f"{name}: {total - initial} runs to do (pip install tqdm for a progress bar)",
              file=sys.stderr)
        return _NoBar()
    return tqdm(total=total, initial=initial, desc=name, unit="run", file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
