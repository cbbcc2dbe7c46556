"""Numbers that summarize a run: the metrics of the Sec. 5.1 comparison."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..sim.signals import DET_A, DET_B, END_TIP, END_TIP_ERROR, ORIENTATION_ERROR
from ..sim.trajectory import Trajectory
from .comparison import VSComparison, compare_runs, push_samples, settling_time
from .singularity import det_A, det_A_grid, det_A_many  # noqa: F401 (re-exported)


@dataclass(frozen=True)
class VSMetrics:
    """How a vibration-suppression run went.

    Base quantities are deviations from the run's first sample (the spring's rest in
    the paper's runs, the static equilibrium under gravity otherwise).

    Attributes:
        name: controller (or run) name.
        bounded: the run reached its end within its bounds.
        stop_time: when a diverged run was stopped, s (None if bounded).
        peak_deflection: largest :math:`|\\Delta x_b|` of the first base coordinate
            (the paper's x) from the push on, m (rad for a rotation).
        settling_time: time from the push until that coordinate stays for good within
            ``band`` times its peak, s; None if it never does within the run.
        rms_error: RMS end-tip position error per task direction from the push to
            the end of the run, m.
        peak_torque: largest :math:`|\\tau_i|` over the run, N m.
        base_axes: names of the base coordinates.
        peak_deviations: ``peak_deflection`` for every base coordinate (k,), m or rad.
        settling_times: ``settling_time`` for every base coordinate (None: not settled).
        rms_orientation_error: RMS end-tip orientation error per axis, rad (empty
            without an orientation task).
        comparison: the run beside its reference (doing nothing: the same task without
            VS, or the arm held rigid), per axis (:func:`~flexctrl.analysis.compare_runs`),
            when :func:`vs_metrics` was given one.
    """

    name: str
    bounded: bool
    stop_time: float | None
    peak_deflection: float
    settling_time: float | None
    rms_error: tuple[float, ...]
    peak_torque: float
    base_axes: tuple[str, ...] = ()
    peak_deviations: tuple[float, ...] = ()
    settling_times: tuple[float | None, ...] = ()
    rms_orientation_error: tuple[float, ...] = ()
    comparison: VSComparison | None = None


def rms_deviation(traj: Trajectory, start: float, end: float) -> np.ndarray:
    """RMS base deviation from the run's first sample over [start, end] s, per base
    coordinate (k,), m or rad: the "late" residual vibration of a run."""
    window = (traj.t >= start) & (traj.t <= end)
    if not window.any():
        raise InputError(f"no sample of the run lies in [{start}, {end}] s")
    deviation = traj.base_deflection[window] - traj.base_deflection[0]
    return np.sqrt(np.mean(deviation**2, axis=0))


def push_start_of(traj: Trajectory) -> float:
    """The first sample time at which the external force acts (the run's start if it
    never does), s."""
    pushed = push_samples(traj)
    return pushed[0] if pushed is not None else float(traj.t[0])


def vs_metrics(traj: Trajectory, name: str, push_start: float | None = None,
               band: float = 0.02, reference: Trajectory | None = None,
               stiffness: np.ndarray | None = None) -> VSMetrics:
    """The Sec. 5.1 metrics of ``traj`` (needs the logged ``end_tip_error``, and reads
    ``orientation_error`` where logged: :data:`flexctrl.signals.READERS`), for any
    number of base coordinates and task directions.

    Args:
        traj: a run of a :class:`~flexctrl.controllers.VSController`.
        name: label for tables.
        push_start: time the base disturbance begins, s (by default the first sample
            with a non-zero external force: 1 s in the paper's runs).
        band: settling band as a fraction of the peak deflection (2 %: 5 % sits on
            the first undershoot of the well-damped PFVS response and jumps).
        reference: the same robot, start and push without VS
            (:class:`~flexctrl.RigidArm`, :func:`~flexctrl.reference_for`): the result's
            ``comparison`` then holds both, per axis.
        stiffness: base stiffness per axis (k,), N/m or N m/rad, for the comparison's
            spring energies (``np.diag(robot.K_b)``; None weighs every axis by 1).
    """
    t = traj.t
    start = push_start_of(traj) if push_start is None else push_start
    deviation = traj.base_deflection - traj.base_deflection[0]
    after = t >= start
    peaks = tuple(float(np.abs(deviation[after, j]).max()) if after.any() else math.nan
                  for j in range(deviation.shape[1]))
    settles = tuple(settling_time(t, deviation[:, j], start, band) if traj.completed else None
                    for j in range(deviation.shape[1]))
    err = traj.signals[END_TIP_ERROR][after]
    rms = tuple(float(np.sqrt(np.mean(err[:, j] ** 2))) for j in range(err.shape[1]))
    orient = traj.signals.get(ORIENTATION_ERROR)
    rms_o = (() if orient is None else tuple(
        float(np.sqrt(np.mean(orient[after, j] ** 2))) for j in range(orient.shape[1])))
    axes = tuple(traj.metadata.get("base_joints") or [f"base {j}" for j in range(traj.k)])
    return VSMetrics(name=name, bounded=traj.completed, stop_time=traj.stop_time,
                     peak_deflection=peaks[0], settling_time=settles[0], rms_error=rms,
                     peak_torque=float(np.abs(traj.tau).max()), base_axes=axes,
                     peak_deviations=peaks, settling_times=settles,
                     rms_orientation_error=rms_o,
                     comparison=None if reference is None else compare_runs(
                         traj, reference, name=name, stiffness=stiffness, band=band))


def metrics_table(rows: Sequence[VSMetrics]) -> str:
    """A Markdown table of metrics, as the README keeps it."""
    lines = ["| controller | bounded | peak base deflection [mm] | settling time (2 %) [s] "
             "| RMS end-tip error x [mm] | RMS end-tip error y [mm] | peak abs(tau) [N m] |",
             "|---|---|---|---|---|---|---|"]
    for m in rows:
        bounded = "yes" if m.bounded else f"no (stopped at {m.stop_time:.2f} s)"
        settle = f"{m.settling_time:.2f}" if m.settling_time is not None else "not settled"
        ex, ey = (1e3 * e for e in m.rms_error[:2])
        lines.append(f"| {m.name} | {bounded} | {1e3 * m.peak_deflection:.2f} | {settle} "
                     f"| {ex:.3g} | {ey:.3g} | {m.peak_torque:.3g} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class GrossMotionMetrics:
    """How a run of the gross path-following VS strategy went (Sec. 5.2).

    Attributes:
        name: label.
        bounded: the run stayed within its bounds.
        switch_time: start of Phase II, s (None: never).
        goal_outside_initial_area: the goal is not in the initial RLM area.
        goal_inside_area_at_switch: the goal is in the RLM area at the switch.
        max_abs_det_A_phase1: largest ``|det A|`` during Phase I, kg m^3.
        min_det_B_phase1: smallest det B during Phase I, kg m^2.
        overshoot: how far the end-tip went past the goal along x in Phase I, m
            (positive: past it).
        final_error: end-tip distance from the goal at the end, m.
        time_to_goal: first time after which the end-tip stays within 1 mm of the
            goal, s (None: never).
        peak_deflection_phase2: largest ``|dx_b|`` in Phase II, m.
        peak_deflection: largest ``|dx_b|`` of the run, m.
    """

    name: str
    bounded: bool
    switch_time: float | None
    goal_outside_initial_area: bool
    goal_inside_area_at_switch: bool | None
    max_abs_det_A_phase1: float
    min_det_B_phase1: float
    overshoot: float
    final_error: float
    time_to_goal: float | None
    peak_deflection_phase2: float | None
    peak_deflection: float


def gross_motion_metrics(traj: Trajectory, name: str, goal: np.ndarray, area_initial,
                         area_switch=None, switch_time: float | None = None,
                         tolerance: float = 1e-3) -> GrossMotionMetrics:
    """The Sec. 5.2 metrics of a gross-motion run (see :class:`GrossMotionMetrics`;
    needs the signals ``end_tip``, ``det_A`` and ``det_B``)."""
    t = traj.t
    tip = traj.signals[END_TIP]
    phase1 = t < switch_time if switch_time is not None else np.ones(t.size, dtype=bool)
    start_x = tip[0, 0]
    direction = np.sign(goal[0] - start_x) or 1.0
    overshoot = float(np.max(direction * (tip[phase1, 0] - goal[0])))
    err = np.linalg.norm(tip - goal[: tip.shape[1]], axis=1)
    outside = np.flatnonzero(err > tolerance)
    if outside.size == 0:
        reached = float(t[0])
    elif outside[-1] + 1 < t.size and traj.completed:
        reached = float(t[outside[-1] + 1])
    else:
        reached = None
    dx = np.abs(traj.base_deflection[:, 0])
    return GrossMotionMetrics(
        name=name, bounded=traj.completed, switch_time=switch_time,
        goal_outside_initial_area=not area_initial.contains(goal),
        goal_inside_area_at_switch=(area_switch.contains(goal) if area_switch is not None
                                    else None),
        max_abs_det_A_phase1=float(np.nanmax(np.abs(traj.signals[DET_A][phase1]))),
        min_det_B_phase1=float(np.nanmin(traj.signals[DET_B][phase1])),
        overshoot=overshoot, final_error=float(err[-1]), time_to_goal=reached,
        peak_deflection_phase2=(float(dx[~phase1].max()) if (~phase1).any() else None),
        peak_deflection=float(dx.max()))


def gross_motion_table(rows: Sequence[GrossMotionMetrics]) -> str:
    """A Markdown table of Sec. 5.2 metrics."""
    def yes(v):
        return "-" if v is None else ("yes" if v else "no")

    def num(v, scale=1.0, fmt=".3g"):
        return "-" if v is None else format(scale * v, fmt)

    lines = ["| run | bounded | Phase II from [s] | goal outside initial area | goal inside area "
             "at switch | max abs(det A) Phase I [kg m^3] | min det B Phase I [kg m^2] "
             "| overshoot past goal in x [mm] | final error [mm] | time to goal (1 mm) [s] "
             "| peak dx_b Phase II [mm] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in rows:
        lines.append(
            f"| {m.name} | {yes(m.bounded)} | {num(m.switch_time, fmt='.3f')} "
            f"| {yes(m.goal_outside_initial_area)} | {yes(m.goal_inside_area_at_switch)} "
            f"| {m.max_abs_det_A_phase1:.2e} | {m.min_det_B_phase1:.2e} "
            f"| {num(m.overshoot, 1e3, '.1f')} | {num(m.final_error, 1e3, '.2g')} "
            f"| {num(m.time_to_goal, fmt='.2f')} | {num(m.peak_deflection_phase2, 1e3, '.2g')} |")
    return "\n".join(lines)
