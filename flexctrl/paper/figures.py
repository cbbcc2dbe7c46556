"""The paper's own figures: the beta_max and push maps of Sec. 5.1 and the gross-motion
figure of Sec. 5.2 (Fig. 7), drawn from saved trajectories and metrics with the
library's panels (:mod:`flexctrl.views.figures`)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..sim.signals import ARM_COM, DET_A, DET_B, END_TIP, F_M_DES, PHASE
from ..sim.trajectory import Trajectory
from ..views.figures import letter, mark_stop, plot_base, plot_joint_angles, save, vs_figure

__all__ = ["beta_max_map_figure", "draw_arm", "gross_motion_figure", "outcome_grid",
           "push_map_figure", "save", "vs_figure"]


_OUTCOME_COLOURS = {"settled": "#4daf4a", "bounded": "#ffbf00", "diverged": "#e41a1c"}


def _outcome(m) -> str:
    if not m.bounded:
        return "diverged"
    return "settled" if m.settling_time is not None else "bounded"


def outcome_grid(ax, column_labels: Sequence[str], results: dict) -> None:
    """One row per controller, one cell per run: green settled (2 % settling time
    after the push written in), amber bounded but not settled, red diverged (stop
    time written in)."""
    names = list(results)
    for i, name in enumerate(names):
        for j, m in enumerate(results[name]):
            outcome = _outcome(m)
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1.0, 1.0,
                                       facecolor=_OUTCOME_COLOURS[outcome], edgecolor="w"))
            text = {"settled": f"{m.settling_time:.2f} s" if m.settling_time is not None else "",
                    "bounded": "no settle",
                    "diverged": f"x {m.stop_time:.2f} s" if m.stop_time else "x"}[outcome]
            ax.text(j, i, text, ha="center", va="center", fontsize=7)
    ax.set_xlim(-0.5, len(column_labels) - 0.5)
    ax.set_ylim(len(names) - 0.5, -0.5)  # first controller on top
    ax.set_xticks(range(len(column_labels)), column_labels,
                  rotation=45 if max(len(c) for c in column_labels) > 4 else 0)
    ax.set_yticks(range(len(names)), names)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, label=k)
               for k, c in _OUTCOME_COLOURS.items()]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))


def beta_max_map_figure(values, results: dict, duration: float) -> Figure:
    """Outcome of the Sec. 5.1 run against beta_max: (a) per run, settled / bounded /
    diverged; (b) how long each run stayed within its bounds."""
    fig, (ax_a, ax_b) = plt.subplots(2, 1, figsize=(11.0, 6.5), constrained_layout=True,
                                     gridspec_kw={"height_ratios": [1.0, 1.4]})
    outcome_grid(ax_a, [f"{b:.2g}".replace("e+0", "e") for b in values], results)
    ax_a.set_xlabel(r"$\beta_{max}$ [1/(kg m$^3$)]")
    paper = int(np.argmin(np.abs(np.log10(values) - 4.0)))
    ax_a.get_xticklabels()[paper].set_fontweight("bold")
    for name, rows in results.items():
        lasted = [duration if m.bounded else m.stop_time for m in rows]
        ax_b.plot(values, lasted, marker="o", label=name)
    ax_b.set_xscale("log")
    ax_b.axvline(1e4, color="k", ls="--", lw=0.8)
    ax_b.text(1e4, 0.2, " paper's 1e4", fontsize=8)
    ax_b.set_ylim(0.0, duration * 1.05)
    ax_b.set_xlabel(r"$\beta_{max}$ [1/(kg m$^3$)]")
    ax_b.set_ylabel("time within bounds [s]")
    ax_b.grid(True, which="both", alpha=0.3)
    ax_b.legend(fontsize=8)
    letter(ax_a, "(a)")
    letter(ax_b, "(b)")
    fig.suptitle(r"Sec. 5.1 run against the clamp $\beta_{max}$ "
                 f"(3 N push along +x at t = 1 s, {duration:g} s runs)")
    return fig


def push_map_figure(pushes, results: dict, duration: float) -> Figure:
    """Outcome of each controller against the push's magnitude and sign."""
    fig, ax = plt.subplots(figsize=(2.0 + 0.8 * len(pushes), 1.4 + 0.8 * len(results)),
                           constrained_layout=True)
    outcome_grid(ax, [f"{p:+g}" for p in pushes], results)
    ax.set_xlabel("push on the base [N], for 50 ms at t = 1 s (sign: direction along x)")
    ax.set_title(f"Sec. 5.1 run against the push ({duration:g} s runs, paper gains, "
                 r"$\beta_{max}$ = 1e4)", fontsize=10)
    return fig


def _phase_marks(ax, traj: Trajectory) -> None:
    """Shade Phase II."""
    phase = traj.signals.get(PHASE)
    if phase is None:
        return
    second = np.flatnonzero(phase >= 1)
    if second.size:
        ax.axvspan(traj.t[second[0]], traj.t[-1], color="0.93", zorder=0, lw=0)
        ax.axvline(traj.t[second[0]], color="0.5", lw=0.8, ls="--")


