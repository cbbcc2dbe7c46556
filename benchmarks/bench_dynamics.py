"""Speed of the model layer and the simulator, with a plain baseline for ratios.

Run:  python benchmarks/bench_dynamics.py [--repeats 7]

Prints medians over repeats (these 2-core machines are noisy):
* microseconds per RobotState (what robot.state computes), against a baseline that
  calls Pinocchio's algorithms one by one and does the rest with numpy;
* microseconds per simulated 1 ms control period (RK4, no controller; and with a
  joint PD), against a baseline plant step (crba + rnea + np.linalg.solve per stage);
* the real-time factor of a 5 s run at 1 ms control.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl.model.state import RobotState
from flexctrl.paper.scenarios import paper_impulse, paper_initial_configuration

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _baseline import baseline_state


def median_us(fn, number: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t) / number * 1e6)
    return float(np.median(times))


def baseline_period(robot, data, q, v, tau, h):
    """One RK4 step of the plant with crba + rnea + np.linalg.solve per stage."""
    model, K, D = robot.model, robot.stiffness_matrix, robot.damping_matrix
    u_in = np.concatenate([np.zeros(robot.k), tau])

    def f(q, v):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        c = pin.rnea(model, data, q, v, np.zeros(robot.nv))
        return np.linalg.solve(M, u_in - c - K @ (q - robot.q_rest) - D @ v)

    a1 = f(q, v)
    a2 = f(q + 0.5 * h * v, v + 0.5 * h * a1)
    a3 = f(q + 0.5 * h * (v + 0.5 * h * a1), v + 0.5 * h * a2)
    a4 = f(q + h * (v + 0.5 * h * a2), v + h * a3)
    q_new = q + h / 6 * (v + 2 * (v + 0.5 * h * a1) + 2 * (v + 0.5 * h * a2) + (v + h * a3))
    return q_new, v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    robot = fc.paper.paper_robot()
    q0 = paper_initial_configuration(robot)
    rng = np.random.default_rng(0)
    q = q0 + rng.normal(0, 0.1, robot.nq)
    v = rng.normal(0, 1.0, robot.nv)
    a = np.zeros(robot.k)
    r = args.repeats

    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}, numpy {np.__version__}; "
          f"medians of {r} repeats")
    t_state = median_us(lambda: RobotState(robot, q, v, a), 5000, r)
    t_checked = median_us(lambda: robot.state(q, v, a), 5000, r)
    t_base = median_us(lambda: baseline_state(robot, q, v), 5000, r)
    print(f"RobotState (computeAllTerms + end-tip frame + copies): {t_state:6.2f} us"
          f"   [target <= 10 us]")
    print(f"robot.state(q, v) with input checks:                  {t_checked:6.2f} us")
    print(f"baseline (separate Pinocchio calls, numpy):            {t_base:6.2f} us"
          f"   -> speed-up {t_base / t_state:.1f}x")

    duration = 5.0
    push = paper_impulse()

    def run(ctrl):
        return fc.simulate(robot, ctrl, duration=duration, q0=q0, external_force=push)

    walls = {}
    for name, ctrl in (("no controller", None),
                       ("joint PD", fc.JointPD(robot, q0[robot.k:]))):
        w = []
        for _ in range(max(3, r // 2)):
            traj = run(ctrl)
            w.append(traj.metadata["wall_time"])
        walls[name] = float(np.median(w))
    data = robot.model.createData()
    tau = np.zeros(robot.n)
    t_plain = median_us(lambda: baseline_period(robot, data, q, v, tau, 1e-3), 2000, r)
    periods = round(duration / 1e-3)
    for name, wall in walls.items():
        us = wall / periods * 1e6
        extra = "   [target <= 40 us]" if name == "no controller" else ""
        print(f"simulated 1 ms period, RK4, {name:<13s}:       {us:6.2f} us{extra}")
    us_free = walls["no controller"] / periods * 1e6
    print(f"baseline plant step (crba + rnea + solve per stage):   {t_plain:6.2f} us"
          f"   -> speed-up {t_plain / us_free:.1f}x (ours also samples the base acceleration "
          "and checks bounds)")
    for name, wall in walls.items():
        print(f"real-time factor, 5 s at 1 ms control, {name:<13s}: {duration / wall:6.1f}x"
              + ("   [target >= 25x]" if name == "no controller" else ""))


if __name__ == "__main__":
    main()
