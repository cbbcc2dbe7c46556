"""The imposed-force (vibration suppression) task, Eq. (3) and (5)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError
from ..model.state import RobotState
from ..sim.profiles import TimeProfile, Zero, as_profile
from .task import Task, TaskRows, same_arithmetic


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

    **Gravity.** Where gravity loads the base, the arm at rest already imposes its
    static load :math:`F_m^{st} = C_b(q_{eq}, 0) = -K_b \\Delta X_b^{eq}`: asking
    :math:`F_m = G_b V_b` would ask it to cancel its own weight (the base falls). With
    ``static_load`` the reference is measured from it,
    :math:`F_m^{ref} = F_m^{st} + F_m^{des} + G_b (V_b - V_b^{des})`, and the closed
    loop of Eq. (5) holds about the equilibrium:
    :math:`H_b \\dot V_b + (D_b + G_b) V_b + K_b (\\Delta X_b - \\Delta X_b^{eq}) =
    F_{ext}`.

    **A subset of the base axes.** With ``axes`` the task has one row per chosen base
    coordinate (rows :math:`H_{bm}` and drift :math:`C_b` restricted to them); the
    others are left to the base.

    Args:
        G_b: inertial damping gain (m x m, scalar or m-vector for a diagonal, m the
            number of axes), N s/m (N m s/rad), positive semi-definite; ``None`` to
            choose it at the first state from ``damping_ratio``.
        f_m_des: desired imposed force :math:`F_m^{des}(t)` (k,), N: a
            :class:`TimeProfile`, a function of t, a constant, or None for zero.
        v_b_des: desired base velocity :math:`V_b^{des}` (k,), m/s; zero by default.
        k: number of base coordinates (the robot's ``k``).
        axes: indices of the base coordinates the task acts on (all k if omitted).
        static_load: :math:`F_m^{st}` (k,), N or N m: an array, ``None`` for zero, or
            ``"initial"`` for the static load at the first state evaluated after
            :meth:`reset` (:meth:`FlexibleBaseRobot.static_base_load`: start a run at
            :meth:`FlexibleBaseRobot.equilibrium` and it is the equilibrium's).
        damping_ratio: with ``G_b=None``, the damping ratio :math:`\\zeta` that every
            base mode of the VS axes gets at the first state, with the base's coupled
            inertia (:func:`critical_damping_gain`; on uncoupled axes the diagonal
            :math:`G_{b,i} = 2\\zeta\\sqrt{K_{b,ii} H_{b,ii}} - D_{b,ii}`).
        name: name used in logs.
    """

    def __init__(self, G_b: ArrayLike | None,
                 f_m_des: TimeProfile | Callable | ArrayLike | None = None,
                 v_b_des: ArrayLike | None = None, k: int = 1,
                 axes: ArrayLike | None = None,
                 static_load: ArrayLike | str | None = None,
                 damping_ratio: float | None = None,
                 name: str = "imposed_force") -> None:
        self.k = int(k)
        if axes is None:
            self.axes = None
        else:
            idx = [int(a) for a in np.atleast_1d(np.asarray(axes))]
            if not idx or len(set(idx)) != len(idx) or not all(0 <= a < self.k for a in idx):
                raise InputError(f"{name}: axes must be distinct base coordinate indices in "
                                 f"0..{self.k - 1}, got {idx}")
            self.axes = None if idx == list(range(self.k)) else np.array(idx)
        self.dimension = self.k if self.axes is None else len(self.axes)
        self._static_given: np.ndarray | str | None
        self.static_load: np.ndarray | None
        self.damping_ratio: float | None
        if isinstance(static_load, str):
            if static_load != "initial":
                raise InputError(f"{name}: static_load must be an array, None or 'initial', "
                                 f"got {static_load!r}")
            self._static_given = "initial"
        else:
            self._static_given = (None if static_load is None else _checks.vector(
                static_load, self.k, f"{name} static load"))
        self.static_load = None if isinstance(self._static_given, str) else self._static_given
        if G_b is None:
            if damping_ratio is None:
                raise InputError(f"{name}: give G_b or a damping_ratio to choose it from")
            self.damping_ratio = _checks.positive(damping_ratio, "damping_ratio")
            self._gain_given = None
            G_b = 0.0
        else:
            self.damping_ratio = None
            self._gain_given = G_b
        self.G_b = _checks.positive_semidefinite(G_b, self.dimension, "inertial damping G_b")
        self.f_m_des = as_profile(f_m_des, self.dimension, "f_m_des (desired imposed force)")
        self.v_b_des = (np.zeros(self.dimension) if v_b_des is None
                        else _checks.vector(v_b_des, self.dimension, "v_b_des"))
        self.name = name
        # the usual case, a diagonal gain and v_b_des = 0, costs one product
        self._g = _checks.diagonal_or_none(self.G_b)
        self._still = not self.v_b_des.any()

    def reset(self, state0: RobotState | None = None) -> None:
        """Forget the static load and the g_b chosen in an earlier run; with ``state0``,
        take them from it now (``static_load="initial"``, ``G_b`` from
        ``damping_ratio``)."""
        self.static_load = None if isinstance(self._static_given, str) else self._static_given
        if self.damping_ratio is not None:
            self._gain_pending = True
        if state0 is not None:
            if self.damping_ratio is not None:
                self._choose_gain(state0)
            if isinstance(self._static_given, str):
                self.static_load = state0.robot.static_base_load(state0.q)

    _gain_pending = True

    def _choose_gain(self, state: RobotState) -> None:
        assert self.damping_ratio is not None, "only a task without a given G_b chooses it"
        self.G_b = critical_damping_gain(state.H_b, state.robot.K_b, state.robot.D_b,
                                         self.damping_ratio, self.axes)
        self._g = _checks.diagonal_or_none(self.G_b)
        self._gain_pending = False

    def rows(self, state: RobotState) -> np.ndarray:
        return state.H_bm if self.axes is None else state.H_bm[self.axes]

    def drift(self, state: RobotState) -> np.ndarray:
        return state.c_b if self.axes is None else state.c_b[self.axes]

    def reference(self, state: RobotState, t: float) -> np.ndarray:
        if self.damping_ratio is not None and self._gain_pending:
            self._choose_gain(state)
        v_b = state.base_velocity if self.axes is None else state.base_velocity[self.axes]
        dv = v_b if self._still else v_b - self.v_b_des
        damping = self._g * dv if self._g is not None else self.G_b @ dv
        # F_m^des = 0 (the VS runs): nothing to add
        ref = damping if type(self.f_m_des) is Zero else self.f_m_des(t) + damping
        if self._static_given is None:
            return ref
        if self.static_load is None:  # "initial": latch it at the first state
            self.static_load = state.robot.static_base_load(state.q)
        load = self.static_load
        return ref + (load if self.axes is None else load[self.axes])

    def metric(self) -> np.ndarray | None:
        """:math:`G_b^{-1/2}` (m x m) when :math:`G_b` is positive definite, else None.

        A solver that can realize only part of :math:`F_m^{ref}` (least squares over
        fewer free joints than VS rows, or damping near a singularity) realizes
        :math:`\\Pi F^{ref}` with :math:`\\Pi = L^{-1} P L`, P an orthogonal
        projector (or a filter with eigenvalues in [0, 1]) in the metric L. The
        realized damping :math:`\\Pi G_b` is symmetric positive semi-definite - it
        only removes energy from the base - exactly when :math:`L^T L = G_b^{-1}`; with
        any other metric it has a skew part that can pump energy into a base mode.
        """
        if self._metric_for is not self.G_b:
            w, V = np.linalg.eigh(self.G_b)
            self._metric = (V / np.sqrt(w)) @ V.T if w.size and w.min() > 0 else None
            self._metric_for = self.G_b
        return self._metric

    _metric_for: np.ndarray | None = None
    _metric: np.ndarray | None = None

    def evaluate(self, state: RobotState, t: float) -> TaskRows:
        ref = self.reference(state, t)
        return TaskRows(self.name, self.rows(state), self.drift(state), ref, None,
                        self.metric())

    def compiled_spec(self) -> dict | None:
        """``{"kind": "imposed_force", axes, G_b, diagonal, v_b_des, static_load,
        metric}`` once G_b and the static load are latched, with a zero F_m^des (a
        desired force profile needs Python)."""
        if not same_arithmetic(self, ImposedForceTask, ("rows", "drift", "reference",
                                                         "metric", "evaluate")):
            return None  # a subclass with its own arithmetic
        if type(self.f_m_des) is not Zero:
            return None
        if self.damping_ratio is not None and self._gain_pending:
            return None
        if self._static_given is not None and self.static_load is None:
            return None
        load = None
        if self._static_given is not None and self.static_load is not None:
            load = self.static_load if self.axes is None else self.static_load[self.axes]
        return {"kind": "imposed_force",
                "axes": list(range(self.k)) if self.axes is None else self.axes.tolist(),
                "G_b": self.G_b, "diagonal": self._g is not None, "v_b_des": self.v_b_des,
                "static_load": load, "metric": self.metric()}

    def describe(self) -> dict:
        pending = self.damping_ratio is not None and self._gain_pending
        return {"type": "ImposedForceTask", "name": self.name,
                "G_b": "chosen at the first state" if pending else self.G_b.tolist(),
                "damping_ratio": self.damping_ratio,
                "f_m_des": self.f_m_des.describe(), "v_b_des": self.v_b_des.tolist(),
                "axes": None if self.axes is None else self.axes.tolist(),
                "static_load": ("taken at the first state" if self._static_given == "initial"
                                and self.static_load is None else None
                                if self.static_load is None
                                else np.asarray(self.static_load).tolist())}


