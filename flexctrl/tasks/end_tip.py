"""The end-tip acceleration task, Eq. (6), with the PD reference of Sec. 4."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..model.directions import world_directions
from ..model.state import RobotState
from .targets import EndTipTarget, HoldPosition
from .task import Task, TaskRows, same_arithmetic

#: what the step calls (the compiled step reproduces these)
_STEP_METHODS = ("rows", "drift", "error", "reference", "_reference_and_error", "_select",
                 "evaluate")


def _axis_slice(S: np.ndarray) -> slice | None:
    """A slice when S picks consecutive world axes in order (``"xy"``, ``"y"``), so
    that selecting is a view instead of a product."""
    rows = [np.flatnonzero(row) for row in S]
    if not all(r.size == 1 and S[i, r[0]] == 1.0 for i, r in enumerate(rows)):
        return None
    idx = [int(r[0]) for r in rows]
    if idx != list(range(idx[0], idx[0] + len(idx))):
        return None
    return slice(idx[0], idx[0] + len(idx))


class EndTipTask(Task):
    """End-tip acceleration task, Eq. (6), along selected world directions S.

    .. math::

        S \\dot v_e = S J_e \\ddot q + S (\\dot J \\dot q + J_{eb} \\dot V_b),

    with the PD reference of Sec. 4,

    .. math::

        \\dot v_e^{ref} = S \\dot v_e^{des} + K_v S (v_e^{des} - v_e)
                         + K_p S (x_e^{des} - x_e).

    Rows: :math:`S J_e` (m x n, m/rad). Drift: :math:`S(\\dot J \\dot q + J_{eb}\\dot V_b)`,
    m/s^2, where :math:`J_{eb} \\dot V_b` is the measured base acceleration seen at
    the end-tip (for the paper's x base, :math:`[\\dot v_b, 0]`). Reference: m/s^2.
    With a predicted base acceleration :math:`\\dot V_b = a_0 + G \\ddot q` the rows
    are :math:`S (J_e + J_{eb} G)` and the drift uses :math:`a_0`.

    Args:
        target: desired end-tip motion (an :class:`EndTipTarget`), a fixed world
            point (3,), m, to hold, or ``None`` to hold the end-tip position of the
            first state evaluated after :meth:`reset` (the start of a run).
        K_p: position gain (m x m, or scalar / m-vector for a diagonal), 1/s^2, PSD.
        K_v: velocity gain, 1/s, PSD.
        directions: world directions of the task (``"xy"`` for the planar robot).
        name: name used in logs.
    """

    def __init__(self, target: EndTipTarget | ArrayLike | None, K_p: ArrayLike, K_v: ArrayLike,
                 directions: str | ArrayLike = "xy", name: str = "end_tip") -> None:
        self.selection = world_directions(directions)
        self.dimension = self.selection.shape[0]
        self._slice = _axis_slice(self.selection)
        self._latch = target is None
        self.target: EndTipTarget | None = (
            None if target is None else target if isinstance(target, EndTipTarget)
            else HoldPosition(target))
        m = self.dimension
        self.K_p = _checks.positive_semidefinite(K_p, m, f"{name} position gain K_p")
        self.K_v = _checks.positive_semidefinite(K_v, m, f"{name} velocity gain K_v")
        self._kp, self._kv = _checks.diagonal_or_none(self.K_p), _checks.diagonal_or_none(self.K_v)
        self._hold = self.target.position if isinstance(self.target, HoldPosition) else None
        self.name = name

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget a held target taken from an earlier run; with ``state0``, hold the
        end-tip where it is in it."""
        if self._latch:
            self.target = self._hold = None
            if state0 is not None:
                self._latch_target(state0)

    def _latch_target(self, state: RobotState) -> EndTipTarget:
        target = HoldPosition(state.end_tip_position)
        self.target, self._hold = target, target.position
        return target

    def _select(self, x: np.ndarray) -> np.ndarray:
        return x[self._slice] if self._slice is not None else self.selection @ x

    def rows(self, state: RobotState) -> np.ndarray:
        gain = state.base_acceleration_gain
        if gain is None:
            return self._select(state.end_tip_jacobian)
        # a predicted base acceleration a0 + G qdd moves the end-tip too:
        # the generalized Jacobian J_e + J_eb G (the C++ state kernel's, where it ran)
        J = state.end_tip_generalized_jacobian
        if J is None:
            J = state.end_tip_jacobian + state.end_tip_base_jacobian @ gain
        return self._select(J)

    def drift(self, state: RobotState) -> np.ndarray:
        return self._select(state.end_tip_bias_acceleration)

    def error(self, state: RobotState, t: float) -> np.ndarray:
        """Position error :math:`S(x_e^{des} - x_e)` (m,), m."""
        target = self.target if self.target is not None else self._latch_target(state)
        x_des = self._hold if self._hold is not None else target(t)[0]
        return self._select(x_des - state.end_tip_position)

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        return self._reference_and_error(state, t)[0]

    def _reference_and_error(self, state: RobotState, t: float) -> tuple[np.ndarray, np.ndarray]:
        sel = self._select
        target = self.target if self.target is not None else self._latch_target(state)
        diagonal = self._kp is not None and self._kv is not None  # the usual case
        if self._hold is not None and diagonal:  # a fixed point: no v_des, a_des terms
            ex = sel(self._hold - state.end_tip_position)
            return self._kp * ex - self._kv * sel(state.end_tip_velocity), ex
        x_des, v_des, a_des = target(t)
        ev = sel(v_des - state.end_tip_velocity)
        ex = sel(x_des - state.end_tip_position)
        if diagonal:
            return sel(a_des) + self._kv * ev + self._kp * ex, ex
        return sel(a_des) + self.K_v @ ev + self.K_p @ ex, ex

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        """Rows, drift, reference and the position error :math:`S(x_e^{des} - x_e)`."""
        ref, err = self._reference_and_error(state, t)
        return TaskRows(self.name, self.rows(state), self.drift(state), ref, err)

    def compiled_spec(self) -> dict | None:
        """``{"kind": "end_tip", S, point, K_p, K_v}`` while the task holds a fixed point
        with diagonal gains (a moving target's reference needs Python)."""
        if not same_arithmetic(self, EndTipTask, _STEP_METHODS):
            return None  # a subclass with its own arithmetic
        if self._hold is None or self._kp is None or self._kv is None:
            return None
        return {"kind": "end_tip", "S": self.selection, "point": self._hold,
                "K_p": self._kp, "K_v": self._kv}

    def describe(self) -> dict:
        return {"type": type(self).__name__, "name": self.name,
                "directions": self.selection.tolist(), "K_p": self.K_p.tolist(),
                "K_v": self.K_v.tolist(),
                "target": None if self.target is None else self.target.describe()}
