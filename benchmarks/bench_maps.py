"""Speed of the configuration maps: det A over a grid, and the RLM area's per-configuration
work, against the RobotState-per-configuration path they replaced.

Run:  python benchmarks/bench_maps.py [--repeats 5] [--grid 101] [--rlm-grid 91]

Prints medians over interleaved repeats (the minimum too: these 2-core machines are noisy):
* configurations per second of ``det_A_grid`` for the paper robot ("xy", 3 x 3 signed
  determinants) and the Panda on the 6-DOF mount of tests/test_your_robot.py ("xyz",
  9 x 7 stacks: sqrt det(A^T A)): the baseline builds a full RobotState per configuration
  (what flexctrl.analysis.det_A did, written out here), the new path is
  flexctrl.analysis.singularity.det_A_grid; flexctrl.analysis.det_A_grid is timed too
  (the old path with a function call, an import and world_directions per configuration,
  until it delegates to the new one);
* the paper's RLM area (Fig. 7 (a), arm at [45 45 45] deg): its per-configuration work is
  X at three samples of the last joint per grid cell plus the end-tip position of each
  solution. Baseline: the old per-cell loop (a RobotState per configuration, written out
  here); new: the batched helpers rlm_area calls; and the whole rlm_area call.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl import analysis
from flexctrl.model.directions import world_directions
from flexctrl.paper import rlm, singularity
from flexctrl.solvers.linalg import singularity_measure

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_times

PANDA_ARM = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def panda_6dof() -> fc.FlexibleBaseRobot:
    return fc.mount_on_compliant_base(
        "panda", axes=("x", "y", "z", "rx", "ry", "rz"), base_mass=20.0,
        base_stiffness=[5e4] * 3 + [5e3] * 3, base_damping=[50.0] * 3 + [5.0] * 3,
        base_inertia=0.5 * np.eye(3), joint_damping=0.1, end_tip_frame="panda_hand_tcp",
        locked_joints=FINGERS)


def baseline_det_A_grid(robot, arm_q, sweep, values, directions):
    """det A over the grid with a RobotState per configuration (the old path)."""
    S = world_directions(directions)
    base = np.array(arm_q, dtype=float)
    out = np.empty((len(values[0]), len(values[1])))
    for i, a in enumerate(values[0]):
        for j, b in enumerate(values[1]):
            q = base.copy()
            q[sweep[0]], q[sweep[1]] = a, b
            s = robot.state(robot.configuration(q))
            out[i, j] = singularity_measure(np.vstack([S @ s.end_tip_jacobian, s.H_bm]))
    return out


def baseline_rlm_points(robot, arm_q, grid):
    """The old rlm_area's per-configuration work: per grid cell, X at three samples of
    the last (revolute) joint from a RobotState each and the closed-form solve; then
    the end-tip position of every solution within the limits from a RobotState each."""
    def X(q):
        return float(robot.state(robot.configuration(q)).arm_moment[0])

    target = X(arm_q)
    lo, hi = rlm.joint_limits(robot)
    axes = [np.linspace(lo[i], hi[i], grid) for i in range(robot.n - 1)]
    configs = []
    for cell in np.ndindex(*(grid,) * (robot.n - 1)):
        prefix = np.array([axes[i][c] for i, c in enumerate(cell)])
        x0, x1, x2 = (X(np.append(prefix, a)) for a in (0.0, 0.5 * np.pi, np.pi))
        A, B = 0.5 * (x0 + x2), 0.5 * (x0 - x2)
        C = x1 - A
        R = math.hypot(B, C)
        if R == 0.0 or abs((target - A) / R) > 1.0:
            continue
        phi, d = math.atan2(C, B), math.acos((target - A) / R)
        for qn in ((phi + d + math.pi) % (2 * math.pi) - math.pi,
                   (phi - d + math.pi) % (2 * math.pi) - math.pi):
            if lo[-1] <= qn <= hi[-1]:
                configs.append([*prefix, qn])
    configs = np.array(configs)
    tips = np.array([robot.state(robot.configuration(c)).end_tip_position for c in configs])
    return configs, tips


def batched_rlm_points(robot, arm_q, grid):
    """The same work as rlm_area now does it: one batch of X, one of end-tip positions."""
    target = rlm.arm_moment(robot, arm_q)
    lo, hi = rlm.joint_limits(robot)
    axes = [np.linspace(lo[i], hi[i], grid) for i in range(robot.n - 1)]
    prefixes = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    rows, last = [], []
    for row, found in enumerate(rlm._last_joint_solutions(robot, prefixes, target, True)):
        for _, qn in found:
            if lo[-1] <= qn <= hi[-1]:
                rows.append(row)
                last.append(qn)
    configs = np.column_stack([prefixes[rows], last])
    return configs, rlm._end_tip_positions(robot, configs)


def report(label, times_s, configurations, extra=""):
    med, best = float(np.median(times_s)), float(np.min(times_s))
    print(f"  {label:<44s} {configurations / med:10.3g} configs/s  (median {med * 1e3:7.1f} ms,"
          f" min {best * 1e3:7.1f} ms){extra}")
    return med


def bench_grid(name, robot, arm_q, directions, values, repeats):
    """det_A_grid over the sweep of the first two arm joints: old path against new."""
    def old():
        return baseline_det_A_grid(robot, arm_q, (0, 1), values, directions)

    def new():
        return singularity.det_A_grid(robot, arm_q, (0, 1), values, directions)

    def shipped():
        return analysis.det_A_grid(robot, arm_q, (0, 1), values, directions)

    a, b = new(), old()
    rel = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
    times = interleaved_times({"old": old, "new": new, "shipped": shipped}, repeats, 1)
    n = a.size
    print(f"det_A_grid, {name}, {a.shape[0]} x {a.shape[1]} grid "
          f"(largest relative difference {rel:.1e}, equal: {np.array_equal(a, b)}):")
    t_old = report("RobotState per configuration (old path)", np.array(times["old"]) * 1e-6, n)
    t_new = report("planning.singularity.det_A_grid", np.array(times["new"]) * 1e-6, n,
                   "   [target >= 1e5]")
    print(f"  speed-up {t_old / t_new:.1f}x")
    report("flexctrl.analysis.det_A_grid (as it is now)", np.array(times["shipped"]) * 1e-6, n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--grid", type=int, default=101, help="det A grid points per joint")
    parser.add_argument("--rlm-grid", type=int, default=91, help="RLM area grid points")
    args = parser.parse_args()
    r = args.repeats
    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}, numpy {np.__version__}; "
          f"medians of {r} interleaved repeats")

    values = (np.linspace(-np.pi, np.pi, args.grid),) * 2
    bench_grid("paper robot (k = 1, n = 3), 'xy'", fc.paper.paper_robot(),
               np.deg2rad([45.0, 45.0, 45.0]), "xy", values, r)
    bench_grid("Panda on a 6-DOF mount (k = 6, n = 7), 'xyz'", panda_6dof(),
               np.array(PANDA_ARM), "xyz", values, r)

    robot = fc.paper.paper_robot()
    q0 = np.deg2rad([45.0, 45.0, 45.0])
    g = args.rlm_grid
    old_c, old_t = baseline_rlm_points(robot, q0, g)
    new_c, new_t = batched_rlm_points(robot, q0, g)
    same = np.array_equal(old_c, new_c) and np.array_equal(old_t, new_t)
    cells = g ** (robot.n - 1)
    n_conf = 3 * cells + len(new_c)
    times = interleaved_times({
        "old": lambda: baseline_rlm_points(robot, q0, g),
        "new": lambda: batched_rlm_points(robot, q0, g),
        "area": lambda: rlm.rlm_area(robot, q0, grid=g),
    }, r, 1)
    print(f"rlm_area, paper robot at [45 45 45] deg, grid {g}: {cells} cells, {n_conf} "
          f"configurations (3 X samples per cell + {len(new_c)} end-tip positions); "
          f"same points: {same}")
    t_old = report("per-configuration work, RobotState (old)", np.array(times["old"]) * 1e-6,
                   n_conf)
    t_new = report("per-configuration work, batched (new)", np.array(times["new"]) * 1e-6,
                   n_conf, "   [target >= 1e5]")
    print(f"  speed-up {t_old / t_new:.1f}x")
    t_area = report("whole rlm_area call (new; + components)",
                    np.array(times["area"]) * 1e-6, n_conf)
    print(f"  = {cells / t_area:.3g} grid cells/s")


if __name__ == "__main__":
    main()
