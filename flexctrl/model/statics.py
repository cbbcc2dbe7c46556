"""Statics and the fastest mode of a flexible-base robot at rest: the static equilibrium
under gravity (:func:`static_equilibrium`, :meth:`FlexibleBaseRobot.equilibrium`) and
the fastest mode of its free dynamics with the RK4 step that resolves it
(:func:`fastest_mode`, :meth:`FlexibleBaseRobot.fastest_mode`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError, ModelError

if TYPE_CHECKING:
    from .robot import FlexibleBaseRobot

#: Largest ``|lambda| h`` for which RK4 is stable: 2.785 on the negative real axis, 2.828
#: on the imaginary axis; :meth:`FlexibleBaseRobot.fastest_mode` uses the smaller.
RK4_STABILITY_LIMIT = 2.78

#: Safety factor of the integration step :meth:`FlexibleBaseRobot.fastest_mode`
#: recommends: ``RK4_STABILITY_LIMIT / (RK4_SAFETY_FACTOR * rate)``.
RK4_SAFETY_FACTOR = 2.0


def _max_sag(value: float) -> float:
    """``max_sag`` as a float > 0 (``inf`` allowed), or an InputError."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"max_sag must be a length in m (or inf), got {value!r}") from None
    if not x > 0.0:
        raise InputError(f"max_sag must be > 0 m (or inf), got {value!r}")
    return x


@dataclass(frozen=True)
class FastestMode:
    """The fastest mode of a robot's free dynamics linearized at rest
    (:func:`fastest_mode`).

    Attributes:
        rate: the largest eigenvalue magnitude :math:`|\\lambda|` of the linearized free
            dynamics, rad/s (1/s for a damping rate).
        eigenvalue: that eigenvalue, 1/s (complex: an oscillation; real: a decay).
        undamped_rate: the largest :math:`\\sqrt{|\\mathrm{eig}(H^{-1} K)|}`, rad/s: the
            fastest oscillation of springs and gravity alone.
        damping_rate: the largest :math:`|\\mathrm{eig}(H^{-1} D)|`, 1/s: the fastest decay
            of the dampers alone.
        joint: the joint (base or arm) that mode moves most.
        recommended_step: the RK4 step recommended for it, s:
            ``RK4_STABILITY_LIMIT / (RK4_SAFETY_FACTOR * rate)`` (``inf`` for no motion).
    """

    rate: float
    eigenvalue: complex
    undamped_rate: float
    damping_rate: float
    joint: str
    recommended_step: float

    def stable_step(self, step: float) -> bool:
        """Whether RK4 with this step, s, is within its stability limit for the mode."""
        return self.rate * step <= RK4_STABILITY_LIMIT


