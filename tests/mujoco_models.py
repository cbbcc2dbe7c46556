"""MuJoCo models of flexctrl's robots, built independently of Pinocchio: re-exported from
the library, where they moved (:mod:`flexctrl.sim.mujoco_plant`, which
:class:`~flexctrl.sim.mujoco_plant.MujocoPlant` simulates on).

:func:`mounted_robot_model` / :func:`mujoco_model` read only the arm's original URDF
(through MuJoCo's own URDF importer, ``mujoco.MjSpec.from_string``; Pinocchio's parser
reads the same file separately) and the mount parameters a
:class:`flexctrl.FlexibleBaseRobot` records in ``robot.spec``; nothing Pinocchio computed
(masses, placements, matrices) enters the MuJoCo model. The tests compare the two
engines' dynamics. How the model is made to hold exactly the URDF's rigid bodies: see
the docstring of :mod:`flexctrl.sim.mujoco_plant`.
"""

from __future__ import annotations

from flexctrl.sim.mujoco_plant import (
    ARM_PREFIX,
    BASE_AXES,
    arm_urdf_path,
    coordinate_map,
    exact_compiler,
    full_mass_matrix,
    joint_names,
    mounted_robot_model,
    mujoco_model,
    no_extras,
    strip_geometry,
    urdf_spec,
)

__all__ = ["ARM_PREFIX", "BASE_AXES", "arm_urdf_path", "coordinate_map", "exact_compiler",
           "full_mass_matrix", "joint_names", "mounted_robot_model", "mujoco_model",
           "no_extras", "strip_geometry", "urdf_spec"]
