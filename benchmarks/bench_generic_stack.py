"""The generic controllers' defaults against the paper's law, compiled and Python (issue 18).

Run:  python benchmarks/bench_generic_stack.py [--repeats 5]

Prints, as medians over interleaved repeats (the best beside them; these 2-core machines
are noisy, so read the ratios of one run, not the absolute figures):

* the paper robot's Fig. 6 run (6 s, 1 ms control, the paper's 3 N push) with the paper's
  PFVS law (StackedPseudoinverse, measured base acceleration) and with the default
  PFVS every other robot gets (predicted base acceleration, the hierarchical stack with
  a damped VS level and a posture level): real-time factors and their ratio
  [target: default >= 90 % of the paper law];
* the Franka Panda on the 6-DOF mount with the PIVS defaults (``directions="xyz"``):
  one control step and the 6 s run of the tests (50 N push) [targets: step <= 35 us,
  >= 15x real time, on the machine of the README's dated figures];
* each of them again on the Python path (the compiled VS step, the state kernel, the C++
  hierarchical solver and the plant's C++ RK4 step off, as with ``FLEXCTRL_NATIVE=0``),
  beside it; and the default controllers with their compiled step in the Python loop
  (``flexctrl.sim.compiled_loop.ENABLED = False``: one Python iteration per period).

The compiled path's default controllers run their steps after the first in one C++ call
(:mod:`flexctrl.controllers.fused`), and the loop runs the stretches of periods between the
push's edges in one C++ call (:mod:`flexctrl.sim.compiled_loop`); the paper's law
(StackedPseudoinverse) is not compiled: its step is the Python of ``PFVS.paper`` on the C++
state kernel.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl import native
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration, study_push
from flexctrl.sim import compiled_loop
from flexctrl.sim.plant import PinocchioPlant
from flexctrl.solvers import HierarchicalSolver

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_times
from bench_your_robot import ARM, panda_on_6dof_mount


def python_path(robot: fc.FlexibleBaseRobot, controller) -> None:
    """Switch ``robot``'s states, ``controller``'s compiled step and its hierarchical
    solver to Python."""
    robot.workspace._kernel = None
    if hasattr(controller, "compiled_step"):
        controller.compiled_step = False
    solver = getattr(controller, "solver", None)
    if isinstance(solver, HierarchicalSolver):
        object.__setattr__(solver, "_native", False)


def paper_runs(compiled: bool) -> dict:
    """The Fig. 6 set-up with the paper's law and with the default PFVS."""
    robot = fc.paper.paper_robot()
    q0 = paper_initial_configuration(robot)
    x0 = robot.state(q0).end_tip_position
    laws = {"paper law": VSStudy("PFVS").build_controller(robot),
            "default PFVS": fc.PFVS(robot, x0, (1.0, 0.0, 0.0))}
    if not compiled:
        for c in laws.values():
            python_path(robot, c)
    return {name: (robot, c, q0, study_push(3.0)) for name, c in laws.items()}


def panda_run(compiled: bool) -> tuple:
    robot = panda_on_6dof_mount()
    controller = fc.PIVS(robot, directions="xyz")
    if not compiled:
        python_path(robot, controller)
    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0, 0, 0, 0])
    return robot, controller, robot.equilibrium(ARM), push


