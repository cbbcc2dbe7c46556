"""A switch with hysteresis on the dynamic-singularity measure ``|det A|``, shared by the
switching baselines :class:`~flexctrl.controllers.vs_switch_off.VSSwitchOff` ([7]) and
:class:`~flexctrl.controllers.vs_momentum_switch.VSMomentumSwitch` ([8]).

Both decide, at every control step and *before* solving, whether the state is in the
vicinity of a dynamic singularity, from :math:`|\\det A|` with
:math:`A = [J_e; H_{bm}]` (kg m^3 for the paper robot) computed on the controller's
model at that step's measured state.
"""

from __future__ import annotations

import math

import numpy as np

from ... import _checks
from ...controllers import ControlOutput
from ...errors import InputError
from ...model.state import RobotState
from ...sim.signals import SWITCH_MEASURE, VS_ACTIVE
from ...solvers.linalg import singularity_measure
from ...tasks import EndTipTask


class Hysteresis:
    """VS on/off from :math:`|\\det A|` with two thresholds.

    The switch starts *on* (VS active) before the first step. At each step, with
    :math:`d = |\\det A|`:

    * on -> off when :math:`d <` ``threshold_off``;
    * off -> on when :math:`d \\ge` ``threshold_on``;
    * otherwise the state is kept.

    ``threshold_on = threshold_off`` (the default) is the switch without hysteresis:
    on exactly where :math:`d \\ge` ``threshold_off``.

    Args:
        threshold_off: below this ``|det A|`` the switch turns off, kg m^3 (> 0).
        threshold_on: at or above this ``|det A|`` it turns on again, kg m^3
            (>= ``threshold_off``; default: ``threshold_off``).

    Attributes:
        active: the current state (True: VS on).
        switches: ``[(t, active), ...]``: each change, with the time (s) of the step
            at which it took effect and the new state. A switch off at the first step
            (a singular start) is recorded too.
    """

    def __init__(self, threshold_off: float, threshold_on: float | None = None) -> None:
        self.threshold_off = _checks.positive(threshold_off, "threshold_off")
        self.threshold_on = (self.threshold_off if threshold_on is None
                             else _checks.positive(threshold_on, "threshold_on"))
        if self.threshold_on < self.threshold_off:
            raise InputError(f"threshold_on ({self.threshold_on:g}) must be >= threshold_off "
                             f"({self.threshold_off:g}): hysteresis turns VS on again only "
                             "farther from the singularity than where it turned it off")
        self.reset()

    def reset(self) -> None:
        """Back to *on*, with no switches recorded."""
        self.active = True
        self.switches: list[tuple[float, bool]] = []

    def update(self, t: float, measure: float) -> bool:
        """The state at time ``t`` (s) for :math:`|\\det A|` = ``measure``."""
        if not math.isfinite(measure):
            raise InputError(f"|det A| is not finite at t = {t:.6g} s")
        if self.active and measure < self.threshold_off:
            self.active = False
            self.switches.append((float(t), False))
        elif not self.active and measure >= self.threshold_on:
            self.active = True
            self.switches.append((float(t), True))
        return self.active

    def describe(self) -> dict:
        """Thresholds and the recorded switches (JSON-serializable)."""
        return {"threshold_off": self.threshold_off, "threshold_on": self.threshold_on,
                "switch_times": [t for t, _ in self.switches],
                "switched_to": ["on" if a else "off" for _, a in self.switches]}


class SwitchingMixin:
    """For a :class:`~flexctrl.controllers.vs.VSController` subclass: updates
    :attr:`switch` from :math:`|\\det A|` before each solve, logs ``vs_active`` (1/0)
    and ``switch_measure`` (the ``|det A|`` the decision used, kg m^3), and adds the
    switch record to :meth:`describe`."""

    switch: Hysteresis
    end_tip: EndTipTask

    def measure(self, state: RobotState) -> float:
        """:math:`|\\det [J_e; H_{bm}]|` at ``state`` (kg m^3 for the paper robot)."""
        return abs(singularity_measure(np.concatenate((self.end_tip.rows(state), state.H_bm))))

    def reset(self, state0: RobotState | None = None) -> None:
        super().reset(state0)  # type: ignore[misc]  # the VSController's, by the MRO
        self.switch.reset()

    def compute(self, t: float, state: RobotState) -> ControlOutput:
        d = self.measure(state)
        active = self.switch.update(t, d)
        out = super().compute(t, state)  # type: ignore[misc]  # the VSController's
        return ControlOutput(out.tau, {**out.log, VS_ACTIVE: float(active), SWITCH_MEASURE: d})

    def describe(self) -> dict:
        return {**super().describe(),  # type: ignore[misc]  # the VSController's
                "switch": self.switch.describe()}
