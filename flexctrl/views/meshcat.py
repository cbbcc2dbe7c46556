"""Meshcat views of flexible-base robots and their runs, built on Pinocchio's
``MeshcatVisualizer`` and ``meshcat``.

A :class:`MeshcatView` draws the robot, plays a trajectory (a :class:`Trajectory`
or a saved ``.npz``) at real speed through Meshcat's animation controls (play,
pause, scrub in the "Animations" folder of the controls), and exports a
self-contained HTML file that plays without a server. Overlays: the end-tip path,
a desired path, reactionless-area points, an arrow on the base while the external
force acts, and a labelled exaggeration of the base deflection (millimetres next
to a 0.3 m arm are otherwise invisible).

This module is their public face (``flexctrl.viz`` is its old name); the code lives in

* :mod:`.scene` - :class:`MeshcatView`: the scene, its overlays and animations;
* :mod:`.html` - :func:`export_html`: a run as a self-contained HTML page;
* :mod:`.server` - the Meshcat server process a view owns (:class:`ServerWindow`);
* :mod:`.run_robot` - a saved run's robot, rebuilt from its checked spec
  (:func:`robot_for`).
"""

from ._meshcat_server import DEFAULT_HOST
from .html import export_html
from .run_robot import (
    MESH_SUFFIXES,
    check_robot_spec,
    check_urdf_meshes,
    load_trajectory,
    robot_for,
)
from .scene import (
    DESIRED_PATH_COLOUR,
    END_TIP_PATH_COLOUR,
    FORCE_COLOUR,
    RLM_POINTS_COLOUR,
    MeshcatView,
)
from .server import SERVER_SCRIPT, STARTUP_TIMEOUT, STOP_TIMEOUT, ServerError, ServerWindow

__all__ = ["DEFAULT_HOST", "DESIRED_PATH_COLOUR", "END_TIP_PATH_COLOUR", "FORCE_COLOUR",
           "MESH_SUFFIXES", "RLM_POINTS_COLOUR", "SERVER_SCRIPT", "STARTUP_TIMEOUT",
           "STOP_TIMEOUT", "MeshcatView", "ServerError", "ServerWindow", "check_robot_spec",
           "check_urdf_meshes", "export_html", "load_trajectory", "robot_for"]
