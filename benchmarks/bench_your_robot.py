"""Speed of the default controllers on a researcher's robot: the Franka Panda (fingers
locked, n = 7) on a 6-DOF compliant mount with gravity (k = 6), as in issue 11 and
``flexctrl run panda-6dof``.

Run:  python benchmarks/bench_your_robot.py [--repeats 9]

Prints, as medians over interleaved repeats (the minimum beside them: these 2-core
machines are noisy): one control step of PIVS and PFVS with their defaults (state with
the predicted base acceleration, tasks, hierarchical solve, Eq. (12)) and its parts;
one simulated 1 ms period of the plant (RK4, no controller); and the real-time factor
of the 6 s PIVS run of the tests (50 N push). Targets: step <= 80 us, run >= 5x.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl.model.state import RobotState

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_times

ARM = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


def panda_on_6dof_mount() -> fc.FlexibleBaseRobot:
    return fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--number", type=int, default=1000)
    args = parser.parse_args()
    robot = panda_on_6dof_mount()
    q0 = robot.equilibrium(ARM)
    rng = np.random.default_rng(0)
    q = q0 + np.r_[rng.normal(0, 1e-3, 6), rng.normal(0, 0.05, 7)]
    v = rng.normal(0, 0.1, robot.nv)
    a = np.zeros(robot.k)
    controllers = {"PIVS": fc.PIVS(robot, directions="xyz"), "PFVS": fc.PFVS(robot)}
    for c in controllers.values():
        c.reset()
        c(0.0, q0, np.zeros(robot.nv), a)  # latch the defaults at the start
    pivs = controllers["PIVS"]
    state = RobotState(robot, q, v, "predicted")
    rows = pivs._evaluate(state, 0.0)
    result = pivs.solver.solve(rows)
    cases = {f"{name} step": (lambda c=c: c.step(0.0, q, v, a))
             for name, c in controllers.items()}
    cases.update({
        "  state (predicted base acceleration)": lambda: RobotState(robot, q, v, "predicted"),
        "  tasks": lambda: pivs._evaluate(state, 0.0),
        "  hierarchical solve": lambda: pivs.solver.solve(rows),
        "  Eq. (12)": lambda: fc.computed_torque(state, result.qdd),
    })
    times = interleaved_times(cases, args.repeats, args.number)
    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}; Panda on a 6-DOF mount "
          f"(k = {robot.k}, n = {robot.n}); {args.repeats} interleaved repeats of "
          f"{args.number} calls")
    for name, ts in times.items():
        target = "   [target <= 80 us]" if name.endswith("step") else ""
        print(f"{name:40s} median {np.median(ts):7.1f} us (min {min(ts):7.1f}){target}")

    plant = []
    for _ in range(3):
        traj = fc.simulate(robot, None, duration=1.0, q0=q)
        plant.append(traj.metadata["wall_time"] / 1000 * 1e6)
    print(f"{'plant: one 1 ms period, RK4, no controller':40s} median {np.median(plant):7.1f} us")

    push = fc.Impulse(50.0, 0.5, 0.05, direction=[1.0, 0, 0, 0, 0, 0])
    walls = []
    for _ in range(3):
        traj = fc.simulate(robot, fc.PIVS(robot, directions="xyz"), duration=6.0, q0=q0,
                           external_force=push)
        walls.append(traj.metadata["wall_time"])
    print(f"PIVS run, 6 s at 1 ms control: median wall {np.median(walls):.2f} s -> "
          f"real-time factor {6.0 / np.median(walls):.1f}x (best {6.0 / min(walls):.1f}x) "
          "[target >= 5x]")


if __name__ == "__main__":
    main()
