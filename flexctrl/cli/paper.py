"""The paper robot's commands: ``info``, ``simulate``, ``reproduce``, ``map`` and
``compare`` (the robot of Table 1, or a flexible-base URDF for ``info`` and
``simulate``)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import FlexctrlError, InputError
from ..views._meshcat_server import DEFAULT_HOST
from .common import (
    _HOST_HELP,
    _OUT_HELP,
    _execution_options,
    _out_folder,
    finite_float,
    nonnegative_float,
    positive_float,
    positive_int,
)

#: The paper's push acts from t = 1 s for 50 ms (Sec. 5.1 and 5.2, ``flexctrl simulate``).
PUSH_START, PUSH_END = 1.0, 1.05

#: Commands that take ``--urdf`` (the others always use their own robots).
URDF_COMMANDS = ("info", "simulate")


def _robot(args):
    from ..model.loaders import load_robot
    from ..paper import paper_robot

    return paper_robot() if args.urdf is None else load_robot(args.urdf)


def cmd_info(args) -> int:
    """``flexctrl info``: the robot and det A at the paper's initial configuration."""
    from ..analysis import det_A
    from ..paper.scenarios import PAPER_Q0_DEG, paper_initial_configuration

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
    from ..controllers import JointPD
    from ..paper.scenarios import paper_impulse, paper_initial_configuration
    from ..sim import simulate
    from ..views.figures import response_figure, save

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
    from ..paper.scenarios import SEC51_FIGURES

    if option == "beta_max":  # PIVS and RLVS clamp beta; Fig. 7's phases too
        return {f for f, c in SEC51_FIGURES.items() if c != "PFVS"} | {"fig7"}
    if option == "duration":  # Fig. 7 runs its own plan, switch and hold
        return set(SEC51_FIGURES)
    raise ValueError(option)


def cmd_reproduce(args) -> int:
    """``flexctrl reproduce``: the paper's figures, their data and metrics."""
    from ..paper.reproduction import FIGURES, reproduce, tables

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


def cmd_map(args) -> int:
    """``flexctrl map``: outcome maps against beta_max or against the push."""
    from ..paper.reproduction import beta_max_map, push_map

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


def cmd_compare(args) -> int:
    """``flexctrl compare``: the comparison of all controllers (four sweeps)."""
    from ..paper.compare import run_comparison

    path = run_comparison(_out_folder(args.out), workers=args.workers, scheduler=args.scheduler,
                          progress=not args.no_progress)
    print(path.read_text())
    print(f"wrote {path} and one CSV and map PNG per question under {path.parent}")
    return 0


def _urdf_option(s) -> None:
    s.add_argument("--urdf", default=argparse.SUPPRESS, metavar="URDF",
                   help="a flexible-base URDF with a <flexctrl> block (see "
                        "urdf/flexible_base_3link.urdf; default: the paper robot of "
                        "Table 1)")


def add_info(sub, help_text: str) -> None:
    """``flexctrl info``'s parser."""
    s = sub.add_parser("info", help=help_text,
                       description="Print the robot's joints, masses, stiffness and damping, "
                                   "and det A at the paper's q = [45 45 45] deg (for a "
                                   "3-joint arm on a 1-DOF base). Writes no file.")
    _urdf_option(s)
    s.set_defaults(func=cmd_info)


def add_simulate(sub, help_text: str) -> None:
    """``flexctrl simulate``'s parser."""
    s = sub.add_parser("simulate", help=help_text,
                       description="Simulate the robot from q = [45 45 45] deg at rest, pushed "
                                   "on the base for 50 ms at t = 1 s; write "
                                   "OUT/simulate_<controller>.npz and .png.")
    _urdf_option(s)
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


def add_reproduce(sub, help_text: str) -> None:
    """``flexctrl reproduce``'s parser."""
    s = sub.add_parser("reproduce", help=help_text,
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


def add_map(sub, help_text: str) -> None:
    """``flexctrl map``'s parser."""
    s = sub.add_parser(
        "map", help=help_text,
        formatter_class=argparse.RawDescriptionHelpFormatter,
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


def add_compare(sub, help_text: str) -> None:
    """``flexctrl compare``'s parser."""
    s = sub.add_parser("compare", help=help_text,
                       description="Run the four comparison sweeps (compare-push, "
                                   "compare-thresholds, compare-model-error, compare-noise) "
                                   "into OUT/<spec name>/ (a CSV and a map PNG each) and write "
                                   "the summary OUT/comparison.md.")
    s.add_argument("--out", default="results/compare", help=_OUT_HELP)
    _execution_options(s)
    s.set_defaults(func=cmd_compare)


#: The parser of each command here.
PARSERS = {"info": add_info, "simulate": add_simulate, "reproduce": add_reproduce,
           "map": add_map, "compare": add_compare}
