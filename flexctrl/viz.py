"""Meshcat views of flexible-base robots and their runs, built on Pinocchio's
``MeshcatVisualizer`` and ``meshcat``.

A :class:`MeshcatView` draws the robot, plays a trajectory (a :class:`Trajectory`
or a saved ``.npz``) at real speed through Meshcat's animation controls (play,
pause, scrub in the "Animations" folder of the controls), and exports a
self-contained HTML file that plays without a server. Overlays: the end-tip path,
a desired path, reactionless-area points, an arrow on the base while the external
force acts, and a labelled exaggeration of the base deflection (millimetres next
to a 0.3 m arm are otherwise invisible).
"""

from __future__ import annotations

import io
import os
import selectors
import signal
import stat
import subprocess
import sys
import time
import weakref
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
import zmq
from meshcat.animation import Animation
from meshcat.visualizer import ViewerWindow
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from . import _checks
from ._atomic import write_text_atomically
from ._meshcat_server import DEFAULT_HOST
from .errors import FlexctrlError, InputError, ModelError
from .loaders import load_robot, paper_robot, robot_from_spec
from .robot import FlexibleBaseRobot
from .sim.trajectory import Trajectory

#: How long a new Meshcat server may take to print its URLs, s.
STARTUP_TIMEOUT = 30.0
#: How long a stopped server may take to exit after SIGTERM before it gets SIGKILL, s.
STOP_TIMEOUT = 5.0
#: The launcher run as the server process (meshcat's bridge bound to one address).
SERVER_SCRIPT = Path(__file__).with_name("_meshcat_server.py")

#: Colours of the overlays (0xRRGGBB).
END_TIP_PATH_COLOUR = 0xD62728
DESIRED_PATH_COLOUR = 0x2CA02C
RLM_POINTS_COLOUR = 0x1F77B4
FORCE_COLOUR = 0xFF7F0E


def load_trajectory(source: Trajectory | str | Path) -> Trajectory:
    """A trajectory, from itself or from a ``.npz`` written by :meth:`Trajectory.save`."""
    return source if isinstance(source, Trajectory) else Trajectory.load(source)


#: What a mesh a run file's URDF names may be (by suffix; textures are images).
MESH_SUFFIXES = frozenset({".stl", ".dae", ".obj", ".ply", ".off", ".3ds", ".glb", ".gltf",
                           ".fbx", ".png", ".jpg", ".jpeg"})


def _urdf_file(value: object, where: str) -> Path:
    """``value`` as the real path of a URDF file a run file may name: a string naming a
    regular file ending ``.urdf`` (through a link too), else an :class:`InputError`
    naming it. Nothing is opened."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{where} must be the path of a URDF file, got {value!r}")
    real = Path(os.path.realpath(value))
    if Path(value).suffix.lower() != ".urdf" or real.suffix.lower() != ".urdf":
        raise InputError(f"{where} {value!r} is not a .urdf file: a run file may name only "
                         f"URDF files (and the meshes in their folders)")
    try:
        regular = stat.S_ISREG(os.stat(real).st_mode)
    except OSError:
        raise InputError(f"{where}: the URDF file {value!r} does not exist") from None
    if not regular:
        raise InputError(f"{where} {value!r} is not a regular file")
    return real


def _package_dirs(value: object, where: str) -> list[Path]:
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(d, str) for d in value):
        raise InputError(f"{where} must be a list of folders, got {value!r}")
    dirs = [Path(os.path.realpath(d)) for d in value]
    for given, real in zip(value, dirs, strict=True):
        if not real.is_dir():
            raise InputError(f"{where}: {given!r} is not a folder")
    return dirs


def check_urdf_meshes(urdf: Path, package_dirs: list[Path], where: str) -> None:
    """Refuse a URDF naming, as a mesh or texture, a file outside its own folder and
    its package folders, or one without a mesh's suffix (``/etc/shadow``), before the
    mesh loader opens anything; meshes that do not exist are left to it (no visual)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(urdf.read_bytes())
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{where}: URDF file {str(urdf)!r} cannot be read: {exc}") from None
    roots = [urdf.parent, *package_dirs]
    for element in (*root.iter("mesh"), *root.iter("texture")):
        name = element.get("filename")
        if not name:
            continue
        if name.startswith("package://"):
            rest = name[len("package://"):]
            candidates = [d / rest for d in package_dirs] + [
                d / rest.partition("/")[2] for d in package_dirs]
            candidates += [urdf.parent / rest]
        else:
            plain = name[len("file://"):] if name.startswith("file://") else name
            candidates = [urdf.parent / plain]
        for candidate in candidates:
            real = Path(os.path.realpath(candidate))
            if real.suffix.lower() not in MESH_SUFFIXES or Path(name).suffix.lower() \
                    not in MESH_SUFFIXES:
                raise InputError(f"{where}: URDF file {str(urdf)!r} names {name!r} as a mesh, "
                                 f"which has no mesh suffix ({', '.join(sorted(MESH_SUFFIXES))})"
                                 f": refused before anything is opened")
            if not any(real.is_relative_to(r) for r in roots):
                raise InputError(f"{where}: URDF file {str(urdf)!r} names the mesh {name!r}, "
                                 f"which is outside its folder and package folders "
                                 f"({', '.join(str(r) for r in roots)}): refused")


