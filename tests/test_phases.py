"""PhaseSequence: switching by time and by predicate, factories, logs, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import flexctrl as fc
from flexctrl.controllers import Controller, ControlOutput
from flexctrl.controllers.phases import Phase, PhaseSequence
from flexctrl.paper.scenarios import paper_initial_configuration


class Constant(Controller):
    """Constant torque; logs its value and, optionally, an extra signal."""

    def __init__(self, robot, value, extra=None):
        super().__init__(robot)
        self.value = value
        self.extra = extra

    def compute(self, t, state):
        log = {"value": self.value}
        if self.extra:
            log[self.extra] = 1.0
        return ControlOutput(np.full(3, self.value), log)


def test_time_switches_and_factories(robot):
    seen = []

    def factory(t, state):
        seen.append((t, state.q.copy()))
        return Constant(robot, 2.0)

    seq = PhaseSequence(robot, [Phase("a", Constant(robot, 1.0, extra="only_a"), 0.05),
                                Phase("b", factory, 0.1),
                                Phase("c", Constant(robot, 3.0))])
    traj = fc.simulate(robot, seq, duration=0.15, q0=paper_initial_configuration(robot))
    t = traj.t
    np.testing.assert_array_equal(traj.signals["phase"], np.where(t < 0.05 - 1e-9, 0,
                                                                  np.where(t < 0.1 - 1e-9, 1, 2)))
    np.testing.assert_array_equal(traj.tau[:, 0], traj.signals["phase"] + 1.0)
    assert seq.switch_times == pytest.approx([0.0, 0.05, 0.1])
    assert len(seen) == 1 and seen[0][0] == pytest.approx(0.05)
    # a signal only one phase logs is NaN elsewhere
    only_a = traj.signals["only_a"]
    assert np.all(only_a[t < 0.05 - 1e-9] == 1.0) and np.all(np.isnan(only_a[t >= 0.05]))


def test_predicate_switch_fires_at_the_first_step_that_satisfies_it(robot):
    q0 = paper_initial_configuration(robot)

    def moved(t, state):  # the base has moved by 1 mm
        return abs(state.base_deflection[0]) > 1e-3

    seq = PhaseSequence(robot, [Phase("free", Constant(robot, 0.0), moved),
                                Phase("after", Constant(robot, 0.0))])
    traj = fc.simulate(robot, seq, duration=1.5, q0=q0, external_force=fc.Impulse())
    first = int(np.flatnonzero(np.abs(traj.base_deflection[:, 0]) > 1e-3)[0])
    switch = int(np.flatnonzero(traj.signals["phase"] == 1)[0])
    assert switch == first
    assert seq.switch_times[1] == pytest.approx(traj.t[first])


def test_a_sequence_restarts_with_the_simulation(robot):
    seq = PhaseSequence(robot, [Phase("a", Constant(robot, 1.0), 0.02),
                                Phase("b", Constant(robot, 2.0))])
    q0 = paper_initial_configuration(robot)
    fc.simulate(robot, seq, duration=0.05, q0=q0)
    traj = fc.simulate(robot, seq, duration=0.05, q0=q0)
    assert traj.signals["phase"][0] == 0.0 and seq.switch_times[0] == 0.0


@pytest.mark.parametrize(
    ("phases", "message"),
    [
        ([], "at least one phase"),
        ([("a", 2.0), ("b", 1.0), ("c", None)], "wrong order or overlap"),
        ([("a", 1.0), ("b", 1.0), ("c", None)], "wrong order or overlap"),
        ([("a", None), ("b", None)], "no switching condition but is not the last"),
        ([("a", float("nan")), ("b", None)], "finite"),
    ],
)
def test_bad_phase_lists(robot, phases, message):
    with pytest.raises(fc.InputError, match=message):
        PhaseSequence(robot, [Phase(n, Constant(robot, 0.0), u) for n, u in phases])
