"""Vibration suppression on compliant mounts of other shapes than the arms sweep's x-y-z
and 6-DOF ones, each beside doing nothing.

Run:  python benchmarks/bench_mounts.py [--arms panda,ur10,ur5] [--workers 2]   (about 4 min)

For each arm (at its documented posture of ``flexctrl.studies.arms.ARMS``) and each mount
of ``MOUNTS`` (the heavy preset's numbers: 20 kg, 5e4 N/m, 5e3 N m/rad, 50 N s/m,
5 N m s/rad, 0.5 kg m^2) it pushes the mount's first axis (50 N, or 5 N m about a
rotation axis, for 50 ms at 0.5 s) under the PIVS and PFVS defaults, the no-VS stack of
each (``reference_for``) and the arm held rigid (``RigidArm``), and prints the mean base
spring energy over [2.5, 4] s of each, flagging a VS run that ends above either
reference (``WORSE``) or less than 3x below both (``<3x``), then the counts.
"""

from __future__ import annotations

import argparse
import multiprocessing
import warnings

import numpy as np

import flexctrl as fc
from flexctrl.model.loaders import example_robot_urdf
from flexctrl.sim.profiles import Impulse
from flexctrl.studies.arms import ARMS

#: the mounts' base axes (the first is pushed)
MOUNTS = (("x",), ("z",), ("rz",), ("x", "y"), ("x", "rz"), ("x", "y", "rz"),
          ("x", "y", "z", "rz"), ("rx", "ry", "rz"), ("x", "y", "z", "rx", "ry"))


def _robot(arm: str, axes: tuple[str, ...]) -> fc.FlexibleBaseRobot:
    spec = ARMS[arm]
    rot = [a.startswith("r") for a in axes]
    source, package = spec.source, []
    if source.endswith(".urdf"):  # a path under example-robot-data's robots/ folder
        path, folder = example_robot_urdf(source)
        source, package = str(path), [str(folder)]
    return fc.mount_on_compliant_base(
        source, package_dirs=package, axes=axes, base_mass=20.0,
        base_stiffness=[5e3 if r else 5e4 for r in rot],
        base_damping=[5.0 if r else 50.0 for r in rot], base_inertia=0.5 * np.eye(3),
        joint_damping=0.1, end_tip_frame=spec.end_tip_frame,
        locked_joints=list(spec.locked_joints))


def case(job: tuple[str, tuple[str, ...], str]) -> tuple[tuple, dict[str, tuple[str, float]]]:
    """One arm, mount and controller: (status, late base spring energy J) of the VS run,
    its no-VS reference and the rigid arm."""
    arm, axes, name = job
    robot = _robot(arm, axes)
    q0 = robot.equilibrium(np.array(ARMS[arm].posture))
    direction = np.zeros(robot.k)
    direction[0] = 1.0
    push = Impulse(5.0 if axes[0].startswith("r") else 50.0, 0.5, 0.05, direction=direction)
    K = np.diag(robot.K_b).copy()

    def make():
        return fc.PIVS(robot, directions="xyz") if name == "PIVS" else fc.PFVS(robot)

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the controllers' reach warnings
        for label, controller in (("vs", make()), ("reference", fc.reference_for(make())),
                                  ("rigid", fc.RigidArm(robot))):
            traj = fc.simulate(robot, controller, duration=4.0, q0=q0, external_force=push)
            late = traj.t >= 2.5
            dx = traj.q[late, :robot.k] - q0[:robot.k]
            energy = float(np.mean(0.5 * dx**2 @ K)) if late.any() else float("nan")
            out[label] = (traj.status, energy)
    return job, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default="panda,ur10,ur5", help="names of ARMS, comma-separated")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(arm, axes, name) for arm in args.arms.split(",") for axes in MOUNTS
            for name in ("PIVS", "PFVS")]
    counts = {"completed": 0, "no worse than no VS": 0, "no worse than the rigid arm": 0,
              "3x below both": 0}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for (arm, axes, name), out in pool.imap(case, jobs):
            (status, vs), (_, ref), (_, rigid) = out["vs"], out["reference"], out["rigid"]
            flag = ("" if status != "completed" else
                    "WORSE" if vs > min(ref, rigid) else "<3x" if 3 * vs > min(ref, rigid) else "")
            print(f"{arm:6s} {'-'.join(axes):14s} {name}: {status:9s} late energy VS {vs:9.3g} "
                  f"J, no VS {ref:9.3g}, rigid {rigid:9.3g}  {flag}", flush=True)
            counts["completed"] += status == "completed"
            counts["no worse than no VS"] += status == "completed" and vs <= ref
            counts["no worse than the rigid arm"] += status == "completed" and vs <= rigid
            counts["3x below both"] += status == "completed" and 3 * vs <= min(ref, rigid)
    print()
    for key, value in counts.items():
        print(f"{key}: {value} of {len(jobs)}")


if __name__ == "__main__":
    main()
