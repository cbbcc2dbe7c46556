"""The planar free-floating benchmark's base yaw at zero momentum (from a public URDF
used by SPART: a 300 kg base, four 5 kg links, ``urdf/free_floating_planar_4link.urdf``):
the kinematic ODE of the yaw in joint space, integrated by scipy, cross-checked by
quadrature and, for one joint, a closed form.

Command line: ``python -m flexctrl.analysis.planar_yaw`` prints the values to 12
digits with the tolerances that give them (:func:`planar_yaw_report`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InputError, ModelError
from ..model.free_floating import planar_benchmark
from ..model.robot import FlexibleBaseRobot

#: Tolerances of the planar benchmark's yaw integration (scipy's DOP853): they give
#: the yaw to 12 significant digits (checked against Gauss-Kronrod quadrature and, for
#: one joint, the closed form).
YAW_RTOL = 1e-13
YAW_ATOL = 1e-15


def yaw_rate_gain(robot: FlexibleBaseRobot, arm_q: ArrayLike) -> np.ndarray:
    """:math:`\\partial \\psi / \\partial q` (n,): the base's yaw per arm joint angle at
    zero momentum (the z row of :math:`G = -H_b^{-1} H_{bm}`), rad/rad, for an arm
    whose joints all turn about z."""
    q = robot.configuration(arm_q)
    data = robot._aux_data
    H = pin.crba(robot.model, data, q)
    H = np.triu(H) + np.triu(H, 1).T
    k = robot.k
    return -np.linalg.solve(H[:k, :k], H[:k, k:])[5]


def base_yaw_along(robot: FlexibleBaseRobot, waypoints: ArrayLike, *,
                   rtol: float = YAW_RTOL, atol: float = YAW_ATOL,
                   method: str = "solve_ivp") -> float:
    """The net base yaw, rad, when the arm moves along straight joint-space segments
    through ``waypoints`` (m x n, rad) at zero momentum: the kinematic ODE
    :math:`d\\psi/d\\lambda = (\\partial \\psi / \\partial q)(q(\\lambda))\\, dq/d\\lambda`
    integrated segment by segment (the yaw rate does not depend on the base pose, nor
    on the speed along the path).

    Args:
        method: ``"solve_ivp"`` (scipy's DOP853 at ``rtol``, ``atol``) or ``"quad"``
            (scipy's adaptive Gauss-Kronrod quadrature at ``epsabs=atol``,
            ``epsrel=rtol``), to cross-check one against the other.
    """
    from scipy.integrate import quad, solve_ivp

    points = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if points.shape[1] != robot.n or len(points) < 2:
        raise InputError(f"waypoints must be at least two rows of n = {robot.n} joint "
                         f"angles, got shape {points.shape}")
    total = 0.0
    for a, b in itertools.pairwise(points):
        d = b - a

        def rate(lam: float, d=d, a=a) -> float:
            return float(yaw_rate_gain(robot, a + lam * d) @ d)

        if method == "quad":
            value, _ = quad(rate, 0.0, 1.0, epsabs=atol, epsrel=rtol, limit=200)
        elif method == "solve_ivp":
            sol = solve_ivp(lambda lam, y: [rate(lam)], (0.0, 1.0), [0.0],
                            method="DOP853", rtol=rtol, atol=atol)
            if not sol.success:
                raise ModelError(f"the yaw integration failed: {sol.message}")
            value = float(sol.y[0, -1])
        else:
            raise InputError(f"method must be 'solve_ivp' or 'quad', got {method!r}")
        total += value
    return total


def one_joint_yaw_closed_form(robot: FlexibleBaseRobot, joint_angle: float) -> float:
    """The base yaw, rad, when joint 1 alone turns from 0 to ``joint_angle`` (rad) with
    the other joints at 0, at zero momentum, in closed form (planar arm, joints about z).

    Two rigid bodies, the base (mass :math:`m_1`, :math:`I_1` about its centre) and the
    straight arm (:math:`m_2`, :math:`I_2` about its centre), joined at :math:`a` from
    the base's centre (base frame); the arm's centre at :math:`b` from the joint. Zero
    angular momentum about the system's centre of mass, with :math:`\\mu = m_1 m_2 /
    (m_1 + m_2)`, gives

    .. math::

        \\frac{d\\psi}{dq_1} = -\\frac{I_2 + \\mu (b^2 + a b \\cos q_1)}
        {I_1 + I_2 + \\mu (a^2 + b^2 + 2 a b \\cos q_1)}
        = -\\frac{\\alpha + \\beta \\cos q_1}{\\gamma + \\delta \\cos q_1},

    integrated exactly: :math:`\\psi = -[\\tfrac{\\beta}{\\delta} q_1 + (\\alpha -
    \\tfrac{\\beta\\gamma}{\\delta}) \\tfrac{2}{\\sqrt{\\gamma^2 - \\delta^2}}
    \\arctan(\\sqrt{\\tfrac{\\gamma - \\delta}{\\gamma + \\delta}} \\tan\\tfrac{q_1}{2})]`
    (for :math:`|q_1| < \\pi`).
    """
    model = robot.model
    base = model.inertias[robot.base_joint_ids[0]]
    q = robot.configuration(np.zeros(robot.n))
    data = robot._aux_data
    pin.forwardKinematics(model, data, q)
    # the arm as one body, expressed in the frame of joint 1 (at q = 0)
    j1 = robot.arm_root_ids[0]
    arm = pin.Inertia.Zero()
    for j in robot.arm_joint_ids:
        arm += (data.oMi[j1].inverse() * data.oMi[j]).act(model.inertias[j])
    m1, I1 = float(base.mass), float(base.inertia[2, 2])
    m2 = float(arm.mass)
    I2 = float(arm.inertia[2, 2])
    a_vec = data.oMi[j1].translation - data.oMi[robot.base_joint_ids[0]].act(base.lever)
    b_vec = arm.lever
    if abs(b_vec[1]) > 1e-12 or abs(a_vec[1]) > 1e-12:
        raise ModelError("the closed form needs the base's centre, joint 1 and the arm's "
                         "centre on one line (the x axis) at q = 0")
    a, b = float(a_vec[0]), float(b_vec[0])
    mu = m1 * m2 / (m1 + m2)
    alpha, beta = I2 + mu * b * b, mu * a * b
    gamma, delta = I1 + I2 + mu * (a * a + b * b), 2.0 * mu * a * b
    x = float(joint_angle)
    root = np.sqrt(gamma * gamma - delta * delta)
    integral = 2.0 / root * np.arctan(np.sqrt((gamma - delta) / (gamma + delta))
                                      * np.tan(0.5 * x))
    return -((beta / delta) * x + (alpha - beta * gamma / delta) * integral)


#: The square joint loop of the planar benchmark, (q1, q2) in deg.
SQUARE_LOOP_DEG = ((0.0, 0.0), (90.0, 0.0), (90.0, 90.0), (0.0, 90.0), (0.0, 0.0))


def planar_yaw_values(robot: FlexibleBaseRobot | None = None, *, rtol: float = YAW_RTOL,
                      atol: float = YAW_ATOL) -> Mapping[str, float]:
    """The planar benchmark's base yaw, rad: ``"joint1_90"`` after joint 1 turns from 0
    to 90 deg (the others at 0), by the ODE, the quadrature and the closed form; and
    ``"square_loop"`` after the square loop :data:`SQUARE_LOOP_DEG` of (q1, q2), by
    the ODE and the quadrature."""
    robot = planar_benchmark() if robot is None else robot
    n = robot.n

    def arm(points_deg):
        out = np.zeros((len(points_deg), n))
        out[:, :2] = np.radians(points_deg)
        return out

    one = arm([(0.0, 0.0), (90.0, 0.0)])
    loop = arm(SQUARE_LOOP_DEG)
    return {
        "joint1_90": base_yaw_along(robot, one, rtol=rtol, atol=atol),
        "joint1_90_quad": base_yaw_along(robot, one, rtol=rtol, atol=atol, method="quad"),
        "joint1_90_closed_form": one_joint_yaw_closed_form(robot, np.pi / 2),
        "square_loop": base_yaw_along(robot, loop, rtol=rtol, atol=atol),
        "square_loop_quad": base_yaw_along(robot, loop, rtol=rtol, atol=atol, method="quad"),
    }


def planar_yaw_report(robot: FlexibleBaseRobot | None = None) -> str:
    """The planar benchmark's base yaw values (:func:`planar_yaw_values`) as text, to
    12 significant digits, with the tolerances that give them."""
    v = planar_yaw_values(robot)
    lines = [
        "planar 4-link free-floating benchmark (urdf/free_floating_planar_4link.urdf), "
        "zero momentum",
        f"yaw ODE: scipy solve_ivp DOP853, rtol = {YAW_RTOL:g}, atol = {YAW_ATOL:g} rad; "
        "cross-checks: scipy quad (same tolerances), closed form",
        "base yaw after joint 1 turns 0 -> 90 deg (others at 0):",
        f"  ODE         {v['joint1_90']:.12g} rad = {np.degrees(v['joint1_90']):.12g} deg",
        f"  quadrature  {v['joint1_90_quad']:.12g} rad",
        f"  closed form {v['joint1_90_closed_form']:.12g} rad",
        "net base yaw after the square loop (q1, q2) = (0,0) -> (90,0) -> (90,90) -> "
        "(0,90) -> (0,0) deg:",
        f"  ODE         {v['square_loop']:.12g} rad = {np.degrees(v['square_loop']):.12g} deg",
        f"  quadrature  {v['square_loop_quad']:.12g} rad",
    ]
    return "\n".join(lines)


def main() -> None:  # pragma: no cover - exercised by a test through planar_yaw_report
    print(planar_yaw_report())


if __name__ == "__main__":  # pragma: no cover
    main()
