"""MuJoCo models of flexctrl's robots, built independently of Pinocchio: re-exported from
the library, where they moved (:mod:`flexctrl.sim.mujoco_model`, which
:class:`~flexctrl.sim.mujoco_plant.MujocoPlant` simulates on).

:func:`mounted_robot_model` / :func:`mujoco_model` read only the arm's original URDF
(through MuJoCo's own URDF importer, ``mujoco.MjSpec.from_string``; Pinocchio's parser
reads the same file separately) and the mount parameters a
:class:`flexctrl.FlexibleBaseRobot` records in ``robot.spec``; nothing Pinocchio computed
(masses, placements, matrices) enters the MuJoCo model. The tests compare the two
engines' dynamics. How the model is made to hold exactly the URDF's rigid bodies: see
the docstring of :mod:`flexctrl.sim.mujoco_model`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from flexctrl.sim.mujoco_coordinates import coordinate_map, joint_names
from flexctrl.sim.mujoco_model import (
    ARM_PREFIX,
    BASE_AXES,
    arm_urdf_path,
    exact_compiler,
    mounted_robot_model,
    mujoco_model,
    no_extras,
    strip_geometry,
    urdf_spec,
)

__all__ = ["ARM_PREFIX", "BASE_AXES", "arm_urdf_path", "coordinate_map", "exact_compiler",
           "full_mass_matrix", "joint_names", "mounted_robot_model", "mujoco_model",
           "no_extras", "strip_geometry", "urdf_spec"]


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The dense joint-space inertia matrix of ``data`` (after ``mj_forward``)."""
    M = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, M, data.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, M)
    return M
