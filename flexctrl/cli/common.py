"""What the commands share: argparse types that refuse bad values at parse time,
the ``--out`` check, the options and help texts several commands take, and the stop
signals (SIGINT, SIGTERM, SIGHUP), handled like Ctrl-C and held back where a library
would swallow them."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from .._atomic import check_writable_folder


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer (>= 1), got {text!r}")
    return value


def finite_float(text: str) -> float:
    """An argparse type: a finite float (no nan, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite float > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a positive number (> 0), got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite float >= 0."""
    value = finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _out_folder(folder: str | Path) -> Path:
    """``--out`` as a writable folder (created if missing), checked before any run."""
    return check_writable_folder(folder, "--out folder")


#: Signals that stop a command (SIGHUP: its terminal went away), handled like Ctrl-C.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The stop signals this process received (a library may swallow the KeyboardInterrupt
#: one raises - trimesh's optional imports catch BaseException -, the note stays).
_caught: list[int] = []


def _on_stop_signal(signum: int, frame: object) -> None:
    """SIGINT, SIGTERM and SIGHUP: note it, then unwind like Ctrl-C."""
    _caught.append(signum)
    raise KeyboardInterrupt


def check_signals() -> None:
    """Raise KeyboardInterrupt if a stop signal arrived whose KeyboardInterrupt was
    swallowed on its way (called at the steps of a command)."""
    if _caught:
        raise KeyboardInterrupt


def _note_stop_signal(signum: int, frame: object) -> None:
    """A stop signal inside :func:`signals_deferred`: noted, delivered after the block."""
    _caught.append(signum)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold back the stop signals during the block (imports that catch BaseException, or
    whose C extensions abort on an exception raised inside them - nanobind's enum
    creation in trimesh's manifold3d does), then deliver any that arrived, in the main
    thread, where Python handles signals.

    The Python-level handler is swapped for one that only notes the signal: a mask
    (``pthread_sigmask``) would hold it back from the main thread only, and a signal
    taken by another thread (a BLAS or a library's worker) still runs the Python handler
    in the main thread at its next bytecode."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _note_stop_signal) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        check_signals()


_OUT_HELP = "output folder, created if missing (default: %(default)s)"
_HOST_HELP = ("address the Meshcat web server listens on (default: %(default)s, this machine "
              "only). WARNING: another address (0.0.0.0, a LAN address) exposes the scene, "
              "without authentication, to every machine on that network")


def _execution_options(s) -> None:
    s.add_argument("--workers", type=positive_int, default=None,
                   help="processes, >= 1 (default: all cores; 1: serial)")
    s.add_argument("--scheduler", default=None,
                   help="run on Dask: a scheduler address (tcp://host:8786), or 'local' for "
                        "a LocalCluster of --workers processes on 127.0.0.1 (default: no Dask, "
                        "local processes)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
