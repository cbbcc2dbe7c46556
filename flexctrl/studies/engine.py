"""Run a sweep: every parameter set of a spec, one CSV row each, on a process pool or
a Dask cluster, with a progress bar, restartable.

* Rows are appended to ``DIR/results.csv`` (and flushed) as each run finishes, keyed
  by the scenario kind's ``row_key``; a restarted sweep with the same
  ``out`` skips the keys already there (a torn last line is dropped and re-run).
* When every run is done the file is rewritten in spec order, so the finished
  file is the same whichever executor ran it and in whatever order runs finished.
* Values are written losslessly (floats as their shortest round-trip repr).
* The columns are the spec's scenario kind's (:mod:`~flexctrl.studies.kinds`): the
  paper robot's (:data:`COLUMNS`) or the robot study's.
* The runs execute in this process, on a process pool or on Dask
  (:mod:`~flexctrl.studies.executors`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from .._atomic import atomic_path
from ..errors import InputError
from .executors import (
    _HELD_LOCKS,
    _dask,
    _pool,
    _serial,
    check_scheduler,
    check_workers,
    dask_client,
)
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
