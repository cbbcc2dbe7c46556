"""What a real robot adds to a simulated study: a controller model that differs from
the plant, and imperfect measurements, delay and torque limits.

* :func:`perturbed_robot` - the controller's model with masses, inertias, base
  stiffness or damping scaled against the plant's (the plant itself is never touched:
  :func:`flexctrl.simulate` integrates the nominal robot).
* :class:`Perturbed` - a wrapper around a controller: noise and bias on the measured
  base acceleration and on the joint velocities (seeded), a control delay of whole
  periods, and torque saturation.

Every perturbation at its neutral value (scales 1, noise and bias 0, delay 0, no
limit) is skipped, not applied as a no-op arithmetic: the nominal run is reproduced
bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pinocchio as pin

from .. import _checks
from ..controllers.base import ControlOutput
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..sim.signals import TAU_COMMAND


def perturbed_robot(robot: FlexibleBaseRobot, *, mass_scale: float = 1.0,
                    inertia_scale: float = 1.0, base_mass_scale: float = 1.0,
                    stiffness_scale: float = 1.0, damping_scale: float = 1.0,
                    joint_damping_scale: float = 1.0) -> FlexibleBaseRobot:
    """A copy of ``robot`` with scaled dynamic parameters (the controller's model).

    Args:
        robot: the nominal robot (not modified).
        mass_scale: factor on the mass of every arm body (the bodies outside the
            base); their rotational inertias scale with it (a uniformly denser body),
            the centres of mass stay.
        inertia_scale: an extra factor on the arm bodies' rotational inertias about
            their centres of mass.
        base_mass_scale: factor on the base bodies' masses and inertias.
        stiffness_scale: factor on the base stiffness K_b.
        damping_scale: factor on the base damping D_b.
        joint_damping_scale: factor on the joint damping D_m.

    Returns:
        A new :class:`FlexibleBaseRobot` (the same robot object if every factor is 1).
    """
    scales = {"mass_scale": mass_scale, "inertia_scale": inertia_scale,
              "base_mass_scale": base_mass_scale, "stiffness_scale": stiffness_scale,
              "damping_scale": damping_scale, "joint_damping_scale": joint_damping_scale}
    for name, value in scales.items():
        _checks.positive(value, name)
    if all(v == 1.0 for v in scales.values()):
        return robot
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if j in robot.base_joint_ids:
            m_s, i_s = base_mass_scale, base_mass_scale
        else:
            m_s, i_s = mass_scale, mass_scale * inertia_scale
        model.inertias[j] = pin.Inertia(inertia.mass * m_s, inertia.lever.copy(),
                                        inertia.inertia * i_s)
    return FlexibleBaseRobot(
        model, base_joints=robot.base_joint_names, base_stiffness=robot.K_b * stiffness_scale,
        end_tip_frame=robot.end_tip_frame, base_damping=robot.D_b * damping_scale,
        joint_damping=robot.D_m * joint_damping_scale, base_rest=robot.base_rest,
        visual_model=robot.visual_model, collision_model=robot.collision_model,
        name=f"{robot.name} (perturbed model)", source=robot.source)


class Perturbed:
    """A controller seen through imperfect sensors and actuators.

    Called as the simulator calls a controller, ``(t, q, v, base_acceleration)``; at
    each call it

    1. adds bias and Gaussian noise (``numpy.random.Generator`` seeded by ``seed``,
       re-seeded by :meth:`reset`) to the measured base acceleration and to the arm
       joint velocities ``v[k:]``;
    2. calls ``controller`` with those measurements;
    3. returns the torque computed ``delay`` calls earlier (zero torque for the
       first ``delay`` periods), saturated at +/- ``torque_limit``.

    The wrapped controller's logged signals are passed on (those of the current
    call), with ``tau_command`` (the torque before delay and saturation, N m) added
    when delay or saturation is on.

    Args:
        controller: the controller (a :class:`~flexctrl.controllers.Controller` or
            any callable of the same signature).
        accel_noise: standard deviation of the noise on the measured base
            acceleration, m/s^2 (rad/s^2), per sample.
        accel_bias: constant bias on it, m/s^2.
        velocity_noise: standard deviation of the noise on each arm joint velocity,
            rad/s (m/s), per sample.
        velocity_bias: constant bias on each arm joint velocity, rad/s.
        delay: control delay in whole control periods (>= 0).
        torque_limit: saturation of each joint torque, N m (> 0; ``inf``: none).
        seed: seed of the noise generator.
        k: number of base coordinates (the robot's ``k``).
    """

    def __init__(self, controller, *, accel_noise: float = 0.0, accel_bias: float = 0.0,
                 velocity_noise: float = 0.0, velocity_bias: float = 0.0, delay: int = 0,
                 torque_limit: float = math.inf, seed: int = 0, k: int = 1) -> None:
        self.controller = controller
        self.accel_noise = _checks.nonnegative(accel_noise, "accel_noise")
        self.velocity_noise = _checks.nonnegative(velocity_noise, "velocity_noise")
        self.accel_bias = float(accel_bias)
        self.velocity_bias = float(velocity_bias)
        if not (math.isfinite(self.accel_bias) and math.isfinite(self.velocity_bias)):
            raise InputError("accel_bias and velocity_bias must be finite")
        if int(delay) != delay or delay < 0:
            raise InputError(f"delay must be a whole number of control periods >= 0, "
                             f"got {delay!r}")
        self.delay = int(delay)
        self.torque_limit = float(torque_limit)
        if not self.torque_limit > 0:
            raise InputError(f"torque_limit must be > 0 (inf: none), got {torque_limit!r}")
        self.seed = int(seed)
        self.k = int(k)
        self.reset()

    @property
    def active(self) -> bool:
        """Whether any perturbation is on."""
        return bool(self.accel_noise or self.accel_bias or self.velocity_noise
                    or self.velocity_bias or self.delay or math.isfinite(self.torque_limit))

    def reset(self) -> None:
        """Re-seed the noise, empty the delay line, reset the wrapped controller."""
        self.rng = np.random.default_rng(self.seed)
        self._queue: deque = deque()
        if hasattr(self.controller, "reset"):
            self.controller.reset()

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray,
                 base_acceleration: np.ndarray) -> ControlOutput:
        k = self.k
        a = base_acceleration
        if self.accel_noise or self.accel_bias:
            a = a + self.accel_bias
            if self.accel_noise:
                a = a + self.accel_noise * self.rng.standard_normal(a.shape)
        if self.velocity_noise or self.velocity_bias:
            v = v.copy()
            v[k:] += self.velocity_bias
            if self.velocity_noise:
                v[k:] += self.velocity_noise * self.rng.standard_normal(v.size - k)
        out = self.controller(t, q, v, a)
        if not isinstance(out, ControlOutput):
            out = ControlOutput(np.asarray(out, dtype=float), {})
        if not self.delay and not math.isfinite(self.torque_limit):
            return out
        command = np.asarray(out.tau, dtype=float)
        tau = command
        if self.delay:
            self._queue.append(command)
            tau = (self._queue.popleft() if len(self._queue) > self.delay
                   else np.zeros_like(command))
        if math.isfinite(self.torque_limit):
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        log = dict(out.log)
        log[TAU_COMMAND] = command
        return ControlOutput(tau, log)

    def describe(self) -> dict:
        """The wrapped controller's description and the perturbations."""
        inner = (self.controller.describe() if hasattr(self.controller, "describe")
                 else repr(self.controller))
        return {"type": "Perturbed", "controller": inner, "accel_noise": self.accel_noise,
                "accel_bias": self.accel_bias, "velocity_noise": self.velocity_noise,
                "velocity_bias": self.velocity_bias, "delay": self.delay,
                "torque_limit": self.torque_limit, "seed": self.seed}