def check_robot_spec(spec: object, where: str = "the run file's robot_spec") -> None:
    """Check, before anything is opened, the files a saved robot spec names: only URDF
    files (regular files ending ``.urdf``) and, in them, meshes inside their folders or
    package folders (:func:`check_urdf_meshes`); an :class:`InputError` names the key
    and the value. Example-robot-data names are flexctrl's own files."""
    from .loaders import EXAMPLE_ROBOTS

    if not isinstance(spec, dict):
        raise InputError(f"{where} must be a mapping, got {spec!r}")
    kind = spec.get("kind")
    if kind == "paper":
        return
    if kind not in ("urdf", "mount"):
        raise InputError(f"{where}: unknown kind {kind!r} (expected 'paper', 'urdf' or "
                         f"'mount')")
    key = "urdf" if kind == "urdf" else "arm"
    if kind == "mount" and spec.get("arm") in EXAMPLE_ROBOTS:
        return
    urdf = _urdf_file(spec.get(key), f"{where} {key}")
    dirs = _package_dirs(spec.get("package_dirs"), f"{where} package_dirs")
    check_urdf_meshes(urdf, dirs, where)


def robot_for(traj: Trajectory) -> FlexibleBaseRobot:
    """The robot a saved trajectory was simulated with, rebuilt from the spec in its
    metadata (``robot_spec``: URDF, locked joints, mount parameters); runs saved
    before specs existed fall back to their URDF, or to the paper robot.

    A run file is data: the files it names are checked first
    (:func:`check_robot_spec`), so it cannot make flexctrl read anything but URDF files
    and their meshes.

    Raises:
        ModelError: the run's robot has no spec (``robot_spec`` is recorded as empty: it
            was built from a ``pin.Model`` or by the :class:`FlexibleBaseRobot`
            constructor, which flexctrl cannot write down): pass the robot itself.
    """
    meta = traj.metadata
    spec = meta.get("robot_spec")
    if spec:
        check_robot_spec(spec)
        return robot_from_spec(spec)
    if "robot_spec" in meta:  # recorded, and empty: not a run saved before specs existed
        raise ModelError(
            f"this run's robot {meta.get('robot', '?')!r} has no spec: it was built from a "
            "pin.Model (or by the FlexibleBaseRobot constructor), which cannot be rebuilt "
            "from the run; pass the robot: MeshcatView(robot).animate(traj), "
            "export_html(traj, path, robot=robot), or build it from a URDF "
            "(mount_on_compliant_base(path, ...)) so its runs carry a spec")
    source = traj.metadata.get("robot_source")
    if source:
        where = "the run file's robot_source"
        urdf = _urdf_file(source, where)
        check_urdf_meshes(urdf, [], where)
        return load_robot(urdf)
    return paper_robot()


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


class ServerError(FlexctrlError, RuntimeError):
    """A Meshcat server that did not start, or a view whose server is stopped."""


