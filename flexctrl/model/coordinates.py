"""The arm's Pinocchio coordinates from its joint positions: continuous joints given by
their angle or by Pinocchio's (cos, sin)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .. import _checks
from ..errors import InputError

if TYPE_CHECKING:
    from .robot import FlexibleBaseRobot


def arm_configuration(robot: FlexibleBaseRobot, arm: ArrayLike) -> np.ndarray:
    """The arm's Pinocchio coordinates (nq - k,) of ``robot`` from its joint positions
    (:meth:`FlexibleBaseRobot.arm_configuration`).

    Pinocchio stores a continuous (unbounded revolute) joint as ``(cos, sin)`` of its
    angle (nq = 2, nv = 1), so an arm with continuous joints has more coordinates
    (nq - k) than joints (n). Both forms are accepted:

    * one value per joint, length n: rad or m, a continuous joint's angle in rad
      (converted to ``(cos, sin)``);
    * Pinocchio's coordinates, length nq - k (a ``(cos, sin)`` pair must be on the
      unit circle).

    Args:
        arm: the arm joint positions, shape (n,) or (nq - k,).

    Returns:
        A new (nq - k,) array.

    Raises:
        InputError: another length (naming the continuous joints and both accepted
            lengths), a non-finite value, or a ``(cos, sin)`` pair off the unit circle.
    """
    nq_arm, n = robot.nq - robot.base_nq, robot.n
    model = robot.model
    size = np.size(arm) if not isinstance(arm, str) else -1
    if not robot.continuous_joint_names or nq_arm == n or size not in (n, nq_arm):
        if robot.continuous_joint_names and nq_arm != n:
            shape = np.shape(arm) if not isinstance(arm, str) else repr(arm)
            raise InputError(
                f"arm configuration must have n = {n} values (one per joint, rad or m; "
                f"the arm has continuous joints {list(robot.continuous_joint_names)}, each "
                f"given as its angle in rad) or nq - k = {nq_arm} coordinates (Pinocchio's "
                f"form: (cos, sin) for each continuous joint), got shape {shape}")
        return _checks.vector(arm, nq_arm, "arm configuration")
    values = _checks.vector(arm, size, "arm configuration")
    if size == nq_arm:
        for name in robot.continuous_joint_names:
            i = model.joints[model.getJointId(name)].idx_q - robot.base_nq
            norm = float(np.hypot(values[i], values[i + 1]))
            if abs(norm - 1.0) > 1e-6:
                raise InputError(
                    f"continuous joint {name!r} is given as (cos, sin) = "
                    f"{values[i:i + 2].tolist()}, which is not on the unit circle (norm "
                    f"{norm:.6g}); give its angle instead (n = {n} values, one per joint)")
        return values
    if any(model.joints[j].nq != model.joints[j].nv and model.joints[j].nq != 2
           for j in robot.arm_joint_ids):
        raise InputError(f"arm configuration: the arm has joints that are not given by "
                         f"one value each; give its nq - k = {nq_arm} coordinates")
    out = np.empty(nq_arm)
    for j in robot.arm_joint_ids:
        joint = model.joints[j]
        if joint.nv == 0:
            continue
        iq, iv = joint.idx_q - robot.base_nq, joint.idx_v - robot.k
        if joint.nq == 2 and joint.nv == 1:
            out[iq:iq + 2] = np.cos(values[iv]), np.sin(values[iv])
        else:
            out[iq:iq + joint.nq] = values[iv:iv + joint.nv]
    return out
