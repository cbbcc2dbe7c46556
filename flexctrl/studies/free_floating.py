"""The satellite results of issue 17, as functions and a command.

``python -m flexctrl.studies.free_floating`` prints them (and ``python -m
flexctrl.model.free_floating`` the planar benchmark's yaw):

* :func:`reactionless_study`: the Panda on the 500 kg satellite moves its hand 0.3 m
  along a straight line with :class:`~flexctrl.controllers.free_floating.ReactionlessControl`,
  beside the generalized-Jacobian controller and the fixed-base baseline: the base
  attitude change of each, and the momentum drift;
* :func:`singularity_study`: a straight path through a dynamic singularity of
  :math:`J^*` (joints 1, 2, 4 of the Panda) with the Singularity-Consistent method and
  with the exact inverse: the largest joint speeds, the path deviation, where
  :math:`\\det J^*` and the fixed-base :math:`\\det J_e` vanish.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers import free_floating as ffc
from ..model import free_floating as ff
from ..model.robot import FlexibleBaseRobot
from ..sim import Trajectory, simulate

#: The Panda's start posture for the reactionless study (rad): example-robot-data's
#: "ready" posture.
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
#: The start posture of the singularity study (rad): the hand 0.64 m above the
#: satellite, 0.44 m in front of joint 1's axis; the path crosses that axis.
SINGULARITY_START = (0.0, -0.3, 0.0, -1.6, 0.0, 1.4, 0.785)


@dataclass(frozen=True)
class RunSummary:
    """One run's figures.

    Attributes:
        name: the controller.
        status: the simulator's status (``completed``, ``diverged``, ...).
        attitude_change: the largest base rotation from the start, rad.
        tip_error_final: the end-tip's final error to the path's end, m.
        path_deviation: the largest distance of the end-tip from the straight line, m.
        max_joint_speed: the largest arm joint speed, rad/s.
        momentum_drift: the largest change of the system momentum, relative to the
            largest momentum the arm carried (max :math:`|H_{bm}\\dot q|`).
        stop_time: when a run that did not complete stopped, s (else None).
    """

    name: str
    status: str
    attitude_change: float
    tip_error_final: float
    path_deviation: float
    max_joint_speed: float
    momentum_drift: float
    stop_time: float | None


def summarize(robot: FlexibleBaseRobot, traj: Trajectory, name: str,
              displacement) -> RunSummary:
    """The figures of one free-floating run (see :class:`RunSummary`)."""
    states = [robot.state(q, v) for q, v in zip(traj.q, traj.v, strict=True)]
    x = np.array([s.end_tip_position for s in states])
    u = np.asarray(displacement, dtype=float)
    u = u / np.linalg.norm(u)
    rel = x - x[0]
    normal = rel - np.outer(rel @ u, u)
    h = np.array([ff.momentum(s) for s in states])
    scale = max(float(np.abs(s.H_bm @ s.arm_velocity).max()) for s in states)
    att = traj.signals[ffc.ATTITUDE]
    att = att[~np.isnan(att).any(axis=1)]
    return RunSummary(
        name=name, status=traj.status,
        attitude_change=float(np.linalg.norm(att, axis=1).max()),
        tip_error_final=float(np.linalg.norm(x[-1] - (x[0] + np.asarray(displacement)))),
        path_deviation=float(np.linalg.norm(normal, axis=1).max()),
        max_joint_speed=float(np.abs(traj.v[:, robot.k:]).max()),
        momentum_drift=float(np.abs(h - h[0]).max() / scale) if scale > 0 else 0.0,
        stop_time=traj.stop_time)


def reactionless_study(robot: FlexibleBaseRobot | None = None, *,
                       displacement=(0.0, 0.0, 0.3), duration: float = 5.0,
                       control_period: float = 1e-3) -> dict[str, tuple[RunSummary, Trajectory]]:
    """The hand moved ``displacement`` (m) along a line in ``duration`` (s), then held
    1 s, from :data:`READY` at rest, by the reactionless, generalized-Jacobian and
    fixed-base controllers."""
    robot = ff.satellite_panda() if robot is None else robot
    q0 = robot.configuration(READY)
    out = {}
    for name, cls in (("reactionless", ffc.ReactionlessControl),
                      ("generalized_jacobian", ffc.GeneralizedJacobianControl),
                      ("fixed_base", ffc.FixedBaseJacobianControl)):
        traj = simulate(robot, cls(robot, displacement, duration), duration=duration + 1.0,
                        control_period=control_period, q0=q0)
        out[name] = (summarize(robot, traj, name, displacement), traj)
    return out


def singularity_study(robot: FlexibleBaseRobot | None = None, *, duration: float = 5.0,
                      control_period: float = 1e-3, beta_max: float = 1e3
                      ) -> dict[str, tuple[RunSummary, Trajectory]]:
    """The hand moved along world -x from :data:`SINGULARITY_START` to the mirror point
    behind joint 1's axis (0.88 m), through a dynamic singularity of :math:`J^*`
    (joints 1, 2, 4; the others held), by the Singularity-Consistent method and by the
    exact inverse."""
    robot = ff.satellite_panda() if robot is None else robot
    q0 = robot.configuration(SINGULARITY_START)
    x0 = robot.state(q0).end_tip_position
    displacement = (-2.0 * x0[0], 0.0, 0.0)
    out = {}
    for method in ("sc", "exact"):
        ctrl = ffc.SingularityConsistentPathControl(robot, displacement, duration,
                                                    method=method, beta_max=beta_max)
        traj = simulate(robot, ctrl, duration=duration + 1.0, control_period=control_period,
                        q0=q0)
        out[method] = (summarize(robot, traj, method, displacement), traj)
    return out


def singular_points(robot: FlexibleBaseRobot, traj: Trajectory,
                    joints=(0, 1, 3)) -> dict[str, np.ndarray]:
    """The end-tip's world x (m) where :math:`\\det J^*` and the fixed-base
    :math:`\\det J_e` (over ``joints``) change sign along a run."""
    out = {}
    tips, det_star, det_fixed = [], [], []
    for q, v in zip(traj.q, traj.v, strict=True):
        s = robot.state(q, v)
        tips.append(s.end_tip_position[0])
        det_star.append(ff.dynamic_singularity_index(s, joints=joints))
        det_fixed.append(np.linalg.det(s.end_tip_jacobian[:, list(joints)]))
    x = np.array(tips)
    for name, det in (("generalized", np.array(det_star)), ("fixed_base", np.array(det_fixed))):
        i = np.where(np.diff(np.sign(det)) != 0)[0]
        out[name] = x[i]
    return out


# ------------------------------------------------------------ flexctrl run
def free_floating_references(scenario, robot: FlexibleBaseRobot, controller
                             ) -> dict[str, Trajectory]:
    """A free-floating scenario's run (under its controller type's name) and, on the same
    robot, start and path, the baseline that ignores the base (``"FixedBaseJacobian"``;
    the generalized-Jacobian controller instead when the scenario's is that baseline)."""
    from .runfile import run_scenario

    kind = scenario["controller"]["type"]
    path = controller.path
    other, cls = (("GeneralizedJacobian", ffc.GeneralizedJacobianControl)
                  if isinstance(controller, ffc.FixedBaseJacobianControl)
                  else ("FixedBaseJacobian", ffc.FixedBaseJacobianControl))
    reference = cls(robot, path.displacement, path.duration, K_p=controller.K_p,
                    K_v=controller.K_v, posture_gains=controller.posture_gains)
    return {kind: run_scenario(scenario, robot, controller=controller),
            other: run_scenario(scenario, robot, controller=reference)}


def free_floating_figure(robot: FlexibleBaseRobot, runs: dict[str, Trajectory],
                         title: str):
    """A figure of free-floating runs: (a) the first run's arm joint angles, (b) each
    run's base attitude change, (c) end-tip error, (d) system momentum change."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11.0, 7.5), constrained_layout=True)
    (ax_a, ax_b), (ax_c, ax_d) = axes
    first = next(iter(runs.values()))
    for i in range(robot.n):
        ax_a.plot(first.t, np.degrees(first.arm_q()[:, i]), label=f"joint {i + 1}")
    ax_a.set(xlabel="time (s)", ylabel="joint angle (deg)",
             title=f"(a) arm joints, {next(iter(runs))}")
    ax_a.legend(fontsize=7, ncol=2)
    for label, traj in runs.items():
        att = np.linalg.norm(traj.signals[ffc.ATTITUDE], axis=1)
        err = np.linalg.norm(traj.signals[ffc.TIP_ERROR], axis=1)
        h = np.array([ff.momentum(robot.state(q, v)) for q, v in
                      zip(traj.q[::10], traj.v[::10], strict=True)])
        ax_b.semilogy(traj.t, np.maximum(att, 1e-16), label=label)
        ax_c.semilogy(traj.t, np.maximum(1e3 * err, 1e-16), label=label)
        ax_d.semilogy(traj.t[::10], np.maximum(np.abs(h - h[0]).max(axis=1), 1e-18),
                      label=label)
    ax_b.set(xlabel="time (s)", ylabel="base attitude change (rad)",
             title="(b) base attitude |log(R0^T R_b)|")
    ax_c.set(xlabel="time (s)", ylabel="end-tip error (mm)", title="(c) end-tip error")
    ax_d.set(xlabel="time (s)", ylabel="momentum change (N s, N m s)",
             title="(d) system momentum change (largest component)")
    for ax in (ax_b, ax_c, ax_d):
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def run_free_floating_scenario(scenario, out, name: str) -> int:
    """``flexctrl run`` of a free-floating scenario: the run and its baseline saved as
    ``OUT/<name>.npz`` (and ``<name>_<baseline>.npz``), a figure ``OUT/<name>.png``, the
    figures printed. Exit status 1 if the scenario's run did not complete."""
    import time

    from ..views.figures import save
    from .runfile import run_with_references, scenario_robot

    start = time.perf_counter()
    robot = scenario_robot(scenario)
    runs = run_with_references(scenario, robot)
    wall = time.perf_counter() - start
    labels = list(runs)
    runs[labels[0]].save(out / f"{name}.npz")
    runs[labels[1]].save(out / f"{name}_{labels[1]}.npz")
    save(free_floating_figure(robot, runs, f"{labels[0]} on {robot.name}"), out / f"{name}.png")
    displacement = runs[labels[0]].metadata["controller"].get("displacement", (1.0, 0, 0))
    print(f"{name}: {len(runs)} runs of {runs[labels[0]].t[-1]:.2f} s, {wall:.1f} s")
    for label, traj in runs.items():
        s = summarize(robot, traj, label, displacement)
        print(f"  {label}: {s.status}{' (' + traj.message + ')' if traj.message else ''}; "
              f"base attitude change {s.attitude_change:.3g} rad, final end-tip error "
              f"{s.tip_error_final:.3g} m, max joint speed {s.max_joint_speed:.3g} rad/s, "
              f"momentum drift {s.momentum_drift:.2g} (relative)")
    print(f"  wrote {out / (name + '.npz')}, {out / (name + '.png')}")
    return 0 if runs[labels[0]].completed else 1


def report() -> str:
    """The satellite's figures as text."""
    robot = ff.satellite_panda()
    lines = ["Panda on a 500 kg satellite (diag(400, 400, 300) kg m^2), no gravity, "
             "RK4 on SE(3) at 1 ms, control period 1 ms",
             "reactionless study: hand +0.3 m along world z in 5 s (quintic), then 1 s held"]
    for name, (s, _) in reactionless_study(robot).items():
        lines.append(f"  {name:<22s} {s.status:<9s} base attitude change "
                     f"{s.attitude_change:.3g} rad, final hand error {s.tip_error_final:.3g} m, "
                     f"max joint speed {s.max_joint_speed:.3g} rad/s, momentum drift "
                     f"{s.momentum_drift:.2g} (relative)")
    lines.append("singularity study: hand along world -x through joint 1's axis "
                 "(joints 1, 2, 4 active), 5 s")
    runs = singularity_study(robot)
    for name, (s, _) in runs.items():
        stop = f", stopped at t = {s.stop_time:.4g} s" if s.stop_time is not None else ""
        lines.append(f"  {name:<6s} {s.status:<9s}{stop}: max joint speed "
                     f"{s.max_joint_speed:.4g} rad/s, path deviation {s.path_deviation:.3g} m, "
                     f"final hand error {s.tip_error_final:.3g} m, momentum drift "
                     f"{s.momentum_drift:.2g}")
    points = singular_points(robot, runs["sc"][1])
    star, fixed = (np.round(points[key], 4).tolist() for key in ("generalized", "fixed_base"))
    lines.append(f"  det J* changes sign at hand x = {star} m; the fixed-base det J_e at "
                 f"x = {fixed} m")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(report())
