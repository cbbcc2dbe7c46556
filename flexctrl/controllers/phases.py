"""Phase-sequenced control (Sec. 3): a strategy made of phases, each a controller
with its own references, left when its switching condition holds."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.robot import FlexibleBaseRobot
from ..model.state import RobotState
from ..sim.signals import PHASE
from .base import Controller, ControlOutput

#: A phase's controller, or a factory that builds it at the switch from the time
#: (s) and the state there (e.g. to start a spline at the current end-tip position).
ControllerOrFactory = Controller | Callable[[float, RobotState], Controller]
#: When to leave a phase: a time (s), or a predicate on (t, state).
SwitchCondition = float | Callable[[float, RobotState], bool] | None
#: Extra signals logged at every step: (t, state) -> {name: value}.
Monitor = Callable[[float, RobotState], Mapping[str, float | np.ndarray]]


@dataclass(frozen=True)
class Phase:
    """One phase of a strategy.

    Attributes:
        name: shown in logs and reports.
        controller: the phase's controller, or a factory ``(t, state) -> Controller``
            called when the phase begins.
        until: leave the phase at this time (s), or at the first control step at
            which this predicate holds; ``None`` for the last phase.
    """

    name: str
    controller: ControllerOrFactory
    until: SwitchCondition = None


class PhaseSequence(Controller):
    """Run phases in order; the switch is checked at every control step, before the
    step's torque is computed, so the new phase acts from the step that triggers it.

    Logs ``phase`` (index of the active phase), the active controller's signals, and
    the monitors' signals. Signals a phase does not log are NaN in the trajectory.

    Args:
        robot: the controller's model.
        phases: the phases, in order; time-based ``until`` must increase, and only the
            last phase may have ``until=None``.
        monitors: extra signals logged at every step.

    Attributes:
        switch_times: time at which each phase began (the first at the first step).
    """

    def __init__(self, robot: FlexibleBaseRobot, phases: Sequence[Phase],
                 monitors: Sequence[Monitor] = ()) -> None:
        super().__init__(robot)
        self.phases = tuple(phases)
        if not self.phases:
            raise InputError("a phase sequence needs at least one phase")
        for p in self.phases[:-1]:
            if p.until is None:
                raise InputError(f"phase {p.name!r} has no switching condition but is not the "
                                 "last phase")
        times = [float(p.until) for p in self.phases if isinstance(p.until, int | float)]
        if any(not math.isfinite(t) for t in times):
            raise InputError("phase switching times must be finite")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise InputError(f"phases are in the wrong order or overlap: switching times {times} "
                             "must increase")
        self.monitors = tuple(monitors)
        self.reset()

    def reset(self, state0: RobotState | None = None) -> None:
        super().reset(state0)
        self.index = 0
        self.active: Controller | None = None
        self.switch_times: list[float] = []

    @property
    def phase(self) -> Phase:
        """The active phase."""
        return self.phases[self.index]

    def _begin(self, t: float, state: RobotState) -> None:
        make = self.phase.controller
        self.active = make if isinstance(make, Controller) else make(t, state)
        if hasattr(self.active, "reset"):
            self.active.reset()
        self.switch_times.append(t)

    def _should_leave(self, t: float, state: RobotState) -> bool:
        until = self.phase.until
        if until is None:
            return False
        if isinstance(until, int | float):
            return t >= float(until) - 1e-12
        return bool(until(t, state))

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        if self.active is None:
            self._begin(t, state)
        while self.index < len(self.phases) - 1 and self._should_leave(t, state):
            self.index += 1
            self._begin(t, state)
        active = self.active
        assert active is not None, "a phase has begun"
        out = active.compute(t, state)
        log = dict(out.log)
        log[PHASE] = float(self.index)
        for monitor in self.monitors:
            log.update(monitor(t, state))
        return ControlOutput(out.tau, log)

    def describe(self) -> dict:
        return {"type": "PhaseSequence",
                "phases": [{"name": p.name,
                            "until": p.until if isinstance(p.until, int | float | None)
                            else getattr(p.until, "__name__", type(p.until).__name__)}
                           for p in self.phases]}
