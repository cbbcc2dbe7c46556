"""The end-tip yield on 6-DOF mounts (least-squares VS: a yield for one base mode), in
the linearized closed loop: PIVS's slowest mode with the hand held exactly
(``hand_tolerance=None``) and yielding (the default), on the four arms of the shipped
``arms`` spec at their documented posture and seeded perturbations of it (seeds 1, 2 are
the spec's; the others are postures the spec does not run).

Run:  python benchmarks/bench_mode_yield.py [--seeds 8]

Per start it prints the slowest decay rate (1/s) of any mode and of the slowest base
mode (base share >= 5 %), held and yielding, and the mode the end-tip yields for.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import flexctrl as fc
from flexctrl.studies import arms_run
from flexctrl.studies.arms import complete

ARMS = (("panda", "6dof-heavy"), ("ur10", "6dof-heavy"), ("xarm7", "6dof-heavy"),
        ("kinova", "6dof-light"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8, help="postures per arm (seed 0 "
                        "is the documented one)")
    args = parser.parse_args()
    print("| arm | seed | held: slowest / base mode [1/s] | yielding: slowest / base mode "
          "[1/s] | yields for |")
    print("|---|---|---|---|---|")
    better = total = 0
    for arm, mount in ARMS:
        for seed in range(args.seeds):
            p = complete({"arm": arm, "mount": mount, "push_axis": "x", "controller": "PIVS",
                          "posture": "documented", "posture_seed": seed,
                          "posture_spread": 0.3})
            robot = arms_run.build_robot(p)
            q0 = robot.equilibrium(arms_run.arm_configuration(
                robot, arms_run.posture_angles(robot, p)))
            rates = []
            for tolerance in (None, fc.controllers.DEFAULT_HAND_TOLERANCE):
                controller = fc.PIVS(robot, directions="xyz", hand_tolerance=tolerance)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", fc.controllers.VSReachWarning)
                    modes = fc.analysis.closed_loop_modes(robot, controller, q0)
                base = modes.base_modes(min_share=0.05, oscillating=False)
                rates.append((min(m.decay_rate for m in modes.modes), base[0].decay_rate))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", fc.controllers.VSReachWarning)
                controller.reset()
                controller(0.0, q0, np.zeros(robot.nv), None)
            y = controller.end_tip.hand_yield
            what = (f"{y.frequencies[0]:.1f} rad/s (VS realizes {y.reach_indices[0]:.3f})"
                    if y is not None else "none")
            total += 1
            better += rates[1][0] > rates[0][0]
            print(f"| {arm} | {seed} | {rates[0][0]:.3f} / {rates[0][1]:.3f} | "
                  f"{rates[1][0]:.3f} / {rates[1][1]:.3f} | {what} |", flush=True)
    print(f"\nslowest mode faster when yielding: {better} of {total} starts")


if __name__ == "__main__":
    main()
