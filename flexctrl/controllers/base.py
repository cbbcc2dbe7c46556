"""What a controller is to the simulator: measurements in, joint torque out."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from .. import _checks
from .._warn import warn_outside
from ..errors import InputError
from ..model.state import RobotState


class FeedthroughWarning(RuntimeWarning):
    """A measured base acceleration would make the control loop unstable."""


def require_robot(robot, who: str) -> None:
    """Refuse, naming ``who``, anything but a mounted robot (a short name or a path is
    not one: :func:`flexctrl.mount_on_compliant_base` or :func:`flexctrl.load_robot`
    makes it)."""
    from ..model.robot import FlexibleBaseRobot

    if not isinstance(robot, FlexibleBaseRobot):
        raise InputError(f"{who} needs a FlexibleBaseRobot (fc.mount_on_compliant_base(...) or "
                         f"fc.load_robot(...)), got {type(robot).__name__} {robot!r:.60}")

if TYPE_CHECKING:
    from ..model.robot import FlexibleBaseRobot


class LogLayout:
    """Where each signal of a :class:`PackedLog` sits in its vector: ``where[name]`` is an
    index (a scalar signal) or a slice (a vector signal). One layout serves every step
    of a run (the simulator's record recognizes it by identity)."""

    __slots__ = ("names", "size", "where")

    def __init__(self, where: Mapping[str, int | slice], size: int) -> None:
        self.where = dict(where)
        self.names = tuple(self.where)
        self.size = int(size)


class PackedLog(Mapping):
    """A step's logged signals as one vector and its :class:`LogLayout`: a read-only
    mapping (name -> float or array view), which the simulator stores as one row."""

    __slots__ = ("layout", "vector")

    def __init__(self, layout: LogLayout, vector: np.ndarray) -> None:
        self.layout = layout
        self.vector = vector

    def __getitem__(self, key: str) -> float | np.ndarray:
        where = self.layout.where[key]
        return float(self.vector[where]) if isinstance(where, int) else self.vector[where]

    def __iter__(self):
        return iter(self.layout.names)

    def __len__(self) -> int:
        return len(self.layout.names)


@dataclass
class ControlOutput:
    """One control step's result.

    Attributes:
        tau: joint torque :math:`\\tau` (n,), N m, held until the next step.
        log: signals to record in the trajectory at this step (name -> scalar or
            array of fixed shape), e.g. ``det_A`` or ``beta``: a dict, or a
            :class:`PackedLog` (the compiled step's, stored as one row).
    """

    tau: np.ndarray
    log: Mapping[str, float | np.ndarray] = field(default_factory=dict)


class CompiledControl(Protocol):
    """What :meth:`Controller.compile` returns: the steps after a run's first."""

    def step(self, q: np.ndarray, v: np.ndarray,
             base_acceleration: np.ndarray | None) -> ControlOutput: ...


class Controller(ABC):
    """A controller of a flexible-base robot, called once per control period.

    It sees what a real controller sees: the joint positions and velocities (base
    included, as from an encoder and a deflection sensor) and the base acceleration
    as measured (see :func:`flexctrl.simulate`). It owns its own robot model, which
    may differ from the simulated plant.

    Subclasses implement :meth:`compute` on a :class:`RobotState`.

    Args:
        robot: the controller's model of the robot.
        base_acceleration: which base acceleration :math:`\\dot V_b` the state carries:
            ``"measured"`` (the paper's: what the simulator's accelerometer reports,
            sampled just before the control instant, i.e. produced by the previous
            period's torque) or ``"predicted"`` (the model's: the base row of Eq. (1)
            with the arm's reference acceleration and without the unknown external
            force, :attr:`RobotState.base_acceleration_gain`). A measurement one
            period old feeds back through Eq. (12) with the gain
            :attr:`RobotState.base_acceleration_feedthrough`; where that exceeds 1 the
            measured choice is unstable and the first step warns.
    """

    _compiled: CompiledControl | None = None  # see compile()
    _compile_pending = True

    def __init__(self, robot: FlexibleBaseRobot, *,
                 base_acceleration: Literal["measured", "predicted"] = "measured") -> None:
        require_robot(robot, type(self).__name__)
        if base_acceleration not in ("measured", "predicted"):
            raise InputError(f"base_acceleration must be 'measured' or 'predicted', got "
                             f"{base_acceleration!r}")
        self.robot = robot
        self.base_acceleration = base_acceleration
        self._checked_feedthrough = False
        self._fresh = True
        self._compiled = None
        self._compile_pending = True

    def __getstate__(self) -> dict:
        """Pickled (or copied) without a compiled step, which is made again after the
        next step (it holds C++ objects)."""
        state = self.__dict__.copy()
        state["_compiled"] = None
        state["_compile_pending"] = True
        return state

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget the last run (the simulator calls ``reset()`` before each run).

        With ``state0``, the run's first state, what the controller takes from the start
        (a target held where the end-tip is, the static load, a gain chosen from the
        base mode) is taken from it now. Without, the first :meth:`step` calls
        ``reset(state)`` with its own state: the one place where that happens."""
        self._checked_feedthrough = False
        self._fresh = state0 is None
        self._compiled = None
        self._compile_pending = True

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray,
                 base_acceleration: np.ndarray) -> ControlOutput:
        """Torque for time ``t`` (s) from ``q`` (nq,), ``v`` (nv,) and the measured
        :math:`\\dot V_b` (k,), m/s^2; builds one :class:`RobotState` and hands it to
        :meth:`compute`.

        The inputs are checked here, at the door (shape, real and finite; an
        :class:`InputError` names the one that is wrong), so a wrong length or a NaN never
        surfaces as a Pinocchio or SVD error. With ``base_acceleration="predicted"`` the
        measured value is not used and may be ``None``.
        """
        robot = self.robot
        try:
            finite_time = math.isfinite(t)
        except TypeError:
            finite_time = False
        if not finite_time:
            raise InputError(f"t (time) must be a finite number of seconds, got {t!r}")
        q = _checks.vector(q, robot.nq, "q (configuration)", copy=False)
        v = _checks.vector(v, robot.nv, "v (velocity)", copy=False)
        if self.base_acceleration == "predicted":
            if base_acceleration is not None:
                _checks.vector(base_acceleration, robot.k, "base_acceleration", copy=False)
        else:
            base_acceleration = _checks.vector(base_acceleration, robot.k,
                                               "base_acceleration", copy=False)
        return self.step(t, q, v, base_acceleration)

    def step(self, t: float, q: np.ndarray, v: np.ndarray,
             base_acceleration: np.ndarray | None) -> ControlOutput:
        """:meth:`__call__` without its input checks, for callers that guarantee them:
        ``q`` (nq,) and ``v`` (nv,) finite float64 arrays, ``base_acceleration`` a finite
        (k,) float64 array (or None with ``base_acceleration="predicted"``). The simulator
        calls this - its state is such arrays by construction and is checked for
        finiteness every period - which saves the checks' microseconds per step. Read-only
        ``q`` and ``v`` are kept by the step's :class:`RobotState` without a copy, so a
        caller must not change them afterwards (the simulator's never change)."""
        compiled = self._compiled
        if compiled is not None:
            return compiled.step(q, v, base_acceleration)
        if self.base_acceleration == "predicted":
            state = RobotState(self.robot, q, v, "predicted", copy=False)
            if self._fresh:
                self.reset(state)
            return self._first_compiled(self.compute(t, state))
        assert base_acceleration is not None, "the measured base acceleration is given"
        state = RobotState(self.robot, q, v, base_acceleration, copy=False)
        if self._fresh:
            self.reset(state)
        if not self._checked_feedthrough:
            self._checked_feedthrough = True
            gain = state.base_acceleration_feedthrough
            if gain >= 1.0:
                warn_outside(
                    f"{type(self).__name__} on {self.robot.name!r} uses the measured base "
                    f"acceleration, whose one-period feedback through Eq. (12) has gain "
                    f"{gain:.3g} >= 1 here: the loop is unstable; pass "
                    "base_acceleration='predicted'", FeedthroughWarning)
        return self._first_compiled(self.compute(t, state))

    def _first_compiled(self, out: ControlOutput) -> ControlOutput:
        if self._compile_pending:  # the run's first step has latched what it takes
            self._compile_pending = False
            try:
                self._compiled = self.compile()
            except (ValueError, TypeError):  # what the C++ core refuses runs in Python
                self._compiled = None
        return out

    def compile(self) -> CompiledControl | None:
        """A compiled version of this controller's steps, made after a run's first step
        (when every parameter taken from the start is latched) and used for the rest of
        the run: an object whose ``step(q, v, base_acceleration)`` returns the
        :class:`ControlOutput` that :meth:`compute` would. None (the default): every
        step runs :meth:`compute`."""
        return None

    @abstractmethod
    def compute(self, t: float, state: RobotState) -> ControlOutput:
        """Torque and logged signals at time ``t`` (s) and ``state``."""

    def describe(self) -> dict:
        """A JSON-serializable description, stored with simulation results."""
        return {"type": type(self).__name__, "base_acceleration": self.base_acceleration}
