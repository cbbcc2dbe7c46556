"""Many control periods in one C++ call: a compiled VS step driving the Pinocchio
plant's C++ RK4 step, with no Python between the periods (``run_periods``,
``cpp/loop.cpp``).

:func:`~flexctrl.sim.simulate`'s loop (:mod:`flexctrl.sim.loop`) hands a stretch of
periods to :class:`CompiledPeriods` when the controller's step is compiled
(:mod:`flexctrl.controllers.fused`; from the run's second step on), the plant is a
:class:`~flexctrl.sim.plant.PinocchioPlant` with its C++ step, each period is one RK4
step that crosses no breakpoint of the force (rule 3 of :mod:`flexctrl.sim.plant`),
the force is a pure function of time that can be sampled ahead
(:meth:`~flexctrl.sim.profiles.TimeProfile.samples_exactly`: the built-in piecewise-constant
profiles; not a function of the user's, which may keep state or fail late), and no torque
limit is set. Each period makes the calls the Python loop makes, in its order and on the
same numbers (the force sampled beforehand, one stretch of at most :data:`MAX_PERIODS`
periods at a time), so the trajectory is the same bit for bit
(``tests/test_sim_compiled_loop.py``). A period that would end the run (a non-finite
torque, a state out of bounds, an exception) is left to the Python loop, which runs it
again and reports it.

:data:`ENABLED` (True) switches it off for a comparison; ``FLEXCTRL_NATIVE=0`` too.
"""

from __future__ import annotations

import numpy as np

from .. import native as _native
from ..controllers.base import Controller
from ..controllers.fused import CompiledStep
from .plant import PinocchioPlant, Plant
from .profiles import TimeProfile

#: Whether :func:`~flexctrl.sim.simulate` may run stretches of periods in C++ (the results
#: are the same; False keeps one Python iteration per period, the reference).
ENABLED = True

#: The most periods one C++ call runs: it bounds the force samples taken ahead and the
#: call's result blocks (about 1 MB per 1000 periods for the Panda's 6-DOF stack).
MAX_PERIODS = 2000


class CompiledPeriods:
    """The stretches of a run's grid that C++ may run, and the call that runs one.

    Args:
        plant: the run's plant (its C++ RK4 step).
        times: the control instants, s (n_periods + 1,).
        plain: per period, whether it is one RK4 step crossing no breakpoint (n_periods,).
        y_center, y_bound: the state bounds of the loop (nq + nv,).
        run_periods: the C++ function.
    """

    def __init__(self, plant: PinocchioPlant, times: np.ndarray, plain: np.ndarray,
                 y_center: np.ndarray, y_bound: np.ndarray, run_periods) -> None:
        self.plant = plant
        self.times = times
        self.y_center, self.y_bound = y_center, y_bound
        self._run = run_periods
        # the periods C++ may not run, and the grid's end
        self._stops = np.append(np.flatnonzero(~plain), plain.size)

    def stretch(self, i: int) -> int:
        """The end of the stretch C++ may run from period ``i`` (``i``: none): the first
        period at or after ``i`` that it may not run, at most :data:`MAX_PERIODS` on."""
        stop = int(self._stops[np.searchsorted(self._stops, i)])
        return min(stop, i + MAX_PERIODS)

    def run(self, stack, compiled, i: int, j: int, y: np.ndarray, a: np.ndarray, force,
            record) -> tuple[int, np.ndarray, np.ndarray]:
        """Periods ``i <= p < j`` from the state ``y`` and measured base acceleration ``a``
        at ``t_i``, recorded in ``record``: returns the number of periods run (fewer than
        ``j - i`` where the next one is the Python loop's), the state and acceleration
        reached."""
        plant = self.plant
        t = self.times[i:j]
        h = self.times[i + 1:j + 1] - t
        fa = force.sample(t, 1)
        fm = force.sample(t + 0.5 * h, 1)  # t_start + 0.5 * h, as PinocchioPlant.integrate
        fb = force.sample(self.times[i + 1:j + 1], -1)
        done, Y, TAU, A, LOG, y_end, a_end = self._run(
            stack, plant._core, self.times[i:j + 1], y, a, fa, fm, fb, self.y_center,
            self.y_bound)
        if done:
            stop, rows = i + done, j - i
            # eigenpy returns a one-column or one-row matrix as a vector: hence the reshapes
            record.y[i:stop] = Y.reshape(rows, -1)[:done]
            record.tau[i:stop] = TAU.reshape(rows, -1)[:done]
            record.f[i:stop] = fa[:done]
            A = A.reshape(rows, -1)
            record.a[i:stop] = A[:done]
            record.log_rows(i, compiled.layout, compiled.finish(LOG.reshape(rows, -1)[:done]))
            nq = plant.robot.nq
            last = record.y[stop - 1]
            compiled.last = (0.0, last[:nq].copy(), last[nq:].copy(), A[done - 1].copy())
            plant._set_state(y_end)
        return done, y_end, a_end


def compiled_periods(plant: Plant, controller, force: TimeProfile, times: np.ndarray,
                     inner: dict, limits, y_center: np.ndarray, y_bound: np.ndarray
                     ) -> CompiledPeriods | None:
    """The :class:`CompiledPeriods` of a run, or None where none can run in C++ (see the
    module docstring; the controller's compiled step is checked per stretch, since it is
    made by the run's first step)."""
    if not ENABLED or limits is not None or not isinstance(controller, Controller):
        return None
    if type(controller).step is not Controller.step or "step" in vars(controller):
        return None  # a step of its own (a subclass's, or one set on the instance)
    if not force.samples_exactly():
        return None  # a force the Python loop must call time by time
    if type(plant) is not PinocchioPlant or plant._core is None:
        return None  # a subclass may integrate otherwise
    module = _native.load()
    run = getattr(module, "run_periods", None)
    if run is None:
        return None
    steps = np.diff(times)
    plain = steps <= plant._one_step
    for i in inner:
        plain[i] = False
    return CompiledPeriods(plant, times, plain, y_center, y_bound, run)


def native_stack(controller):
    """The compiled step of ``controller`` and its C++ stack, or (None, None): only the
    library's own :class:`~flexctrl.controllers.fused.CompiledStep` (a subclass may step
    otherwise)."""
    compiled = getattr(controller, "_compiled", None)
    if type(compiled) is not CompiledStep:
        return None, None
    return compiled, compiled.native_stack
