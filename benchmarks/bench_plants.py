"""The two plants side by side: flexctrl's Pinocchio RK4 and MuJoCo, on the Fig. 6 run.

Run:  python benchmarks/bench_plants.py [--repeats 3] [--memory-duration 60]

Prints, after a machine/version line:

* the real-time factor of the Fig. 6 run (PFVS, 6 s at 1 ms control, 3 N push) on each
  plant: Pinocchio at its default step (the 1 ms control period) and at 0.1 ms, MuJoCo
  (RK4) at its default 0.1 ms and at 1 ms; the loop's wall time (``metadata["wall_time"]``),
  medians over interleaved repeats;
* the controller's microseconds per step, ``controller.step`` as the loop calls it,
  replayed along the run's own samples (q, v, measured base acceleration);
* each plant's microseconds per 1 ms control period: ``integrate`` over the period plus
  the ``acceleration`` the loop asks for at its end (zero torque, the study's push);
* the peak memory of a 60 s PFVS run on each plant, each in a fresh process: the
  tracemalloc peak and the growth of the peak RSS over the run (ru_maxrss as Linux keeps
  it per process, VmHWM, reset to the current RSS just before the run through
  ``/proc/self/clear_refs``; two separate runs, so that tracemalloc's own bookkeeping does
  not enter the RSS), against the bytes of the trajectory's arrays.

These 2-core machines are noisy: medians, with the minimum for the microseconds.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import flexctrl as fc
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration, study_push
from flexctrl.sim.plant import PinocchioPlant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_times

PERIOD = 1e-3
PLANTS = {  # name -> (plant factory, the label printed)
    "pinocchio": (lambda robot: PinocchioPlant(robot, 1e-3), "Pinocchio RK4, 1 ms step (default)"),
    "pinocchio_0.1ms": (lambda robot: PinocchioPlant(robot, 1e-4), "Pinocchio RK4, 0.1 ms step"),
    "mujoco": (lambda robot: _mujoco(robot, 1e-4), "MuJoCo RK4, 0.1 ms step (default)"),
    "mujoco_1ms": (lambda robot: _mujoco(robot, 1e-3), "MuJoCo RK4, 1 ms step"),
}


def _mujoco(robot, timestep):
    from flexctrl.sim.mujoco_plant import MujocoPlant

    return MujocoPlant(robot, timestep=timestep)


def fig6_run(robot, plant, duration: float = 6.0) -> fc.Trajectory:
    """The Fig. 6 run as ``VSStudy("PFVS").run`` makes it, on ``plant``."""
    study = VSStudy("PFVS", duration=duration)
    return fc.simulate(robot, study.build_controller(robot), duration=duration,
                       q0=paper_initial_configuration(robot), external_force=study_push(3.0),
                       control_period=PERIOD,
                       bounds=fc.StateBounds(max_base_deflection=study.max_base_deflection,
                                             max_speed=study.max_speed),
                       plant=plant)


def machine_line() -> str:
    import mujoco

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy "
            f"{np.__version__}, pinocchio {pin.__version__}, mujoco {mujoco.__version__}, "
            f"flexctrl {fc.__version__}")


def controller_case(robot, traj):
    """One ``controller.step`` per call, along the run's samples in time order."""
    controller = VSStudy("PFVS").build_controller(robot)
    controller.reset()
    samples = [(float(t), q, v, a) for t, q, v, a in
               zip(traj.t, traj.q, traj.v, traj.base_acceleration, strict=True)]
    for _, q, v, a in samples:
        q.flags.writeable = v.flags.writeable = a.flags.writeable = False
    state = {"i": 0}

    def step():
        i = state["i"]
        if i == len(samples):
            controller.reset()
            i = 0
        controller.step(*samples[i])
        state["i"] = i + 1

    return step


def plant_case(robot, plant):
    """One control period per call: integrate, then the loop's acceleration sample."""
    q0 = paper_initial_configuration(robot)
    v0 = np.zeros(robot.nv)
    plant.reset(q0, v0)
    force = study_push(3.0)
    tau = np.zeros(robot.n)
    state = {"i": 0}

    def period():
        i = state["i"]
        if i == 6000:  # 6 s of the run's time, then again from the start
            plant.reset(q0, v0)
            i = 0
        t = i * PERIOD
        plant.integrate(t, t + PERIOD, tau, force)
        plant.acceleration(tau, force(t + PERIOD, -1))
        state["i"] = i + 1

    return period


