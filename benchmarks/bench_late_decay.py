"""No sustained oscillation: every case of the shipped ``arms`` spec (its arms, mounts,
postures and pushes) run for 8 s under the VS controller's defaults, and the ratio of
the base's spring energy over [7, 8] s to that over [4, 5] s, largest first (a decaying
loop gives well below 1; a limit cycle about 1).

Run:  python benchmarks/bench_late_decay.py [--mounts xyz-heavy 6dof-heavy ...]
      (about 2 min for all 168 cases on 2 cores)
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import flexctrl as fc
from flexctrl.studies import arms_run
from flexctrl.studies.arms import complete

ARMS = {"xyz-heavy": ("panda", "ur10", "xarm7"), "xyz-light": ("kinova",),
        "6dof-heavy": ("panda", "ur10", "xarm7"), "6dof-light": ("kinova",)}


def late_ratio(arm: str, mount: str, controller: str, seed: int, axis: str) -> tuple:
    """(E over [7, 8] s / E over [4, 5] s, E over [4, 5] s / its peak) of one case."""
    light = {"push": 12.5, "push_torque": 1.25} if mount.endswith("light") else {}
    p = complete({"arm": arm, "mount": mount, "push_axis": axis, "controller": controller,
                  "posture": "documented", "posture_seed": seed, "posture_spread": 0.3,
                  **light})
    robot = arms_run.build_robot(p)
    q0 = robot.equilibrium(arms_run.arm_configuration(robot, arms_run.posture_angles(robot, p)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fc.controllers.VSReachWarning)
        traj = fc.simulate(robot, arms_run.vs_controller(robot, controller), duration=8.0,
                           q0=q0, external_force=arms_run.push_profile(robot, p))
    energy = 0.5 * ((traj.q[:, :robot.k] - q0[:robot.k]) ** 2) @ np.diag(robot.K_b)
    early = energy[(traj.t >= 4.0) & (traj.t < 5.0)].mean()
    late = energy[(traj.t >= 7.0) & (traj.t < 8.0)].mean()
    return late / early, early / energy.max()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mounts", nargs="+", default=list(ARMS))
    parser.add_argument("--show", type=int, default=8, help="cases to print, largest first")
    args = parser.parse_args()
    rows = []
    for mount in args.mounts:
        axes = ("x", "y", "z", "rz") if mount.startswith("6dof") else ("x", "y", "z")
        for arm in ARMS[mount]:
            for controller in ("PIVS", "PFVS"):
                for seed in (0, 1, 2):
                    for axis in axes:
                        ratio, share = late_ratio(arm, mount, controller, seed, axis)
                        rows.append((ratio, share, arm, mount, controller, seed, axis))
    rows.sort(reverse=True)
    print("| E[7, 8 s] / E[4, 5 s] | E[4, 5 s] / peak | arm | mount | controller | seed | push |")
    print("|---|---|---|---|---|---|---|")
    for ratio, share, *case in rows[:args.show]:
        print(f"| {ratio:.3g} | {share:.2g} | " + " | ".join(str(c) for c in case) + " |")
    print(f"\n{len(rows)} cases; the largest ratio {rows[0][0]:.3g}")


if __name__ == "__main__":
    main()
