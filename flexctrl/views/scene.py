"""A Meshcat scene of a flexible-base robot, built on Pinocchio's
``MeshcatVisualizer``: :class:`MeshcatView` draws the robot and its overlays and plays
a run at real speed through Meshcat's animation controls (play, pause, scrub in the
"Animations" folder of the controls). Overlays: the end-tip path, a desired path,
reactionless-area points, an arrow on the base while the external force acts, and a
labelled exaggeration of the base deflection (millimetres next to a 0.3 m arm are
otherwise invisible). The server the view owns is :mod:`.server`'s.
"""

from __future__ import annotations

import io
import weakref
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from .. import _checks
from .._atomic import write_text_atomically
from ..errors import InputError, ModelError
from ..model.robot import FlexibleBaseRobot
from ..sim.trajectory import Trajectory
from ._meshcat_server import DEFAULT_HOST
from .run_robot import load_trajectory
from .server import STARTUP_TIMEOUT, ServerError, ServerWindow

#: Colours of the overlays (0xRRGGBB).
END_TIP_PATH_COLOUR = 0xD62728
DESIRED_PATH_COLOUR = 0x2CA02C
RLM_POINTS_COLOUR = 0x1F77B4
FORCE_COLOUR = 0xFF7F0E


def _label_png(text: str) -> bytes:
    """``text`` rendered to a PNG (for a label in the 3-D scene)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 0.6), dpi=100)
    fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=20, color="0.15")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", transparent=True)
    return buf.getvalue()


def _arrow(length: float, radius: float) -> list[tuple[str, mg.Geometry, np.ndarray]]:
    """Shaft and head of an arrow along +x ending at the origin (meshcat cylinders
    run along y)."""
    to_x = tf.rotation_matrix(-np.pi / 2, [0, 0, 1])
    head = 0.3 * length
    shaft_tf = tf.translation_matrix([-head - 0.5 * (length - head), 0, 0]) @ to_x
    head_tf = tf.translation_matrix([-0.5 * head, 0, 0]) @ to_x
    return [("shaft", mg.Cylinder(length - head, radius), shaft_tf),
            ("head", mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.5 * radius), head_tf)]


class MeshcatView:
    """The robot in Meshcat, and animations of its runs.

    Unless given a ``viewer``, the view owns its Meshcat server (a child process,
    :mod:`flexctrl._meshcat_server`), the ZeroMQ socket to it and the pipes:
    :meth:`close` (or leaving a ``with MeshcatView(...) as view:`` block, or the
    view being garbage-collected, or the interpreter exiting) stops the server and
    releases them all. The server also exits by itself as soon as this process dies,
    whatever signal killed it.

    Args:
        robot: a robot with a visual model (URDF ``<visual>`` elements).
        viewer: an existing ``meshcat.Visualizer``; a new server is started if None
            (the view then never stops that viewer's server).
        zmq_url: connect to a running ``meshcat-server`` instead (the view closes
            its socket, and leaves that server running).
        host: address the new server's web page listens on. The default,
            127.0.0.1, serves this machine only; another host (e.g. 0.0.0.0 or a
            LAN address) exposes the scene, without any authentication, to that
            network. The server's ZeroMQ command socket always listens on 127.0.0.1.
        startup_timeout: how long the server may take to start, s.
        open: open the page in a browser.
        root: name of the robot's node in the scene.
        camera_target: point the camera looks at (3,), m; if None the camera frames
            the robot (and, in :meth:`animate`, the whole run).
        camera_offset: camera position relative to ``camera_target``, world frame
            (3,), m.
    """

    def __init__(self, robot: FlexibleBaseRobot, *, viewer: meshcat.Visualizer | None = None,
                 zmq_url: str | None = None, host: str = DEFAULT_HOST,
                 startup_timeout: float = STARTUP_TIMEOUT, open: bool = False,
                 root: str = "flexctrl", camera_target: ArrayLike | None = None,
                 camera_offset: ArrayLike = (0.0, -0.25, 0.55)) -> None:
        if robot.visual_model is None or robot.visual_model.ngeoms == 0:
            raise ModelError("the robot has no visual geometry to draw")
        if not isinstance(host, str) or not host.strip():
            raise InputError(f"host must be a host name or an IP address, got {host!r}")
        startup_timeout = _checks.positive(startup_timeout, "startup_timeout")
        self.robot = robot
        self.viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
        self._window: ServerWindow | None = None
        if viewer is None:
            self._window = ServerWindow(host=host, zmq_url=zmq_url, timeout=startup_timeout)
            viewer = meshcat.Visualizer(window=self._window)
        # closes the window when the view is collected or at exit; close() calls it
        self._finalizer = weakref.finalize(self, self._window.close) if self._window \
            else None
        self.viewer = viewer
        try:
            self.viz.initViewer(viewer=self.viewer, open=open)
            self.viz.loadViewerModel(root)
            self.root = root
            self.overlay = self.viewer[f"{root}_overlay"]
            self._drawn: set[str] = set()
            self._style()
            self.show(robot.q_rest, frame=camera_target is None)
            if camera_target is not None:
                self.set_camera(camera_target, camera_offset)
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> MeshcatView:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # ------------------------------------------------------------- the scene
    @property
    def serving(self) -> bool:
        """Whether the page at :attr:`url` can be opened: False once the view's own
        server is stopped (a viewer passed in is assumed to serve)."""
        return self._window is None or not self._window.closed

    @property
    def url(self) -> str:
        """Address of the live Meshcat page; a :class:`ServerError` once the view's
        server is stopped."""
        if not self.serving:
            raise ServerError("this view's Meshcat server is stopped")
        return self.viewer.url()

    def _style(self) -> None:
        v = self.viewer
        v["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        v["/Background"].set_property("bottom_color", [0.90, 0.91, 0.93])
        v["/Grid"].set_property("visible", False)
        v["/Axes"].set_property("visible", False)
        if self.robot.base_axes is not None:  # a rail along each base direction
            for i, axis in enumerate(self.robot.base_axes):
                R = np.eye(4)
                R[:3, 0] = axis
                R[:3, 1] = np.cross([0.0, 0.0, 1.0], axis) if abs(axis[2]) < 0.9 else [0, 1, 0]
                R[:3, 2] = np.cross(R[:3, 0], R[:3, 1])
                R[:3, 3] = [0.0, 0.0, -0.055]
                node = self.overlay[f"rail_{i}"]
                node.set_object(mg.Box([0.5, 0.012, 0.01]),
                                mg.MeshLambertMaterial(color=0x9A9A9A))
                node.set_transform(R)

    def frame_points(self, points: ArrayLike, elevation: float = 65.0) -> None:
        """Aim the camera at the bounding box of ``points`` (N, 3), from above and
        slightly in front (``elevation`` degrees above the x-y plane)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        size = max(float(np.max(hi - lo)), 0.1)
        e = np.deg2rad(elevation)
        self.set_camera(0.5 * (lo + hi), 1.5 * size * np.array([0.0, -np.cos(e), np.sin(e)]))

    def set_camera(self, target: ArrayLike, offset: ArrayLike) -> None:
        """Look at ``target`` from ``target + offset`` (world frame, m).

        This Meshcat's orbit controls always aim at the scene's origin, so the scene
        (robot and overlays) is shifted by ``-target`` instead of moving the camera.
        """
        target = _checks.vector(target, 3, "camera target")
        offset = _checks.vector(offset, 3, "camera offset")
        shift = tf.translation_matrix(-target)
        self.viewer[self.root].set_transform(shift)
        self.overlay.set_transform(shift)
        # the camera node is y-up: world (x, y, z) is (x, z, -y) there
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [offset[0], offset[2], -offset[1]])

    def show(self, q: ArrayLike, frame: bool = True) -> None:
        """Draw the robot at configuration ``q`` (and aim the camera at it)."""
        q = self.robot.check_configuration(q)
        self.viz.display(q)
        if frame:
            self.frame_points(self._outline(q[None, :]))

    def draw_path(self, name: str, points: ArrayLike, colour: int = DESIRED_PATH_COLOUR) -> None:
        """A polyline through ``points`` (N, 3), m."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise InputError(f"a path needs N >= 2 points of shape (N, 3), got {pts.shape}")
        self._drawn.add(name)
        self.overlay[name].set_object(mg.Line(mg.PointsGeometry(pts.T.astype(np.float32)),
                                              mg.LineBasicMaterial(color=colour, linewidth=2)))

    def draw_points(self, name: str, points: ArrayLike, colour: int = RLM_POINTS_COLOUR,
                    size: float = 0.004) -> None:
        """Dots at ``points`` (N, 3), m (e.g. an RLM area)."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"points must have shape (N, 3), got {pts.shape}")
        self._drawn.add(name)
        # meshcat's points material always takes per-vertex colours
        rgb = np.array([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255]) / 255.0
        colours = np.tile(rgb, (len(pts), 1)).T.astype(np.float32)
        self.overlay[name].set_object(
            mg.Points(mg.PointsGeometry(pts.T.astype(np.float32), color=colours),
                      mg.PointsMaterial(size=size, color=colour)))

    def draw_marker(self, name: str, position: ArrayLike, colour: int, radius: float = 0.008):
        """A sphere at ``position`` (3,), m (e.g. the goal)."""
        p = _checks.vector(position, 3, "marker position")
        self._drawn.add(name)
        self.overlay[name].set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=colour))
        self.overlay[name].set_transform(tf.translation_matrix(p))

    def label(self, name: str, text: str, position: ArrayLike, width: float = 0.24) -> None:
        """A flat text label lying in the x-y plane at ``position`` (3,), m."""
        p = _checks.vector(position, 3, "label position")
        texture = mg.ImageTexture(image=mg.PngImage(_label_png(text)))
        self._drawn.add(name)
        self.overlay[name].set_object(mg.Box([width, width * 0.15, 1e-4]),
                                      mg.MeshBasicMaterial(map=texture, transparent=True,
                                                           side=0))
        self.overlay[name].set_transform(tf.translation_matrix(p))

    def clear(self) -> None:
        """Remove what :meth:`animate` and the ``draw_*`` calls added (paths, points,
        markers, labels, the force arrow); the robot and its rails stay."""
        for name in ("end_tip_path", "desired_path", "rlm_area", "goal", "exaggeration",
                     "force"):
            self.overlay[name].delete()
        for name in self._drawn:
            self.overlay[name].delete()
        self._drawn.clear()

    # ------------------------------------------------------------ animation
    def _outline(self, qs: np.ndarray) -> np.ndarray:
        """Every joint's origin and the end-tip over configurations ``qs`` (for
        framing: the whole arm, however tall)."""
        model, data = self.viz.model, self.viz.data
        fid = self.robot.end_tip_frame_id
        pts: list[np.ndarray] = []
        for q in qs:
            pin.forwardKinematics(model, data, q)
            pts.extend(data.oMi[j].translation.copy() for j in range(1, model.njoints))
            pts.append(pin.updateFramePlacement(model, data, fid).translation.copy())
        return np.array(pts)

    def displayed_configurations(self, traj: Trajectory, exaggeration: float) -> np.ndarray:
        """The configurations drawn: the base's deviation from the run's start (the
        spring's rest in the paper's runs, the static equilibrium under gravity
        otherwise) times ``exaggeration``."""
        q = traj.q.copy()
        k = self.robot.k
        if self.robot.free_flyer:  # the base pose scaled along the group from the start
            model = self.robot.model
            for row in q:
                twist = pin.difference(model, traj.q[0], row)
                twist[k:] = 0.0
                row[:7] = pin.integrate(model, traj.q[0], exaggeration * twist)[:7]
            return q
        start = q[0, :k].copy()
        q[:, :k] = start + exaggeration * (q[:, :k] - start)
        return q

    def animate(self, source: Trajectory | str | Path, *, exaggeration: float = 1.0,
                fps: float = 30.0, end_tip_path: bool = True,
                desired_path: ArrayLike | None = None, rlm_points: ArrayLike | None = None,
                goal: ArrayLike | None = None, force_arrow: bool = True, play: bool = True,
                repetitions: int = 1) -> Animation:
        """Play a run in real time through Meshcat's animation controls.

        Args:
            source: a trajectory or a saved ``.npz``.
            exaggeration: factor on the drawn base deflection (1: true scale); a label
                in the scene says so when it is not 1.
            fps: animation frames per second of simulated time.
            end_tip_path: draw the end-tip's path (as drawn, i.e. with the
                exaggeration).
            desired_path: points (N, 3) of a desired path to draw, m.
            rlm_points: points (N, 3) of an RLM area to draw, m.
            goal: a goal position to mark (3,), m.
            force_arrow: show an arrow on the base while the external force acts
                (translational bases).
            play: start playing at once.
            repetitions: how many times to play.

        Returns:
            The meshcat ``Animation`` (sent to the viewer).
        """
        traj = load_trajectory(source)
        exaggeration = _checks.positive(exaggeration, "exaggeration")
        fps = _checks.positive(fps, "fps")
        if traj.q.shape[1] != self.robot.nq:
            raise InputError(f"the trajectory has nq = {traj.q.shape[1]}, the robot has "
                             f"{self.robot.nq}")
        model, data = self.viz.model, self.viz.data
        vmodel, vdata = self.viz.visual_model, self.viz.visual_data
        q_disp = self.displayed_configurations(traj, exaggeration)
        t0, t1 = float(traj.t[0]), float(traj.t[-1])
        frames = int(np.floor((t1 - t0) * fps)) + 1
        index = np.searchsorted(traj.t, t0 + np.arange(frames) / fps - 1e-12)
        index = index.clip(0, len(traj) - 1)
        anim = Animation(default_framerate=fps)
        nodes = [(vmodel.getGeometryId(g.name),
                  self.viz.getViewerNodeName(g, pin.GeometryType.VISUAL))
                 for g in vmodel.geometryObjects]
        tips = []
        fid = self.robot.end_tip_frame_id
        arrow_node = self.overlay["force"]
        axes = self.robot.base_axes  # None: the base takes torques too, no force arrow
        force_arrow = force_arrow and axes is not None
        if force_arrow:
            for part, geom, T in _arrow(0.15, 0.004):
                arrow_node[part].set_object(geom, mg.MeshLambertMaterial(color=FORCE_COLOUR))
                arrow_node[part].set_transform(T)
        fmax = float(np.abs(traj.f_ext).max()) or 1.0
        for frame_no, i in enumerate(index):
            pin.forwardKinematics(model, data, q_disp[i])
            pin.updateGeometryPlacements(model, data, vmodel, vdata)
            with anim.at_frame(self.viewer, frame_no) as frame:
                for gid, name in nodes:
                    frame[name].set_transform(vdata.oMg[gid].homogeneous)
                if force_arrow and axes is not None:
                    f = traj.f_ext[i]
                    on = bool(np.abs(f).max() > 0.0)
                    base = data.oMi[self.robot.base_joint_ids[-1]].translation
                    direction = axes.T @ f
                    angle = float(np.arctan2(direction[1], direction[0])) if on else 0.0
                    T = tf.translation_matrix(base) @ tf.rotation_matrix(angle, [0, 0, 1]) @ \
                        tf.translation_matrix([-0.055, 0.0, 0.0])
                    frame[f"{self.root}_overlay/force"].set_transform(T)
                    frame[f"{self.root}_overlay/force"].set_property("visible", "boolean", on)
                    scale = max(np.linalg.norm(direction) / fmax, 1e-3)
                    frame[f"{self.root}_overlay/force"].set_property("scale", "vector3",
                                                                     [scale, 1.0, 1.0])
            if end_tip_path:
                pin.updateFramePlacement(model, data, fid)
                tips.append(data.oMf[fid].translation.copy())
        if end_tip_path and len(tips) > 1:
            self.draw_path("end_tip_path", np.array(tips), END_TIP_PATH_COLOUR)
        if desired_path is not None:
            self.draw_path("desired_path", desired_path, DESIRED_PATH_COLOUR)
        if rlm_points is not None:
            self.draw_points("rlm_area", rlm_points)
        if goal is not None:
            self.draw_marker("goal", goal, END_TIP_PATH_COLOUR)
        label_at = np.array([[0.0, -0.09, -0.05]]) if exaggeration != 1.0 else np.zeros((0, 3))
        self.frame_points(np.vstack([self._outline(q_disp[index[:: max(1, frames // 20)]]),
                                     np.array(tips) if tips else np.zeros((0, 3)), label_at]))
        if exaggeration != 1.0:
            self.label("exaggeration", f"base deflection drawn x{exaggeration:g}",
                       label_at[0])
        # the still scene shows the first frame (what a page shows before it plays)
        self.viz.display(q_disp[index[0]])
        self.viewer.set_animation(anim, play=play, repetitions=repetitions)
        return anim

    # --------------------------------------------------------------- export
    def html(self) -> str:
        """The scene (with its animation) as one self-contained HTML page."""
        return self.viewer.static_html()

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`html` to ``path`` (atomically: a failed write leaves an
        existing file as it was); the path written."""
        return write_text_atomically(path, self.html())

    def close(self) -> None:
        """Stop the Meshcat server this view started, close its socket, context and
        pipes (nothing for a viewer passed in); safe to call twice."""
        if self._finalizer is not None:
            self._finalizer()