def run_once(setup: tuple, compiled: bool, duration: float = 6.0, loop: bool = True) -> float:
    """Real-time factor of one run (``loop``: stretches of periods in C++ where they can)."""
    robot, controller, q0, push = setup
    compiled_loop.ENABLED = loop
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 6-DOF mount's reach warning
        traj = fc.simulate(robot, controller, duration=duration, q0=q0, external_force=push,
                           plant=PinocchioPlant(robot, 1e-3, native=compiled))
    assert traj.metadata["plant"]["step"] == ("C++" if compiled else "Python")
    assert traj.t[-1] >= duration - 1e-9, "the run stopped early"
    return duration / traj.metadata["wall_time"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--number", type=int, default=2000, help="calls per step timing")
    args = parser.parse_args()
    if native.load() is None:
        sys.exit(f"the C++ core is unavailable ({native.failure() or 'FLEXCTRL_NATIVE=0'}): "
                 "nothing to compare")
    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}; {args.repeats} interleaved "
          "repeats; real-time factor = simulated s / wall s")

    setups = {}
    for compiled in (True, False):
        path = "compiled" if compiled else "Python"
        for name, setup in paper_runs(compiled).items():
            setups[f"Fig. 6, {name}, {path}"] = (setup, compiled, True)
        setups[f"Panda 6-DOF PIVS, {path}"] = (panda_run(compiled), compiled, True)
    setups["Fig. 6, default PFVS, Python loop"] = (paper_runs(True)["default PFVS"], True, False)
    setups["Panda 6-DOF PIVS, Python loop"] = (panda_run(True), True, False)
    factors = {name: [] for name in setups}
    for _ in range(args.repeats):
        for name, (setup, compiled, loop) in setups.items():
            factors[name].append(run_once(setup, compiled, loop=loop))
    compiled_loop.ENABLED = True
    med = {name: float(np.median(f)) for name, f in factors.items()}
    for name, f in factors.items():
        print(f"{name:40s} real-time factor median {med[name]:6.1f}x (best {max(f):6.1f}x)")
    for path in ("compiled", "Python"):
        ratio = med[f"Fig. 6, default PFVS, {path}"] / med[f"Fig. 6, paper law, {path}"]
        ratios = [d / p for d, p in zip(factors[f"Fig. 6, default PFVS, {path}"],
                                        factors[f"Fig. 6, paper law, {path}"], strict=True)]
        print(f"Fig. 6 default PFVS / paper law, {path:8s}: {ratio:5.2f} of its real-time "
              f"factor (per repeat {min(ratios):.2f}-{max(ratios):.2f})"
              + ("  [target >= 0.90]" if path == "compiled" else ""))
    for name in ("Fig. 6, paper law", "Fig. 6, default PFVS", "Panda 6-DOF PIVS"):
        speedup = med[name + ", compiled"] / med[name + ", Python"]
        print(f"{name:22s} compiled / Python: {speedup:.1f}x")
    for name in ("Fig. 6, default PFVS", "Panda 6-DOF PIVS"):
        speedup = med[name + ", compiled"] / med[name + ", Python loop"]
        print(f"{name:22s} compiled / compiled step in the Python loop: {speedup:.2f}x")

    # one control step of the Panda's PIVS, as in bench_your_robot.py
    cases = {}
    rng = np.random.default_rng(0)
    for compiled in (True, False):
        robot, controller, q0, _ = panda_run(compiled)
        q = q0 + np.r_[rng.normal(0, 1e-3, 6), rng.normal(0, 0.05, 7)]
        v = rng.normal(0, 0.1, robot.nv)
        q.flags.writeable = v.flags.writeable = False
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            controller.reset()
            controller(0.0, q0, np.zeros(robot.nv), None)
        cases[f"Panda 6-DOF PIVS step, {'compiled' if compiled else 'Python'}"] = (
            lambda c=controller, q=q, v=v: c.step(0.0, q, v, None))
        for name, (robot, c, q0, _) in paper_runs(compiled).items():
            qp = q0 + rng.normal(0, 0.01, robot.nq)
            vp = rng.normal(0, 0.1, robot.nv)
            a = np.zeros(robot.k)
            qp.flags.writeable = vp.flags.writeable = False
            c.reset()
            c(0.0, q0, np.zeros(robot.nv), a)
            cases[f"paper robot {name} step, {'compiled' if compiled else 'Python'}"] = (
                lambda c=c, q=qp, v=vp, a=a: c.step(0.0, q, v, a))
    times = interleaved_times(cases, args.repeats, args.number)
    for name, ts in times.items():
        target = "   [target <= 35 us]" if name == "Panda 6-DOF PIVS step, compiled" else ""
        print(f"{name:44s} median {np.median(ts):7.1f} us (min {min(ts):7.1f}){target}")


if __name__ == "__main__":
    main()
