"""Which base modes a least-squares VS level leaves undamped, and the end-tip motion that
damps one of them without pushing on the others.

Where the VS rows outnumber the joints the end-tip task leaves (a 6-DOF mount under an
x-y-z hand), the damped least squares realizes only part of the commanded damping
:math:`G_b V_b`, and the part it realizes depends on the base mode: with the reach of
the VS level (:func:`~flexctrl.solvers.level_reach`: left singular vectors
:math:`u_j` and singular values :math:`\\sigma_j` in the metric :math:`W \\propto
G_b^{-1/2}`) and the level's damping :math:`\\lambda`, the damped least squares is the
filter :math:`\\Pi_\\lambda = \\sum_j u_j u_j^T \\sigma_j^2/(\\sigma_j^2 + \\lambda^2)`
in W's coordinates, and a base mode of shape :math:`\\phi` gets the share

.. math::

    \\rho = \\hat v^T \\Pi_\\lambda \\hat v, \\qquad
    \\hat v = \\frac{W^{-T}\\phi}{\\|W^{-T}\\phi\\|}

of its commanded damping :math:`\\phi^T G_b \\phi` (the realized damping force is
:math:`W^{-1}\\Pi_\\lambda W G_b V_b`, and :math:`W G_b = W^{-T}` for a metric with
:math:`W^T W \\propto G_b^{-1}`). Its predicted decay rate is then
:math:`(\\phi^T D_b \\phi + \\rho\\, \\phi^T G_b \\phi) / (2 \\phi^T H_b \\phi)` (1/s).
The base modes are those of the base on the arm held rigid (:math:`K_b \\phi = \\omega^2
H_b \\phi` over the VS axes): an estimate, since the held end-tip moves the arm with the
base.

:func:`clean_yield_direction` finds, in the end-tip task's row space, the end-tip
acceleration that pushes one mode with a unit modal force per unit modal mass^(1/2)
while pushing the other modes as little as it can (each weighted by the share
:math:`1-\\rho` the VS level cannot take up), and its leakage: the largest modal force
it puts on another mode, relative to its own (a diagnostic: whether a yield is kept is
decided by :func:`linearized_decay_rate`, the loop as the controller's model sees it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..model.robot import FlexibleBaseRobot
from ..model.state import RobotState
from ..solvers import ReachDirection


@dataclass(frozen=True)
class BaseModeReach:
    """One base mode (the arm held rigid) and how much of its damping a damped VS level
    realizes.

    Attributes:
        frequency: :math:`\\omega`, rad/s.
        shape: :math:`\\phi` over the VS axes (m,), unit length (a displacement shape,
            and, as a functional, the modal force :math:`\\phi^T F`).
        modal_mass: :math:`\\phi^T H_b \\phi` (kg, or kg m^2 for a rotation).
        realized_share: :math:`\\rho` in [0, 1] (dimensionless).
        decay_rate: the predicted decay rate under VS, 1/s.
    """

    frequency: float
    shape: np.ndarray
    modal_mass: float
    realized_share: float
    decay_rate: float


def realized_share(shape: np.ndarray, metric: np.ndarray, reach: Sequence[ReachDirection],
                   damping: float) -> float:
    """:math:`\\rho` of the module docstring: the share of the commanded damping
    :math:`\\phi^T G_b \\phi` of a base motion of ``shape`` :math:`\\phi` (over the VS
    axes) that a level of damping :math:`\\lambda` = ``damping`` (dimensionless) with
    this ``reach`` (every direction) and ``metric`` (:math:`W \\propto G_b^{-1/2}`)
    realizes, in [0, 1]."""
    u = np.column_stack([np.linalg.solve(metric.T, r.functional) for r in reach])
    u /= np.linalg.norm(u, axis=0)
    s2 = np.array([r.singular_value**2 for r in reach])
    lam2 = damping**2
    gain = np.divide(s2, s2 + lam2, out=np.zeros_like(s2), where=s2 + lam2 > 0.0)
    v = np.linalg.solve(metric.T, np.asarray(shape, dtype=float))  # W^-T phi
    v /= np.linalg.norm(v)
    return float(np.clip(gain @ (u.T @ v) ** 2, 0.0, 1.0))


def base_mode_reach(state: RobotState, axes: np.ndarray, G_b: np.ndarray,
                    metric: np.ndarray, reach: Sequence[ReachDirection],
                    damping: float) -> tuple[BaseModeReach, ...]:
    """The base modes over ``axes`` at ``state``, slowest predicted decay first.

    Args:
        state: the first state of a run (its coupled base inertia :math:`H_b`).
        axes: the VS task's base coordinate indices.
        G_b: the VS task's inertial damping over those axes (N s/m, N m s/rad).
        metric: the VS task's metric :math:`W \\propto G_b^{-1/2}` (positive definite).
        reach: the VS level's reach with the end-tip held (every direction).
        damping: the damped VS level's :math:`\\lambda` (dimensionless).
    """
    robot = state.robot
    H = state.H_b[np.ix_(axes, axes)]
    K = robot.K_b[np.ix_(axes, axes)]
    D = robot.D_b[np.ix_(axes, axes)]
    w2, Phi = scipy.linalg.eigh(K, H)
    out = []
    for i in range(Phi.shape[1]):
        phi = Phi[:, i] / np.linalg.norm(Phi[:, i])
        rho = realized_share(phi, metric, reach, damping)
        mass = float(phi @ H @ phi)
        decay = float((phi @ D @ phi + rho * (phi @ G_b @ phi)) / (2.0 * mass))
        out.append(BaseModeReach(frequency=float(np.sqrt(max(w2[i], 0.0))), shape=phi,
                                 modal_mass=mass, realized_share=rho, decay_rate=decay))
    return tuple(sorted(out, key=lambda m: m.decay_rate))


def clean_yield_direction(J: np.ndarray, A: np.ndarray, modes: Sequence[BaseModeReach],
                          target: int, regularization: float) -> tuple[np.ndarray, float]:
    """The end-tip acceleration (in the task's rows, J's row space) that damps mode
    ``target`` with the least push on the other ``modes``, and its leakage.

    With :math:`g_j = (J J^T)^{-1} J A^T \\phi_j / \\sqrt{m_j}` (the modal force per
    unit end-tip acceleration, energy-normalized), it minimizes
    :math:`\\sum_{j \\ne i} (1-\\rho_j)^2 (g_j^T a)^2 + \\epsilon \\|a\\|^2` subject to
    :math:`g_i^T a = 1`, :math:`\\epsilon` = ``regularization`` times the larger of
    :math:`\\mathrm{tr}\\sum_j (1-\\rho_j)^2 g_j g_j^T` and :math:`\\|g_i\\|^2`
    (dimensionless; it keeps a that is nearly blocked finite).

    Returns:
        ``(a, leakage)``: a (rows,) with :math:`g_i^T a = 1`, and
        :math:`\\max_{j \\ne i} (1-\\rho_j) |g_j^T a|` (dimensionless): above 1 the
        end-tip would push another undamped mode harder than its own.
    """
    JJ = J @ J.T
    grads = [np.linalg.solve(JJ, J @ (A.T @ (m.shape / np.sqrt(m.modal_mass)))) for m in modes]
    g = grads[target]
    others = np.column_stack([(1.0 - m.realized_share) * grads[j]
                              for j, m in enumerate(modes) if j != target]) \
        if len(modes) > 1 else np.zeros((J.shape[0], 0))
    Q = others @ others.T
    Q += regularization * max(float(np.trace(Q)), float(g @ g)) * np.eye(J.shape[0])
    a = np.linalg.solve(Q, g)
    a /= g @ a
    leakage = float(np.abs(others.T @ a).max()) if others.shape[1] else 0.0
    return a, leakage


def linearized_loop(robot: FlexibleBaseRobot,
                    accelerations: Callable[[np.ndarray, np.ndarray], np.ndarray],
                    q0: np.ndarray, v0: np.ndarray, step: float = 1e-6) -> np.ndarray:
    r"""The closed loop as the controller's own model sees it, linearized: the state
    matrix (2 nv x 2 nv) of :math:`\dot x = (v, a(q, v))` in continuous time,
    ``accelerations(q, v)`` the generalized acceleration (nv,) the controller's stack
    and model predict (exact computed torque: the arm follows :math:`\ddot q^{ref}`,
    the base :math:`a_0 + G \ddot q^{ref}`), by central differences of ``step`` at
    (q0, v0) along ``pin.integrate`` (positions, in the tangent space) and v.

    It is the continuous-time counterpart of
    :func:`flexctrl.analysis.closed_loop_modes` (which linearizes the sampled loop on the
    simulator's plant, a layer above the controllers): on the Panda's 6-DOF mount their
    slowest decay rates agree within 5 % (tests/test_controllers_blocked_modes.py). The
    same ``step`` for positions (m, rad) and velocities (m/s, rad/s) suits states of
    order 1 in SI units; the rates change by about 1e-6 for steps from 1e-4 to 1e-8."""
    nv = robot.nv
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    for i in range(nv):
        e = np.zeros(nv)
        e[i] = step
        plus = accelerations(pin.integrate(robot.model, q0, e), v0)
        minus = accelerations(pin.integrate(robot.model, q0, -e), v0)
        A[nv:, i] = (plus - minus) / (2.0 * step)
        A[nv:, nv + i] = (accelerations(q0, v0 + e) - accelerations(q0, v0 - e)) / (2.0 * step)
    return A


def linearized_decay_rate(robot: FlexibleBaseRobot,
                          accelerations: Callable[[np.ndarray, np.ndarray], np.ndarray],
                          q0: np.ndarray, v0: np.ndarray, step: float = 1e-6) -> float:
    """The slowest decay rate (1/s) of :func:`linearized_loop` (the largest real part
    of its eigenvalues, negated). Negative: a growing mode."""
    return float(-np.linalg.eigvals(linearized_loop(robot, accelerations, q0, v0, step))
                 .real.max())


def base_impulse_energy(A: np.ndarray, state: RobotState) -> float:
    r"""The base's spring energy integrated over the linear loop's response to a unit
    impulse along each base axis, summed over the axes (J s per (N s)^2, or per
    (N m s)^2 about a rotation axis): :math:`\sum_i \int_0^\infty \tfrac12 \Delta
    X_b^T K_b \Delta X_b\, dt` from :math:`x_0 = (0, H^{-1} S_b^T e_i)` (an impulse
    changes the velocities only, through the inertia H at ``state``), by the Lyapunov
    equation :math:`A^T P + P A = -Q` of the state matrix ``A``
    (:func:`linearized_loop`). It weighs each mode by how much of the base it moves, as
    the late spring energy of a push does, where the slowest decay rate alone does not
    (a slow arm mode the base hardly shares). Infinite for a loop that does not decay."""
    robot = state.robot
    nv, k = robot.nv, robot.k
    if np.linalg.eigvals(A).real.max() >= 0.0:
        return float("inf")
    Q = np.zeros((2 * nv, 2 * nv))
    Q[:k, :k] = 0.5 * robot.K_b
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    X0 = np.zeros((2 * nv, k))
    X0[nv:] = np.linalg.solve(state.H, np.eye(nv)[:, :k])
    return float(np.trace(X0.T @ P @ X0))
