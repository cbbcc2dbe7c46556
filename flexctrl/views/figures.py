"""Figures drawn from saved trajectories (never from controller internals)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..sim.signals import (
    BETA,
    DET_A,
    DET_B,
    END_TIP_ERROR,
    LEVEL_INDEX,
    LEVEL_SCALE,
    ORIENTATION_ERROR,
)
from ..sim.trajectory import Trajectory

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


BASE_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:olive", "tab:cyan")


def _base_labels(traj: Trajectory) -> tuple[list[str], list[str]]:
    """Short names and units (m or rad) of the base coordinates."""
    names = traj.metadata.get("base_joints") or [f"b{j}" for j in range(traj.k)]
    units = traj.metadata.get("base_units") or ["m"] * traj.k
    return [n.removeprefix("flex_").removeprefix("base_") for n in names], units


def plot_base(ax, traj: Trajectory, references: Sequence[Trajectory] = ()) -> None:
    """External force on the base (left axis) and base deflection (right axis): for a
    one-axis base as in the paper, for several axes each coordinate's deviation from
    the start (translations in mm, rotations in mrad, dashed). Each run of
    ``references`` (the same push without VS) is drawn per axis in the same colours,
    thin and faint, dotted for the first and dash-dotted for the second."""
    ax.set_xlabel("time [s]")
    if traj.k == 1:
        ax.step(traj.t, traj.f_ext[:, 0], where="post", color="tab:gray", label="$f_{ext}$")
        ax.set_ylabel("base disturbance $f_{ext}$ [N]")
    else:
        ax.step(traj.t, np.linalg.norm(traj.f_ext, axis=1), where="post", color="tab:gray",
                label=r"$\|F_{ext}\|$")
        ax.set_ylabel(r"base disturbance $\|F_{ext}\|$ [N, N m]")
    ax2 = ax.twinx()
    if traj.k == 1 and traj.base_deflection[0, 0] == 0.0:
        ax2.plot(traj.t, 1e3 * traj.base_deflection[:, 0], color="tab:red",
                 label=r"$\Delta x_b$")
        ax2.set_ylabel(r"base deflection $\Delta x_b$ [mm]")
    else:
        names, units = _base_labels(traj)
        deviation = traj.base_deflection - traj.base_deflection[0]
        for j in range(traj.k):
            rot = units[j] == "rad"
            ax2.plot(traj.t, 1e3 * deviation[:, j], color=BASE_COLOURS[j % 6],
                     ls="--" if rot else "-", lw=1.0,
                     label=f"{names[j]} [{'mrad' if rot else 'mm'}]")
        ax2.set_ylabel("base deviation from the start [mm, mrad]")
    for i, ref in enumerate(references):
        names = _base_labels(ref)[0]
        deviation = ref.base_deflection - ref.base_deflection[0]
        style = (":", "-.")[i % 2]
        label = (ref.metadata.get("controller") or {}).get("name", "reference") \
            if isinstance(ref.metadata.get("controller"), dict) else "reference"
        for j in range(ref.k):
            ax2.plot(ref.t, 1e3 * deviation[:, j], color=BASE_COLOURS[j % 6], ls=style,
                     lw=0.8, alpha=0.6, label="_nolegend_")
        ax2.plot([], [], color="tab:gray", ls=style, lw=0.8,
                 label=f"{label} ({', '.join(names)})")
    align_zeros(ax, ax2)
    if traj.k > 1:  # a norm is never negative: the axis reaches below 0 only to align zeros
        top = ax.get_ylim()[1]
        ax.set_yticks([v for v in ax.get_yticks() if 0.0 <= v <= top])
    lines = [ln for ln in ax.get_lines() + ax2.get_lines()
             if not ln.get_label().startswith("_")]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8,
              ncol=1 if traj.k == 1 else 2)
    mark_stop(ax, traj)


def align_zeros(ax, ax2) -> None:
    """Put the zero of two y-axes sharing a panel at the same height (each axis only
    grows: no data is cut)."""
    ranges = []
    for a in (ax, ax2):
        lo, hi = a.get_ylim()
        ranges.append((min(lo, 0.0), max(hi, 0.0)))
    shares = [-lo / (hi - lo) if hi > lo else 0.0 for lo, hi in ranges]
    f = max(shares)  # the larger share below zero wins; the other axis extends down
    if not 0.0 < f < 1.0:
        return
    for a, (lo, hi), share in zip((ax, ax2), ranges, shares, strict=True):
        if share < f:
            lo = -f * hi / (1.0 - f)
        a.set_ylim(lo, hi)


def plot_end_tip_errors(ax, traj: Trajectory) -> None:
    """End-tip position errors :math:`x_e^{des} - x_e` per direction, in mm (and the
    orientation error in mrad, dashed, for a 6-D hand task)."""
    err = traj.signals[END_TIP_ERROR]
    names = "xyz" if err.shape[1] == 3 else "xy"
    for j in range(err.shape[1]):
        ax.plot(traj.t, 1e3 * err[:, j], color=("tab:blue", "tab:orange", "tab:green")[j % 3],
                label=f"ET error {names[j] if j < len(names) else j} [mm]")
    orient = traj.signals.get(ORIENTATION_ERROR)
    unit = "mm"
    if orient is not None:
        unit = "mm, mrad"
        for j in range(orient.shape[1]):
            ax.plot(traj.t, 1e3 * orient[:, j], color=("tab:blue", "tab:orange", "tab:green")[j],
                    ls="--", lw=1.0, label=f"orientation error r{'xyz'[j]} [mrad]")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"end-tip error [{unit}]")
    ax.legend(loc="best", fontsize=8)
    mark_stop(ax, traj)


def plot_levels(ax_top, ax_bottom, traj: Trajectory) -> None:
    """For a hierarchical stack: the scale-free singularity index of each level below
    the first on top (a level with more rows than joints left has none), and below,
    the fraction of each level's residual that its correction removed."""
    index, scale = traj.signals[LEVEL_INDEX], traj.signals[LEVEL_SCALE]
    drawn = 0
    for j in range(1, index.shape[1]):
        if np.nanmax(index[:, j]) > 0.0:
            ax_top.semilogy(traj.t, np.maximum(index[:, j], 1e-12), color=JOINT_COLOURS[j],
                            label=rf"$\mu_{j + 1}$ (level {j + 1})")
            drawn += 1
    if not drawn:
        ax_top.text(0.5, 0.5, "no level below the first has an index:\nmore rows than "
                    "joints left (least squares)", ha="center", va="center",
                    transform=ax_top.transAxes, fontsize=9)
    else:
        ax_top.legend(loc="lower right", fontsize=8)
    ax_top.set_ylabel(r"singularity index $\mu$ [-]")
    for j in range(1, scale.shape[1]):
        ax_bottom.plot(traj.t, scale[:, j], color=JOINT_COLOURS[j], lw=0.9,
                       label=f"level {j + 1}")
    ax_bottom.set_ylabel("fraction met [-]")
    ax_bottom.set_ylim(-0.05, 1.05)
    ax_bottom.legend(loc="lower right", fontsize=8)
    ax_bottom.set_xlabel("time [s]")
    for ax in (ax_top, ax_bottom):
        mark_stop(ax, traj)


