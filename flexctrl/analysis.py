"""Numbers that summarize a run: the metrics of the Sec. 5.1 comparison."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .sim.trajectory import Trajectory


@dataclass(frozen=True)
class VSMetrics:
    """How a vibration-suppression run went.

    Attributes:
        name: controller (or run) name.
        bounded: the run reached its end within its bounds.
        stop_time: when a diverged run was stopped, s (None if bounded).
        peak_deflection: largest :math:`|\\Delta x_b|` from the push on, m.
        settling_time: time from the push until :math:`|\\Delta x_b|` stays for good
            within ``band`` times the peak, s; None if it never does within the run.
        rms_error: RMS end-tip position error per direction (x, y) from the push to
            the end of the run, m.
        peak_torque: largest :math:`|\\tau_i|` over the run, N m.
    """

    name: str
    bounded: bool
    stop_time: float | None
    peak_deflection: float
    settling_time: float | None
    rms_error: tuple[float, ...]
    peak_torque: float


def settling_time(t: np.ndarray, y: np.ndarray, start: float, band: float) -> float | None:
    """Time after ``start`` from which ``|y|`` stays within ``band * max|y|`` (the
    peak taken from ``start`` on) until the end; None if it is outside at the end."""
    after = t >= start
    ya = np.abs(y[after])
    if ya.size == 0:
        return None
    limit = band * ya.max()
    outside = np.flatnonzero(ya > limit)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == ya.size - 1:
        return None
    return float(t[after][last + 1] - start)


def vs_metrics(traj: Trajectory, name: str, push_start: float = 1.0,
               band: float = 0.02) -> VSMetrics:
    """The Sec. 5.1 metrics of ``traj`` (needs the logged ``end_tip_error``).

    Args:
        traj: a run of a :class:`~flexctrl.controllers.VSController`.
        name: label for tables.
        push_start: time the base disturbance begins, s.
        band: settling band as a fraction of the peak deflection (2 %: 5 % sits on
            the first undershoot of the well-damped PFVS response and jumps).
    """
    t = traj.t
    dx = traj.base_deflection[:, 0]
    after = t >= push_start
    peak = float(np.abs(dx[after]).max()) if after.any() else math.nan
    settle = settling_time(t, dx, push_start, band) if traj.completed else None
    err = traj.signals["end_tip_error"][after]
    rms = tuple(float(np.sqrt(np.mean(err[:, j] ** 2))) for j in range(err.shape[1]))
    return VSMetrics(name=name, bounded=traj.completed, stop_time=traj.stop_time,
                     peak_deflection=peak, settling_time=settle, rms_error=rms,
                     peak_torque=float(np.abs(traj.tau).max()))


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
