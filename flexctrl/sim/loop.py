"""The sampled loop that :func:`~flexctrl.sim.simulate` runs (rules 1-4 of
:mod:`flexctrl.sim.plant`), the run's preallocated record, and the bounds beyond which a
run counts as diverged."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _checks
from ..controllers.base import Controller, ControlOutput, LogLayout, PackedLog
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from .compiled_loop import compiled_periods, native_stack
from .plant import Plant
from .signals import TAU_COMMAND, TORQUE_SATURATED
from .trajectory import Trajectory


@dataclass(frozen=True)
class StateBounds:
    """Limits beyond which a run counts as diverged and stops.

    Attributes:
        max_base_deflection: largest allowed :math:`|\\Delta X_b|` per base coordinate,
            m (rad for a rotational base).
        max_speed: largest allowed :math:`|v_i|` for every velocity coordinate,
            m/s or rad/s.
    """

    max_base_deflection: float = 1.0
    max_speed: float = 1.0e3

    def __post_init__(self) -> None:
        _checks.positive(self.max_base_deflection, "max_base_deflection")
        _checks.positive(self.max_speed, "max_speed")


class _Record:
    """The run's preallocated arrays: one row per control instant (a long run holds no
    per-step Python objects), logged signals NaN where not logged."""

    def __init__(self, robot: FlexibleBaseRobot, n_samples: int) -> None:
        self.robot = robot
        self.n_samples = n_samples
        self.y = np.empty((n_samples, robot.nq + robot.nv))
        self.tau = np.empty((n_samples, robot.n))
        self.f = np.empty((n_samples, robot.k))
        self.a = np.empty((n_samples, robot.k))
        self.signals: dict[str, np.ndarray] = {}
        self._shapes: dict[str, tuple] = {}
        # the rows logged as a PackedLog of one layout: one array row per step, split
        # into the signals when the trajectory is made
        self._layout: LogLayout | None = None
        self._packed: np.ndarray | None = None
        self._packed_rows: np.ndarray | None = None

    def log(self, i: int, log: Mapping[str, Any]) -> None:
        if type(log) is PackedLog:
            if self._layout is None:  # the run's first packed row sets the layout
                self._layout = log.layout
                self._packed = np.empty((self.n_samples, log.layout.size))
                self._packed_rows = np.zeros(self.n_samples, dtype=bool)
            if log.layout is self._layout and log.vector.shape == (log.layout.size,):
                self._packed[i] = log.vector  # type: ignore[index]
                self._packed_rows[i] = True  # type: ignore[index]
                return
        signals, shapes = self.signals, self._shapes
        for key, val in log.items():
            series = signals.get(key)
            if series is None:
                series = signals[key] = _new_signal(key, val, self.n_samples)
                shapes[key] = series.shape[1:]
            kind = type(val)
            if kind is float or (kind is np.ndarray and val.shape == shapes[key]):
                series[i] = val  # the usual case, checked in two comparisons
            else:
                _log_value(series, key, val, i)

    def log_rows(self, i: int, layout: LogLayout, block: np.ndarray) -> None:
        """Rows ``i, i + 1, ...`` logged as the vectors of one layout (one per row of
        ``block``), as :meth:`log` stores one."""
        if self._layout is None:
            self.log(i, PackedLog(layout, block[0]))
        if layout is self._layout and block.shape[1:] == (layout.size,):
            self._packed[i:i + len(block)] = block  # type: ignore[index]
            self._packed_rows[i:i + len(block)] = True  # type: ignore[index]
            return
        for r, row in enumerate(block):
            self.log(i + r, PackedLog(layout, row))

    def _unpack(self) -> None:
        """Move the packed rows into the signals (NaN where a signal was not logged)."""
        layout, packed, rows = self._layout, self._packed, self._packed_rows
        if layout is None or packed is None or rows is None:
            return
        self._layout = self._packed = self._packed_rows = None
        if not rows.any():
            return
        block = packed[rows]
        for name in layout.names:
            where = layout.where[name]
            values = block[:, where]
            series = self.signals.get(name)
            if series is None:
                series = self.signals[name] = _new_signal(name, values[0], self.n_samples)
                self._shapes[name] = series.shape[1:]
            elif series.shape[1:] != values.shape[1:]:
                raise InputError(f"controller logged {name!r} with changing shapes: "
                                 f"{series.shape[1:]} and {values.shape[1:]}")
            series[rows] = values

    def trajectory(self, grid, rows: int, meta: dict, status: str, message: str,
                   stop_time: float | None) -> Trajectory:
        self._unpack()
        robot, nq, k = self.robot, self.robot.nq, self.robot.k
        full = rows == self.n_samples
        sig = {key: series if full else series[:rows].copy()
               for key, series in self.signals.items()}
        y = self.y[:rows]
        return Trajectory(
            t=grid[:rows].copy(), q=y[:, :nq].copy(), v=y[:, nq:].copy(),
            tau=self.tau[:rows], f_ext=self.f[:rows], base_acceleration=self.a[:rows],
            base_deflection=(_free_flyer_deflection(robot, y[:, :nq]) if robot.free_flyer
                             else y[:, :k] - robot.base_rest),
            signals=sig, metadata=meta, status=status, message=message, stop_time=stop_time)


def _free_flyer_deflection(robot: FlexibleBaseRobot, q: np.ndarray) -> np.ndarray:
    """A free-flyer base's deflection at each row of ``q``: the base twist (base frame,
    m and rad) that moves its rest pose to the pose in ``q`` (``pin.difference``)."""
    return np.array([pin.difference(robot.model, robot.q_rest, row)[:robot.k] for row in q]
                    ).reshape(len(q), robot.k)


def _loop(plant: Plant, controller, force, grid: np.ndarray, inner: dict, bounds: StateBounds,
          limits: np.ndarray | None, record: _Record):
    """The sampled loop (rules 1-4 of :mod:`flexctrl.sim.plant`): returns the status,
    message, stop time, number of rows recorded and the controller's exception."""
    robot = plant.robot
    nq, nv, k, n = robot.nq, robot.nv, robot.k, robot.n
    y_center = np.concatenate((robot.q_rest, np.zeros(nv)))
    y_bound = np.full(nq + nv, np.inf)
    y_bound[:robot.base_nq] = bounds.max_base_deflection
    y_bound[nq:] = bounds.max_speed
    y_log, tau_log, f_log, a_log = record.y, record.tau, record.f, record.a
    n_periods = len(grid) - 1

    tau = np.zeros(n)  # rule 2: zero torque before the first call
    q, v, y = plant.q, plant.v, plant.y
    a_meas = plant.acceleration(tau, force(grid[0], -1))[:k]  # rule 4 at t0
    a_meas.flags.writeable = False
    # a flexctrl Controller is called through its trusted entry: q, v and the measured
    # acceleration are finite float64 arrays of the right sizes by construction here
    step = controller.step if isinstance(controller, Controller) else controller
    integrate, acceleration = plant.integrate, plant.acceleration
    times = grid.tolist()  # Python floats: cheaper arithmetic downstream than numpy scalars
    fast = compiled_periods(plant, controller, force, grid, inner, limits, y_center, y_bound)
    i, python_next = 0, False
    while i <= n_periods:
        if fast is not None and i < n_periods and not python_next:
            j = fast.stretch(i)
            compiled, stack = native_stack(controller) if j > i else (None, None)
            if stack is not None:  # periods i .. j - 1 in one C++ call
                done, _, a_end = fast.run(stack, compiled, i, j, y, a_meas, force, record)
                if done:
                    i += done
                    q, v, y = plant.q, plant.v, plant.y
                    a_meas = a_end
                    a_meas.flags.writeable = False
                python_next = i < j  # it stopped before a period that Python reports
                continue
        python_next = False
        t = times[i]
        if controller is not None:
            try:
                out = step(t, q, v, a_meas)  # read-only arrays: the plant's state is safe
            except Exception as exc:  # keep the run so far; say when and what
                return ("failed", f"the controller raised {type(exc).__name__}: {exc} at "
                        f"t = {t:.6g} s", float(t), i, exc)
            if isinstance(out, ControlOutput):
                tau_new, log = out.tau, out.log
            else:
                tau_new, log = out, None
            if type(tau_new) is not np.ndarray or tau_new.dtype != np.float64 \
                    or tau_new.shape != (n,):
                tau_new = _as_torque(tau_new, n, t)
            # one float sum catches a NaN or an infinity (an overflow to inf of a finite
            # torque is told apart by the second test)
            if not math.isfinite(sum(tau_new.tolist())) and not np.isfinite(tau_new).all():
                return ("diverged", f"the controller returned a non-finite torque {tau_new} "
                        f"at t = {t:.6g} s (the run ends before that control step)",
                        float(t), i, None)
            if limits is not None:
                clipped = np.clip(tau_new, -limits, limits)
                log = {**(log or {}), TAU_COMMAND: tau_new,
                       TORQUE_SATURATED: float(np.count_nonzero(clipped != tau_new))}
                tau_new = clipped
            tau = tau_new
            if log:
                record.log(i, log)
        y_log[i] = y
        tau_log[i] = tau
        f_log[i] = force(t, 1)
        a_log[i] = a_meas
        if i == n_periods:
            break
        t_next = times[i + 1]
        if i in inner:  # rule 3: pieces that end on the force's breakpoints
            for ea, eb in itertools.pairwise((t, *inner[i], t_next)):
                integrate(ea, eb, tau, force)
        else:
            integrate(t, t_next, tau, force)
        q, v, y = plant.q, plant.v, plant.y
        if not (np.abs(y - y_center) <= y_bound).all():
            return ("diverged", _divergence_cause(y, y_center, y_bound, robot, tau, t_next,
                                                  bounds), float(t_next), i + 1, None)
        a_meas = acceleration(tau, force(t_next, -1))[:k]  # rule 4
        a_meas.flags.writeable = False
        i += 1
    return "completed", "", None, n_periods + 1, None


