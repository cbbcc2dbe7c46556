"""The closed loop's modes against simulated runs, on every x-y-z case of the arms study.

Run:  python benchmarks/bench_modes.py [--arms panda ur10 xarm7 kinova] [--duration 4]

For each arm of ``flexctrl.studies.arms.ARMS`` on its x-y-z mount (heavy or light, as
the shipped spec ``arms`` has it), each posture of the spec (the documented one and
the seeded perturbations 1 and 2 of up to 0.3 rad) and each of PIVS and PFVS with their
defaults, it computes the slowest oscillating base mode by
``flexctrl.analysis.closed_loop_modes`` and fits the decay of a simulated run
(``fit_base_decay``, matrix pencil, from 1.5 s after the push to the end - from the
push's end for a mode that decays by e^-5 within 1.5 s) on that
mode's dominant axis, pushed along that axis, and reads the fitted pole nearest to the
predicted one (a run's late motion can be shaped by several modes; the run's dominant
late pole is printed too) (50 N, or 12.5 N on the light mount, for
50 ms at 0.5 s; ``--push-scale`` scales it). Where PIVS's end-tip yields (its
``hand_tolerance``, on every x-y-z case here) the spec's push saturates the yield's
stroke, the decay is then not exponential, and the linearized loop describes the
motion only once it fits in the stroke: ``--push-scale 0.02`` checks it there. It
prints one Markdown row per case with both frequencies and damping ratios and their
relative differences, the slowest base mode of the arm held rigid
(``RigidArm``) beside it, and the largest difference over all cases; the issue's bar is
20 %.

Those base modes are damped so well (zeta 0.25-1) that they are gone within a fraction
of a second; the base settles with a slower mode of the arm that still moves it. The
second reading predicts that one: ``ClosedLoopModes.settling_mode``, the mode that
carries most of the linearized loop's response along the axis over the same late window
(from 1.5 s after the push to the run's end) after an impulse along it, against the fit
of the same window: the fitted pole nearest to it (and whether it is the fit's dominant
pole, the one of largest RMS contribution).

With ``--least-squares 2 1 0.7 0.5 0.4 0.3`` it instead linearizes every 6-DOF start of the
spec (the VS rows solved in least squares) under PIVS and PFVS with each VS damping given,
and prints, per damping, the slowest mode's decay rate (any mode, the self-motion's
included) in the worst start, and which start that is: the criterion the least-squares
default ``DEFAULT_VS_DAMPING_LEAST_SQUARES`` was chosen by (20 s).
"""

from __future__ import annotations

import argparse
import time
import warnings

import flexctrl as fc
from flexctrl.analysis import closed_loop_modes, fit_base_decay
from flexctrl.controllers import VSReachWarning
from flexctrl.solvers import DampedLevel
from flexctrl.studies import arms, arms_run

#: The mount each arm uses in the shipped spec (the Kinova Jaco2 is the light arm).
MOUNT = {"panda": "xyz-heavy", "ur10": "xyz-heavy", "xarm7": "xyz-heavy",
         "kinova": "xyz-light"}


def _controller(robot, name: str, damping: float | None):
    if damping is None:
        return arms_run.vs_controller(robot, name)
    kwargs = {"directions": "xyz"} if name == "PIVS" else {}
    return {"PIVS": fc.PIVS, "PFVS": fc.PFVS}[name](robot, vs_method=DampedLevel(damping),
                                                      **kwargs)


