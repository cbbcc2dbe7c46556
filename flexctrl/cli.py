"""The ``flexctrl`` command: ``info``, ``simulate``, ``reproduce``, ``run``, ``map``,
``view``, ``sweep``, ``compare``.

Every input is checked before any work: option values at parse time (argparse exits
with status 2 and its usage line), output folders and option combinations before the
first run (one ``flexctrl: error: ...`` line on stderr, status 2).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the command line never opens windows

import numpy as np

from . import __version__
from ._atomic import check_writable_folder, resolve_target
from ._meshcat_server import DEFAULT_HOST
from .errors import FlexctrlError, InputError
from .signals import END_TIP_ERROR

#: The paper's push acts from t = 1 s for 50 ms (Sec. 5.1 and 5.2, ``flexctrl simulate``).
PUSH_START, PUSH_END = 1.0, 1.05

#: Commands that take ``--urdf`` (the others always use their own robots).
URDF_COMMANDS = ("info", "simulate")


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


def _robot(args):
    from .loaders import load_robot, paper_robot

    return paper_robot() if args.urdf is None else load_robot(args.urdf)


def cmd_info(args) -> int:
    """``flexctrl info``: the robot and det A at the paper's initial configuration."""
    from .analysis import det_A
    from .scenarios import PAPER_Q0_DEG, paper_initial_configuration

    robot = _robot(args)
    print(robot.describe())
    if robot.n == 3 and robot.k == 1:
        q0 = paper_initial_configuration(robot)
        state = robot.state(q0)
        print(f"  at q = {list(PAPER_Q0_DEG)} deg: end-tip {state.end_tip_position[:2]} m, "
              f"det A = det[J_e; h_bm] = {det_A(robot, q0[robot.k:]):.3e} (kg m^3)")
    return 0


def cmd_simulate(args) -> int:
    """``flexctrl simulate``: the free or PD-held response to the paper's push."""
    from .controllers import JointPD
    from .plots import response_figure, save
    from .scenarios import paper_impulse, paper_initial_configuration
    from .sim import simulate

    out = _out_folder(args.out)
    robot = _robot(args)
    q0 = paper_initial_configuration(robot)
    controller = None
    if args.controller == "pd":
        controller = JointPD(robot, q0[robot.k:], K_p=args.kp, K_d=args.kd)
    traj = simulate(robot, controller, duration=args.duration, q0=q0,
                    external_force=paper_impulse(args.impulse),
                    control_period=args.control_period, plant=args.plant)
    name = f"simulate_{args.controller}"
    traj.save(out / f"{name}.npz")
    title = (f"{'free' if controller is None else 'PD-held'} response to a "
             f"{args.impulse:g} N, 50 ms push at t = 1 s")
    save(response_figure(traj, title), out / f"{name}.png")
    after = traj.t >= PUSH_START
    if after.any():
        peak = f"peak base deflection {1e3 * np.abs(traj.base_deflection[after]).max():.3f} mm"
    else:
        peak = (f"push at t = {PUSH_START:g} s not reached (the run ends at {traj.t[-1]:g} s); "
                f"largest base deflection {1e3 * np.abs(traj.base_deflection).max():.3f} mm")
    print(f"{name}: {traj.status}{' (' + traj.message + ')' if traj.message else ''}; "
          f"{peak}; wrote {out / name}.npz and .png")
    return 0


#: Why a figure does not use a ``reproduce`` option.
_IGNORED_BECAUSE = {
    "beta_max": "PFVS has no beta_max clamp",
    "duration": "Fig. 7's runs have their own lengths",
}


def _figures_using(option: str) -> set[str]:
    """The figures of ``flexctrl reproduce`` whose runs use ``option``."""
    from .scenarios import SEC51_FIGURES

    if option == "beta_max":  # PIVS and RLVS clamp beta; Fig. 7's phases too
        return {f for f, c in SEC51_FIGURES.items() if c != "PFVS"} | {"fig7"}
    if option == "duration":  # Fig. 7 runs its own plan, switch and hold
        return set(SEC51_FIGURES)
    raise ValueError(option)