def _reset_peak_rss() -> bool:
    """Set the process's peak RSS (ru_maxrss, VmHWM) back to its current RSS (Linux:
    ``/proc/self/clear_refs``), so that its growth over a run is the run's own peak and
    not that of the imports before; False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _peak_rss() -> int:
    """The process's peak RSS, bytes: VmHWM of ``/proc/self/status`` where there is one
    (the peak of this process's own memory, which ``_reset_peak_rss`` resets), else
    ru_maxrss (which on Linux also carries the parent's RSS at fork across exec)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def memory_child(plant_name: str, duration: float, trace: bool) -> None:
    """In a fresh process: one long PFVS run; prints a JSON line."""
    import tracemalloc

    robot = fc.paper.paper_robot()
    make = PLANTS[plant_name][0]
    fig6_run(robot, make(robot), duration=0.01)  # imports and caches outside the measurement
    plant = make(robot)
    gc.collect()
    reset = _reset_peak_rss()
    rss0 = _peak_rss()
    if trace:
        tracemalloc.start()
    wall = time.perf_counter()
    traj = fig6_run(robot, plant, duration=duration)
    wall = time.perf_counter() - wall
    peak = tracemalloc.get_traced_memory()[1] if trace else None
    rss1 = _peak_rss()
    arrays = sum(a.nbytes for a in (traj.t, traj.q, traj.v, traj.tau, traj.f_ext,
                                    traj.base_acceleration, traj.base_deflection))
    arrays += sum(a.nbytes for a in traj.signals.values())
    print(json.dumps({"status": traj.status, "samples": len(traj.t), "wall": wall,
                      "peak_reset": reset,
                      "tracemalloc_peak": peak, "maxrss_growth": rss1 - rss0,
                      "arrays": arrays}))


def memory(plant_name: str, duration: float, trace: bool) -> dict:
    out = subprocess.run([sys.executable, __file__, "--memory-child", plant_name,
                          "--memory-duration", str(duration)] + (["--trace"] if trace else []),
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats of the Fig. 6 runs")
    parser.add_argument("--timing-repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=1000, help="calls per timing repeat")
    parser.add_argument("--memory-duration", type=float, default=60.0, help="s")
    parser.add_argument("--memory-child", help=argparse.SUPPRESS)
    parser.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        memory_child(args.memory_child, args.memory_duration, args.trace)
        return

    robot = fc.paper.paper_robot()
    step = PinocchioPlant(robot).describe().get("step", "Python")
    print(f"{machine_line()}; PinocchioPlant's RK4 step in {step}")
    walls: dict[str, list[float]] = {name: [] for name in PLANTS}
    runs = {}
    for _ in range(args.repeats):
        for name, (make, _) in PLANTS.items():
            runs[name] = fig6_run(robot, make(robot))
            walls[name].append(runs[name].metadata["wall_time"])
    ref = runs["pinocchio_0.1ms"].base_deflection
    duration = runs["pinocchio"].metadata["duration"]
    print(f"\nFig. 6 run (PFVS, {duration:g} s at 1 ms control), median of {args.repeats} "
          "interleaved repeats:")
    for name, (_, label) in PLANTS.items():
        wall = float(np.median(walls[name]))
        dev = float(np.abs(runs[name].base_deflection - ref).max())
        print(f"  {label:38s} wall {wall:6.3f} s  real-time factor {duration / wall:5.1f}x  "
              f"(max |deflection - Pinocchio 0.1 ms| {dev:.1e} m)")

    cases = {"controller.step (PFVS)": controller_case(robot, runs["pinocchio"])}
    for make, label in PLANTS.values():
        cases[f"plant period: {label}"] = plant_case(robot, make(robot))
    times = interleaved_times(cases, args.timing_repeats, args.number)
    print(f"\nMicroseconds per call, median (min) of {args.timing_repeats} interleaved repeats "
          f"of {args.number}:")
    for name, ts in times.items():
        print(f"  {name:56s} {np.median(ts):7.1f} us ({min(ts):6.1f})")

    print(f"\nMemory of a {args.memory_duration:g} s PFVS run, each in a fresh process:")
    for name in ("pinocchio", "mujoco"):
        rss = memory(name, args.memory_duration, trace=False)
        traced = memory(name, args.memory_duration, trace=True)
        mib = 1 / 2**20
        print(f"  {PLANTS[name][1]:38s} {rss['status']}, {rss['samples']} samples, wall "
              f"{rss['wall']:.1f} s: trajectory arrays {rss['arrays'] * mib:.1f} MiB; "
              f"tracemalloc peak {traced['tracemalloc_peak'] * mib:.1f} MiB "
              f"({traced['tracemalloc_peak'] / traced['arrays']:.2f}x); peak RSS growth "
              f"{rss['maxrss_growth'] * mib:.1f} MiB "
              f"({rss['maxrss_growth'] / rss['arrays']:.2f}x"
              f"{'' if rss['peak_reset'] else '; peak not reset: growth over the imports'})")


if __name__ == "__main__":
    main()