def plot_determinants(ax_top, ax_bottom, traj: Trajectory) -> None:
    """det A on top; beta (PIVS, RLVS) or det B (PFVS) below; a hierarchical stack's
    singularity indices and applied fractions instead where it has them
    (:func:`plot_levels`)."""
    if LEVEL_INDEX in traj.signals:
        plot_levels(ax_top, ax_bottom, traj)
        return
    ax_top.plot(traj.t, traj.signals[DET_A], color="tab:purple", label=r"$\det A$")
    ax_top.axhline(0.0, color="k", lw=0.5)
    ax_top.set_ylabel(r"$\det A$ [kg m$^3$]")
    ax_top.legend(loc="best", fontsize=8)
    ax_top.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    if DET_B in traj.signals:
        ax_bottom.plot(traj.t, traj.signals[DET_B], color="tab:green",
                       label=r"$\det B = \sqrt{\det(B B^T)}$")
        ax_bottom.set_ylabel(r"$\det B$ [kg m$^2$]")
        ax_bottom.set_ylim(bottom=0.0)
    else:
        ax_bottom.plot(traj.t, traj.signals[BETA], color="tab:red", lw=0.8, label=r"$\beta$")
        ax_bottom.set_ylabel(r"$\beta$ [1/(kg m$^3$)]")
    ax_bottom.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax_bottom.legend(loc="best", fontsize=8)
    ax_bottom.set_xlabel("time [s]")
    for ax in (ax_top, ax_bottom):
        mark_stop(ax, traj)


