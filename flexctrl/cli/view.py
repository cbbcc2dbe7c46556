"""``flexctrl view``: play a saved run (or a figure's) in Meshcat, on a local server
the command owns, until Ctrl-C."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from .._atomic import resolve_target
from ..errors import FlexctrlError, InputError
from ..views._meshcat_server import DEFAULT_HOST
from .common import _HOST_HELP, _caught, check_signals, finite_float, signals_deferred


def cmd_view(args) -> int:
    """``flexctrl view``: play a saved run in Meshcat."""
    if args.html:  # refused before any work: a device, a FIFO, a folder
        resolve_target(args.html, "--html file")
    with signals_deferred():  # pinocchio.visualize imports trimesh, which eats Ctrl-C
        from ..paper.reproduction import FIGURES, decorations, reproduce
        from ..sim import Trajectory
        from ..views.run_robot import robot_for
        from ..views.scene import MeshcatView

    path = Path(args.run)
    if path.suffix != ".npz":
        runs = {run: name for name, spec in FIGURES.items() for run in spec.runs}
        if args.run not in runs:
            raise FlexctrlError(f"unknown run {args.run!r}; choose among {', '.join(runs)} "
                                "or give a .npz file")
        path = Path(args.results) / f"{args.run}.npz"
        if not path.is_file():
            print(f"{path} is missing: running {runs[args.run]} first")
            reproduce([runs[args.run]], args.results)
    traj = Trajectory.load(path)
    if len(traj) == 0:
        raise InputError(f"trajectory file {str(path)!r} holds no samples: nothing to play")
    try:  # the robot the run was simulated with, from its metadata (files checked first)
        robot = robot_for(traj)
    except InputError as exc:
        raise InputError(f"trajectory file {str(path)!r}: {exc}") from None
    check_signals()
    serving = False
    try:
        # the view owns its server: leaving the block (or any signal) stops it
        with MeshcatView(robot, host=args.host) as view:
            check_signals()
            view.animate(traj, exaggeration=args.exaggeration, **decorations(traj, robot))
            check_signals()
            if args.html:
                print(f"wrote {view.save_html(args.html)} (plays in a browser: "
                      "Controls > Animations)")
            if args.no_wait:
                print("drawn; stopping the Meshcat server (--no-wait)")
                return 0
            if args.host not in ("127.0.0.1", "localhost", "::1"):
                print(f"flexctrl: warning: serving the scene to every machine that can reach "
                      f"{args.host}, without authentication", file=sys.stderr)
            print(f"Meshcat: {view.url}  (open Controls > Animations to play, pause or scrub)")
            serving = True  # before saying so: a signal right after the line stops serving
            print("serving; press Ctrl-C to stop", flush=True)
            while True:
                check_signals()
                time.sleep(0.2)
    except KeyboardInterrupt:
        signum = _caught[0] if _caught else signal.SIGINT
        _caught.clear()
        if serving:  # the way to stop serving
            print("stopped the Meshcat server")
            return 0
        print("flexctrl: interrupted; the Meshcat server is stopped", file=sys.stderr)
        return 128 + signum


def add_view(sub, help_text: str) -> None:
    """``flexctrl view``'s parser."""
    s = sub.add_parser("view", help=help_text,
                       description="Play a saved run in Meshcat: start a local server, print "
                                   "its URL, serve until Ctrl-C. A figure's run is read from "
                                   "RESULTS/<run>.npz (made there first if missing).")
    s.add_argument("run", help="fig4 ... fig7, fig7_auto, fig7_literal, or a .npz file")
    s.add_argument("--results", default="results",
                   help="where the figures' .npz are, made there if missing (default: "
                        "%(default)s)")
    s.add_argument("--exaggeration", type=finite_float, default=10.0,
                   help="factor on the drawn base deflection (default: %(default)s)")
    s.add_argument("--html", default=None, help="also save the animation as this HTML file")
    s.add_argument("--no-wait", action="store_true",
                   help="draw, stop the server and return instead of serving until Ctrl-C "
                        "(with --html, to write the file only)")
    s.add_argument("--host", default=DEFAULT_HOST, help=_HOST_HELP)
    s.set_defaults(func=cmd_view)


#: The parser of each command here.
PARSERS = {"view": add_view}
