"""The decay of a simulated run, fitted: the dominant damped oscillations of a base
coordinate by the matrix pencil method, to check :mod:`flexctrl.analysis.modes`'s
prediction against the loop the simulator ran."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..sim.trajectory import Trajectory
from .comparison import push_samples


@dataclass(frozen=True)
class DecayFit:
    """A damped oscillation fitted to a signal: :math:`y(t) \\approx \\mathrm{Re}(c\\,
    e^{s t})` for its dominant pole s.

    Attributes:
        frequency: natural frequency :math:`|s|`, rad/s.
        damping_ratio: :math:`-\\mathrm{Re}(s)/|s|`.
        decay_rate: :math:`-\\mathrm{Re}(s)`, 1/s.
        amplitude: :math:`|c|` at the window's start (the signal's units).
        residual: RMS of the fit's residual over the window relative to the signal's RMS.
        poles: every fitted pole s (1/s), with ``shares``: each pole's RMS contribution
            over the window relative to the largest.
    """

    frequency: float
    damping_ratio: float
    decay_rate: float
    amplitude: float
    residual: float
    poles: tuple[complex, ...] = ()
    shares: tuple[float, ...] = ()


#: Most poles :func:`fit_decay` fits by default (the base mode, its neighbours, round-off).
DEFAULT_ORDER = 8


def fit_decay(t: np.ndarray, y: np.ndarray, *, order: int = DEFAULT_ORDER,
              max_samples: int = 1500, near: complex | None = None,
              min_share: float = 0.01) -> DecayFit:
    """Fit the dominant damped oscillation of ``y(t)`` (uniform samples) by the matrix
    pencil method: the signal's poles from a Hankel matrix's shift invariance, their
    amplitudes by least squares, and the pole of largest amplitude returned (with
    ``near``: the pole nearest to that s, 1/s, among those that carry at least
    ``min_share`` of the largest contribution - to read one predicted mode out of a
    run that several modes shape).

    Args:
        t: sample times (uniform), s.
        y: the signal (the mean is not removed: fit deviations from equilibrium).
        order: most poles fitted (8: the base mode, its neighbours, round-off).
        max_samples: the signal is decimated to at most this many samples (the
            pencil's SVD grows with the square of it).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 4 * order:
        raise InputError(f"fit_decay needs matching 1-D t and y of at least {4 * order} "
                         f"samples, got {t.shape} and {y.shape}")
    step = max(1, math.ceil(t.size / max_samples))
    t, y = t[::step], y[::step]
    dt = float(t[1] - t[0])
    N = y.size
    L = N // 2
    Y = np.array([y[i:i + L + 1] for i in range(N - L)])
    _, sv, Vt = np.linalg.svd(Y, full_matrices=False)
    r = min(int(order), int(np.count_nonzero(sv > sv[0] * 1e-9)))
    V = Vt[:r].T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    basis = np.power.outer(z, np.arange(N)).T  # N x r
    c, *_ = np.linalg.lstsq(basis, y.astype(complex), rcond=None)
    fitted = np.real(basis @ c)
    share = np.abs(c) * np.sqrt(np.mean(np.abs(basis) ** 2, axis=0))
    share = share / share.max()
    poles = np.log(z.astype(complex)) / dt
    best = int(np.argmax(share))
    if near is not None:
        target = complex(near)
        candidates = [i for i in range(z.size) if share[i] >= min_share]
        best = min(candidates, key=lambda i: abs(complex(poles[i].real, abs(poles[i].imag))
                                                 - complex(target.real, abs(target.imag))))
    s = poles[best]
    w = abs(s)
    size = math.sqrt(float(np.mean(y**2))) or 1.0
    return DecayFit(frequency=float(w), damping_ratio=float(-s.real / w) if w else 1.0,
                    decay_rate=float(-s.real), amplitude=float(2 * abs(c[best])
                                                               if abs(z[best].imag) > 0
                                                               else abs(c[best])),
                    residual=math.sqrt(float(np.mean((fitted - y) ** 2))) / size,
                    poles=tuple(complex(p) for p in poles),
                    shares=tuple(float(x) for x in share))


def fit_base_decay(traj: Trajectory, axis: int | str = 0, start: float | None = None,
                   end: float | None = None, near: complex | None = None) -> DecayFit:
    """:func:`fit_decay` of one base coordinate's deviation from the run's first sample
    over [start, end] s (by default from 0.1 s after the push ends to the run's end);
    ``near``: the fitted pole nearest to this s (e.g. a :class:`Mode`'s ``s``)."""
    names = [b.removeprefix("flex_") for b in traj.metadata.get("base_joints", [])]
    if isinstance(axis, str):
        if axis not in names:
            raise InputError(f"base axis {axis!r} is not one of the run's {names}")
        j = names.index(axis)
    else:
        j = int(axis)
        if not 0 <= j < traj.k:
            raise InputError(f"base axis index {axis} is outside 0..{traj.k - 1}")
    if start is None:
        pushed = push_samples(traj)
        start = pushed[1] + 0.1 if pushed is not None else float(traj.t[0])
    end = float(traj.t[-1]) if end is None else end
    window = (traj.t >= start) & (traj.t <= end)
    if np.count_nonzero(window) < 4 * DEFAULT_ORDER:  # what fit_decay needs
        raise InputError(f"the window [{start:g}, {end:g}] s holds {np.count_nonzero(window)} "
                         f"of the run's samples over [{traj.t[0]:g}, {traj.t[-1]:g}] s; the "
                         f"fit needs at least {4 * DEFAULT_ORDER}")
    dev = traj.base_deflection[window, j] - traj.base_deflection[0, j]
    return fit_decay(traj.t[window], dev, near=near)