def _start_server(host: str, timeout: float) -> tuple[subprocess.Popen, str, str]:
    """Start :data:`SERVER_SCRIPT` listening on ``host``; the process, its ZeroMQ URL and
    its web URL, read from its first two lines within ``timeout`` s.

    The child runs in a session of its own (so a Ctrl-C meant for a notebook cell
    does not stop it) and watches its stdin: the write end stays open here, and the
    kernel closes it when this process dies, however, so the child exits with us.
    """
    env = dict(os.environ)
    meshcat_home = str(Path(meshcat.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (meshcat_home, env.get("PYTHONPATH")) if p)
    cmd = [sys.executable, "-u", str(SERVER_SCRIPT), "--host", host,
           "--parent-pid", str(os.getpid())]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        assert proc.stdout is not None
        fd = proc.stdout.fileno()
        urls: dict[str, str] = {}
        output = b""
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while not {"zmq_url", "web_url"} <= urls.keys():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not sel.select(remaining):
                    raise ServerError(f"the Meshcat server did not start within {timeout:g} s: "
                                      f"{output.decode(errors='replace').strip()!r}")
                chunk = os.read(fd, 65536)
                if not chunk:
                    proc.wait()
                    raise ServerError(f"the Meshcat server exited (status {proc.returncode}) "
                                      f"before it served: "
                                      f"{output.decode(errors='replace').strip()!r}")
                output += chunk
                whole = output[:output.rfind(b"\n") + 1]  # only lines already ended
                for line in whole.decode(errors="replace").splitlines():
                    key, _, value = line.partition("=")
                    if key in ("zmq_url", "web_url") and value:
                        urls[key] = value
        proc.stdout.close()  # the child sends the rest of its output to the null device
        return proc, urls["zmq_url"], urls["web_url"]
    except BaseException:
        _stop_server(proc)
        raise


def _stop_server(proc: subprocess.Popen) -> None:
    """Stop a server started by :func:`_start_server` and release its pipes: close
    its stdin (it exits on end of file), SIGTERM to its process group, SIGKILL after
    :data:`STOP_TIMEOUT` s, then reap it."""
    if proc.stdin is not None:
        proc.stdin.close()
    if proc.poll() is None:  # not reaped: its pid (= its group's id) is still its own
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        try:
            proc.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


class ServerWindow(ViewerWindow):
    """A meshcat window (what a ``meshcat.Visualizer`` sends its commands through)
    that owns what it opens: its ZeroMQ context and REQ socket and, unless it
    connects to ``zmq_url``, the server process it starts. :meth:`close` releases
    them all; meshcat's own window leaks its sockets and the server's pipes.

    Args:
        host: address the new server's web page listens on (its ZeroMQ socket is
            always on 127.0.0.1).
        zmq_url: connect to this running server instead of starting one.
        timeout: how long starting (or asking a running server for its URL) may
            take, s.
    """

    def __init__(self, host: str = DEFAULT_HOST, zmq_url: str | None = None,
                 timeout: float = STARTUP_TIMEOUT) -> None:
        self.context = zmq.Context()
        self.zmq_socket: zmq.Socket | None = None
        self.server_proc: subprocess.Popen | None = None
        self.closed = False
        try:
            if zmq_url is None:
                self.server_proc, self.zmq_url, self.web_url = _start_server(host, timeout)
                self.connect_zmq()
            else:
                self.zmq_url = zmq_url
                self.connect_zmq()
                self.zmq_socket.send(b"url")
                if not self.zmq_socket.poll(1e3 * timeout):
                    raise ServerError(f"no Meshcat server answered at {zmq_url} within "
                                      f"{timeout:g} s")
                self.web_url = self.zmq_socket.recv().decode("utf-8")
                self.connect_zmq()  # meshcat does so too: the bridge wants a fresh peer
        except BaseException:
            self.close()
            raise

    def connect_zmq(self) -> None:
        """A new REQ socket to the server (the previous one is closed)."""
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(self.zmq_url)

    def close(self) -> None:
        """Close the socket and the context, stop the server (if this window started
        it) and release its pipes; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
        self.context.term()
        if self.server_proc is not None:
            _stop_server(self.server_proc)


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
        pts = []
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
        force_arrow = force_arrow and self.robot.base_axes is not None  # a force, not a torque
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
                if force_arrow:
                    f = traj.f_ext[i]
                    on = bool(np.abs(f).max() > 0.0)
                    base = data.oMi[self.robot.base_joint_ids[-1]].translation
                    direction = self.robot.base_axes.T @ f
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


def export_html(source: Trajectory | str | Path, path: str | Path, *,
                robot: FlexibleBaseRobot | None = None, viewer: meshcat.Visualizer | None = None,
                host: str = DEFAULT_HOST, **animate: object) -> Path:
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