def cmd_reproduce(args) -> int:
    """``flexctrl reproduce``: the paper's figures, their data and metrics."""
    from .reproduction import FIGURES, reproduce, tables

    names = args.figures or list(FIGURES)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise FlexctrlError(f"unknown figure(s) {unknown}; available: {', '.join(FIGURES)}")
    options = {}
    if args.beta_max is not None:
        options["beta_max"] = args.beta_max
    if args.duration is not None:
        if args.duration <= PUSH_END:
            raise InputError(
                f"--duration {args.duration:g} s ends before the push (t = {PUSH_START:g} s to "
                f"{PUSH_END:g} s) is over, so there is nothing to measure: give more than "
                f"{PUSH_END:g} s")
        options["duration"] = args.duration
    for option, value in options.items():
        users = _figures_using(option)
        ignoring = [n for n in names if n not in users]
        if not ignoring:
            continue
        flag = "--" + option.replace("_", "-")
        if args.figures:  # named explicitly: refuse rather than ignore
            raise InputError(f"{flag} does not apply to {', '.join(ignoring)} "
                             f"({_IGNORED_BECAUSE[option]}); it applies to "
                             f"{', '.join(n for n in FIGURES if n in users)}")
        print(f"flexctrl: note: {flag} {value:g} applies to "
              f"{', '.join(n for n in names if n in users)} only, not to {', '.join(ignoring)} "
              f"({_IGNORED_BECAUSE[option]})", file=sys.stderr)
    out = _out_folder(args.out)
    start = time.perf_counter()
    metrics = reproduce(names, out, html=args.html, host=args.host, **options)
    for name in names:
        print(f"{name}: {FIGURES[name].description} -> {Path(args.out) / name}.png, .npz")
    if metrics:
        print()
        print(tables(metrics))
    print(f"\n(metrics also in {Path(args.out) / 'metrics.md'}; "
          f"{time.perf_counter() - start:.1f} s)")
    return 0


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


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold back the stop signals during the block (imports that catch BaseException),
    then deliver any that arrived; in the main thread, where Python handles signals."""
    if (threading.current_thread() is not threading.main_thread()
            or not hasattr(signal, "pthread_sigmask")):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # pending ones arrive here
        check_signals()


def cmd_view(args) -> int:
    """``flexctrl view``: play a saved run in Meshcat."""
    if args.html:  # refused before any work: a device, a FIFO, a folder
        resolve_target(args.html, "--html file")
    with signals_deferred():  # pinocchio.visualize imports trimesh, which eats Ctrl-C
        from .reproduction import FIGURES, decorations, reproduce
        from .sim import Trajectory
        from .viz import MeshcatView, robot_for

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


def cmd_run(args) -> int:
    """``flexctrl run SCENARIO``: your robot on its mount, from a TOML scenario, beside
    doing nothing (the same task without VS, and the arm held rigid)."""
    from .analysis import vs_metrics
    from .plots import save, vs_figure
    from .robot_scenario import read_scenario, run_with_references, scenario_robot

    scenario = read_scenario(args.scenario)
    name = Path(scenario["source"]).stem
    out = _out_folder(args.out)
    from .robot_scenario import FREE_FLOATING_CONTROLLERS
    if scenario["controller"]["type"] in FREE_FLOATING_CONTROLLERS:  # no VS, no push
        from .free_floating_demo import run_free_floating_scenario
        return run_free_floating_scenario(scenario, out, name)
    start = time.perf_counter()
    robot = scenario_robot(scenario)
    runs = run_with_references(scenario, robot)
    wall = time.perf_counter() - start
    traj = runs["VS"]
    traj.save(out / f"{name}.npz")
    title = f"{scenario['controller']['type']} on {traj.metadata['robot']}"
    refs = [runs["no VS"], runs["rigid arm"]]
    save(vs_figure(traj, title, references=refs), out / f"{name}.png")
    stiffness = np.diag(robot.K_b)
    units = traj.metadata["base_units"]
    simulated = f"{traj.t[-1] - traj.t[0]:.2f} s" if len(traj) else "no sample"
    print(f"{name}: {traj.status}{' (' + traj.message + ')' if traj.message else ''}; "
          f"{simulated} simulated in each of 3 runs (VS, no VS, rigid arm), {wall:.1f} s")
    push = scenario.get("push")
    push_start = float(push.get("start", 0.0)) if push else None
    m = vs_metrics(traj, name) if END_TIP_ERROR in traj.signals and len(traj) else None
    pushed = False
    if m is None:
        print("  the controller logged nothing (the run stopped at its start): no metrics")
    elif push is None or float(push["magnitude"]) == 0.0:
        print("  no push in the run")
    elif not traj.t[0] <= push_start <= traj.t[-1]:
        print(f"  no push in the run: the push at t = {push_start:g} s is outside the run "
              f"(t = {traj.t[0]:g} to {traj.t[-1]:g} s)")
    else:
        pushed = True
        print("  peak base deviation after the push: " + ", ".join(
            f"{a.removeprefix('flex_')} {1e3 * p:.3g} {'mrad' if u == 'rad' else 'mm'}"
            for a, p, u in zip(m.base_axes, m.peak_deviations, units, strict=True)))
    if m is not None:
        err = traj.signals[END_TIP_ERROR]
        print(f"  largest end-tip error {1e3 * float(np.abs(err).max()):.3g} mm; "
              f"peak abs(tau) {m.peak_torque:.3g} N m")
    for label, ref in (("no VS", runs["no VS"]), ("rigid arm", runs["rigid arm"])):
        if not pushed or not len(ref):
            break
        try:
            c = vs_metrics(traj, name, reference=ref, stiffness=stiffness).comparison
        except InputError as exc:  # e.g. a run too short for the late window
            print(f"  beside {label}: {exc}")
            continue
        assert c is not None
        grow = " (the reference itself grows)" if c.reference_growing else ""
        print(f"  beside {label} ({ref.status}{grow}), late window {c.window[0]:.2f}-"
              f"{c.window[1]:.2f} s:")
        print("    late RMS VS / reference: " + ", ".join(
            f"{a.axis} {a.late_rms:.2g} / {a.late_rms_reference:.2g}"
            f"{' WORSE' if a.worse and a.energy_share >= 0.05 else ''}" for a in c.axes))
        print(f"    late spring energy VS / reference: {c.late_energy:.3g} / "
              f"{c.late_energy_reference:.3g} J")
    plays = (f"flexctrl view {out / name}.npz plays it" if len(traj)
             else "no samples: nothing to play")
    print(f"wrote {out / name}.npz and .png ({plays})")
    return 0 if traj.completed else 1


def cmd_map(args) -> int:
    """``flexctrl map``: outcome maps against beta_max or against the push."""
    from .reproduction import beta_max_map, push_map

    out = _out_folder(args.out)
    if args.which == "beta-max":
        path, results = beta_max_map(out, workers=args.workers)
    else:
        path, results = push_map(out, workers=args.workers)
    for name, rows in results.items():
        outcome = " ".join("ok" if m.bounded else "x" for m in rows)
        print(f"{name}: {outcome}")
    print(f"wrote {path}")
    return 0


def cmd_sweep(args) -> int:
    """``flexctrl sweep SPEC``: run a sweep spec (a TOML file or a shipped name)."""
    from .studies import load_spec, run_sweep
    from .studies.plot import save_map

    spec = load_spec(args.spec, max_runs=args.max_runs)
    out = _out_folder(Path(args.out) if args.out else Path("results") / spec.name)
    robot = spec.scenario == "robot"
    if args.table:
        return _print_table(spec, out)
    start = time.perf_counter()
    res = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress, limit=args.limit)
    if robot:
        done = sum(all(r[f"status{s}"] == "completed" for s in ("", "_reference", "_rigid"))
                   for r in res.rows)
        summary = f"{done} with all three runs completed"
    else:
        summary = f"{sum(r['bounded'] for r in res.rows)} bounded"
    print(f"{spec.name}: {len(res.rows)} of {spec.count} runs in {res.path} "
          f"({res.ran} run now, {res.skipped} already there; {summary}; "
          f"{time.perf_counter() - start:.1f} s)")
    if res.complete and robot:
        _print_table(spec, out)
    elif res.complete:
        print(f"wrote {save_map(spec, res.rows, out)}")
    else:
        print("incomplete: run the same command again to finish (rows written are kept)")
    return 0


def _print_table(spec, out: Path) -> int:
    """Print a robot sweep's Markdown table (:func:`flexctrl.studies.arms.arms_table`)
    of the rows in ``out`` and write it to ``out/<spec name>.md``."""
    from ._atomic import write_text_atomically
    from .studies import read_rows
    from .studies.arms import arms_table
    from .studies.engine import RESULTS_NAME

    if spec.scenario != "robot":
        raise InputError(f"--table: spec {spec.name!r} is a paper-robot sweep; its summary is "
                         "the map PNG (--table is for robot sweeps)")
    keys = {spec.kind.row_key(p) for p in spec.runs()}
    rows = [r for r in read_rows(out / RESULTS_NAME, spec.kind) if r["key"] in keys]
    if not rows:
        raise InputError(f"--table: no rows of spec {spec.name!r} in {out / RESULTS_NAME}; run "
                         f"'flexctrl sweep {spec.name}' first")
    table = arms_table(rows)
    path = write_text_atomically(out / f"{spec.name}.md", table + "\n")
    print(table)
    print(f"wrote {path} ({len(rows)} of {len(keys)} runs)")
    return 0


def cmd_compare(args) -> int:
    """``flexctrl compare``: the comparison of all controllers (four sweeps)."""
    from .studies.compare import run_comparison

    path = run_comparison(_out_folder(args.out), workers=args.workers, scheduler=args.scheduler,
                          progress=not args.no_progress)
    print(path.read_text())
    print(f"wrote {path} and one CSV and map PNG per question under {path.parent}")
    return 0


def _execution_options(s) -> None:
    s.add_argument("--workers", type=positive_int, default=None,
                   help="processes, >= 1 (default: all cores; 1: serial)")
    s.add_argument("--scheduler", default=None,
                   help="run on Dask: a scheduler address (tcp://host:8786), or 'local' for "
                        "a LocalCluster of --workers processes on 127.0.0.1 (default: no Dask, "
                        "local processes)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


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

_OUT_HELP = "output folder, created if missing (default: %(default)s)"
_HOST_HELP = ("address the Meshcat web server listens on (default: %(default)s, this machine "
              "only). WARNING: another address (0.0.0.0, a LAN address) exposes the scene, "
              "without authentication, to every machine on that network")


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser."""
    raw = argparse.RawDescriptionHelpFormatter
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

    def urdf_option(s) -> None:
        s.add_argument("--urdf", default=argparse.SUPPRESS, metavar="URDF",
                       help="a flexible-base URDF with a <flexctrl> block (see "
                            "urdf/flexible_base_3link.urdf; default: the paper robot of "
                            "Table 1)")

    s = sub.add_parser("info", help=_HELP["info"],
                       description="Print the robot's joints, masses, stiffness and damping, "
                                   "and det A at the paper's q = [45 45 45] deg (for a "
                                   "3-joint arm on a 1-DOF base). Writes no file.")
    urdf_option(s)
    s.set_defaults(func=cmd_info)

    s = sub.add_parser("simulate", help=_HELP["simulate"],
                       description="Simulate the robot from q = [45 45 45] deg at rest, pushed "
                                   "on the base for 50 ms at t = 1 s; write "
                                   "OUT/simulate_<controller>.npz and .png.")
    urdf_option(s)
    s.add_argument("--controller", choices=("free", "pd"), default="pd",
                   help="'free': no torque; 'pd': a joint PD holding the initial posture "
                        "(default: %(default)s)")
    s.add_argument("--duration", type=positive_float, default=5.0,
                   help="simulated time, s (default: %(default)s)")
    s.add_argument("--impulse", type=finite_float, default=3.0,
                   help="push on the base along x, N, for 50 ms from t = 1 s (negative: "
                        "toward -x; default: %(default)s)")
    s.add_argument("--kp", type=nonnegative_float, default=10.0,
                   help="PD stiffness, N m/rad (default: %(default)s)")
    s.add_argument("--kd", type=nonnegative_float, default=0.5,
                   help="PD damping, N m s/rad (default: %(default)s)")
    s.add_argument("--control-period", type=float, default=1e-3,
                   help="control (and logging) period, s (default: %(default)s)")
    s.add_argument("--plant", choices=("pinocchio", "mujoco"), default="pinocchio",
                   help="the engine that integrates the robot: flexctrl's RK4 on Pinocchio, "
                        "or MuJoCo's RK4 at 0.1 ms (the [mujoco] extra; default: "
                        "%(default)s)")
    s.add_argument("--out", default="results", help=_OUT_HELP)
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("reproduce", help=_HELP["reproduce"],
                       description="Run the paper's studies and write, for each figure, "
                                   "OUT/figN.png and OUT/figN.npz (Fig. 7: fig7, fig7_auto and "
                                   "fig7_literal), the metrics tables to OUT/metrics.md, and "
                                   "with --html OUT/<run>.html.")
    s.add_argument("figures", nargs="*", metavar="FIGURE",
                   help="fig4 fig5 fig6 fig7 (default: all)")
    s.add_argument("--out", default="results", help=_OUT_HELP)
    s.add_argument("--beta-max", type=positive_float, default=None,
                   help="override the paper's beta_max = 1e4, 1/(kg m^3), > 0 (used by fig4, "
                        "fig5 and fig7; PFVS of fig6 has no clamp)")
    s.add_argument("--duration", type=positive_float, default=None,
                   help="simulated time of fig4-fig6, s, more than 1.05 (the push ends there; "
                        "default: the paper's 6 s; fig7 has its own)")
    s.add_argument("--html", action="store_true",
                   help="also write self-contained HTML animations next to the PNGs")
    s.add_argument("--host", default=DEFAULT_HOST, help=_HOST_HELP)
    s.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("view", help=_HELP["view"],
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

    s = sub.add_parser("run", help=_HELP["run"],
                       description="Run a TOML scenario (robot, mount, controller, push) and "
                                   "write OUT/<name>.npz and OUT/<name>.png, <name> being the "
                                   "scenario file's stem. Exit status 1 if the run diverged.")
    s.add_argument("scenario", help="a scenario TOML file (see flexctrl/robots/*.toml), or a "
                                    "shipped one: panda-6dof, panda-xyz, satellite-panda, "
                                    "planar-free-floating")
    s.add_argument("--out", default="results", help=_OUT_HELP)
    s.set_defaults(func=cmd_run)

    s = sub.add_parser(
        "map", help=_HELP["map"],
        formatter_class=raw,
        description="Run the Sec. 5.1 study (q = [45 45 45] deg, a push at t = 1 s for\n"
                    "50 ms) over a range and draw which runs stay bounded:\n"
                    "  beta-max  PIVS and RLVS, 8 s each, push 3 N, beta_max at 17 values\n"
                    "            log-spaced from 1e1 to 1e5 1/(kg m^3) -> OUT/map_beta_max.png\n"
                    "  push      PIVS, RLVS and PFVS, 6 s each, push at 12 values\n"
                    "            +/- 0.5, 1, 2, 3, 4.5, 6 N -> OUT/map_push.png")
    s.add_argument("which", choices=("beta-max", "push"),
                   help="the map: 'beta-max' (34 runs) or 'push' (36 runs)")
    s.add_argument("--out", default="results", help=_OUT_HELP)
    s.add_argument("--workers", type=positive_int, default=None,
                   help="processes, >= 1 (default: all cores; 1: serial)")
    s.set_defaults(func=cmd_map)

    s = sub.add_parser("sweep", help=_HELP["sweep"],
                       description="Run the runs of a sweep spec that OUT/results.csv does not "
                                   "hold yet (one row per run, written as it finishes). Rerun "
                                   "the same command to resume. A spec describes one of two "
                                   "scenarios: the paper's robot (Sec. 5.1: planar 3-link arm "
                                   "on a 1-DOF base; parameters in "
                                   "flexctrl.studies.PARAMETERS), then OUT/<spec name>.png is "
                                   "drawn; or any arm on a compliant mount ([sweep] scenario = "
                                   "\"robot\", or a spec that sets arm, mount, ...; parameters in "
                                   "flexctrl.studies.arms.PARAMETERS: arm, mount, posture, "
                                   "push_axis, controller, ...), where each row runs the VS "
                                   "controller, its no-VS reference and the rigid arm, and "
                                   "OUT/<spec name>.md gets a Markdown table.")
    s.add_argument("spec", help="a TOML spec file, or a shipped spec: arms (robot), beta-max, "
                                "push, compare-push, compare-thresholds, compare-model-error, "
                                "compare-noise (paper robot)")
    s.add_argument("--table", action="store_true",
                   help="robot sweeps: run nothing, print the Markdown table of the rows in "
                        "OUT (and write OUT/<spec name>.md)")
    s.add_argument("--out", default=None,
                   help="output folder, created if missing (default: results/<spec name>)")
    s.add_argument("--limit", type=positive_int, default=None,
                   help="stop after this many new runs, >= 1 (default: no limit; rerun to "
                        "resume)")
    s.add_argument("--max-runs", type=positive_int, default=None,
                   help="allow a spec of up to this many runs (default: the spec's [sweep] "
                        "max_runs, else 10000); the count is checked before any run")
    _execution_options(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("compare", help=_HELP["compare"],
                       description="Run the four comparison sweeps (compare-push, "
                                   "compare-thresholds, compare-model-error, compare-noise) "
                                   "into OUT/<spec name>/ (a CSV and a map PNG each) and write "
                                   "the summary OUT/comparison.md.")
    s.add_argument("--out", default="results/compare", help=_OUT_HELP)
    _execution_options(s)
    s.set_defaults(func=cmd_compare)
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
