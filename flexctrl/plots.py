"""Figures drawn from saved trajectories (never from controller internals)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .sim.trajectory import Trajectory

#: Colours of the three joints and of x / y, kept the same across figures.
JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                 "tab:brown", "tab:pink")


def letter(ax, text: str) -> None:
    """Put a panel letter such as ``(a)`` in the top-left corner of ``ax``."""
    ax.text(-0.12, 1.04, text, transform=ax.transAxes, fontsize=12, fontweight="bold",
            va="bottom", ha="left")


def mark_stop(ax, traj: Trajectory) -> None:
    """Mark where a diverged run was stopped."""
    if traj.stop_time is not None:
        ax.axvline(traj.stop_time, color="k", ls=":", lw=1.0)


def plot_joint_angles(ax, traj: Trajectory) -> None:
    """Arm joint angles in degrees against time."""
    q = np.rad2deg(traj.arm_q())
    for j in range(q.shape[1]):
        ax.plot(traj.t, q[:, j], color=JOINT_COLOURS[j % len(JOINT_COLOURS)], label=f"$q_{j+1}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [deg]")
    ax.legend(loc="best", fontsize=8)
    mark_stop(ax, traj)


def plot_base(ax, traj: Trajectory) -> None:
    """External force on the base (left axis) and base deflection (right axis)."""
    f = traj.f_ext[:, 0]
    ax.step(traj.t, f, where="post", color="tab:gray", label="$f_{ext}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("base disturbance $f_{ext}$ [N]")
    ax2 = ax.twinx()
    ax2.plot(traj.t, 1e3 * traj.base_deflection[:, 0], color="tab:red",
             label=r"$\Delta x_b$")
    ax2.set_ylabel(r"base deflection $\Delta x_b$ [mm]")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    mark_stop(ax, traj)


def response_figure(traj: Trajectory, title: str | None = None) -> Figure:
    """Base disturbance and deflection (a) and joint angles (b) of a run."""
    fig, (ax_a, ax_b) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True,
                                     constrained_layout=True)
    plot_base(ax_a, traj)
    letter(ax_a, "(a)")
    plot_joint_angles(ax_b, traj)
    letter(ax_b, "(b)")
    if title:
        fig.suptitle(title)
    if not traj.completed:
        fig.text(0.5, 0.005, f"diverged: {traj.message}", ha="center", fontsize=8, color="k")
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Write ``fig`` as a PNG and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