def static_equilibrium(robot: FlexibleBaseRobot, arm_q: ArrayLike, *,
                       tolerance: float = 1e-12, max_iterations: int = 50,
                       allow_unstable: bool = False, max_sag: float | None = None
                       ) -> np.ndarray:
    """The configuration at static equilibrium under gravity for an arm posture.

    Solves :math:`K_b (X_b - X_b^{rest}) + C_b(q, 0) = 0` for the base
    coordinates :math:`X_b` with the arm held at ``arm_q`` (by its joint torques),
    by Newton's method on :math:`K_b + \\partial C_b / \\partial X_b` (the gravity
    stiffness of a rotational mount). Without gravity along the base this is the
    spring's rest.

    The equilibrium must be one the springs can hold: the base stiffness there,
    :math:`K_b + \\partial C_b / \\partial X_b`, must be positive semi-definite (a
    soft rotational spring under a heavy arm has an equilibrium, but gravity tips
    the base over from it), and no translational deflection may exceed ``max_sag``.

    Args:
        arm_q: arm joint positions (n,) or Pinocchio coordinates (nq - k,), rad or m
            (see :meth:`FlexibleBaseRobot.arm_configuration`).
        tolerance: stop when the residual force is below this times the largest
            static load met (or times 1 N, whichever is larger).
        max_iterations: Newton iterations before giving up.
        allow_unstable: return an unstable equilibrium (a negative base stiffness)
            instead of refusing it.
        max_sag: the largest translational base deflection accepted, m; the robot's
            size at the posture (:meth:`FlexibleBaseRobot.size`) if omitted, ``inf``
            for any.

    Returns:
        The full configuration (nq,), base first.

    Raises:
        ModelError: the spring cannot carry the load (singular stiffness along a
            loaded axis), Newton does not converge, the equilibrium lies outside the
            base joints' position limits, it is unstable (naming the negative
            stiffness, N/m or N m/rad, and the base axis it is mostly on), or it sags
            more than ``max_sag`` (naming the sag).
    """
    q = robot.configuration(arm_q)
    _checks.positive(tolerance, "tolerance")
    model, data, k = robot.model, robot._aux_data, robot.k
    outside = [(robot.model.names[j], float(q[robot.model.joints[j].idx_q]))
               for j in robot.arm_joint_ids if robot.model.joints[j].nq == 1 and not (
                   robot.model.lowerPositionLimit[robot.model.joints[j].idx_q]
                   <= q[robot.model.joints[j].idx_q]
                   <= robot.model.upperPositionLimit[robot.model.joints[j].idx_q])]
    if outside:
        raise ModelError(f"arm posture outside its joint limits: {outside} (rad, m)")
    if robot.free_flyer:  # the rest pose, if nothing loads the base
        load = pin.computeGeneralizedGravity(model, data, q)[:k]
        if np.abs(load).max() > 0.0:
            raise ModelError(
                f"a free-flyer base under gravity {model.gravity.linear.tolist()} m/s^2 "
                "has no static equilibrium flexctrl computes (a free-floating one has "
                "none at all): build it without gravity (the default for axes=('free',))")
        return q
    lo = robot.model.lowerPositionLimit[:k]
    hi = robot.model.upperPositionLimit[:k]
    scale = 1.0
    for _ in range(int(max_iterations)):
        load = pin.computeGeneralizedGravity(model, data, q)[:k]
        residual = robot.K_b @ (q[:k] - robot.base_rest) + load
        scale = max(scale, float(np.abs(load).max()))
        if np.abs(residual).max() <= tolerance * scale:
            break
        stiffness = robot.K_b + pin.computeGeneralizedGravityDerivatives(
            model, data, q)[:k, :k]
        try:
            step = np.linalg.solve(stiffness, -residual)
        except np.linalg.LinAlgError:
            raise ModelError(
                f"no static equilibrium: the base stiffness {np.diag(robot.K_b).tolist()} "
                f"cannot carry the gravity load {load.tolist()} (N, N m) on "
                f"{list(robot.base_joint_names)}") from None
        q[:k] += step
    else:
        raise ModelError(f"no static equilibrium found in {max_iterations} Newton "
                         f"iterations (residual {residual.tolist()} N, N m); is the base "
                         "stiffness positive along every loaded axis?")
    if not np.all(np.isfinite(q[:k])) or np.any(q[:k] < lo) or np.any(q[:k] > hi):
        raise ModelError(
            f"the static equilibrium of the base, {q[:k].tolist()} (m, rad), is outside "
            f"the base joints' limits [{lo.tolist()}, {hi.tolist()}]: the spring is too "
            "soft for the robot's weight")
    if not allow_unstable:
        stiffness = robot.K_b + pin.computeGeneralizedGravityDerivatives(
            model, data, q)[:k, :k]
        eig, vectors = np.linalg.eigh(0.5 * (stiffness + stiffness.T))
        if eig[0] < -1e-9 * max(1.0, float(np.abs(robot.K_b).max())):
            i = int(np.argmax(np.abs(vectors[:, 0])))
            raise ModelError(
                f"the static equilibrium {q[:k].tolist()} (m, rad) of the base is "
                f"unstable: its stiffness K_b + dC_b/dX_b has the negative eigenvalue "
                f"{eig[0]:.4g} {robot._base_unit(i)}, mostly on "
                f"{robot.base_joint_names[i]!r} ({abs(vectors[i, 0]):.2f} of the mode): "
                "gravity tips the base over faster than the springs pull it back; "
                "stiffen the springs, or pass allow_unstable=True to get it anyway")
    limit = robot.size(q) if max_sag is None else _max_sag(max_sag)
    for i in range(k):
        sag = float(q[i] - robot.base_rest[i])
        if robot._base_unit(i, per="") == "m" and abs(sag) > limit:
            raise ModelError(
                f"the static equilibrium deflects {robot.base_joint_names[i]!r} by "
                f"{sag:.4g} m, more than max_sag = {limit:.4g} m"
                + (" (the robot's size)" if max_sag is None else "")
                + f": the spring (K_b = {np.diag(robot.K_b).tolist()}) is too soft for "
                "the robot's weight; stiffen it, or pass a larger max_sag to accept it")
    return q


