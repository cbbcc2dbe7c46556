"""The compiled VS step: a generic VS controller's whole control period in one call of
flexctrl's C++ core (``VSStack``, ``cpp/stack.cpp``).

A :class:`~flexctrl.controllers.VSController` with a
:class:`~flexctrl.solvers.HierarchicalSolver` spends most of a step in Python glue: the
:class:`~flexctrl.model.state.RobotState`, each task's rows, drift and reference, the
levels' stacking, the torque of Eq. (12) and the logs. Once its first step has run in
Python (where every task latches its target, static load and gain, the reach is checked
and the measured base acceleration's feedthrough is checked), the controller hands the
rest of the run to :func:`compile_step`: the same arithmetic, statement by statement,
in C++, so that the two paths agree to round-off (``tests/test_controllers_fused.py``
checks 1e-12 per step). It applies where every task says how
(:meth:`~flexctrl.tasks.Task.compiled_spec`: an end-tip task holding a fixed point, one
that yields (:class:`~flexctrl.tasks.YieldingEndTipTask`), an imposed-force task
without a desired-force profile, a posture) on a robot that is not a free flyer
(continuous joints included), and where the C++ core is available (``FLEXCTRL_NATIVE=0``
turns it off). Anything else runs the Python step, as before.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import native as _native
from ..errors import InputError
from ..sim.signals import (
    BETA,
    CLAMPED,
    DET_A,
    DET_B,
    END_TIP_ERROR,
    F_M_REF,
    LEVEL_INDEX,
    LEVEL_SCALE,
    QDD_REF,
)
from ..solvers import HierarchicalSolver
from ..solvers.linalg import gram_root, singularity_measure
from ..tasks.task import same_arithmetic
from .base import ControlOutput, LogLayout, PackedLog

if TYPE_CHECKING:
    from .vs import VSController


class CompiledStep:
    """One control period of ``controller`` in C++: ``step(q, v, a_b)`` returns the same
    torque and signals as the controller's Python step, the signals as a
    :class:`~flexctrl.controllers.base.PackedLog` of the C++ step's vector."""

    def __init__(self, controller: VSController, core, n_levels: int, log_det_a: bool,
                 log_det_b: bool, error_size: int, force_size: int | None,
                 det_a_shape: tuple[int, int] | None = None,
                 det_b_shape: tuple[int, int] | None = None) -> None:
        self.controller = controller
        self._core = core
        self._predicted = controller.base_acceleration == "predicted"
        self._zeros = np.zeros(controller.robot.k)
        n, L = controller.robot.n, n_levels
        at = 2 * n + 2 * L  # [tau, qdd, measures, scales] then beta, clamped, ...
        error = slice(at + 2, at + 2 + error_size)
        force = slice(error.stop, error.stop + (force_size or 0))  # none without VS
        where: dict[str, int | slice] = {  # in the order of VSController.compute's log
            BETA: at, CLAMPED: at + 1, END_TIP_ERROR: error, QDD_REF: slice(n, 2 * n)}
        if log_det_a:
            where[DET_A] = force.stop
        if force_size is not None:
            where[F_M_REF] = force
        where[LEVEL_INDEX] = slice(2 * n, 2 * n + L)
        where[LEVEL_SCALE] = slice(2 * n + L, at)
        if log_det_b:
            where[DET_B] = force.stop + 1
        # det_A, det_B without a closed form: their matrices follow, and Python computes
        # them with the Python step's own functions (LAPACK's LU)
        at = force.stop + 2
        self._python_dets = []  # (where its value goes, its matrix, shape, measure)
        for i, shape, measure in ((force.stop, det_a_shape, singularity_measure),
                                  (force.stop + 1, det_b_shape, gram_root)):
            if shape is not None:
                size = shape[0] * shape[1]
                self._python_dets.append((i, slice(at, at + size), shape, measure))
                at += size
        self.layout = LogLayout(where, at)
        self._tau = slice(0, n)
        self.last: tuple | None = None

    def step(self, q: np.ndarray, v: np.ndarray, base_acceleration: np.ndarray | None
             ) -> ControlOutput:
        if self._predicted:
            a = self._zeros
        elif base_acceleration is None:
            raise InputError(f"{self.controller.name} uses the measured base acceleration: "
                             "give it (k,), m/s^2 or rad/s^2")
        else:
            a = base_acceleration
        self.last = (0.0, q, v, base_acceleration)  # for VSController.task_rows
        out = self._core.step(q, v, a)
        for i, where, shape, measure in self._python_dets:
            out[i] = measure(out[where].reshape(shape))
        return ControlOutput(out[self._tau], PackedLog(self.layout, out))

    @property
    def native_stack(self):
        """The C++ step (``VSStack``) that :func:`flexctrl.sim.compiled_loop` drives for
        many periods at once; its rows go through :meth:`finish` and :attr:`layout`."""
        return self._core

    def finish(self, rows: np.ndarray) -> np.ndarray:
        """The C++ step's vectors of several periods (one per row, changed in place),
        completed as :meth:`step` completes one: det_A and det_B where Python computes
        them."""
        for i, where, shape, measure in self._python_dets:
            rows[:, i] = [measure(row.reshape(shape)) for row in rows[:, where]]
        return rows


