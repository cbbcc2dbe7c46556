"""What a controller is to the simulator: measurements in, joint torque out."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..state import RobotState

if TYPE_CHECKING:
    from ..robot import FlexibleBaseRobot


@dataclass
class ControlOutput:
    """One control step's result.

    Attributes:
        tau: joint torque :math:`\\tau` (n,), N m, held until the next step.
        log: signals to record in the trajectory at this step (name -> scalar or
            array of fixed shape), e.g. ``det_A`` or ``beta``.
    """

    tau: np.ndarray
    log: Mapping[str, float | np.ndarray] = field(default_factory=dict)


class Controller(ABC):
    """A controller of a flexible-base robot, called once per control period.

    It sees what a real controller sees: the joint positions and velocities (base
    included, as from an encoder and a deflection sensor) and the base acceleration
    as measured (see :func:`flexctrl.simulate`). It owns its own robot model, which
    may differ from the simulated plant.

    Subclasses implement :meth:`compute` on a :class:`RobotState`.

    Args:
        robot: the controller's model of the robot.
    """

    def __init__(self, robot: FlexibleBaseRobot) -> None:
        self.robot = robot

    def reset(self) -> None:  # noqa: B027 - optional hook, most controllers are stateless
        """Forget any internal state; called by the simulator before a run."""

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray,
                 base_acceleration: np.ndarray) -> ControlOutput:
        """Torque for time ``t`` (s) from ``q``, ``v`` and the measured
        :math:`\\dot V_b`. The simulator has checked the inputs; this builds one
        :class:`RobotState` and hands it to :meth:`compute`."""
        return self.compute(t, RobotState(self.robot, q, v, base_acceleration))

    @abstractmethod
    def compute(self, t: float, state: RobotState) -> ControlOutput:
        """Torque and logged signals at time ``t`` (s) and ``state``."""

    def describe(self) -> dict:
        """A JSON-serializable description, stored with simulation results."""
        return {"type": type(self).__name__}
