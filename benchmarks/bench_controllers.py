"""Speed of one controller step (state, tasks, solve, torque) for PIVS, RLVS, PFVS,
against a naive numpy implementation of the same laws, and the real-time factor of
the Fig. 6 run.

Run:  python benchmarks/bench_controllers.py [--repeats 15]

Each step is timed on a fresh state, as in a simulation (the controller's ``step`` is
called with q, v and the measured base acceleration, as ``simulate`` calls it; the
public ``controller(t, q, v, a)`` adds the input checks, printed too). Medians over
interleaved repeats; the minimum is printed too, since these 2-core machines are noisy.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _baseline import baseline_state
from _timing import interleaved_times

KP, KV, GB, BMAX = 4e4, 3e2, 20.0, 1e4


def naive_step(robot, data, name, x_des, t, q, v, a_b):
    """The same control laws written plainly: separate Pinocchio calls, np.linalg.pinv,
    np.linalg.det and np.linalg.inv for the adjugate."""
    k = robot.k
    s = baseline_state(robot, q, v, data, with_com=False)
    M, c, J, x, drift = s["M"], s["c"], s["J"][:2], s["x"][:2], s["drift"][:2]
    Je, Jb, h, c_b = J[:, k:], J[:, :k], M[:k, k:], c[:k]
    ve = J @ v
    r_e = KV * (0.0 - ve) + KP * (x_des - x) - drift - Jb @ a_b
    r_f = GB * v[:k] - c_b
    if name == "PFVS":
        B = np.vstack([Je[1:2], h])
        qdd = np.linalg.pinv(B) @ np.concatenate([r_e[1:2], r_f])
    else:
        A = np.vstack([Je, h]) if name == "PIVS" else np.vstack([h, Je])
        r = np.concatenate([r_e, r_f]) if name == "PIVS" else np.concatenate([r_f, r_e])
        P, rP = (Je, r_e) if name == "PIVS" else (h, r_f)
        xP = np.linalg.pinv(P) @ rP
        det = np.linalg.det(A)
        adj = det * np.linalg.inv(A) if det != 0 else np.zeros_like(A)
        beta = 1.0 / det if abs(det) * BMAX > 1 else np.sign(det or 1.0) * BMAX
        qdd = xP + beta * (adj @ r - det * xP)
    return M[k:, k:] @ qdd + M[k:, :k] @ a_b + robot.D_m @ v[k:] + c[k:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args()
    robot = fc.paper.paper_robot()
    q0 = paper_initial_configuration(robot)
    x0 = robot.state(q0).end_tip_position
    rng = np.random.default_rng(0)
    q = q0 + rng.normal(0, 0.1, robot.nq)
    v = rng.normal(0, 1.0, robot.nv)
    a = np.array([0.3])
    for x in (q, v, a):  # as simulate hands them over: read-only, never changed later
        x.flags.writeable = False
    controllers = {name: VSStudy(name).build_controller(robot) for name in ("PIVS", "RLVS",
                                                                               "PFVS")}
    data = robot.model.createData()
    # the step as the simulator calls it (Controller.step: no input checks, the
    # simulator's arrays are checked by construction), and the public call with them
    cases = {name: (lambda c=c: c.step(1.0, q, v, a)) for name, c in controllers.items()}
    cases["PIVS, public call with input checks"] = lambda: controllers["PIVS"](1.0, q, v, a)
    cases.update({f"naive {name}": (lambda n=name: naive_step(robot, data, n, x0[:2], 1.0,
                                                              q, v, a))
                  for name in controllers})
    cases["RobotState alone"] = lambda: fc.RobotState(robot, q, v, a, copy=False)
    times = interleaved_times(cases, args.repeats, args.number)
    med = {name: float(np.median(ts)) for name, ts in times.items()}
    print(f"flexctrl {fc.__version__}, pinocchio {pin.__version__}; {args.repeats} interleaved "
          f"repeats of {args.number} steps")
    for name in controllers:
        ours, naive = med[name], med[f"naive {name}"]
        print(f"{name} step: median {ours:6.2f} us (min {min(times[name]):6.2f})   "
              f"[target <= 20 us];  naive numpy/pinv {naive:6.1f} us -> "
              f"speed-up {naive / ours:.1f}x")
    print(f"of which RobotState: {med['RobotState alone']:.2f} us; PIVS through the public "
          f"call (checks q, v, a): {med['PIVS, public call with input checks']:.2f} us")
    # sanity: both implementations agree on the torque
    for name, c in controllers.items():
        tau = c(1.0, q, v, a).tau
        tau_naive = naive_step(robot, data, name, x0[:2], 1.0, q, v, a)
        assert np.allclose(tau, tau_naive, rtol=1e-9, atol=1e-9), name

    walls = []
    for _ in range(5):
        traj = VSStudy("PFVS").run(robot)
        walls.append(traj.metadata["wall_time"])
    duration = traj.metadata["duration"]
    print(f"Fig. 6 run (PFVS, {duration:g} s at 1 ms control): median wall "
          f"{np.median(walls):.3f} s -> real-time factor {duration / np.median(walls):.1f}x "
          "[target >= 25x]")


if __name__ == "__main__":
    main()