def fastest_mode(robot: FlexibleBaseRobot, q: ArrayLike | None = None) -> FastestMode:
    """The fastest mode of the free dynamics linearized at rest at ``q`` (the
    springs' rest with the arm at Pinocchio's neutral if omitted), and the largest
    fixed RK4 step that integrates it stably, with a safety factor.

    The free dynamics (no torque, no external force) linearized about ``(q, v = 0)``
    is :math:`\\dot x = A x` with

    .. math::

        A = \\begin{bmatrix} 0 & I \\\\ -H^{-1} K & -H^{-1} D \\end{bmatrix},
        \\quad K = K_{springs} + \\partial G / \\partial q,

    ``K`` the base springs plus the gravity stiffness, ``D`` the base and joint
    damping. Its largest eigenvalue magnitude is the rate an explicit integrator
    must resolve: RK4 is stable for :math:`|\\lambda| h` below about 2.785 on the
    negative real axis (a damping rate) and 2.828 on the imaginary axis (an
    oscillation); the recommended step is
    :data:`RK4_STABILITY_LIMIT` / (:data:`RK4_SAFETY_FACTOR` :math:`|\\lambda|`), a
    factor of 2 inside the limit. A controller adds its own gains to ``K`` and
    ``D``, so a closed loop may need a smaller step.

    Returns:
        A :class:`FastestMode`.
    """
    q = robot.q_rest if q is None else robot.check_configuration(q)
    model, data, nv = robot.model, robot._aux_data, robot.nv
    H = pin.crba(model, data, q)
    H = np.triu(H) + np.triu(H, 1).T
    K = robot.stiffness_matrix + pin.computeGeneralizedGravityDerivatives(model, data, q)
    D = robot.damping_matrix
    HK, HD = np.linalg.solve(H, K), np.linalg.solve(H, D)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [-HK, -HD]])
    eig, vectors = np.linalg.eig(A)
    i = int(np.argmax(np.abs(eig)))
    rate = float(np.abs(eig[i]))
    mode = np.abs(vectors[:nv, i]) + np.abs(vectors[nv:, i])
    names = list(robot.base_joint_names) + [
        robot.model.names[j] for j in robot.arm_joint_ids
        for _ in range(robot.model.joints[j].nv)]
    return FastestMode(
        rate=rate, eigenvalue=complex(eig[i]),
        undamped_rate=float(np.sqrt(np.abs(np.linalg.eigvals(HK)).max())),
        damping_rate=float(np.abs(np.linalg.eigvals(HD)).max()),
        joint=names[int(np.argmax(mode))],
        recommended_step=(RK4_STABILITY_LIMIT / (RK4_SAFETY_FACTOR * rate)
                          if rate > 0.0 else np.inf))
