"""Speed of the free-floating satellite (issue 17) beside the compliant Panda of
``bench_your_robot.py``: the Panda (fingers locked, n = 7) on a 500 kg free-floating
satellite (a free-flyer base, k = 6, nq = 14) and on the 6-DOF compliant mount
(k = 6, nq = 13).

Run:  python benchmarks/bench_free_floating.py [--repeats 5]

Prints, as medians over interleaved repeats (the minimum beside them: these 2-core
machines are noisy): one control step (the satellite's ReactionlessControl and
GeneralizedJacobianControl; the compliant Panda's PIVS), the state with the predicted
base acceleration, one simulated 1 ms period of the plant without controller (the
satellite's RK4 on SE(3) runs in Python; the compliant mount's Euclidean RK4 in C++
where the core builds), and the real-time factor of a 6 s closed-loop run of each
(the satellite's reactionless 0.3 m move; the compliant Panda's PIVS with a 50 N push).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl.controllers import free_floating as ffc
from flexctrl.model import free_floating as ff
from flexctrl.model.state import RobotState

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_times
from bench_your_robot import ARM, panda_on_6dof_mount


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--number", type=int, default=500)
    args = parser.parse_args()
    sat, comp = ff.satellite_panda(), panda_on_6dof_mount()
    rng = np.random.default_rng(0)
    qs = sat.configuration(np.add(ARM, rng.normal(0, 0.05, 7)), base=rng.normal(0, 0.01, 6))
    vs = rng.normal(0, 0.1, sat.nv)
    qc0 = comp.equilibrium(ARM)
    qc = qc0 + np.r_[rng.normal(0, 1e-3, 6), rng.normal(0, 0.05, 7)]
    vc = rng.normal(0, 0.1, comp.nv)
    a = np.zeros(6)
    rl = ffc.ReactionlessControl(sat, (0.0, 0.0, 0.3), 5.0)
    gj = ffc.GeneralizedJacobianControl(sat, (0.0, 0.0, 0.3), 5.0)
    pivs = fc.PIVS(comp, directions="xyz")
    for c, q, n in ((rl, qs, sat.nv), (gj, qs, sat.nv), (pivs, qc0, comp.nv)):
        c.reset()
        c(0.0, q, np.zeros(n), a)  # latch the start
    cases = {
        "satellite: ReactionlessControl step": lambda: rl.step(0.1, qs, vs, None),
        "satellite: GeneralizedJacobianControl step": lambda: gj.step(0.1, qs, vs, None),
        "satellite: state (predicted)": lambda: RobotState(sat, qs, vs, "predicted"),
        "compliant: PIVS step": lambda: pivs.step(0.0, qc, vc, a),
        "compliant: state (predicted)": lambda: RobotState(comp, qc, vc, "predicted"),
    }
    times = interleaved_times(cases, args.repeats, args.number)
    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}; Panda on a 500 kg "
          f"satellite (free flyer, nq = {sat.nq}, nv = {sat.nv}) and on a 6-DOF compliant "
          f"mount (nq = nv = {comp.nv}); {args.repeats} interleaved repeats of "
          f"{args.number} calls")
    for name, ts in times.items():
        print(f"{name:44s} median {np.median(ts):7.1f} us (min {min(ts):7.1f})")

    for label, robot, q in (("satellite", sat, qs), ("compliant", comp, qc)):
        plant = []
        for _ in range(3):
            traj = fc.simulate(robot, None, duration=1.0, q0=q)
            plant.append(traj.metadata["wall_time"] / 1000 * 1e6)
        step = traj.metadata["plant"].get("step")
        print(f"{label + ': plant, one 1 ms period (' + step + ' RK4)':44s} median "
              f"{np.median(plant):7.1f} us")

    runs = {
        "satellite: ReactionlessControl, 6 s": lambda: fc.simulate(
            sat, ffc.ReactionlessControl(sat, (0.0, 0.0, 0.3), 5.0), duration=6.0,
            q0=sat.configuration(ARM)),
        "compliant: PIVS with a 50 N push, 6 s": lambda: fc.simulate(
            comp, fc.PIVS(comp, directions="xyz"), duration=6.0, q0=qc0,
            external_force=fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0, 0, 0, 0])),
    }
    for name, run in runs.items():
        walls = [run().metadata["wall_time"] for _ in range(3)]
        print(f"{name:44s} median wall {np.median(walls):.2f} s -> real-time factor "
              f"{6.0 / np.median(walls):.1f}x (best {6.0 / min(walls):.1f}x)")


if __name__ == "__main__":
    main()
