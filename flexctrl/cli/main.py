"""The ``flexctrl`` command: ``info``, ``simulate``, ``reproduce``, ``run``, ``map``,
``view``, ``sweep``, ``compare``.

Every input is checked before any work: option values at parse time (argparse exits
with status 2 and its usage line), output folders and option combinations before the
first run (one ``flexctrl: error: ...`` line on stderr, status 2).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the command line never opens windows

from .. import __version__
from ..errors import FlexctrlError
from . import paper, run, sweep, view
from .common import STOP_SIGNALS, _caught, _on_stop_signal, check_signals
from .paper import URDF_COMMANDS

#: The commands and what they do, for the top-level help.
_HELP = {
    "info": "the robot's joints, masses, stiffness, damping and det A (writes nothing)",
    "simulate": "free or PD-held response to the paper's push -> OUT/simulate_*.npz, .png",
    "reproduce": "the paper's figures 4-7 -> OUT/fig*.png, fig*.npz, metrics.md",
    "view": "play a run in Meshcat (a local server; prints its URL)",
    "run": "your robot on a compliant mount, from a TOML scenario -> OUT/<name>.npz, .png",
    "map": "outcome maps against beta_max or the push -> OUT/map_*.png",
    "sweep": "run a sweep spec (the paper robot, or any arm on a mount) -> "
             "OUT/results.csv (one row per run) and a map PNG or a table",
    "compare": "all controllers on the same pushes, thresholds, model error and noise -> "
               "OUT/comparison.md, a CSV and a map per question",
}

#: Every command's parser, by name.
_PARSERS = {**paper.PARSERS, **view.PARSERS, **run.PARSERS, **sweep.PARSERS}


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser."""
    p = argparse.ArgumentParser(
        prog="flexctrl",
        description="Control of robot manipulators on flexible (compliant) bases: the paper's "
                    "figures (Hara, Sato and Kanamiya), simulations, outcome maps and sweeps. "
                    "SI units throughout.",
        epilog="OUT is each command's --out folder (default: results/, for compare "
               "results/compare/, for sweep results/<spec name>/). 'flexctrl COMMAND -h' "
               "describes a command's options, units and defaults.")
    p.add_argument("--version", action="version", version=f"flexctrl {__version__}",
                   help="print flexctrl's version and exit")
    p.add_argument("--urdf", default=None, metavar="URDF",
                   help="a flexible-base URDF for 'info' and 'simulate' (the same as their own "
                        "--urdf; default: the paper robot)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           title="commands")
    for command, help_text in _HELP.items():  # in this order in the help
        _PARSERS[command](sub, help_text)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``flexctrl`` command; flexctrl errors print one line and return 2; Ctrl-C
    or SIGTERM prints one line and returns 130 (files already written stay whole: every
    write is atomic, and ``reproduce`` leaves OUT/INCOMPLETE naming what is missing)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "urdf", None) is not None and args.command not in URDF_COMMANDS:
        parser.error(f"--urdf applies to {' and '.join(URDF_COMMANDS)} only, not to "
                     f"{args.command!r} (which uses its own robots)")
    main_thread = threading.current_thread() is threading.main_thread()
    _caught.clear()
    previous = {sig: signal.signal(sig, _on_stop_signal) for sig in STOP_SIGNALS} \
        if main_thread else {}
    try:
        status = args.func(args)
        check_signals()  # a signal whose KeyboardInterrupt a library swallowed
        return status
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        marker = Path(out) / "INCOMPLETE" if out else None
        note = (f"; {marker} says what is not written" if marker and marker.is_file()
                else "")
        print(f"flexctrl: interrupted{note}", file=sys.stderr)
        return 130
    except FlexctrlError as exc:
        message = str(exc)
    except OSError as exc:  # a file that cannot be read or written, the disk full, ...
        where = f"{exc.filename}: " if exc.filename else ""
        message = f"{where}{exc.strerror or exc}"
    except MemoryError:
        message = "out of memory (ask for a shorter run, fewer runs or fewer workers)"
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _caught.clear()
    print(f"flexctrl: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
