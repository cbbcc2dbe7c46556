"""A VS run beside doing nothing: per base axis, the late residual vibration, the
spring energy and the settling after the push, for the VS run and a reference run of
the same robot, start and push (:mod:`flexctrl.controllers.reference`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..sim.trajectory import Trajectory

#: The default late window, s after the push's last sample: [1.95, 3.45] s after a push
#: whose last sample is at 0.55 s is the issue's [2.5, 4] s.
LATE_WINDOW = (1.95, 3.45)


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


@dataclass(frozen=True)
class AxisComparison:
    """One base axis of a VS run beside its reference.

    Attributes:
        axis: the base coordinate's name (``"x"``, ``"rz"``, ...).
        late_rms: RMS deviation from the start over the late window, VS run, m or rad.
        late_rms_reference: the same for the reference run.
        late_energy: mean spring energy :math:`\\frac12 K_{jj} \\Delta x_j^2` over the
            late window, VS run, J.
        late_energy_reference: the same for the reference run, J.
        energy_share: this axis's share of the reference's late spring energy (all
            axes sum to 1).
        settling_time: 2 % settling time after the push, VS run, s (None: not settled).
        settling_time_reference: the same for the reference run, s.
    """

    axis: str
    late_rms: float
    late_rms_reference: float
    late_energy: float
    late_energy_reference: float
    energy_share: float
    settling_time: float | None
    settling_time_reference: float | None

    @property
    def improvement(self) -> float:
        """``late_rms_reference / late_rms`` (inf for a VS run at rest)."""
        return self.late_rms_reference / self.late_rms if self.late_rms > 0 else math.inf

    @property
    def worse(self) -> bool:
        """Whether VS left this axis with more late vibration than the reference."""
        return self.late_rms > self.late_rms_reference


@dataclass(frozen=True)
class VSComparison:
    """A VS run beside a reference run (:func:`compare_runs`).

    Attributes:
        name, reference_name: the two runs' names.
        window: the late window, s (absolute times).
        axes: one :class:`AxisComparison` per base coordinate.
        both_completed: whether both runs reached their end.
        reference_growing: whether the reference's late envelope grows (its RMS over the
            window's second half above that of its first half): a reference that
            diverges flatters any ratio against it.
    """

    name: str
    reference_name: str
    window: tuple[float, float]
    axes: tuple[AxisComparison, ...]
    both_completed: bool
    reference_growing: bool

    @property
    def late_energy(self) -> float:
        """Total late spring energy of the VS run, J."""
        return float(sum(a.late_energy for a in self.axes))

    @property
    def late_energy_reference(self) -> float:
        """Total late spring energy of the reference run, J."""
        return float(sum(a.late_energy_reference for a in self.axes))

    def significant_axes(self, min_share: float = 0.05) -> tuple[AxisComparison, ...]:
        """The axes carrying at least ``min_share`` of the reference's late energy."""
        return tuple(a for a in self.axes if a.energy_share >= min_share)

    def __str__(self) -> str:
        """What ``print`` shows: one line of totals, then :meth:`table`."""
        notes = "" if self.both_completed else "; a run stopped early"
        if self.reference_growing:
            notes += f"; {self.reference_name} grows (ratios against it flatter)"
        return (f"{self.name} beside {self.reference_name}, late window [{self.window[0]:.2f}, "
                f"{self.window[1]:.2f}] s: late spring energy {self.late_energy:.3g} J against "
                f"{self.late_energy_reference:.3g} J{notes}\n{self.table()}")

    def table(self) -> str:
        """A Markdown table, one row per axis."""
        def st(v):
            return "-" if v is None else f"{v:.2f}"
        lines = [f"| axis | late RMS {self.name} | late RMS {self.reference_name} | ratio | "
                 f"energy share | settling {self.name} [s] | settling "
                 f"{self.reference_name} [s] |", "|---|---|---|---|---|---|---|"]
        for a in self.axes:
            lines.append(f"| {a.axis} | {a.late_rms:.3g} | {a.late_rms_reference:.3g} | "
                         f"{a.improvement:.3g} | {a.energy_share:.2f} | "
                         f"{st(a.settling_time)} | {st(a.settling_time_reference)} |")
        return "\n".join(lines)


def push_samples(traj: Trajectory) -> tuple[float, float] | None:
    """The first and last sample times at which the external force acts, s (None if it
    never does)."""
    acting = np.flatnonzero(np.any(traj.f_ext != 0.0, axis=1))
    if not acting.size:
        return None
    return float(traj.t[acting[0]]), float(traj.t[acting[-1]])