def gross_motion_figure(traj: Trajectory, title: str, goal, area_initial,
                        area_switch=None) -> Figure:
    """Fig. 7: (a) the RLM area at the initial configuration (and at the switch) with
    the initial (o) and goal (*) end-tip positions; (b) end-tip and arm centre-of-mass
    paths; (c) joint angles; (d) det A and det B; (e) desired imposed force and end-tip
    x (relative to its initial value) with the goal line; (f) base disturbance and
    deflection. Phase II is shaded. Reads the signals ``end_tip``, ``arm_com``,
    ``det_A``, ``det_B``, ``f_m_des`` and ``phase`` (where logged)."""
    fig = plt.figure(figsize=(12.0, 11.0), constrained_layout=True)
    grid = fig.add_gridspec(3, 2)
    ax = {key: fig.add_subplot(grid[i // 2, i % 2]) for i, key in enumerate("abcdef")}
    tip = traj.signals[END_TIP]
    x0 = tip[0]

    a = ax["a"]
    a.scatter(area_initial.end_tip[:, 0], area_initial.end_tip[:, 1], s=2, color="tab:blue",
              label=f"RLM area at start (X = {area_initial.moment:.4f} kg m)")
    if area_switch is not None:
        a.scatter(area_switch.end_tip[:, 0], area_switch.end_tip[:, 1], s=2, color="tab:orange",
                  alpha=0.7, label=f"RLM area at the switch (X = {area_switch.moment:.4f} kg m)")
    a.plot(x0[0], x0[1], "o", ms=9, mfc="w", mec="k", label="initial end-tip")
    a.plot(goal[0], goal[1], "*", ms=13, color="tab:red", mec="k", label="goal")
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.set_aspect("equal", adjustable="datalim")
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))

    b = ax["b"]
    com = traj.signals[ARM_COM]
    b.plot(tip[:, 0], tip[:, 1], color="tab:red", label="end-tip")
    b.plot(com[:, 0], com[:, 1], color="tab:green", ls="--", label="arm centre of mass")
    for path in (tip, com):
        b.plot(path[0, 0], path[0, 1], "o", ms=8, mfc="w", mec="k")
        b.plot(path[-1, 0], path[-1, 1], "*", ms=11, color="k")
    b.plot(goal[0], goal[1], "*", ms=13, color="tab:red", mec="k", label="goal")
    b.set_xlabel("x [m]")
    b.set_ylabel("y [m]")
    b.set_aspect("equal", adjustable="datalim")
    b.legend(fontsize=7, loc="best")

    plot_joint_angles(ax["c"], traj)

    d = ax["d"]
    d.plot(traj.t, traj.signals[DET_A], color="tab:purple", label=r"$\det A$ [kg m$^3$]")
    d.set_ylabel(r"$\det A$ [kg m$^3$]")
    d.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    d2 = d.twinx()
    d2.plot(traj.t, traj.signals[DET_B], color="tab:green",
            label=r"$\det B=\sqrt{\det(BB^T)}$ [kg m$^2$] (Phase I)")
    d2.set_ylabel(r"$\det B$ [kg m$^2$]")
    d2.set_ylim(bottom=0.0)
    lines = d.get_lines() + d2.get_lines()
    d.legend(lines, [str(ln.get_label()) for ln in lines], fontsize=7, loc="lower right")
    d.set_xlabel("time [s]")

    e = ax["e"]
    e.plot(traj.t, traj.signals[F_M_DES], color="tab:blue", label=r"$f_m^{des}$")
    e.set_ylabel(r"desired imposed force $f_m^{des}$ [N]")
    e.set_xlabel("time [s]")
    e2 = e.twinx()
    e2.plot(traj.t, tip[:, 0] - x0[0], color="tab:red", label="end-tip x (from start)")
    e2.axhline(goal[0] - x0[0], color="tab:red", ls="--", lw=1.0, label="goal")
    e2.set_ylabel("end-tip x - initial x [m]")
    lines = e.get_lines() + e2.get_lines()
    e.legend(lines, [str(ln.get_label()) for ln in lines], fontsize=7, loc="lower right")

    plot_base(ax["f"], traj)
    for key in "cdef":
        _phase_marks(ax[key], traj)
        mark_stop(ax[key], traj)
        if traj.stop_time is None:
            ax[key].set_xlim(traj.t[0], traj.t[-1])
    for key in "abcdef":
        letter(ax[key], f"({key})")
    fig.suptitle(title if traj.completed else f"{title}\nstopped: {traj.message}")
    return fig


def draw_arm(ax, robot, q, colour: str = "tab:blue", label: str | None = None,
             show_com: bool = True) -> None:
    """Draw a planar arm at configuration ``q`` in the x-y plane: links from the base
    through every arm joint to the end-tip, and the arm's centre of mass."""
    s = robot.state(q)
    joints = s.joint_positions
    pts = np.vstack([joints[[j - 1 for j in robot.arm_joint_ids], :2], s.end_tip_position[:2]])
    ax.plot(pts[:, 0], pts[:, 1], "-o", color=colour, lw=3, ms=6, label=label)
    ax.plot(*pts[-1], "o", color="tab:red", ms=7)
    base = joints[robot.base_joint_ids[-1] - 1, :2]
    ax.add_patch(plt.Rectangle((base[0] - 0.05, base[1] - 0.05), 0.1, 0.1, color="0.7",
                               zorder=0))
    if show_com:
        com = s.arm_com[:2]
        ax.plot(*com, "x", color="tab:green", ms=9, mew=2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")

