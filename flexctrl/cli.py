"""The ``flexctrl`` command: ``info``, ``simulate``, ``reproduce``, ``run``, ``map``,
``view``, ``sweep``, ``compare``."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the command line never opens windows

import numpy as np

from .errors import FlexctrlError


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

    robot = _robot(args)
    q0 = paper_initial_configuration(robot)
    controller = None
    if args.controller == "pd":
        controller = JointPD(robot, q0[robot.k:], K_p=args.kp, K_d=args.kd)
    traj = simulate(robot, controller, duration=args.duration, q0=q0,
                    external_force=paper_impulse(args.impulse),
                    control_period=args.control_period)
    out = Path(args.out)
    name = f"simulate_{args.controller}"
    traj.save(out / f"{name}.npz")
    title = (f"{'free' if controller is None else 'PD-held'} response to a "
             f"{args.impulse:g} N, 50 ms push at t = 1 s")
    save(response_figure(traj, title), out / f"{name}.png")
    peak = np.abs(traj.base_deflection[traj.t >= 1.0]).max()
    print(f"{name}: {traj.status}{' (' + traj.message + ')' if traj.message else ''}; "
          f"peak base deflection {1e3 * peak:.3f} mm; wrote {out / name}.npz and .png")
    return 0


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
        options["duration"] = args.duration
    start = time.perf_counter()
    metrics = reproduce(names, args.out, html=args.html, **options)
    for name in names:
        print(f"{name}: {FIGURES[name].description} -> {Path(args.out) / name}.png, .npz")
    if metrics:
        print()
        print(tables(metrics))
    print(f"\n(metrics also in {Path(args.out) / 'metrics.md'}; "
          f"{time.perf_counter() - start:.1f} s)")
    return 0


def cmd_view(args) -> int:
    """``flexctrl view``: play a saved run in Meshcat."""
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
    robot = robot_for(traj)  # the robot the run was simulated with, from its metadata
    view = MeshcatView(robot)
    view.animate(traj, exaggeration=args.exaggeration, **decorations(traj, robot))
    print(f"Meshcat: {view.url}  (open Controls > Animations to play, pause or scrub)")
    if args.html:
        print(f"wrote {view.save_html(args.html)}")
    if not args.no_wait:
        try:
            print("serving; press Ctrl-C to stop")
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    view.close()
    return 0


def cmd_run(args) -> int:
    """``flexctrl run SCENARIO``: your robot on its mount, from a TOML scenario."""
    from .analysis import vs_metrics
    from .plots import save, vs_figure
    from .robot_scenario import read_scenario, run_scenario

    scenario = read_scenario(args.scenario)
    name = Path(scenario["source"]).stem
    out = Path(args.out)
    start = time.perf_counter()
    traj = run_scenario(scenario)
    wall = time.perf_counter() - start
    traj.save(out / f"{name}.npz")
    title = f"{scenario['controller']['type']} on {traj.metadata['robot']}"
    save(vs_figure(traj, title), out / f"{name}.png")
    m = vs_metrics(traj, name)
    units = traj.metadata["base_units"]
    print(f"{name}: {traj.status}{' (' + traj.message + ')' if traj.message else ''}; "
          f"{traj.t[-1] - traj.t[0]:.2f} s simulated in {wall:.1f} s")
    print("  peak base deviation after the push: " + ", ".join(
        f"{a.removeprefix('flex_')} {1e3 * p:.3g} {'mrad' if u == 'rad' else 'mm'}"
        for a, p, u in zip(m.base_axes, m.peak_deviations, units, strict=True)))
    err = traj.signals["end_tip_error"]
    print(f"  largest end-tip error {1e3 * float(np.abs(err).max()):.3g} mm; "
          f"peak abs(tau) {m.peak_torque:.3g} N m")
    print(f"wrote {out / name}.npz and .png (flexctrl view {out / name}.npz plays it)")
    return 0 if traj.completed else 1


def cmd_map(args) -> int:
    """``flexctrl map``: outcome maps against beta_max or against the push."""
    from .reproduction import beta_max_map, push_map

    if args.which == "beta-max":
        path, results = beta_max_map(args.out, workers=args.workers)
    else:
        path, results = push_map(args.out, workers=args.workers)
    for name, rows in results.items():
        outcome = " ".join("ok" if m.bounded else "x" for m in rows)
        print(f"{name}: {outcome}")
    print(f"wrote {path}")
    return 0


def cmd_sweep(args) -> int:
    """``flexctrl sweep SPEC``: run a sweep spec (a TOML file or a shipped name)."""
    from .studies import load_spec, run_sweep
    from .studies.plot import save_map

    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path("results") / spec.name
    start = time.perf_counter()
    res = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress, limit=args.limit)
    bounded = sum(r["bounded"] for r in res.rows)
    print(f"{spec.name}: {len(res.rows)} of {len(spec.runs())} runs in {res.path} "
          f"({res.ran} run now, {res.skipped} already there; {bounded} bounded; "
          f"{time.perf_counter() - start:.1f} s)")
    if res.complete:
        print(f"wrote {save_map(spec, res.rows, out)}")
    else:
        print("incomplete: run the same command again to finish (rows written are kept)")
    return 0


def cmd_compare(args) -> int:
    """``flexctrl compare``: the comparison of all controllers (four sweeps)."""
    from .studies.compare import run_comparison

    path = run_comparison(args.out, workers=args.workers, scheduler=args.scheduler,
                          progress=not args.no_progress)
    print(path.read_text())
    print(f"wrote {path} and one CSV and map PNG per question under {path.parent}")
    return 0


def _execution_options(s) -> None:
    s.add_argument("--workers", type=int, default=None,
                   help="processes (default: all cores; 1: serial)")
    s.add_argument("--scheduler", default=None,
                   help="run on Dask: a scheduler address (tcp://host:8786), or 'local' for "
                        "a LocalCluster of --workers processes on 127.0.0.1")
    s.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser."""
    p = argparse.ArgumentParser(prog="flexctrl", description=__doc__)
    p.add_argument("--urdf", default=None, help="a flexible-base URDF (default: the paper robot)")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("info", help="the robot's joints, masses, stiffness, damping and det A")
    s.set_defaults(func=cmd_info)

    s = sub.add_parser("simulate", help="free or PD-held response to the paper's impulse")
    s.add_argument("--controller", choices=("free", "pd"), default="pd")
    s.add_argument("--duration", type=float, default=5.0, help="simulated time, s")
    s.add_argument("--impulse", type=float, default=3.0, help="push magnitude, N (50 ms)")
    s.add_argument("--kp", type=float, default=10.0, help="PD gain, N m/rad")
    s.add_argument("--kd", type=float, default=0.5, help="PD gain, N m s/rad")
    s.add_argument("--control-period", type=float, default=1e-3, help="s")
    s.add_argument("--out", default="results", help="output folder (default results/)")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("reproduce", help="the paper's figures as PNG + .npz, and their metrics")
    s.add_argument("figures", nargs="*", metavar="FIGURE",
                   help="fig4 fig5 fig6 fig7 (default: all)")
    s.add_argument("--out", default="results", help="output folder (default results/)")
    s.add_argument("--beta-max", type=float, default=None,
                   help="override the paper's beta_max = 1e4 (PIVS, RLVS)")
    s.add_argument("--duration", type=float, default=None, help="simulated time, s")
    s.add_argument("--html", action="store_true",
                   help="also write self-contained HTML animations next to the PNGs")
    s.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("view", help="play a run in Meshcat (starts a server, prints its URL)")
    s.add_argument("run", help="fig4 ... fig7, fig7_auto, fig7_literal, or a .npz file")
    s.add_argument("--results", default="results",
                   help="where the figures' .npz are (made there if missing)")
    s.add_argument("--exaggeration", type=float, default=10.0,
                   help="factor on the drawn base deflection (default 10)")
    s.add_argument("--html", default=None, help="also save the animation as this HTML file")
    s.add_argument("--no-wait", action="store_true",
                   help="return at once instead of serving until Ctrl-C")
    s.set_defaults(func=cmd_view)

    s = sub.add_parser("run", help="your robot on a compliant mount, from a TOML scenario")
    s.add_argument("scenario", help="a scenario TOML file (see flexctrl/robots/*.toml), or a "
                                    "shipped one: panda-6dof, panda-xyz")
    s.add_argument("--out", default="results", help="output folder (default results/): "
                                                    "<name>.npz and <name>.png")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("map", help="outcome maps: against beta_max, or against the push")
    s.add_argument("which", choices=("beta-max", "push"))
    s.add_argument("--out", default="results", help="output folder (default results/)")
    s.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    s.set_defaults(func=cmd_map)

    s = sub.add_parser("sweep", help="run a sweep spec: one CSV row per run and a map PNG")
    s.add_argument("spec", help="a TOML spec file, or a shipped spec: beta-max, push, "
                                "compare-push, compare-thresholds, compare-model-error, "
                                "compare-noise")
    s.add_argument("--out", default=None,
                   help="output folder (default results/<spec name>); rerun to resume")
    s.add_argument("--limit", type=int, default=None,
                   help="stop after this many new runs (resume later)")
    _execution_options(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("compare", help="all controllers on the same pushes, thresholds, model "
                                       "error and noise (four sweeps and a summary)")
    s.add_argument("--out", default="results/compare", help="output folder")
    _execution_options(s)
    s.set_defaults(func=cmd_compare)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``flexctrl`` command; flexctrl errors print one line and return 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FlexctrlError as exc:
        print(f"flexctrl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