def case(arm: str, seed: int, controller: str, duration: float,
         damping: float | None = None, push_scale: float = 1.0) -> dict:
    mount = MOUNT[arm]
    p = arms.complete({"arm": arm, "mount": mount, "posture_seed": seed,
                       "controller": controller})
    robot = arms_run.build_robot(p)
    q0 = robot.equilibrium(arms_run.arm_configuration(robot, arms_run.posture_angles(robot, p)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", VSReachWarning)
        modes = closed_loop_modes(robot, _controller(robot, controller, damping), q0)
        first = _controller(robot, controller, damping)
        first.reset()
        first.compute(0.0, robot.state(q0))  # the first step decides the end-tip yield
        yields = any(getattr(t, "hand_yield", None) is not None for t in first.tasks)
        # the oscillating base modes; where VS damps them so well that their base share
        # falls below 0.2, those above 0.02. Where the end-tip yields, the base's motion
        # spreads over modes damped so well that they are real or share little: the
        # slowest of every mode with a base share of at least 0.02
        share = 0.2 if modes.base_modes(0.2) and not yields else 0.02
        oscillating = not yields and bool(modes.base_modes(share))
        slow = modes.slowest_base_mode(min_share=share, oscillating=oscillating)
        axis = arms.MOUNTS[mount].axes[slow.dominant_axis]
        p = arms.complete({**p, "push_axis": axis,
                           "push": push_scale * (12.5 if mount.endswith("light") else 50.0)})
        traj = fc.simulate(robot, _controller(robot, controller, damping), duration=duration,
                           q0=q0, external_force=arms_run.push_profile(robot, p))
    # fit from 1.5 s after the push, or right after it for a mode that has decayed by
    # e^-5 within those 1.5 s (nothing of it is left to fit then)
    after = 1.5 if slow.decay_rate * 1.5 < 5.0 else 0.05
    fit = fit_base_decay(traj, slow.dominant_axis, start=p["push_start"]
                         + p["push_duration"] + after, near=slow.s)
    dominant = fit_base_decay(traj, slow.dominant_axis, start=p["push_start"]
                              + p["push_duration"] + 1.5)
    # the mode the base settles with: the late window's, from the impulse's middle
    middle = p["push_start"] + 0.5 * p["push_duration"]
    window = {"after": p["push_start"] + p["push_duration"] + 1.5 - middle,
              "until": duration - middle}
    settle = modes.settling_mode(slow.dominant_axis, **window)
    late = fit_base_decay(traj, slow.dominant_axis, start=p["push_start"]
                          + p["push_duration"] + 1.5, near=settle.s)
    rigid = closed_loop_modes(robot, fc.RigidArm(robot), q0).slowest_base_mode()
    return {"arm": arm, "seed": seed, "controller": controller, "axis": axis,
            "completed": traj.completed, "w_modes": slow.frequency, "w_fit": fit.frequency,
            "z_modes": slow.damping_ratio, "z_fit": fit.damping_ratio,
            "z_rigid": rigid.damping_ratio, "dominant": dominant.frequency,
            "dw": abs(fit.frequency - slow.frequency) / slow.frequency,
            "dz": abs(fit.damping_ratio - slow.damping_ratio) / abs(slow.damping_ratio),
            "weak share": share < 0.2, "after": after,
            "w_settle": settle.frequency, "z_settle": settle.damping_ratio,
            "settle_share": float(modes.impulse_shares(slow.dominant_axis, **window).max()),
            "w_late": late.frequency, "z_late": late.damping_ratio,
            "late_is_dominant": abs(late.frequency - dominant.frequency) <= 1e-9
            * dominant.frequency and abs(late.damping_ratio - dominant.damping_ratio) <= 1e-9,
            "dominant_mode_gap": _nearest_mode_gap(modes, dominant),
            "dw_settle": abs(late.frequency - settle.frequency) / settle.frequency,
            "dz_settle": abs(late.damping_ratio - settle.damping_ratio)
            / abs(settle.damping_ratio)}


def _nearest_mode_gap(modes, fit) -> float:
    """How far a fitted pole is from the nearest mode of the loop (any mode), relative
    to its magnitude: whether the linearized loop has the pole a run shows, whatever its
    amplitude."""
    s = complex(fit.decay_rate * -1.0, fit.frequency * (1.0 - fit.damping_ratio**2) ** 0.5)
    return min(abs(complex(m.s.real, abs(m.s.imag)) - s) for m in modes.modes) / abs(s)


#: The 6-DOF mount of each arm in the shipped spec.
MOUNT_6DOF = {arm: mount.replace("xyz", "6dof") for arm, mount in MOUNT.items()}


def least_squares_scan(dampings: list[float], arm_names: list[str]) -> None:
    """Per VS damping, the slowest mode's decay in the worst 6-DOF start (see the
    module docstring)."""
    worst: dict[float, tuple[float, str]] = {}
    print("| start | " + " | ".join(f"decay at {lam:g} [1/s]" for lam in dampings) + " |")
    print("|---|" + "---|" * len(dampings))
    for arm in arm_names:
        for seed in (0, 1, 2):
            p = arms.complete({"arm": arm, "mount": MOUNT_6DOF[arm], "posture_seed": seed})
            robot = arms_run.build_robot(p)
            q0 = robot.equilibrium(arms_run.arm_configuration(
                robot, arms_run.posture_angles(robot, p)))
            for controller in ("PIVS", "PFVS"):
                name = f"{arms.ARMS[arm].label} {seed} {controller}"
                cells = []
                for lam in dampings:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", VSReachWarning)
                        modes = closed_loop_modes(robot, _controller(robot, controller, lam), q0)
                    decay = modes.modes[0].decay_rate
                    cells.append(f"{decay:.3g}")
                    if lam not in worst or decay < worst[lam][0]:
                        worst[lam] = (decay, name)
                print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    print()
    for lam in dampings:
        decay, name = worst[lam]
        print(f"damping {lam:g}: worst slowest-mode decay {decay:.3g} 1/s ({name})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=list(MOUNT), choices=list(MOUNT))
    parser.add_argument("--duration", type=float, default=4.0, help="run length, s")
    parser.add_argument("--vs-damping", type=float, default=None,
                        help="the VS level's DampedLevel damping instead of the defaults "
                             "(1.0: the defaults before the closed-loop modes chose 0.3)")
    parser.add_argument("--push-scale", type=float, default=1.0,
                        help="the push as a share of the spec's (50 N, 12.5 N light): "
                             "PIVS's end-tip yield (hand_tolerance) saturates at the spec's "
                             "push, and the linearized loop then describes only the motion "
                             "small enough for the stroke (0.02: 1 N, 0.25 N)")
    parser.add_argument("--least-squares", type=float, nargs="+", default=None,
                        metavar="DAMPING",
                        help="scan these VS dampings on the 6-DOF starts instead (the "
                             "criterion of the least-squares default)")
    args = parser.parse_args()
    if args.least_squares:
        least_squares_scan(args.least_squares, args.arms)
        return
    start = time.perf_counter()
    print("| arm | posture | controller | axis | frequency modes / fit [rad/s] | damping "
          "ratio modes / fit | rigid arm's | differences (frequency, damping) | the run's "
          "dominant late pole [rad/s] | settling mode: frequency / fit [rad/s] | damping "
          "ratio / fit | differences | fit's dominant pole | dominant pole to the nearest mode |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for arm in args.arms:
        for seed in (0, 1, 2):
            for controller in ("PIVS", "PFVS"):
                r = case(arm, seed, controller, args.duration, args.vs_damping,
                         args.push_scale)
                rows.append(r)
                print(f"| {arms.ARMS[arm].label} | {'documented' if seed == 0 else seed} | "
                      f"{controller}{' (base share < 0.2)' if r['weak share'] else ''} | "
                      f"{r['axis']} | {r['w_modes']:.4g} / {r['w_fit']:.4g} | "
                      f"{r['z_modes']:.3g} / {r['z_fit']:.3g} | {r['z_rigid']:.3g} | "
                      f"{100 * r['dw']:.2g} %, {100 * r['dz']:.2g} % | {r['dominant']:.4g} | "
                      f"{r['w_settle']:.4g} / {r['w_late']:.4g} | "
                      f"{r['z_settle']:.3g} / {r['z_late']:.3g} | "
                      f"{100 * r['dw_settle']:.2g} %, {100 * r['dz_settle']:.2g} % | "
                      f"{'yes' if r['late_is_dominant'] else 'no'} | "
                      f"{100 * r['dominant_mode_gap']:.2g} % |", flush=True)
    within = sum(max(r["dw"], r["dz"]) < 0.2 for r in rows)
    print(f"\n{len(rows)} cases in {time.perf_counter() - start:.0f} s; every run completed: "
          f"{all(r['completed'] for r in rows)}")
    print(f"slowest base mode vs fit: within 20 % in {within} / {len(rows)}; largest "
          f"difference: frequency {100 * max(r['dw'] for r in rows):.2g} %, damping ratio "
          f"{100 * max(r['dz'] for r in rows):.2g} %")
    within = sum(max(r["dw_settle"], r["dz_settle"]) < 0.2 for r in rows)
    print(f"settling mode vs fit: within 20 % in {within} / {len(rows)} (the fit's dominant "
          f"pole in {sum(r['late_is_dominant'] for r in rows)}); largest difference: "
          f"frequency {100 * max(r['dw_settle'] for r in rows):.2g} %, damping ratio "
          f"{100 * max(r['dz_settle'] for r in rows):.2g} %")
    print(f"the run's dominant late pole is a mode of the linearized loop within "
          f"{100 * max(r['dominant_mode_gap'] for r in rows):.2g} % (of |s|) in every case")


if __name__ == "__main__":
    main()