def _push_interval(traj: Trajectory) -> tuple[float, float]:
    pushed = push_samples(traj)
    if pushed is None:
        raise InputError("the run has no push (its external force is zero throughout): "
                         "give window and push_end explicitly")
    return pushed


def compare_runs(run: Trajectory, reference: Trajectory, *, name: str | None = None,
                 reference_name: str | None = None, window: tuple[float, float] | None = None,
                 push_end: float | None = None, stiffness: np.ndarray | None = None,
                 band: float = 0.02) -> VSComparison:
    """Compare a VS run with a reference run of the same robot, start and push.

    Args:
        run: the VS run.
        reference: the run without VS (:class:`~flexctrl.RigidArm` or
            :func:`~flexctrl.reference_for`), same duration and push.
        name, reference_name: labels (the controllers' names by default).
        window: the late window (start, end), s; by default :data:`LATE_WINDOW` after
            the push's last sample, clipped to the shorter run.
        push_end: where the settling times start, s (by default the push's last sample;
            give it, with ``window``, for a run without a push).
        stiffness: the base stiffness per axis (k,), N/m or N m/rad, for the energies
            (``robot.K_b``, k x k, is taken by its diagonal); None weighs every axis
            by 1.
        band: settling band as a fraction of each axis's peak after the push (2 %).
    """
    if run.k != reference.k:
        raise InputError(f"the runs have {run.k} and {reference.k} base coordinates")
    if push_end is None:
        _, t1 = _push_interval(run)
    else:
        t1 = float(push_end)
    end = min(float(run.t[-1]), float(reference.t[-1]))
    if window is None:
        window = (t1 + LATE_WINDOW[0], min(end, t1 + LATE_WINDOW[1]))
    a, b = float(window[0]), float(window[1])
    if not a < b:
        raise InputError(f"the late window {window} is empty (the runs end at {end} s)")
    K = np.ones(run.k) if stiffness is None else _stiffness(stiffness, run.k)
    axes = [j.removeprefix("flex_") for j in run.metadata.get("base_joints", [])] or \
        [f"base {j}" for j in range(run.k)]

    def late(traj):
        w = (traj.t >= a) & (traj.t <= b)
        dev = traj.base_deflection[w] - traj.base_deflection[0]
        return np.sqrt(np.mean(dev**2, axis=0)), 0.5 * K * np.mean(dev**2, axis=0), dev

    rms_v, e_v, _ = late(run)
    rms_r, e_r, dev_r = late(reference)
    total = float(e_r.sum())
    half = dev_r.shape[0] // 2
    growing = bool(np.sqrt(np.mean(dev_r[half:] ** 2)) > np.sqrt(np.mean(dev_r[:half] ** 2)))

    def settle(traj, j):
        if not traj.completed:
            return None
        return settling_time(traj.t, traj.base_deflection[:, j] - traj.base_deflection[0, j],
                             t1, band)

    rows = tuple(AxisComparison(
        axis=axes[j], late_rms=float(rms_v[j]), late_rms_reference=float(rms_r[j]),
        late_energy=float(e_v[j]), late_energy_reference=float(e_r[j]),
        energy_share=float(e_r[j] / total) if total > 0 else 0.0,
        settling_time=settle(run, j), settling_time_reference=settle(reference, j))
        for j in range(run.k))
    ctrl = run.metadata.get("controller", {})
    rctrl = reference.metadata.get("controller", {})
    return VSComparison(
        name=name or (ctrl.get("name", "VS") if isinstance(ctrl, dict) else "VS"),
        reference_name=reference_name or (rctrl.get("name", "reference")
                                          if isinstance(rctrl, dict) else "reference"),
        window=(a, b), axes=rows, both_completed=run.completed and reference.completed,
        reference_growing=growing)


def _stiffness(stiffness, k: int) -> np.ndarray:
    """The per-axis stiffness (k,) of a vector or of a k x k matrix (its diagonal)."""
    try:
        K = np.asarray(stiffness, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"stiffness must be numbers, got {stiffness!r}") from None
    if K.shape == (k, k):
        K = np.diag(K).copy()
    if K.shape != (k,) or not np.all(np.isfinite(K)) or np.any(K < 0):
        raise InputError(f"stiffness must be {k} finite values >= 0 (one per base axis, "
                         f"N/m or N m/rad) or the k x k K_b, got shape {K.shape}")
    return K
