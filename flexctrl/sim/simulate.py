"""The closed loop: a sampled controller driving a plant, Eq. (1)/(11).

:func:`simulate` calls the controller every ``control_period`` and advances a
:class:`~flexctrl.sim.plant.Plant` (Pinocchio's by default, MuJoCo's with
``plant="mujoco"``) between the calls, under the rules of a sampled loop written once
here for every plant and documented in :mod:`flexctrl.sim.plant`: control instants
snapped onto the force's edges, torque held (zero before the first call), periods cut
at the force's breakpoints, the base acceleration sampled at the force's left limit.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..controllers.base import ControlOutput
from ..errors import DivergedError, InputError
from ..model.robot import FlexibleBaseRobot
from ..model.statics import RK4_STABILITY_LIMIT, FastestMode
from .loop import StateBounds, _loop, _Record
from .plant import PinocchioPlant, Plant, as_plant
from .profiles import TimeProfile, as_profile
from .trajectory import Trajectory

ControllerLike = Callable[[float, np.ndarray, np.ndarray, np.ndarray], "ControlOutput | ArrayLike"]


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
        "controller": (describe() if (describe := getattr(controller, "describe", None))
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


