"""The model: a robot on a compliant (or, later, free-floating) base and its per-state
quantities.

* :mod:`~flexctrl.model.robot` - :class:`FlexibleBaseRobot`: Pinocchio's model with the
  base's coordinates first, its stiffness K_b and damping D_b;
* :mod:`~flexctrl.model.state` - :class:`RobotState`: H, c, J and what the tasks read,
  computed once per control step;
* :mod:`~flexctrl.model.loaders`, :mod:`~flexctrl.model.urdf`, :mod:`~flexctrl.model.mounting` -
  URDFs with a ``<flexctrl>`` block, example-robot-data
  arms, any arm mounted on a compliant base, locked joints, specs to rebuild a robot;
* :mod:`~flexctrl.model.urdf_export` - a mounted robot written back as one URDF;
* :mod:`~flexctrl.model.directions` - world direction selections shared by tasks and
  analysis.
"""

from .loaders import example_robot_urdf, load_robot
from .mounting import mount_on_compliant_base, robot_from_spec
from .robot import FlexibleBaseRobot
from .state import RobotState

__all__ = ["FlexibleBaseRobot", "RobotState", "example_robot_urdf", "load_robot",
           "mount_on_compliant_base", "robot_from_spec"]
