"""The paper's robot (Table 1), from the URDF flexctrl ships."""

from __future__ import annotations

from ..model.mounting import robot_from_spec
from ..model.robot import FlexibleBaseRobot


def paper_robot() -> FlexibleBaseRobot:
    """The planar three-link arm on a one-DOF flexible base of Table 1.

    Base: 0.4 kg on a spring of 191 N/m and a damper of 0.33 N s/m along world x.
    Arm: three 0.1 m links of 0.025 kg (centre of mass at 0.05 m, inertia 0.0135,
    0.0135, 0.00307 kg m^2 about the joint), point masses 0.285, 0.285 and 0.095 kg at
    joints 2, 3 and the end-tip, joint damping 0.05 N m s/rad. See
    ``urdf/flexible_base_3link.urdf`` for the reading of Table 1. Its spec is
    ``{"kind": "paper"}``.
    """
    return robot_from_spec({"kind": "paper"})
