"""The plain baseline the benchmarks compare against: one Pinocchio call per
algorithm and numpy for the rest, as a first implementation would do it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def baseline_state(robot, q, v, data=None, with_com=True) -> dict:
    """H blocks, c, end-tip Jacobian, position and drift (and the centre of mass)."""
    model, fid, k = robot.model, robot.end_tip_frame_id, robot.k
    data = robot.data if data is None else data
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    c = pin.nonLinearEffects(model, data, q, v).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, LWA)[:3]
    x = data.oMf[fid].translation.copy()
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    drift = pin.getFrameClassicalAcceleration(model, data, fid, LWA).linear
    out = {"M": M, "c": c, "H_b": M[:k, :k], "H_bm": M[:k, k:], "H_m": M[k:, k:],
           "c_b": c[:k], "c_m": c[k:], "J": J, "x": x, "drift": drift}
    if with_com:
        out["com"] = pin.centerOfMass(model, data, q).copy()
        out["Jcom"] = pin.jacobianCenterOfMass(model, data, q).copy()
    return out