def _as_torque(tau: Any, n: int, t: float) -> np.ndarray:
    """A controller's torque as a float64 (n,) array, or an InputError naming it."""
    if tau is None or np.iscomplexobj(tau):
        raise InputError(f"controller returned a torque {tau!r}, expected {n} "
                         f"real numbers (N m) at t = {t:.6g} s")
    try:
        tau = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"controller returned a torque {tau!r}, expected {n} "
                         f"numbers (N m) at t = {t:.6g} s") from None
    if tau.shape != (n,):
        raise InputError(f"controller returned a torque of shape {tau.shape}, "
                         f"expected ({n},) at t = {t:.6g} s")
    return tau


def _new_signal(key: str, value: Any, n_samples: int) -> np.ndarray:
    """The array for a logged signal, one row per sample, shaped by its first value and
    NaN until logged (preallocated: a long run holds no per-step Python objects)."""
    shape = np.shape(value)
    return np.full((n_samples, *shape), np.nan)


def _log_value(series: np.ndarray, key: str, value: Any, i: int) -> None:
    """Store a logged ``value`` at sample ``i``; a value whose shape differs from the
    first one logged under ``key`` is an :class:`InputError`."""
    if np.shape(value) != series.shape[1:]:
        raise InputError(f"controller logged {key!r} with changing shapes: "
                         f"{series.shape[1:]} first, {np.shape(value)} at sample {i}")
    try:
        series[i] = value
    except (TypeError, ValueError):
        raise InputError(f"controller logged {key!r} = {value!r}, which is not numeric") \
            from None


def _divergence_cause(y, y_center, y_bound, robot, tau, t, bounds) -> str:
    nq = robot.nq
    where = f"at t = {t:.4f} s"
    if not np.all(np.isfinite(tau)):
        return f"the controller returned a non-finite torque {tau} {where}"
    if not np.all(np.isfinite(y)):
        return f"the state became non-finite {where}"
    excess = np.abs(y - y_center) / y_bound
    i = int(np.argmax(excess))
    if i < nq:
        name = robot.base_joint_names[0] if robot.k == 1 else f"base coordinate {i}"
        return (f"base deflection of {name} reached {y[i] - y_center[i]:+.4g} "
                f"(bound {bounds.max_base_deflection:g}) {where}")
    j = i - nq
    what = "base" if j < robot.k else f"arm joint {j - robot.k + 1}"
    return (f"speed of {what} reached {y[i]:+.4g} (bound {bounds.max_speed:g}) {where}")
