"""``flexctrl run SCENARIO``: your robot on its mount, from a TOML scenario, beside
its references (the same task without VS, and the arm held rigid)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..sim.signals import END_TIP_ERROR
from .common import _OUT_HELP, _out_folder


def cmd_run(args) -> int:
    """``flexctrl run SCENARIO``: your robot on its mount, from a TOML scenario, beside
    doing nothing (the same task without VS, and the arm held rigid)."""
    from ..analysis import vs_metrics
    from ..studies.runfile import read_scenario, run_with_references, scenario_robot
    from ..views.figures import save, vs_figure

    scenario = read_scenario(args.scenario)
    name = Path(scenario["source"]).stem
    out = _out_folder(args.out)
    from ..studies.runfile import FREE_FLOATING_CONTROLLERS
    if scenario["controller"]["type"] in FREE_FLOATING_CONTROLLERS:  # no VS, no push
        from ..studies.free_floating import run_free_floating_scenario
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


def add_run(sub, help_text: str) -> None:
    """``flexctrl run``'s parser."""
    s = sub.add_parser("run", help=help_text,
                       description="Run a TOML scenario (robot, mount, controller, push) and "
                                   "write OUT/<name>.npz and OUT/<name>.png, <name> being the "
                                   "scenario file's stem. Exit status 1 if the run diverged.")
    s.add_argument("scenario", help="a scenario TOML file (see flexctrl/robots/*.toml), or a "
                                    "shipped one: panda-6dof, panda-xyz, satellite-panda, "
                                    "planar-free-floating")
    s.add_argument("--out", default="results", help=_OUT_HELP)
    s.set_defaults(func=cmd_run)


#: The parser of each command here.
PARSERS = {"run": add_run}