def vs_figure(traj: Trajectory, title: str,
              references: Sequence[Trajectory] = ()) -> Figure:
    """A Sec. 5.1 figure (Figs. 4-6): (a) joint angles, (b) det A and beta or det B
    (a hierarchical stack's singularity indices and applied fractions), (c) base
    disturbance and deflection (every base coordinate), (d) end-tip errors.

    Reads the signals ``end_tip_error`` and either ``level_index`` and ``level_scale``
    or ``det_A`` with ``det_B`` or ``beta`` (``orientation_error`` where logged;
    :data:`flexctrl.signals.READERS`); a run without samples (its controller failed at
    the start) gives a figure that says so. ``references``: runs of the same push
    without VS (:class:`~flexctrl.RigidArm`, :func:`~flexctrl.reference_for`), drawn
    faint in (c) beside the VS run."""
    if len(traj) == 0:
        return _empty_figure(traj, title)
    fig = plt.figure(figsize=(11.0, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2)
    ax_a = fig.add_subplot(grid[0, 0])
    sub = grid[0, 1].subgridspec(2, 1, hspace=0.05)
    ax_b1 = fig.add_subplot(sub[0])
    ax_b2 = fig.add_subplot(sub[1], sharex=ax_b1)
    ax_b1.tick_params(labelbottom=False)
    ax_c = fig.add_subplot(grid[1, 0])
    ax_d = fig.add_subplot(grid[1, 1])
    panels: tuple[tuple[Callable[..., None], tuple, dict], ...] = (
        (plot_joint_angles, (ax_a,), {}), (plot_determinants, (ax_b1, ax_b2), {}),
              (plot_base, (ax_c,), {"references": references}),
              (plot_end_tip_errors, (ax_d,), {}))
    for draw, axes, options in panels:
        try:
            draw(*axes, traj, **options)
        except KeyError as exc:  # a run that failed before its controller logged anything
            _not_logged(axes, traj, exc.args[0] if exc.args else "a signal")
    for ax, name in ((ax_a, "(a)"), (ax_b1, "(b)"), (ax_c, "(c)"), (ax_d, "(d)")):
        letter(ax, name)
    full_time_axis(fig, traj)
    fig.suptitle(title if traj.completed else f"{title}\nstopped: {traj.message}")
    return fig


def _empty_figure(traj: Trajectory, title: str) -> Figure:
    """A figure for a run that has no samples, saying why."""
    fig = plt.figure(figsize=(11.0, 3.0), constrained_layout=True)
    fig.text(0.5, 0.5, f"the run has no samples: {traj.status}"
             f"{' (' + traj.message + ')' if traj.message else ''}", ha="center", va="center",
             wrap=True, fontsize=10)
    fig.suptitle(title)
    return fig


def _not_logged(axes, traj: Trajectory, signal: str) -> None:
    """Panels whose signal the run never logged: cleared, with a note saying so."""
    for ax in axes:
        ax.cla()
    why = f"stopped at t = {traj.t[-1]:g} s" if len(traj) else "has no samples"
    axes[0].text(0.5, 0.5, f"{signal} was not logged: the run {why}", ha="center",
                 va="center", transform=axes[0].transAxes, fontsize=9, wrap=True)


def full_time_axis(fig: Figure, traj: Trajectory) -> None:
    """The planned run's time axis; for a run stopped early, up to a little after
    the stop (at least 2 s), so that what led to it stays readable."""
    start = traj.metadata.get("t0", traj.t[0])
    end = start + traj.metadata.get("duration", traj.t[-1] - start)
    if traj.stop_time is not None:
        end = min(end, max(start + 2.0, start + 1.2 * (traj.stop_time - start)))
    for ax in fig.axes:
        ax.set_xlim(start, end)


def response_figure(traj: Trajectory, title: str | None = None) -> Figure:
    """Base disturbance and deflection (a) and joint angles (b) of a run."""
    if len(traj) == 0:
        return _empty_figure(traj, title or "")
    fig, (ax_a, ax_b) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True,
                                     constrained_layout=True)
    plot_base(ax_a, traj)
    ax_a.set_xlabel("")
    letter(ax_a, "(a)")
    plot_joint_angles(ax_b, traj)
    letter(ax_b, "(b)")
    full_time_axis(fig, traj)
    if title or not traj.completed:
        fig.suptitle((title or "") + ("" if traj.completed else f"\nstopped: {traj.message}"))
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Write ``fig`` to ``path`` and close it; returns ``path``.

    The format is the suffix's (``.png``, ``.pdf``, ``.svg``, ...; PNG when there is
    none), at ``dpi`` dots per inch. The figure is drawn into a temporary file in the
    same folder and renamed into place, so a save that fails leaves an existing file as
    it was.
    """
    from .._atomic import atomic_path
    from ..errors import InputError

    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    try:
        supported = fig.canvas.get_supported_filetypes()
        if fmt not in supported:
            raise InputError(f"cannot save a figure as {str(path)!r}: format {fmt!r} is not "
                             f"one of {sorted(supported)}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=fmt)
    finally:
        plt.close(fig)
    return path


def __getattr__(name: str):
    from .._compat import moved_name

    return moved_name(__name__, name)