def critical_damping_gain(H_b: np.ndarray, K_b: np.ndarray, D_b: np.ndarray,
                          damping_ratio: float, axes: np.ndarray | None = None) -> np.ndarray:
    """The inertial damping :math:`G_b` that gives every mode of Eq. (5)'s closed loop
    :math:`H \\dot V + (D + G) V + K \\Delta X = 0` the damping ratio :math:`\\zeta`,
    with the base's coupled inertia:

    .. math::

        G = 2\\zeta\\, H^{1/2} \\left(H^{-1/2} K H^{-1/2}\\right)^{1/2} H^{1/2} - D,

    (the damping matrix proportional to the modes' own frequencies: in the mass-normalized
    modal coordinates of (H, K) it is :math:`2\\zeta\\omega_i` on each mode), made
    symmetric positive semi-definite (negative eigenvalues, where the mount's own D
    already gives more, are cut to 0). On uncoupled axes (diagonal H and K) it is the
    diagonal :math:`2\\zeta\\sqrt{K_{ii} H_{ii}} - D_{ii}`. With ``axes`` only those base
    coordinates are damped: H, K and D are restricted to them (the others are left to
    the mount).

    Args:
        H_b: the base block of the joint-space inertia (k x k), kg or kg m^2.
        K_b: base stiffness (k x k), N/m or N m/rad.
        D_b: base damping (k x k), N s/m or N m s/rad.
        damping_ratio: :math:`\\zeta` (> 0).
        axes: the VS axes (indices), or None for all.

    Returns:
        :math:`G_b` (m x m), m the number of VS axes.
    """
    idx = np.arange(H_b.shape[0]) if axes is None else np.asarray(axes)
    H = np.asarray(H_b)[np.ix_(idx, idx)]
    K = np.asarray(K_b)[np.ix_(idx, idx)]
    D = np.asarray(D_b)[np.ix_(idx, idx)]
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    root = (V * np.sqrt(w)) @ V.T
    inv_root = (V / np.sqrt(w)) @ V.T
    kw, kV = np.linalg.eigh(inv_root @ K @ inv_root)
    omega = (kV * np.sqrt(np.maximum(kw, 0.0))) @ kV.T
    G = 2.0 * damping_ratio * root @ omega @ root - D
    G = 0.5 * (G + G.T)
    gw, gV = np.linalg.eigh(G)
    G = (gV * np.maximum(gw, 0.0)) @ gV.T
    if not (H - np.diag(np.diag(H))).any() and not (K - np.diag(np.diag(K))).any() \
            and not (D - np.diag(np.diag(D))).any():
        # uncoupled: the exact diagonal, without the eigendecompositions' round-off
        G = np.diag(np.maximum(0.0, 2.0 * damping_ratio * np.sqrt(np.diag(K) * np.diag(H))
                               - np.diag(D)))
    return G