def compile_step(controller: VSController) -> CompiledStep | None:
    """The compiled step of ``controller`` with its tasks' parameters as latched now (call
    it after the run's first step), or None where it does not apply (see the module
    docstring)."""
    from .vs import VSController

    robot = controller.robot
    solver = controller.solver
    if not isinstance(solver, HierarchicalSolver) or solver._core() is None or \
            type(solver).solve is not HierarchicalSolver.solve:
        return None
    if not same_arithmetic(controller, VSController, ("step", "compute", "_evaluate")):
        return None  # a subclass with its own step
    det_b = controller._compiled_det_b()
    if det_b is False:
        return None  # logs of its own (extra_log) that the compiled step does not make
    if robot.free_flyer or controller._orientation is not None:
        return None
    module = _native.load()
    kernel = robot.workspace.kernel(robot)
    if module is None or kernel is None:
        return None
    given = [task.compiled_spec() for task in controller.tasks]
    end_tip_spec = controller.end_tip.compiled_spec()
    specs = [spec for spec in given if spec is not None and spec["kind"] in _ADD]
    codes = solver.native_codes()
    if len(specs) != len(given) or end_tip_spec is None or codes is None:
        return None  # a task whose step needs Python, or a level the core does not know
    core = module.VSStack(kernel, controller.base_acceleration == "predicted", *codes,
                          float(solver.rcond))
    slot = 0
    for level, tasks in enumerate(controller.levels):
        for _ in tasks:
            spec = specs[slot]
            slot += 1
            _ADD[spec["kind"]](core, level, spec)
    slots = controller._slot
    end_tip = controller._end_tip_slot
    S, point = end_tip_spec["S"], end_tip_spec["point"]
    det_b_path = -1 if det_b is None or isinstance(det_b, bool) else slots[det_b]
    force = controller.imposed_force
    log_det_a = force is not None and bool(controller._log_det_a)
    n, m_e = robot.n, controller.end_tip.dimension
    a_shape = (m_e + force.dimension, n) if log_det_a and force is not None else None
    b_shape = None
    if det_b_path >= 0 and force is not None:
        b_shape = (controller.tasks[det_b_path].dimension + force.dimension, n)
    a_matrix = a_shape is not None and not _closed_form(*a_shape)
    b_matrix = b_shape is not None and not _closed_form(*b_shape)
    core.set_logs(-1 if end_tip is None else end_tip, _f(S), _f(point),
                  -1 if force is None else slots[force], log_det_a, a_matrix, det_b_path,
                  b_matrix)
    return CompiledStep(controller, core, len(controller.levels), log_det_a,
                        det_b_path >= 0, m_e, None if force is None else force.dimension,
                        a_shape if a_matrix else None, b_shape if b_matrix else None)


def _closed_form(m: int, n: int) -> bool:
    """Whether :func:`~flexctrl.solvers.linalg.singularity_measure` and
    :func:`~flexctrl.solvers.linalg.gram_root` of an m x n matrix take a closed form
    (the C++ step computes those alike) rather than LAPACK's LU."""
    return n <= 3 if m == n else min(m, n) <= 2


def _f(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


def _end_tip(core, level: int, spec: dict) -> None:
    core.add_end_tip(level, _f(spec["S"]), _f(spec["point"]), _f(spec["K_p"]), _f(spec["K_v"]))


def _yielding_end_tip(core, level: int, spec: dict) -> None:
    core.add_yielding_end_tip(level, _f(spec["S"]), _f(spec["point"]), _f(spec["K_p"]),
                              _f(spec["K_v"]),
                              _f(spec["U"]), _f(spec["Delta"]), _f(spec["omega"]),
                              _f(spec["wall"]), list(spec["axes"]), _f(spec["G_b"]),
                              _f(spec["base0"]), _f(spec["limits"]))


def _imposed_force(core, level: int, spec: dict) -> None:
    load, metric = spec["static_load"], spec["metric"]
    core.add_imposed_force(level, list(spec["axes"]), _f(spec["G_b"]), bool(spec["diagonal"]),
                           _f(spec["v_b_des"]), _f(np.zeros(0) if load is None else load),
                           _f(np.zeros((0, 0)) if metric is None else metric))


def _posture(core, level: int, spec: dict) -> None:
    core.add_posture(level, _f(spec["nominal"]), _f(spec["K_p"]), _f(spec["K_v"]))


#: the task kinds the C++ step evaluates (Task.compiled_spec()["kind"])
_ADD = {"end_tip": _end_tip, "yielding_end_tip": _yielding_end_tip,
        "imposed_force": _imposed_force, "posture": _posture}
