"""The imposed-force (vibration suppression) task, Eq. (3) and (5)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..profiles import TimeProfile, as_profile
from ..state import RobotState
from .task import Task, TaskRows


class ImposedForceTask(Task):
    """The force the arm imposes on the base, Eq. (3), with inertial damping, Eq. (5).

    .. math::

        F_m = H_{bm} \\ddot q + C_b, \\qquad
        F_m^{ref} = F_m^{des}(t) + G_b (V_b - V_b^{des}).

    Rows: the inertia coupling :math:`H_{bm}` (k x n). Drift: :math:`C_b` (k,), N.
    Reference: :math:`F_m^{ref}`, N (N m for a rotational base coordinate).

    **Sign.** The base row of Eq. (1) reads
    :math:`H_b \\dot V_b + D_b V_b + K_b \\Delta X_b = F_{ext} - F_m`: the base feels
    :math:`-F_m` (Eq. (3): :math:`F_m = -F_b`). Hence :math:`F_m^{ref} = +G_b V_b`
    gives the closed loop of Eq. (5),
    :math:`H_b \\dot V_b + (D_b + G_b) V_b + K_b \\Delta X_b = F_{ext}`. The formula
    printed in Sec. 4, :math:`f_m^{ref} = f_m^{des} + g_b (v_{bx}^{des} - v_{bx})`, has
    the opposite sign in its damping term; with it the base's net damping is
    :math:`d_b - g_b < 0` and every controller diverges shortly after the push. We
    follow Eq. (5). The sign of :math:`F_m^{des}` is kept as printed: since the arm's
    x-moment obeys :math:`\\ddot X = F_m`, Sec. 5.2's :math:`f_m^{des} = -0.25` N drives
    the arm (and the end-tip) toward -x.

    Args:
        G_b: inertial damping gain (k x k, scalar or k-vector for a diagonal),
            N s/m (N m s/rad), positive semi-definite.
        f_m_des: desired imposed force :math:`F_m^{des}(t)` (k,), N: a
            :class:`TimeProfile`, a function of t, a constant, or None for zero.
        v_b_des: desired base velocity :math:`V_b^{des}` (k,), m/s; zero by default.
        k: number of base coordinates (the robot's ``k``).
        name: name used in logs.
    """

    def __init__(self, G_b: ArrayLike, f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, k: int = 1,
                 name: str = "imposed_force") -> None:
        self.dimension = int(k)
        self.G_b = _checks.positive_semidefinite(G_b, self.dimension, "inertial damping G_b")
        self.f_m_des = as_profile(f_m_des, self.dimension, "f_m_des (desired imposed force)")
        self.v_b_des = (np.zeros(self.dimension) if v_b_des is None
                        else _checks.vector(v_b_des, self.dimension, "v_b_des"))
        self.name = name
        # the usual case, a diagonal gain and v_b_des = 0, costs one product
        self._g = _checks.diagonal_or_none(self.G_b)
        self._still = not self.v_b_des.any()

    def rows(self, state: RobotState) -> np.ndarray:
        return state.H_bm

    def drift(self, state: RobotState) -> np.ndarray:
        return state.c_b

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        dv = state.base_velocity if self._still else state.base_velocity - self.v_b_des
        damping = self._g * dv if self._g is not None else self.G_b @ dv
        return self.f_m_des(t) + damping

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        return TaskRows(self.name, state.H_bm, state.c_b, self.reference(state, t))

    def describe(self) -> dict:
        return {"type": "ImposedForceTask", "name": self.name, "G_b": self.G_b.tolist(),
                "f_m_des": self.f_m_des.describe(), "v_b_des": self.v_b_des.tolist()}
