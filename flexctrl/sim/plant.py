"""The plant: what the simulation loop drives between two control instants.

A :class:`Plant` holds the state :math:`(q, v)` of a flexible-base robot and
integrates its full equation of motion, Eq. (1)/(11),

.. math::

    H(q) \\dot v + c(q, v) + D v + K (q - q_{rest}) = [F_{ext}(t);\\ \\tau],

over an interval in which the torque :math:`\\tau` is held and the external force
:math:`F_{ext}` on the base is smooth. The rules of a sampled closed loop (where the
control instants fall, what is held, when the accelerometer is read) are the loop's,
in :func:`flexctrl.simulate`, written once for every plant:

1. the control instants are ``t0 + i * control_period``, each moved onto a breakpoint
   of the external force that lies within ``1e-9`` periods of it;
2. the torque a controller returns at :math:`t_i` is held until :math:`t_{i+1}`
   (zero-order hold); before the first call it is zero;
3. a period that contains a breakpoint of the force is integrated in pieces that end
   on it (:meth:`Plant.integrate` is only asked to cross smooth parts of the force,
   which it reads as ``force(t, +1)`` after an instant and ``force(t, -1)`` before);
4. the base acceleration the controller sees at :math:`t_i` is
   :meth:`Plant.acceleration` at the state reached, under the torque held over the
   period that ends there and the force's left limit ``force(t_i, -1)`` - what an
   accelerometer read at :math:`t_i` reports; at :math:`t_0` under zero torque.

A plant implements ``reset``, ``acceleration`` and ``integrate`` and keeps its state in
``_q`` and ``_v`` (read by :attr:`Plant.q`, :attr:`Plant.v`); the loop's tests run on
:class:`PinocchioPlant`, on ``flexctrl.sim.mujoco_plant.MujocoPlant`` (a second engine
behind the same interface) and on minimal plants written in the tests themselves.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .. import _checks
from .. import native as _native
from ..errors import InputError
from ..model.robot import FlexibleBaseRobot

#: ``force(t, side)``: the external force on the base at time t (s), N or N m (k,);
#: ``side = +1`` for the limit from the right, ``-1`` from the left.
ForceProfile = Callable[[float, int], np.ndarray]


class Plant(ABC):
    """A simulated flexible-base robot: its state and its dynamics.

    Attributes:
        robot: the robot it simulates (sizes, joint names, the spring's rest).
    """

    robot: FlexibleBaseRobot

    @abstractmethod
    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the state: configuration ``q`` (nq,) and velocity ``v`` (nv,)."""

    # A plant keeps its state in ``_q`` and ``_v`` (or overrides these two).
    _q: np.ndarray
    _v: np.ndarray

    @property
    def q(self) -> np.ndarray:
        """The configuration (nq,): a read-only array the plant does not change later
        (each integration makes a new one)."""
        return self._q

    @property
    def v(self) -> np.ndarray:
        """The velocity (nv,), ``[V_b; q_dot]``, read-only like :attr:`q`."""
        return self._v

    @abstractmethod
    def acceleration(self, tau: np.ndarray, f_ext: np.ndarray) -> np.ndarray:
        """The generalized acceleration :math:`\\dot v` (nv,) at the current state under
        the arm torque ``tau`` (n,), N m, and the base force ``f_ext`` (k,), N or N m
        (Eq. (1) solved for :math:`\\dot v`); the state is not changed."""

    @abstractmethod
    def integrate(self, t_start: float, t_end: float, tau: np.ndarray,
                  force: ForceProfile) -> None:
        """Advance the state from ``t_start`` to ``t_end`` (s) with ``tau`` (n,), N m,
        held and the base force ``force(t, side)``, smooth on the open interval."""

    @property
    def y(self) -> np.ndarray:
        """The state ``[q; v]`` (nq + nv,) that the loop logs and bounds (it never writes
        into it)."""
        return np.concatenate((self.q, self.v))

    def describe(self) -> dict:
        """What the trajectory's metadata records about this plant."""
        return {"type": type(self).__name__}


class PinocchioPlant(Plant):
    """flexctrl's own plant: Pinocchio's ABA inside fixed-step RK4.

    Each call of :meth:`integrate` takes ``ceil((t_end - t_start) / integration_step)``
    equal RK4 steps; a stage's input is the force at the stage's time (from the right
    at the step's start and middle, from the left at its end). Configurations on a Lie
    group (continuous joints, a free-flyer base) advance along ``pin.integrate`` (RK4
    in local coordinates; never ``q + v dt``).

    Unless the base is a free flyer, the RK4 step runs in C++ (:mod:`flexctrl.native`:
    the same arithmetic around the same Pinocchio ABA and ``integrate``, without the
    Python glue between their calls); without the C++ core, or with ``native=False``,
    the same step runs in Python (results equal to round-off).

    Args:
        robot: the robot.
        integration_step: largest RK4 step, s (> 0).
        native: ``None`` (default): the C++ step where it can be had; ``False``: always
            Python; ``True``: C++ or an :class:`InputError` saying why not.
    """

    def __init__(self, robot: FlexibleBaseRobot, integration_step: float = 1e-3, *,
                 native: bool | None = None) -> None:
        self.robot = robot
        self.integration_step = _checks.positive(integration_step, "integration_step")
        self._one_step = self.integration_step * (1.0 + 1e-9)  # a piece this short: one step
        model = robot.model
        nq, nv, k = robot.nq, robot.nv, robot.k
        self._model = model
        self._data = model.createData()  # the plant's own; controllers keep robot.data
        self._nq = nq
        # u = [F_ext; tau] - K (q - q_rest) - D v  ==  u_in + Kq_rest - KD @ [q; v]
        Kq = np.zeros((nv, nq))
        if robot.free_flyer:  # its spring acts on pin.difference(q_rest, q): see _spring
            self._K_free = robot.K_b if robot.K_b.any() else None
        else:
            Kq[:k, :k] = robot.K_b
            self._K_free = None
        self._KD = np.hstack([Kq, robot.damping_matrix])
        self._Kq_rest = Kq @ robot.q_rest
        self._core = self._native_core(native)
        self._y = np.concatenate((robot.q_rest, np.zeros(nv)))
        self._views()

    def _native_core(self, native: bool | None):
        if native is False:
            return None
        if self.robot.free_flyer:
            if native:
                raise InputError("native=True: the C++ RK4 step does not take a free-flyer "
                                 "base (its spring and its RKMK step are Python's)")
            return None
        module = _native.load()
        if module is None:
            if native:
                raise InputError(f"native=True, but the C++ RK4 step is unavailable: "
                                 f"{_native.failure() or 'FLEXCTRL_NATIVE=0'}")
            return None
        return module.Rk4Core(self._model, self._KD, self._Kq_rest)

    @property
    def native(self) -> bool:
        """Whether the RK4 step runs in C++."""
        return self._core is not None

    def __getstate__(self) -> dict:  # the C++ step is rebuilt on unpickling
        state = self.__dict__.copy()
        state["_core"] = state["_core"] is not None
        del state["_data"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._data = self._model.createData()
        self._core = self._native_core(None) if state["_core"] else None

    def _views(self) -> None:
        y = self._y
        y.flags.writeable = False  # and so are its views
        self._q, self._v = y[:self._nq], y[self._nq:]

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        r = self.robot
        self._end = None
        self._y = np.concatenate((r.check_configuration(q),
                                  _checks.vector(v, r.nv, "v (velocity)")))
        self._views()

    @property
    def y(self) -> np.ndarray:
        """The state ``[q; v]`` (nq + nv,), read-only."""
        return self._y

    def _set_state(self, y: np.ndarray) -> None:
        """Take the state ``y`` (nq + nv,) reached outside :meth:`integrate` (by the C++
        loop of :mod:`flexctrl.sim.compiled_loop`, which drives this plant's C++ step)."""
        self._end = None
        self._y = y
        self._views()

    #: (tau, f_ext, v_dot) at the end of the last one-piece C++ step, or None
    _end: tuple | None = None

    def acceleration(self, tau: np.ndarray, f_ext: np.ndarray) -> np.ndarray:
        y = self._y
        end = self._end
        if end is not None:
            try:
                same = end[0] == tau.tolist() and end[1] == f_ext.tolist()
            except AttributeError:  # not arrays: computed below
                same = False
            if same:  # computed with the step, at this state, from the same inputs
                return end[2].copy()  # the caller's to change
        if self._core is not None:
            try:
                return self._core.acceleration(y, f_ext, tau)
            except Exception:
                return self._core.acceleration(y, *_arrays(f_ext, tau))
        u = np.concatenate((f_ext, tau)) + self._Kq_rest
        if self._K_free is not None:
            u = u - self._spring(y[:self._nq])
        return pin.aba(self._model, self._data, y[:self._nq], y[self._nq:], u - self._KD @ y)

    def _spring(self, q: np.ndarray) -> np.ndarray:
        """A free-flyer base's spring force (nv,), zero on the arm: the gradient of the
        potential :math:`U = \\tfrac12 d^T K_b d`, :math:`d` the base twist (base frame)
        from the rest pose to ``q`` (``pin.difference``), i.e. :math:`J_d^T K_b d` with
        :math:`J_d` = ``pin.dDifference`` (so the spring is conservative; at rest
        :math:`J_d = I`)."""
        model, rest, k = self._model, self.robot.q_rest, self.robot.k
        d = pin.difference(model, rest, q)[:k]
        J = pin.dDifference(model, rest, q, pin.ArgumentPosition.ARG1)[:k, :k]
        out = np.zeros(self.robot.nv)
        out[:k] = J.T @ (self._K_free @ d)
        return out

    def integrate(self, t_start: float, t_end: float, tau: np.ndarray,
                  force: ForceProfile) -> None:
        core = self._core
        if core is not None and t_end - t_start <= self._one_step:  # the usual case
            h = t_end - t_start
            fa, fm, fb = force(t_start, 1), force(t_start + 0.5 * h, 1), force(t_end, -1)
            try:
                out = core.step_measured(self._y, h, fa, fm, fb, tau)
            except Exception:  # e.g. a profile that returns lists: as the Python step does
                fa, fm, fb, tau = _arrays(fa, fm, fb, tau)
                out = core.step_measured(self._y, h, fa, fm, fb, tau)
            # the step's end acceleration under (tau, fb) came with it: what the
            # simulator's accelerometer reads next (acceleration() returns it)
            at = self._nq + self.robot.nv
            self._y = out[:at]
            self._end = (tau.tolist(), fb.tolist(), out[at:])
            self._views()
            return
        self._end = None
        Kq_rest, rk4 = self._Kq_rest, self._rk4
        y = self._y
        steps = max(1, math.ceil((t_end - t_start) / self.integration_step - 1e-9))
        if core is not None:  # the C++ step builds the stage inputs itself
            h = (t_end - t_start) / steps
            for s in range(steps):
                ta = t_start + s * h
                tb = t_end if s == steps - 1 else ta + h
                y = core.step(y, h, *_arrays(force(ta, 1), force(ta + 0.5 * h, 1),
                                             force(tb, -1), tau))
            self._y = y
            self._views()
            return
        if steps == 1:  # the common case: one step per control period
            h = t_end - t_start
            fa, fm, fb = force(t_start, 1), force(t_start + 0.5 * h, 1), force(t_end, -1)
            ua = np.concatenate((fa, tau)) + Kq_rest
            if fa is fm and fm is fb:  # a constant force returns the same array
                y = rk4(y, h, ua, ua, ua)
            else:
                y = rk4(y, h, ua, np.concatenate((fm, tau)) + Kq_rest,
                        np.concatenate((fb, tau)) + Kq_rest)
        else:
            h = (t_end - t_start) / steps
            for s in range(steps):
                ta = t_start + s * h
                tb = t_end if s == steps - 1 else ta + h
                fa, fm, fb = force(ta, 1), force(ta + 0.5 * h, 1), force(tb, -1)
                y = rk4(y, h, np.concatenate((fa, tau)) + Kq_rest,
                        np.concatenate((fm, tau)) + Kq_rest,
                        np.concatenate((fb, tau)) + Kq_rest)
        self._y = y
        self._views()

    @property
    def _rk4(self):
        """The Python RK4 step: on plain vectors, or along pin.integrate (Lie groups)."""
        return self._rk4_vector if self.robot.is_euclidean else self._rk4_lie

    def _rk4_vector(self, y: np.ndarray, h: float, ua: np.ndarray, um: np.ndarray,
                    ub: np.ndarray) -> np.ndarray:
        # written out because this is the simulator's hot path
        model, data, nq, KD, aba = self._model, self._data, self._nq, self._KD, pin.aba
        hh = 0.5 * h
        v1 = y[nq:]
        k1 = np.concatenate((v1, aba(model, data, y[:nq], v1, ua - KD @ y)))
        y2 = y + hh * k1
        v2 = y2[nq:]
        k2 = np.concatenate((v2, aba(model, data, y2[:nq], v2, um - KD @ y2)))
        y3 = y + hh * k2
        v3 = y3[nq:]
        k3 = np.concatenate((v3, aba(model, data, y3[:nq], v3, um - KD @ y3)))
        y4 = y + h * k3
        v4 = y4[nq:]
        k4 = np.concatenate((v4, aba(model, data, y4[:nq], v4, ub - KD @ y4)))
        return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)

    def _rk4_lie(self, y: np.ndarray, h: float, ua: np.ndarray, um: np.ndarray,
                 ub: np.ndarray) -> np.ndarray:
        model, data, nq, KD = self._model, self._data, self._nq, self._KD
        nv = self.robot.nv

        spring = self._spring if getattr(self, "_K_free", None) is not None else None

        def accel(z: np.ndarray, u: np.ndarray) -> np.ndarray:
            if spring is not None:
                u = u - spring(z[:nq])
            return pin.aba(model, data, z[:nq], z[nq:], u - KD @ z)

        def advance(z: np.ndarray, c: float, dz: np.ndarray) -> np.ndarray:
            return np.concatenate((pin.integrate(model, z[:nq], c * dz[:nv]), z[nq:] + c * dz[nv:]))

        if self.robot.free_flyer:
            return self._rkmk4(y, h, ua, um, ub, accel)
        k1 = np.concatenate((y[nq:], accel(y, ua)))
        y2 = advance(y, 0.5 * h, k1)
        k2 = np.concatenate((y2[nq:], accel(y2, um)))
        y3 = advance(y, 0.5 * h, k2)
        k3 = np.concatenate((y3[nq:], accel(y3, um)))
        y4 = advance(y, h, k3)
        k4 = np.concatenate((y4[nq:], accel(y4, ub)))
        return advance(y, h / 6.0, k1 + 2.0 * (k2 + k3) + k4)

    def _rkmk4(self, y: np.ndarray, h: float, ua: np.ndarray, um: np.ndarray,
               ub: np.ndarray, accel) -> np.ndarray:
        """RK4 of Munthe-Kaas for a free-flyer base (SE(3) is not commutative): the
        configuration's stages are ``pin.integrate(q, xi)`` and their velocities are
        mapped back to the tangent at ``q`` through the inverse of
        ``pin.dIntegrate(q, xi)`` (the dexp^-1 of RKMK), which keeps the step's order 4
        (without it, the base pose loses two orders and the momentum drifts)."""
        model, nq, nv = self._model, self._nq, self.robot.nv
        q0, v0 = y[:nq], y[nq:]
        arg = pin.ArgumentPosition.ARG1

        def stage(xi: np.ndarray, v: np.ndarray, u: np.ndarray):
            q = pin.integrate(model, q0, xi)
            a = accel(np.concatenate((q, v)), u)
            if not xi.any():
                return v, a
            return np.linalg.solve(pin.dIntegrate(model, q0, xi, arg), v), a

        k1, a1 = stage(np.zeros(nv), v0, ua)
        k2, a2 = stage(0.5 * h * k1, v0 + 0.5 * h * a1, um)
        k3, a3 = stage(0.5 * h * k2, v0 + 0.5 * h * a2, um)
        k4, a4 = stage(h * k3, v0 + h * a3, ub)
        xi = (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return np.concatenate((pin.integrate(model, q0, xi),
                               v0 + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)))

    def describe(self) -> dict:
        return {"type": "PinocchioPlant", "integrator": "RK4",
                "integration_step": self.integration_step, "pinocchio": pin.__version__,
                "step": "C++" if self._core is not None else "Python"}


def _arrays(*values) -> tuple[np.ndarray, ...]:
    """Float arrays for the C++ step (which takes nothing else)."""
    return tuple(np.asarray(x, dtype=float) for x in values)


def as_plant(plant: Plant | str, robot: FlexibleBaseRobot, integration_step: float | None,
             control_period: float) -> Plant:
    """The plant ``simulate`` drives: ``"pinocchio"`` (default), ``"mujoco"`` (the
    ``[mujoco]`` extra) or a :class:`Plant` of the same robot."""
    if isinstance(plant, Plant):
        if integration_step is not None:
            raise InputError("integration_step belongs to the plant: pass it when "
                             "constructing the plant object, not to simulate()")
        if plant.robot is not robot:
            raise InputError(f"the plant simulates {plant.robot.name!r}, not the robot "
                             f"{robot.name!r} given to simulate()")
        return plant
    if plant == "pinocchio":
        return PinocchioPlant(robot, control_period if integration_step is None
                              else integration_step)
    if plant == "mujoco":
        try:
            from .mujoco_plant import MujocoPlant
        except ImportError as exc:
            raise InputError(f"plant='mujoco' needs the mujoco package: pip install "
                             f"'flexctrl[mujoco]' ({exc})") from None
        return MujocoPlant(robot) if integration_step is None else MujocoPlant(
            robot, timestep=integration_step)
    raise InputError(f"plant must be 'pinocchio', 'mujoco' or a flexctrl.sim.Plant, got "
                     f"{plant!r}")
