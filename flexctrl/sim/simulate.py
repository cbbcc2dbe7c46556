"""The closed loop: a sampled controller driving a plant, Eq. (1)/(11).

:func:`simulate` calls the controller every ``control_period`` and advances a
:class:`~flexctrl.sim.plant.Plant` (Pinocchio's by default, MuJoCo's with
``plant="mujoco"``) between the calls, under the rules of a sampled loop written once
here for every plant and documented in :mod:`flexctrl.sim.plant`: control instants
snapped onto the force's edges, torque held (zero before the first call), periods cut
at the force's breakpoints, the base acceleration sampled at the force's left limit.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..controllers.base import Controller, ControlOutput
from ..errors import DivergedError, InputError
from ..model.robot import FlexibleBaseRobot
from ..model.statics import RK4_STABILITY_LIMIT, FastestMode
from .plant import PinocchioPlant, Plant, as_plant
from .profiles import TimeProfile, as_profile
from .signals import TAU_COMMAND, TORQUE_SATURATED
from .trajectory import Trajectory

ControllerLike = Callable[[float, np.ndarray, np.ndarray, np.ndarray], "ControlOutput | ArrayLike"]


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


def _grid(t0: float, period: float, n_periods: int, breakpoints: tuple[float, ...]):
    """Control instants (snapped onto breakpoints that fall on them) and, per period,
    the breakpoints strictly inside it."""
    grid = t0 + period * np.arange(n_periods + 1)
    inner: dict[int, list[float]] = {}
    snap = 1e-9 * period
    for b in sorted(set(breakpoints)):
        if not (grid[0] + snap < b < grid[-1] - snap):
            continue
        j = round((b - t0) / period)
        if abs(grid[j] - b) <= snap:
            grid[j] = b
        else:
            inner.setdefault(math.floor((b - t0) / period), []).append(b)
    return grid, inner


def simulate(
    robot: FlexibleBaseRobot,
    controller: ControllerLike | None = None,
    *,
    duration: float,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    external_force: TimeProfile | Callable[[float], ArrayLike] | ArrayLike | None = None,
    control_period: float = 1e-3,
    integration_step: float | None = None,
    t0: float = 0.0,
    bounds: StateBounds | None = None,
    on_divergence: Literal["stop", "raise"] = "stop",
    torque_limits: ArrayLike | str | None = None,
    metadata: dict | None = None,
    max_samples: int = 10_000_000,
    plant: Plant | str = "pinocchio",
) -> Trajectory:
    """Simulate ``robot`` from ``(q0, v0)`` for ``duration`` seconds.

    Args:
        robot: the plant.
        controller: called as ``controller(t, q, v, base_acceleration)`` every
            ``control_period``; returns a :class:`ControlOutput` or the torque (n,),
            N m. ``None`` applies zero torque. A :class:`Controller` is ``reset()``
            first.
        duration: simulated time, s; rounded to a whole number of control periods
            (at least ``control_period``: a longer period is refused).
        q0: initial configuration (nq,); the spring's rest with the arm at
            Pinocchio's neutral if omitted.
        v0: initial velocity (nv,), zero if omitted.
        external_force: :math:`F_{ext}(t)` on the base, N (k,), e.g.
            :class:`flexctrl.Impulse`; a profile, a function of t, a constant or None.
        control_period: time between controller calls, s (> 0).
        integration_step: the plant's integration step, s: the largest RK4 step of the
            Pinocchio plant (the control period if omitted), MuJoCo's timestep (1e-4 s if
            omitted). Give it to the plant's constructor when passing a plant object.
        t0: initial time, s; refused when it is so large that floating point cannot
            resolve the control instants (the spacing of doubles at ``t0 + duration``
            above ``1e-6 * control_period``).
        bounds: when the run counts as diverged (:class:`StateBounds`).
        on_divergence: what happens when the run cannot go on. ``"stop"`` returns the
            run up to the last good sample: ``status == "diverged"`` when the state left
            its bounds or the controller returned a non-finite torque (the run then
            ends just before that control instant, so no row holds a NaN),
            ``status == "failed"`` when the controller raised an exception; the time
            and the cause are in ``message`` and ``stop_time``. ``"raise"`` raises
            :class:`DivergedError` for a divergence and re-raises the controller's
            exception.
        torque_limits: saturate the controller's torque at these limits (n,), N m:
            ``"urdf"`` for the URDF's effort limits (:attr:`robot.effort_limits`), an
            array, or None (default: no saturation, as in the paper's figures). The
            trajectory's ``tau`` is then the applied torque, its signal
            ``tau_command`` the controller's, and ``torque_saturated`` counts the joints
            held at their limit at each sample.
        metadata: extra entries for the trajectory's metadata.
        max_samples: most control instants a run may have (``duration /
            control_period + 1``); a longer run is refused before anything is
            allocated (each sample holds about ``8 * (2 nv + n + 3 k)`` bytes plus the
            logged signals).

        plant: ``"pinocchio"`` (:class:`~flexctrl.sim.plant.PinocchioPlant`: ABA in
            fixed-step RK4), ``"mujoco"`` (``flexctrl.sim.mujoco_plant.MujocoPlant``, the
            ``[mujoco]`` extra: MuJoCo's RK4) or a :class:`~flexctrl.sim.plant.Plant`
            of this robot.

    The controller receives read-only views of the plant's ``q`` and ``v`` (and of the
    base acceleration), which the plant never changes later: it cannot write into the
    plant's state.

    Before the run, the Pinocchio plant's RK4 step is checked against the robot's
    fastest free mode at ``q0`` (:meth:`FlexibleBaseRobot.fastest_mode`): a step beyond
    RK4's stability limit warns (:class:`RK4StepWarning`, naming the step to use), and
    if the run then diverges its message says so.

    Returns:
        The :class:`Trajectory` sampled at every control instant.

    Raises:
        InputError: a bad argument (named), before any work; or, during the run, an
            ``external_force`` function returning a bad value or a controller returning
            a torque of the wrong shape (named, with the time).
    """
    period = _checks.positive(control_period, "control_period")
    if integration_step is not None:
        integration_step = _checks.positive(integration_step, "integration_step")
    t0, n_periods = _timing(duration, period, t0, max_samples)
    if on_divergence not in ("stop", "raise"):
        raise InputError(f"on_divergence must be 'stop' or 'raise', got {on_divergence!r}")
    if bounds is None:
        bounds = StateBounds()
    elif not isinstance(bounds, StateBounds):
        raise InputError(f"bounds must be a flexctrl.StateBounds (or None), got "
                         f"{type(bounds).__name__} {bounds!r}")
    if controller is not None and not callable(controller):
        raise InputError(f"controller must be callable as controller(t, q, v, "
                         f"base_acceleration) or None, got {controller!r}")
    q0 = robot.q_rest.copy() if q0 is None else robot.check_configuration(q0)
    v0 = np.zeros(robot.nv) if v0 is None else _checks.vector(v0, robot.nv,
                                                              "v0 (initial velocity)")
    force = as_profile(external_force, robot.k, "external_force")
    limits = _torque_limits(robot, torque_limits)
    grid, inner = _grid(t0, period, n_periods, force.breakpoints)
    plant = as_plant(plant, robot, integration_step, period)
    plant.reset(q0, v0)
    stiff = _rk4_instability(plant, q0, period)
    if stiff is not None:
        warnings.warn(f"simulate: {stiff}", RK4StepWarning, stacklevel=2)

    record = _Record(robot, len(grid))
    if controller is not None and hasattr(controller, "reset"):
        controller.reset()
    wall = time.perf_counter()
    status, message, stop_time, rows, failure = _loop(
        plant, controller, force, grid, inner, bounds, limits, record)
    wall = time.perf_counter() - wall
    if status == "diverged" and stiff is not None:
        message = f"{message}; {stiff}"

    meta = {
        "robot": robot.name, "robot_source": robot.source, "k": robot.k, "n": robot.n,
        "nq": robot.nq, "nv": robot.nv, "base_nq": robot.base_nq,
        "free_flyer": robot.free_flyer,
        # one name per base coordinate (a free flyer's six: free_flyer_x, ...)
        "base_joints": list(robot.base_coordinate_names),
        "arm_joints": list(robot.arm_joint_names),
        "base_units": [robot._base_unit(i, per="") for i in range(robot.k)],
        "duration": n_periods * period, "control_period": period,
        "integration_step": getattr(plant, "integration_step", integration_step),
        "plant": plant.describe(),
        "t0": t0, "q0": q0.tolist(), "v0": v0.tolist(),
        "external_force": force.describe(),
        "controller": (controller.describe() if hasattr(controller, "describe")
                       else repr(controller)),
        "bounds": asdict(bounds), "wall_time": wall,
        "base_acceleration_measurement": "sampled just before each control instant",
        "base_acceleration_used": getattr(controller, "base_acceleration", "measured"),
        "robot_spec": robot.spec,
        "torque_limits": None if limits is None else limits.tolist(),
        "pinocchio": pin.__version__,
    }
    meta.update(metadata or {})
    traj = record.trajectory(grid, rows, meta, status, message, stop_time)
    if status != "completed" and on_divergence == "raise":
        if failure is not None:
            raise failure
        raise DivergedError(message)
    return traj


class RK4StepWarning(UserWarning):
    """The Pinocchio plant's RK4 step is beyond its stability limit for the robot's
    fastest free mode at ``q0``: the integration will likely diverge."""


def _rk4_step(plant: Plant, period: float) -> float | None:
    """The RK4 step the Pinocchio plant takes over a control period, s (None for
    another plant)."""
    if not isinstance(plant, PinocchioPlant):
        return None
    return period / max(1, math.ceil(period / plant.integration_step - 1e-9))


def _rk4_instability(plant: Plant, q0: np.ndarray, period: float) -> str | None:
    """Why the plant's RK4 step is unstable for the robot's fastest free mode at ``q0``
    (:meth:`FlexibleBaseRobot.fastest_mode`, computed once), or None when it is stable
    (or the plant is not the Pinocchio plant)."""
    h = _rk4_step(plant, period)
    if h is None:
        return None
    try:
        mode: FastestMode = plant.robot.fastest_mode(q0)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if mode.stable_step(h):
        return None
    return (f"the RK4 step {h:.3g} s times the model's fastest rate {mode.rate:.4g} rad/s at "
            f"q0 (mostly joint {mode.joint!r}: eigenvalue {mode.eigenvalue:.4g} 1/s) is "
            f"{h * mode.rate:.3g}, beyond RK4's stability limit of about "
            f"{RK4_STABILITY_LIMIT}: the integration diverges whatever the controller; use "
            f"integration_step={mode.recommended_step:.2g} (s) or smaller")


def _timing(duration: float, period: float, t0: float, max_samples: int) -> tuple[float, int]:
    """``t0`` as a float and the number of control periods, or an InputError."""
    duration = _checks.positive(duration, "duration")
    t0 = float(t0)
    if not math.isfinite(t0):
        raise InputError(f"t0 must be finite, got {t0}")
    if period > duration:
        raise InputError(f"control_period ({period:g} s) is longer than duration "
                         f"({duration:g} s): the run would simulate one whole period")
    if isinstance(max_samples, bool) or not isinstance(max_samples, (int, np.integer)) \
            or max_samples < 2:
        raise InputError(f"max_samples must be an integer >= 2, got {max_samples!r}")
    n_periods = max(1, round(duration / period))
    if n_periods + 1 > max_samples:
        raise InputError(f"duration = {duration:g} s at control_period = {period:g} s needs "
                         f"{n_periods + 1:.4g} samples, more than max_samples = {max_samples:g}; "
                         f"shorten the run, lengthen the period or raise max_samples")
    end = t0 + duration
    if not math.isfinite(end) or np.spacing(max(abs(t0), abs(end))) > 1e-6 * period:
        raise InputError(f"t0 = {t0:g} s (t0 + duration = {end:g} s) is too large to resolve "
                         f"control_period = {period:g} s in floating point (spacing "
                         f"{np.spacing(max(abs(t0), abs(end))):g} s); use a smaller t0")
    return t0, n_periods


def _torque_limits(robot: FlexibleBaseRobot, torque_limits) -> np.ndarray | None:
    n = robot.n
    if torque_limits is None:
        return None
    _checks._refuse_bool(torque_limits, "torque_limits")  # True would saturate at 1 N m
    if isinstance(torque_limits, str):
        if torque_limits != "urdf":
            raise InputError(f"torque_limits must be 'urdf', an array of {n} limits (N m) or "
                             f"None, got {torque_limits!r}")
        return robot.effort_limits.copy()
    limits = np.array(torque_limits, dtype=float)
    if limits.ndim == 0:
        limits = np.full(n, float(limits))
    if limits.shape != (n,) or np.isnan(limits).any() or (limits <= 0).any():
        raise InputError(f"torque_limits must be {n} positive limits (N m), got "
                         f"{torque_limits!r}")
    return limits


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

    def log(self, i: int, log: dict) -> None:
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

    def trajectory(self, grid, rows: int, meta: dict, status: str, message: str,
                   stop_time: float | None) -> Trajectory:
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
    for i in range(n_periods + 1):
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
    return "completed", "", None, n_periods + 1, None


def _as_torque(tau: object, n: int, t: float) -> np.ndarray:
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


def _new_signal(key: str, value: object, n_samples: int) -> np.ndarray:
    """The array for a logged signal, one row per sample, shaped by its first value and
    NaN until logged (preallocated: a long run holds no per-step Python objects)."""
    shape = np.shape(value)
    return np.full((n_samples, *shape), np.nan)


def _log_value(series: np.ndarray, key: str, value: object, i: int) -> None:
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
