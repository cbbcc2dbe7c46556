"""The end-tip yield on 6-DOF mounts (least-squares VS: a yield for one base mode), in
the sampled closed loop (fc.analysis.closed_loop_modes): the slowest mode with the hand
held exactly (``hand_tolerance=None``) and yielding (the default), PIVS and PFVS, on the
four arms of the shipped ``arms`` spec at their documented posture and seeded
perturbations of it (seeds 1, 2 are the spec's; the others are postures it does not run).

Run:  python benchmarks/bench_mode_yield.py [--seeds 8] [--controllers PIVS PFVS]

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


def slowest_rates(name: str, arm: str, mount: str, seed: int) -> tuple[list, object]:
    """(held, yielding) slowest decay rates (any mode, slowest base mode), 1/s, and the
    yield the default controller chose at this start (None: held exactly)."""
    p = complete({"arm": arm, "mount": mount, "push_axis": "x", "controller": name,
                  "posture": "documented", "posture_seed": seed, "posture_spread": 0.3})
    robot = arms_run.build_robot(p)
    q0 = robot.equilibrium(arms_run.arm_configuration(robot, arms_run.posture_angles(robot, p)))
    rates = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fc.controllers.VSReachWarning)
        for tolerance in (None, fc.controllers.DEFAULT_HAND_TOLERANCE):
            controller = (fc.PIVS(robot, directions="xyz", hand_tolerance=tolerance)
                          if name == "PIVS" else fc.PFVS(robot, hand_tolerance=tolerance))
            modes = fc.analysis.closed_loop_modes(robot, controller, q0)
            base = modes.base_modes(min_share=0.05, oscillating=False)
            rates.append((min(m.decay_rate for m in modes.modes), base[0].decay_rate))
        controller.reset()
        controller(0.0, q0, np.zeros(robot.nv), None)
    hand = next(t for t in controller.tasks if isinstance(t, fc.YieldingEndTipTask))
    return rates, hand.hand_yield


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8, help="postures per arm (seed 0 "
                        "is the documented one)")
    parser.add_argument("--controllers", nargs="+", default=["PIVS", "PFVS"])
    args = parser.parse_args()
    print("| controller | arm | seed | held: slowest / base mode [1/s] | "
          "yielding: slowest / base mode [1/s] | yields for |")
    print("|---|---|---|---|---|---|")
    better = worse = total = 0
    for name in args.controllers:
        for arm, mount in ARMS:
            for seed in range(args.seeds):
                (held, yielding), y = slowest_rates(name, arm, mount, seed)
                what = (f"{y.frequencies[0]:.1f} rad/s (VS realizes {y.reach_indices[0]:.3f})"
                        if y is not None else "none")
                total += 1
                better += yielding[0] > held[0]
                worse += yielding[0] < held[0]
                print(f"| {name} | {arm} | {seed} | {held[0]:.3f} / {held[1]:.3f} | "
                      f"{yielding[0]:.3f} / {yielding[1]:.3f} | {what} |", flush=True)
    print(f"\nslowest mode faster when yielding: {better} of {total} starts, slower in {worse}")


if __name__ == "__main__":
    main()
