"""The end-tip task that yields a little along one direction, so that vibration
suppression can reach a base direction the held end-tip blocks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from .end_tip import EndTipTask
from .imposed_force import ImposedForceTask
from .targets import EndTipTarget
from .task import TaskRows


@dataclass(frozen=True)
class HandYield:
    """What a :class:`YieldingEndTipTask` found at the first state of a run.

    Attributes:
        base_direction: the blocked base direction :math:`\\delta` (m,) over the VS
            axes, unit length: the functional of the base force that the held end-tip
            leaves (almost) out of the arm's reach.
        reach_index: that direction's reach index with the whole end-tip held
            (:func:`~flexctrl.solvers.level_reach`), in [0, 1].
        hand_direction: the world direction u (3,) along which the end-tip yields,
            unit length: the one whose acceleration pushes the base along
            :math:`\\delta` most.
        coupling_mass: :math:`m_e = \\delta^T H_{bm} J_e^+ u`, kg: the base force
            along :math:`\\delta` per unit end-tip acceleration along u (N per m/s^2).
        frequency: :math:`\\omega`, rad/s: the base mode that :math:`\\delta` excites
            (the Rayleigh quotient of its static deflection shape :math:`K_b^{-1}\\delta`).
        gains: the soft servo (K 1/s^2, D 1/s) that brings the end-tip back along u.
    """

    base_direction: np.ndarray
    reach_index: float
    hand_direction: np.ndarray
    coupling_mass: float
    frequency: float
    gains: tuple[float, float]


class YieldingEndTipTask(EndTipTask):
    """The end-tip task of Eq. (6), holding a point, that lets the end-tip yield by at
    most ``tolerance`` along one world direction u where the held end-tip blocks the
    imposed-force task (Eq. (5)) from a base direction.

    **Why.** With the end-tip held in x, y and z, the arm's remaining motion (its
    self-motion) may hardly push the base along some direction :math:`\\delta`: its
    reach index (:func:`~flexctrl.solvers.level_reach`) is then near 0, and that base
    mode keeps about the mount's own damping whatever the VS level's damping. The
    end-tip's own acceleration along u pushes the base along :math:`\\delta` with the
    coupling mass :math:`m_e = \\delta^T H_{bm} J_e^+ u` (kg). Damping the mode at
    :math:`\\omega` with a force of amplitude F moves the end-tip by about
    :math:`F / (m_e \\omega^2)`; the task caps that at ``margin * tolerance``.

    **At the first state** of a run the controller takes the VS rows' reach with the
    whole end-tip held (:class:`~flexctrl.controllers.VSController`'s reach check). If
    the weakest direction's index is below its ``reach_threshold`` it calls
    :meth:`yield_toward`, and the task yields from the next step on
    (:attr:`hand_yield`); otherwise it is the plain :class:`EndTipTask` (same
    arithmetic, bit for bit).

    **Yielding.** With y the end-tip's displacement along u from the held point (m),
    the reference is the end-tip task's in the directions orthogonal to u, and along u

    .. math::

        \\ddot y^{ref} = -K_y y - D_y \\dot y + s\\, \\frac{\\delta^T G_b V_b}{m_e},
        \\qquad s = \\min\\left(1, \\frac{\\text{margin}\\cdot\\text{tolerance}\\;
        m_e \\omega^2}{F}\\right),

    F the amplitude of :math:`\\delta^T G_b V_b` over a cycle at :math:`\\omega`
    (:math:`\\sqrt{(\\delta^T G_b V_b)^2 + \\omega^2 (\\delta^T G_b (\\Delta X_b -
    \\Delta X_b^{eq}))^2}`): the imposed-force task's damping along :math:`\\delta`,
    scaled down where the full damping would move the end-tip more than the margin
    allows (then the damping force's amplitude is capped, and the mode's amplitude
    falls linearly instead of exponentially, the most a bounded stroke can remove).
    :math:`K_y, D_y` is a slow servo (a quarter of :math:`\\omega`, critically damped):
    slower than the mode, so that it does not undo the damping. Last, a barrier
    (a second-order control barrier function with the end-tip task's own K_p, K_v)
    clips :math:`\\ddot y^{ref}` to
    :math:`[-K_p(\\text{tol} + y) - K_v \\dot y,\\; K_p(\\text{tol} - y) - K_v \\dot y]`,
    which keeps :math:`|y| \\le` ``tolerance``.

    The levels below (the VS level in the end-tip's null space) see the end-tip's
    motion along u in the drift and rows they already have, and take up what it does
    to the other base directions.

    Args:
        imposed_force: the stack's imposed-force task (its :math:`G_b`, axes and
            static load; evaluated by the stack, read here).
        tolerance: the largest end-tip displacement along u, m (> 0).
        target: a world point (3,) to hold, m, or None to hold the first state's
            end-tip (a moving target needs :class:`EndTipTask`).
        K_p, K_v: the end-tip gains (1/s^2, 1/s), as for :class:`EndTipTask`.
        margin: the share of ``tolerance`` the damping may use (in (0, 1]); the
            barrier keeps the rest for what the estimate misses.
        yield_gains: (K_y 1/s^2, D_y 1/s) of the servo along u, or None for a quarter of
            the blocked mode's frequency, critically damped.
        name: name used in logs.
    """

    def __init__(self, imposed_force: ImposedForceTask, tolerance: float,
                 target: EndTipTarget | ArrayLike | None = None, *,
                 K_p: ArrayLike = 4.0e4, K_v: ArrayLike = 3.0e2,
                 margin: float = 0.7,
                 yield_gains: tuple[float, float] | None = None,
                 name: str = "end_tip") -> None:
        if not isinstance(imposed_force, ImposedForceTask):
            raise InputError("YieldingEndTipTask needs the stack's ImposedForceTask, got "
                             f"{type(imposed_force).__name__}")
        super().__init__(target, K_p=K_p, K_v=K_v, directions="xyz", name=name)
        if self.target is not None and self._hold is None:
            raise InputError("YieldingEndTipTask holds a point: give a world point (3,) "
                             "or None, or use EndTipTask for a moving target")
        self.imposed_force = imposed_force
        self.tolerance = _checks.positive(tolerance, "tolerance")
        self.margin = _checks.positive(margin, "margin")
        if self.margin > 1.0:
            raise InputError(f"margin must be in (0, 1], got {margin!r}")
        if yield_gains is not None:
            yield_gains = (_checks.positive(yield_gains[0], "yield_gains[0]"),
                           _checks.positive(yield_gains[1], "yield_gains[1]"))
        self.yield_gains = yield_gains
        #: what the first state of the run decided (None: the end-tip is held)
        self.hand_yield: HandYield | None = None

    def reset(self, state0: RobotState | None = None) -> None:
        super().reset(state0)
        self.hand_yield = None

    def yield_toward(self, state: RobotState, direction: np.ndarray, index: float,
                     metric: np.ndarray | None) -> HandYield | None:
        """Start yielding for the blocked base direction the controller found at the
        first state (:meth:`VSController <flexctrl.controllers.VSController>`'s reach
        check: the weakest direction ``direction`` of the VS rows' reach, index
        ``index``, in the imposed-force task's ``metric``), from this state on. Returns
        what it chose, or None where the end-tip's motion cannot reach it either."""
        force = self.imposed_force
        J = self.rows(state)
        A = force.rows(state)
        # reach's direction is W^-1 u_i for the left singular vector u_i of W A Z; the
        # base-force functional that the null space Z cannot move is W u_i = W^2 d
        W = np.eye(A.shape[0]) if metric is None else np.asarray(metric, dtype=float)
        delta = W @ (W @ np.asarray(direction, dtype=float))
        delta /= np.linalg.norm(delta)
        g = np.linalg.solve(J @ J.T, J @ (A.T @ delta))
        m_e = float(np.linalg.norm(g))
        if not m_e > 0.0:
            return None
        k = np.arange(state.robot.k)
        axes = k if force.axes is None else k[force.axes]
        K = state.robot.K_b[np.ix_(axes, axes)]
        H = state.H_b[np.ix_(axes, axes)]
        shape = np.linalg.solve(K, delta)
        omega = float(np.sqrt((shape @ K @ shape) / (shape @ H @ shape)))
        gains = self.yield_gains or ((omega / 4.0) ** 2, 2.0 * omega / 4.0)
        u = g / m_e
        self.hand_yield = HandYield(base_direction=delta, reach_index=float(index),
                                    hand_direction=u, coupling_mass=m_e,
                                    frequency=omega, gains=gains)
        self._axes = axes
        self._deflection0 = state.base_deflection[axes].copy()
        self._P = np.eye(3) - np.outer(u, u)
        self._wall = (float(u @ self.K_p @ u), float(u @ self.K_v @ u))
        return self.hand_yield

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        return self.evaluate(state, t).reference

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        rows = super().evaluate(state, t)
        y = self.hand_yield
        if y is None:
            return rows
        u = y.hand_direction
        force = self.imposed_force
        G = force.G_b
        J = rows.rows
        # the coupling mass at this state (the hand direction is the first state's)
        m_e = float(np.linalg.solve(J @ J.T, J @ (force.rows(state).T @ y.base_direction)) @ u)
        disp = -float(u @ rows.error)  # x - x_des along u
        speed = float(u @ state.end_tip_velocity)
        K_y, D_y = y.gains
        accel = -K_y * disp - D_y * speed
        if m_e > 0.0:
            v_b = state.base_velocity[self._axes]
            x_b = state.base_deflection[self._axes] - self._deflection0
            damping = float(y.base_direction @ (G @ v_b))
            amplitude = float(np.hypot(damping,
                                       y.frequency * (y.base_direction @ (G @ x_b))))
            stroke = self.margin * self.tolerance * m_e * y.frequency**2
            scale = 1.0 if amplitude <= stroke else stroke / amplitude
            accel += scale * damping / m_e
        k0, k1 = self._wall
        high = k0 * (self.tolerance - disp) - k1 * speed
        low = -k0 * (self.tolerance + disp) - k1 * speed
        accel = min(max(accel, low), high)
        return TaskRows(self.name, J, rows.drift, self._P @ rows.reference + u * accel,
                        rows.error)

    def compiled_spec(self) -> dict | None:
        """The plain end-tip task's spec while the task does not yield (the yield
        itself runs in Python). A controller compiles after the first step, when the
        reach check has decided."""
        if self.hand_yield is not None:
            return None
        if type(self) is not YieldingEndTipTask or self._hold is None:
            return None
        return {"kind": "end_tip", "S": self.selection, "point": self._hold,
                "K_p": self._kp, "K_v": self._kv}

    def describe(self) -> dict:
        out = super().describe()
        out.update(type=type(self).__name__, tolerance=self.tolerance, margin=self.margin)
        y = self.hand_yield
        if y is not None:
            out["hand_yield"] = {"base_direction": y.base_direction.tolist(),
                                 "reach_index": y.reach_index,
                                 "hand_direction": y.hand_direction.tolist(),
                                 "coupling_mass": y.coupling_mass,
                                 "frequency": y.frequency, "gains": list(y.gains)}
        return out
