"""A run as a self-contained HTML page that plays without a server:
:func:`export_html` animates it in a :class:`~.scene.MeshcatView` (on a temporary
server unless given a viewer) and writes the page atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import meshcat

from ..model.robot import FlexibleBaseRobot
from ..sim.trajectory import Trajectory
from ._meshcat_server import DEFAULT_HOST
from .run_robot import load_trajectory, robot_for
from .scene import MeshcatView


def export_html(source: Trajectory | str | Path, path: str | Path, *,
                robot: FlexibleBaseRobot | None = None, viewer: meshcat.Visualizer | None = None,
                host: str = DEFAULT_HOST, **animate: Any) -> Path:
    """Animate a run and write it as a self-contained HTML file (atomically).

    Args:
        source: a trajectory or a saved ``.npz``.
        path: the HTML file to write.
        robot: the robot (from the trajectory's metadata if None).
        viewer: a running ``meshcat.Visualizer`` to reuse (a server is started and
            stopped otherwise; its URL is not printed, it serves only meanwhile).
        host: address that temporary server listens on (default 127.0.0.1, this
            machine only; another host exposes the scene to that network while the
            file is written).
        **animate: options of :meth:`MeshcatView.animate`.

    Returns:
        The path written.
    """
    traj = load_trajectory(source)
    robot = robot_for(traj) if robot is None else robot
    with MeshcatView(robot, viewer=viewer, host=host) as view:
        view.animate(traj, **animate)
        return view.save_html(path)

