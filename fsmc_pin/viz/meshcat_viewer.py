"""See a run in the browser: meshcat scenes, animations and self-contained HTML files.

A :class:`Viewer` collects one or more runs (a robot, the sample times, the
actual joint coordinates and, optionally, the desired ones) and turns them
into one meshcat scene: each run's arm in its own colour, a translucent
"ghost" of the desired pose, and the end-effector paths (actual: the run's
colour; desired: dark grey) as lines. Several runs stand side by side, offset
in space. The scene is then

* written as a static HTML file (:meth:`Viewer.write_html`,
  :func:`write_html`): meshcat's JavaScript, the geometry and the animation
  are inlined, so the file opens from disk with no server and no network;
* served live (:meth:`Viewer.play`): a meshcat server is started on
  127.0.0.1 (unless another address is named) and the animation plays in
  whatever browser opens its URL;
* shown inline in Jupyter (:meth:`Viewer.jupyter_cell`).

The arms are drawn with Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer`
(one instance per arm and per ghost). Robots with visual meshes in their URDF
show those meshes; robots without visual geometry (the paper's two arms) get
simple link geometry from :func:`link_geometry`: capsules between successive
joint origins, spheres at the joints, a quill along each prismatic axis, and
a box at each point-mass payload.

The animation is a :class:`meshcat.animation.Animation` whose key frames are
taken at ``fps`` frames per second of *animation* time; with ``speed`` s the
animation time runs ``speed`` times faster than the simulated time, so its
duration is ``duration / speed`` [s]. The joint coordinates are interpolated
linearly between the result's samples (a 1 kHz result is subsampled).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import queue
import re
import subprocess
import sys
import threading
import types
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError

__all__ = [
    "Viewer",
    "write_html",
    "link_geometry",
    "end_effector_frame",
    "robot_for_result",
    "animation_times",
    "start_server",
    "DEFAULT_FPS",
    "DEFAULT_HOST",
]

#: Default key-frame rate of the animation [frames per second].
DEFAULT_FPS = 30.0
#: Address the live server listens on unless the user names another.
DEFAULT_HOST = "127.0.0.1"

# Colours of the runs (matplotlib's tab10, so the figures and the scene agree).
_PALETTE = [
    (0.122, 0.467, 0.706),
    (1.000, 0.498, 0.055),
    (0.173, 0.627, 0.173),
    (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.890, 0.467, 0.761),
    (0.498, 0.498, 0.498),
]
_GHOST_RGBA = (0.55, 0.55, 0.55, 0.35)
_DESIRED_PATH_RGB = (0.15, 0.15, 0.15)


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


# ---------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------


def end_effector_frame(robot) -> int:
    """Id of the frame whose path is drawn: the last frame of the deepest joint.

    For the paper's arms this is the payload (two-link) or the quill tip
    (SCARA); for example-robot-data arms it is usually the tool frame
    (``tool0`` on the UR arms).
    """
    model = robot.model
    last_joint = max(f.parentJoint for f in model.frames)
    ids = [i for i, f in enumerate(model.frames) if f.parentJoint == last_joint]
    return ids[-1]


def _prismatic_axis(model: pin.Model, jid: int) -> np.ndarray | None:
    """Unit translation axis of joint ``jid`` in its own frame, or None if not prismatic."""
    jm = model.joints[jid]
    if jm.nv != 1 or jm.nq != 1:
        return None
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    a = data.oMi[jid].copy()
    q1 = q0.copy()
    q1[jm.idx_q] += 1e-3
    pin.forwardKinematics(model, data, q1)
    rel = a.actInv(data.oMi[jid])
    if np.linalg.norm(rel.translation) < 1e-7:
        return None
    return rel.translation / np.linalg.norm(rel.translation)


def _segment_placement(p0: np.ndarray, p1: np.ndarray) -> pin.SE3:
    """Placement of a z-aligned shape centred between p0 and p1, its axis along p1 - p0."""
    d = p1 - p0
    length = np.linalg.norm(d)
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
    return pin.SE3(rot, 0.5 * (p0 + p1))


def link_geometry(robot, radius: float | None = None) -> pin.GeometryModel:
    """Simple visual geometry for a robot that has none.

    Parameters
    ----------
    robot : Robot
        The arm.
    radius : float, optional
        Link radius [m]; by default 2.5 % of the arm's reach (0.01 .. 0.06 m).

    Returns
    -------
    pinocchio.GeometryModel
        Capsules from each joint origin to its children's origins (and to
        the end-effector frame), spheres at the joints, a quill along each
        prismatic axis (the joint's stroke, at most a quarter of the reach),
        a box at each point
        mass (a fixed child link with mass, or a body with no rotational
        inertia) and a flat base plate. Colours are set per object.
    """
    import coal

    model = robot.model
    ee = end_effector_frame(robot)
    ee_frame = model.frames[ee]
    lo, hi = robot.position_limits
    reach = sum(
        np.linalg.norm(model.jointPlacements[j].translation) for j in range(1, model.njoints)
    )
    reach += np.linalg.norm(ee_frame.placement.translation)
    strokes = {}
    for j in range(1, model.njoints):
        axis = _prismatic_axis(model, j)
        if axis is not None:
            iv = model.joints[j].idx_v
            stroke = hi[iv] - lo[iv] if np.isfinite(hi[iv] - lo[iv]) else np.inf
            strokes[j] = (axis, float(stroke))
    # A quill as long as a generous stroke would dwarf the arm: at most a
    # quarter of the reach of the rest of the arm.
    strokes = {
        j: (axis, min(stroke, 0.25 * max(reach, 0.2))) for j, (axis, stroke) in strokes.items()
    }
    if radius is None:
        radius = float(np.clip(0.025 * max(reach, 1e-3), 0.01, 0.06))
    if not (math.isfinite(radius) and radius > 0):
        raise InputError(f"link radius={radius}: must be a number > 0 [m]")
    r = radius
    link_rgba = np.array([0.7, 0.7, 0.7, 1.0])
    joint_rgba = np.array([0.25, 0.25, 0.25, 1.0])
    mass_rgba = np.array([0.85, 0.65, 0.13, 1.0])

    geom = pin.GeometryModel()

    def add(name, shape, joint, placement, rgba):
        obj = pin.GeometryObject(name, int(joint), placement, shape)
        obj.meshColor = np.asarray(rgba, dtype=float)
        geom.addGeometryObject(obj)

    add(
        "base_plate",
        coal.Box(4 * r, 4 * r, 0.5 * r),
        0,
        pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.25 * r])),
        joint_rgba,
    )
    for j in range(1, model.njoints):
        parent = model.parents[j]
        p = model.jointPlacements[j].translation.copy()
        if np.linalg.norm(p) > 1e-6:
            add(
                f"link_{model.names[parent]}_{model.names[j]}",
                coal.Capsule(r, np.linalg.norm(p)),
                parent,
                _segment_placement(np.zeros(3), p),
                link_rgba,
            )
        add(f"joint_{model.names[j]}", coal.Sphere(1.5 * r), j, pin.SE3.Identity(), joint_rgba)
        if j in strokes:
            axis, stroke = strokes[j]
            # The quill slides with the joint: it reaches from the joint origin
            # back along the axis by the stroke, through the parent's tip.
            add(
                f"quill_{model.names[j]}",
                coal.Cylinder(0.6 * r, stroke),
                j,
                _segment_placement(np.zeros(3), -stroke * axis),
                link_rgba,
            )
    tip = ee_frame.placement.translation.copy()
    if np.linalg.norm(tip) > 1e-6:
        add(
            f"link_{model.names[ee_frame.parentJoint]}_tip",
            coal.Capsule(r, np.linalg.norm(tip)),
            ee_frame.parentJoint,
            _segment_placement(np.zeros(3), tip),
            link_rgba,
        )
    # Point masses: fixed child links with mass, and bodies with no rotational inertia.
    side = 3.0 * r
    for f in model.frames:
        if f.type == pin.FrameType.FIXED_JOINT and f.inertia.mass > 0:
            c = f.placement.act(f.inertia.lever)
            add(
                f"mass_{f.name}",
                coal.Box(side, side, side),
                f.parentJoint,
                pin.SE3(f.placement.rotation, c),
                mass_rgba,
            )
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        if Y.mass > 0 and np.max(np.abs(Y.inertia)) < 1e-12 * max(1.0, Y.mass):
            add(
                f"mass_{model.names[j]}",
                coal.Box(side, side, side),
                j,
                pin.SE3(np.eye(3), Y.lever),
                mass_rgba,
            )
    return geom


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh, shape (n, 3)."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    norm[norm == 0] = 1.0
    return vn / norm


def _mesh_classes():
    import meshcat.geometry as mg

    class IndexedMesh(mg.TriangularMeshGeometry):
        """A binary triangle mesh with vertex normals (meshcat's has none)."""

        __slots__ = ["normals"]

        def __init__(self, vertices, faces, normals):
            super().__init__(vertices, faces)
            self.normals = np.asarray(normals, dtype=np.float32)

        def lower(self, object_data):
            out = super().lower(object_data)
            out["data"]["attributes"]["normal"] = mg.pack_numpy_array(self.normals.T)
            return out

    return IndexedMesh


def _indexed_mesh(geometry_object):
    """The BVH Pinocchio loaded for a mesh file, as compact binary meshcat geometry.

    Pinocchio's own MeshcatVisualizer inlines a ``.dae`` file as text (the
    UR5's visual meshes are 6.7 MB of XML, per arm); float32 vertices,
    normals and uint32 faces are about a third of that, which keeps an HTML
    export with two UR5s and their animation under 20 MB.
    """
    import coal

    geom = geometry_object.geometry
    if not isinstance(geom, coal.BVHModelBase) or geom.num_tris == 0:
        return None
    vertices = np.asarray(geom.vertices(), dtype=float)
    tris = (geom.tri_indices(k) for k in range(geom.num_tris))
    faces = np.array([(t[0], t[1], t[2]) for t in tris], dtype=np.uint32)
    # meshScale is not applied here: Pinocchio puts it in each placement.
    return _mesh_classes()(vertices, faces, _vertex_normals(vertices, faces))


def _pin_visualizer_class():
    from pinocchio.visualize import MeshcatVisualizer

    class _Visualizer(MeshcatVisualizer):
        """Pinocchio's MeshcatVisualizer with meshes sent as binary triangles."""

        def loadMeshFromFile(self, geometry_object):
            mesh = _indexed_mesh(geometry_object)
            return mesh if mesh is not None else super().loadMeshFromFile(geometry_object)

    return _Visualizer


def _visual_models(robot):
    """(visual model, ghost model): meshes when the URDF has them, else link geometry.

    The ghost uses the collision meshes when they exist (they are coarse, so
    the translucent ghost costs little), else the same model as the arm.
    """
    try:
        visual, collision = robot.geometry_models()
    except Exception as exc:  # a URDF whose meshes cannot be found: say which
        raise InputError(f"robot '{robot.name}': cannot load its geometry ({exc})") from None
    if visual.ngeoms == 0:
        geom = link_geometry(robot)
        return geom, geom
    ghost = collision if collision.ngeoms > 0 else visual
    return visual, ghost


def _load(viz, **kwargs) -> None:
    """``viz.loadViewerModel(**kwargs)``, failing where Pinocchio only warns.

    Pinocchio turns a geometry it cannot load into a warning and leaves the
    part out; a viewer that silently misses a link would mislead.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerModel(**kwargs)
    for w in caught:
        text = str(w.message)
        if "geometry object" in text:
            raise InputError(f"viewer: {text.splitlines()[0]} ({' '.join(text.split()[-8:])})")
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


# ---------------------------------------------------------------------------
# Windows: offline recording (static HTML) and the live server
# ---------------------------------------------------------------------------


class _Reply:
    def __init__(self):
        self.data = b""

    def send(self, data):
        self.data = data


class _OfflineWindow:
    """A meshcat window with no server: the scene is kept in-process.

    Each command is handed to meshcat's own server logic
    (``ZMQWebSocketBridge.handle_zmq``) acting on a local scene tree, so
    :meth:`get_scene` returns exactly what ``Visualizer.static_html()``
    returns from a running server, without starting one.
    """

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self._state = types.SimpleNamespace(
            tree=SceneTree(), zmq_socket=_Reply(), forward_to_websockets=lambda frames: None
        )
        self.web_url = None

    def _handle(self, frames):
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        ZMQWebSocketBridge.handle_zmq(self._state, frames)
        return self._state.zmq_socket.data

    def send(self, command):
        import umsgpack

        data = command.lower()
        # Single-precision floats halve the animation's size; three.js keeps
        # key frames in float32 anyway.
        packed = umsgpack.packb(data, force_float_precision="single")
        self._handle([data["type"].encode("utf-8"), data["path"].encode("utf-8"), packed])

    def get_scene(self) -> str:
        return self._handle([b"get_scene"]).decode("utf-8")


# Runs meshcat's ZMQ/websocket bridge with its HTTP server bound to the given
# host only: meshcat's own ``meshcat-server`` calls tornado's listen(port) with
# no address, i.e. on every interface, and uses the host only in the URL.
_SERVER_SCRIPT = r"""
import os
import sys

import tornado.ioloop
from meshcat.servers.zmqserver import ZMQWebSocketBridge

host = sys.argv[1]
port = int(sys.argv[2]) if sys.argv[2] else None
parent = int(sys.argv[3])


class Bridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port, **kwargs):
            return listen(port, address=self.host, **kwargs)

        app.listen = listen_on_host
        return app


def check_parent():
    # Exit with the process that started us, however it ended.
    if os.getppid() != parent:
        os._exit(0)


bridge = Bridge(host=host, port=port)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
tornado.ioloop.PeriodicCallback(check_parent, 1000).start()
bridge.run()
"""


def start_server(host: str = DEFAULT_HOST, port: int | None = None, *, timeout: float = 20.0):
    """Start a meshcat server whose web and ZMQ sockets listen on ``host`` only.

    Parameters
    ----------
    host : str
        Address to bind, 127.0.0.1 by default (only this machine can connect).
        ``"0.0.0.0"`` exposes the viewer to the network.
    port : int, optional
        Web port; by default the first free one from 7000.
    timeout : float
        Seconds to wait for the server to report its URLs.

    Returns
    -------
    (subprocess.Popen, str, str)
        The server process, its ZMQ URL and its web URL. The server exits
        by itself when this process ends.
    """
    if not isinstance(host, str) or not re.fullmatch(r"[A-Za-z0-9.\-]+", host):
        raise InputError(f"--host {host!r}: not a host name or IPv4 address")
    if port is not None and not (isinstance(port, int) and 0 < port < 65536):
        raise InputError(f"--port {port!r}: must be an integer in 1..65535")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-c",
            _SERVER_SCRIPT,
            host,
            "" if port is None else str(port),
            str(os.getpid()),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    lines: queue.Queue = queue.Queue()

    def drain():  # keep reading so that the server never blocks on a full pipe
        for raw in proc.stdout:
            lines.put(raw.decode("utf-8", "replace").strip())
        lines.put(None)

    threading.Thread(target=drain, daemon=True).start()
    urls = {}
    try:
        while len(urls) < 2:
            try:
                line = lines.get(timeout=timeout)
            except queue.Empty:
                raise InputError(
                    f"meshcat server on {host}: no answer within {timeout:g} s"
                ) from None
            if line is None:
                raise InputError(
                    f"meshcat server on {host}: exited with status {proc.wait()} "
                    "(address not available, or port in use?)"
                )
            key, sep, value = line.partition("=")
            if sep and key in ("zmq_url", "web_url"):
                urls[key] = value
    except BaseException:
        _stop(proc)
        raise
    return proc, urls["zmq_url"], urls["web_url"]


def _stop(proc) -> None:
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)


# ---------------------------------------------------------------------------
# Runs and timing
# ---------------------------------------------------------------------------


def animation_times(duration: float, fps: float = DEFAULT_FPS, speed: float = 1.0):
    """Key-frame times of an animation.

    Parameters
    ----------
    duration : float
        Simulated duration [s].
    fps : float
        Key frames per second of animation time.
    speed : float
        Playback speed: 1 is real time, 2 twice as fast, 0.5 slow motion.

    Returns
    -------
    frames : ndarray
        Frame numbers (``time * fps``; the last one may be fractional so that
        the animation ends exactly at ``duration / speed``).
    t_sim : ndarray
        The simulated time [s] shown at each frame.
    """
    fps = _positive(fps, "fps")
    speed = _positive(speed, "speed")
    duration = float(duration)
    if not (math.isfinite(duration) and duration >= 0):
        raise InputError(f"duration={duration}: must be a finite number >= 0 [s]")
    end = duration / speed * fps
    frames = np.arange(0.0, math.floor(end + 1e-9) + 1.0)
    if end - frames[-1] > 1e-6:
        frames = np.append(frames, end)
    return frames, np.minimum(frames / fps * speed, duration)


def _positive(x, name: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise InputError(f"{name}={x!r}: not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}={x!r}: must be a finite number > 0")
    return value


def robot_for_result(result):
    """Load the (nominal) robot a :class:`~fsmc_pin.result.Result` was simulated on.

    The result's metadata names the robot spec, its URDF and its locked
    joints; the kinematics (all the viewer needs) do not depend on the
    perturbation of masses and friction.
    """
    from ..errors import FsmcError
    from ..model.robot import known_robot_names, load_robot

    meta = result.metadata.get("robot") or {}
    if isinstance(meta, str):
        meta = {"spec": meta}
    locked = meta.get("locked_joints") or {}
    candidates = []
    if meta.get("spec") in known_robot_names():
        candidates.append(meta["spec"])
    if meta.get("urdf"):
        candidates.append(meta["urdf"])
    if meta.get("spec") and meta["spec"] not in candidates:
        candidates.append(meta["spec"])
    if not candidates:
        raise InputError("result: its metadata names no robot (metadata['robot']['spec'])")
    last = None
    for spec in candidates:
        try:
            robot = load_robot(spec, locked_joints=locked)
        except FsmcError as exc:
            last = exc
            continue
        if robot.nv == result.q.shape[1]:
            return robot
        last = InputError(
            f"result: robot '{spec}' has {robot.nv} joints, the result has {result.q.shape[1]}"
        )
    raise last


def _result_label(result, index: int) -> str:
    meta = result.metadata
    ctrl = meta.get("controller") or {}
    return str(meta.get("controller_label") or ctrl.get("name") or f"run{index + 1}")


class _KeyFrame:
    """Records transforms as key frames of one animation frame.

    meshcat's animation frames record position and rotation only; Pinocchio
    folds mesh scales into the transforms it sets, so the scale is split off
    and recorded as its own track.
    """

    def __init__(self, frame):
        self._frame = frame

    def __getitem__(self, path):
        return _KeyFrame(self._frame[path])

    def set_transform(self, matrix):
        m = np.array(matrix, dtype=float)
        scale = np.linalg.norm(m[:3, :3], axis=0)
        m[:3, :3] /= scale
        self._frame.set_transform(m)
        if np.any(np.abs(scale - 1.0) > 1e-9):
            self._frame.set_property("scale", "vector3", scale.tolist())


class _Run:
    def __init__(self, robot, t, q, q_desired, label, color, ghost, path):
        self.robot = robot
        self.t = t
        self.q = q
        self.qd = q_desired
        self.label = label
        self.color = color
        self.ghost = ghost and q_desired is not None
        self.path = path

    def joint_coordinates_at(self, times, desired=False) -> np.ndarray:
        q = self.qd if desired else self.q
        return np.column_stack([np.interp(times, self.t, q[:, j]) for j in range(q.shape[1])])

    def points(self, times, desired=False):
        """(end-effector positions, all joint origins) in the world at the given times [m]."""
        model, data = self.robot.model, self.robot.model.createData()
        ee = end_effector_frame(self.robot)
        ee_pts, all_pts = [], []
        for theta in self.joint_coordinates_at(times, desired):
            pin.framesForwardKinematics(model, data, self.robot.configuration(theta))
            ee_pts.append(data.oMf[ee].translation.copy())
            all_pts.extend(data.oMi[j].translation.copy() for j in range(model.njoints))
            all_pts.append(ee_pts[-1])
        return np.array(ee_pts), np.array(all_pts)


# ---------------------------------------------------------------------------
# Viewer
# ---------------------------------------------------------------------------


class Viewer:
    """One meshcat scene with one or more runs side by side.

    Parameters
    ----------
    spacing : float, optional
        Distance [m] between neighbouring runs; by default the runs' extent
        along the horizontal axis where they are widest, plus a margin.

    Examples
    --------
    >>> viewer = Viewer()
    >>> viewer.add_result(result_fsmc)
    >>> viewer.add_result(result_smc)
    >>> viewer.write_html("two_link.html", fps=30)
    """

    def __init__(self, *, spacing: float | None = None):
        self._runs: list[_Run] = []
        self._spacing = None if spacing is None else _positive(spacing, "spacing")
        self._proc = None
        self._vis = None
        self.url: str | None = None

    # -- content -------------------------------------------------------------
    def add(
        self,
        robot,
        t,
        q,
        q_desired=None,
        *,
        label: str | None = None,
        color=None,
        ghost: bool = True,
        path: bool = True,
    ) -> str:
        """Add a run given as plain arrays; returns its label (its node name in the scene).

        Parameters
        ----------
        robot : Robot
            The arm (only its kinematics and geometry are used).
        t : array_like, shape (N,)
            Sample times [s], increasing.
        q : array_like, shape (N, nv)
            Actual joint coordinates [rad or m] (continuous joints unwrapped).
        q_desired : array_like, shape (N, nv), optional
            Desired joint coordinates: drawn as a translucent ghost and a path.
        label : str, optional
            Name shown in the legend; letters, digits, ``_`` and ``-`` are
            kept in the node name.
        color : (r, g, b), optional
            Colour of the arm and its path, components in [0, 1].
        ghost, path : bool
            Draw the desired pose as a ghost / the end-effector paths.
        """
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)):
            raise InputError(f"t: expected a finite 1-d array of sample times, got shape {t.shape}")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise InputError("t: sample times must increase strictly")
        q = self._coords(q, robot, t.size, "q")
        qd = None if q_desired is None else self._coords(q_desired, robot, t.size, "q_desired")
        name = re.sub(r"[^A-Za-z0-9_\-]", "_", label or f"run{len(self._runs) + 1}")
        taken = {r.label for r in self._runs}
        base, k = name, 2
        while name in taken:
            name, k = f"{base}_{k}", k + 1
        if color is None:
            color = _PALETTE[len(self._runs) % len(_PALETTE)]
        color = tuple(float(c) for c in color)
        if len(color) != 3 or not all(0 <= c <= 1 for c in color):
            raise InputError(f"color={color}: expected (r, g, b) in [0, 1]")
        self._runs.append(_Run(robot, t, q, qd, name, color, ghost, path))
        return name

    @staticmethod
    def _coords(q, robot, n: int, what: str) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 1 and robot.nv == 1:
            arr = arr[:, None]
        if arr.shape != (n, robot.nv):
            raise InputError(
                f"{what}: expected shape ({n}, {robot.nv}) for robot '{robot.name}', "
                f"got {arr.shape}"
            )
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            i, j = bad[0]
            raise InputError(f"{what}: joint {robot.joint_names[j]} is {arr[i, j]} at sample {i}")
        return arr

    def add_result(self, result, *, robot=None, label: str | None = None, **kwargs) -> str:
        """Add a :class:`~fsmc_pin.result.Result` (actual q, reference qd); returns its label.

        ``robot`` defaults to the nominal robot named in the result's metadata
        (:func:`robot_for_result`); ``label`` to its controller label.
        """
        if robot is None:
            robot = robot_for_result(result)
        if label is None:
            label = _result_label(result, len(self._runs))
        return self.add(robot, result.t, result.q, result.qd, label=label, **kwargs)

    @property
    def labels(self) -> list[str]:
        """Node names of the runs, in the order they were added."""
        return [r.label for r in self._runs]

    @property
    def duration(self) -> float:
        """The longest run's duration [s]."""
        if not self._runs:
            return 0.0
        return max(float(r.t[-1] - r.t[0]) for r in self._runs)

    # -- building ------------------------------------------------------------
    def _layout(self, times_by_run):
        """Offsets of the runs [m] and the camera (target, position) in the world frame."""
        boxes = []
        for run, times in zip(self._runs, times_by_run):
            _, pts = run.points(times)
            if run.qd is not None:
                _, pd = run.points(times, desired=True)
                pts = np.vstack([pts, pd])
            boxes.append((pts.min(axis=0), pts.max(axis=0)))
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        ext = np.maximum(hi - lo, 1e-3)
        a = 0 if ext[0] >= ext[1] else 1  # runs side by side along the wider horizontal axis
        b = 1 - a
        if self._spacing is not None:
            spacing = self._spacing
        else:
            spacing = ext[a] + max(0.3 * ext.max(), 0.2)
        n = len(self._runs)
        offsets = []
        for i in range(n):
            off = np.zeros(3)
            off[a] = (i - (n - 1) / 2) * spacing
            offsets.append(off)
        lo_all = lo + offsets[0]
        hi_all = hi + offsets[-1]
        target = 0.5 * (lo_all + hi_all)
        width = hi_all[a] - lo_all[a]
        height = ext[2]
        # meshcat's camera: vertical field of view 75 degrees; assume a 4:3 window.
        tan_half = math.tan(math.radians(75.0) / 2)
        dist = 1.2 * max(0.5 * width / (tan_half * 4 / 3), 0.5 * height / tan_half) + 0.5 * ext[b]
        dist = max(dist, 0.5)
        # Look across the wide axis, from the side opposite to +b, from slightly
        # above; flatter motions (SCARA) are seen more from above.
        elevation = 0.4 if ext[2] > 0.3 * max(ext[0], ext[1]) else 0.9
        direction = np.zeros(3)
        direction[b] = -1.0
        direction[a] = 0.1
        direction[2] = elevation
        direction /= np.linalg.norm(direction)
        return offsets, target, target + dist * direction

    def _build(self, vis, fps: float, speed: float):
        """Send the scene and its animation to the meshcat Visualizer ``vis``."""
        import meshcat.geometry as mg
        import meshcat.transformations as tf
        from meshcat.animation import Animation

        if not self._runs:
            raise InputError("viewer: nothing to show (add a run first)")
        fps = _positive(fps, "fps")
        speed = _positive(speed, "speed")
        cls = _pin_visualizer_class()
        frame_sets = [animation_times(r.t[-1] - r.t[0], fps, speed) for r in self._runs]
        offsets, target, eye = self._layout(
            [r.t[0] + ts for r, (_, ts) in zip(self._runs, frame_sets)]
        )
        anim = Animation(default_framerate=fps)
        for run, off, (frames, ts) in zip(self._runs, offsets, frame_sets):
            root = vis[run.label]
            root.set_transform(tf.translation_matrix(off - target))
            visual, ghost_model = _visual_models(run.robot)
            arms = []
            arm = cls(run.robot.model, None, visual)
            arm.initViewer(viewer=vis)
            _load(
                arm,
                rootNodeName=f"{run.label}/arm",
                visual_color=None if visual is ghost_model else [*run.color, 1.0],
            )
            if visual is ghost_model:  # link geometry: colour the links, keep joints dark
                for obj in visual.geometryObjects:
                    if obj.name.startswith(("link_", "quill_")):
                        arm.loadViewerGeometryObject(
                            obj, pin.GeometryType.VISUAL, [*run.color, 1.0]
                        )
            arms.append((arm, False))
            if run.ghost:
                ghost = cls(run.robot.model, None, ghost_model)
                ghost.initViewer(viewer=vis)
                _load(ghost, rootNodeName=f"{run.label}/ghost", visual_color=_GHOST_RGBA)
                arms.append((ghost, True))
            if run.path:
                t_path = np.linspace(
                    run.t[0],
                    run.t[-1],
                    max(2, int(min(run.t.size, 100 * (run.t[-1] - run.t[0]) + 1))),
                )
                ee, _ = run.points(t_path)
                root["path_actual"].set_object(
                    mg.Line(
                        mg.PointsGeometry(ee.T.astype(np.float32)),
                        mg.LineBasicMaterial(color=_hex(run.color), linewidth=2),
                    )
                )
                if run.qd is not None:
                    eed, _ = run.points(t_path, desired=True)
                    root["path_desired"].set_object(
                        mg.Line(
                            mg.PointsGeometry(eed.T.astype(np.float32)),
                            mg.LineBasicMaterial(color=_hex(_DESIRED_PATH_RGB), linewidth=2),
                        )
                    )
            q_act = run.joint_coordinates_at(run.t[0] + ts)
            q_des = run.joint_coordinates_at(run.t[0] + ts, desired=True) if run.ghost else None
            for viz, desired in arms:
                qs = q_des if desired else q_act
                viz.display(run.robot.configuration(qs[0]))
                for frame, theta in zip(frames, qs):
                    # Pinocchio's display() writes each geometry's placement to
                    # self.viewer; pointing it at an animation frame records
                    # a key frame instead of moving the live scene.
                    viz.viewer = _KeyFrame(anim.at_frame(vis, float(frame)))
                    viz.display(run.robot.configuration(theta))
                viz.viewer = vis
        # meshcat's camera always looks at the world origin (its orbit
        # controls ignore the transform of /Cameras/default), so the scene is
        # shifted to put the camera target there; the floor grid and the axes
        # move with it, and stay at the robots' base.
        shift = tf.translation_matrix(-target)
        for node in ("/Grid", "/Axes"):
            vis[node].set_transform(shift)
        d = eye - target
        # The camera node below /Cameras/default is in three.js' y-up axes.
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])]
        )
        vis.set_animation(anim, play=True, repetitions=1)

    # -- outputs -------------------------------------------------------------
    def static_html(self, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> str:
        """The scene and its animation as one self-contained HTML page (no network needed)."""
        import meshcat

        window = _OfflineWindow()
        vis = meshcat.Visualizer(window=window)
        self._build(vis, fps, speed)
        html = vis.static_html()
        title = title or "fsmc-pin: " + ", ".join(self.labels)
        html = html.replace("<title>MeshCat</title>", f"<title>{_escape(title)}</title>", 1)
        return html.replace("</body>", self._legend_html(speed) + "\n</body>", 1)

    def _legend_html(self, speed: float) -> str:
        rows = []
        for run in self._runs:
            rows.append(
                f'<div><span style="color:#{_hex(run.color):06x}">&#9632;</span> '
                f"{_escape(run.label)} ({_escape(run.robot.name)})</div>"
            )
        rows.append(
            '<div><span style="color:#8c8c8c">&#9632;</span> ghost and dark line: desired</div>'
        )
        if speed != 1:
            rows.append(f"<div>playback speed x{speed:g}</div>")
        return (
            '<div id="fsmc-legend" style="position:fixed;left:8px;top:8px;padding:4px 8px;'
            "background:rgba(255,255,255,0.8);font:13px sans-serif;border-radius:4px;"
            'pointer-events:none">' + "".join(rows) + "</div>"
        )

    def write_html(self, path, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> Path:
        """Write :meth:`static_html` to ``path`` atomically; returns the path."""
        from ..io import write_atomic

        return write_atomic(Path(path), self.static_html(fps=fps, speed=speed, title=title))

    def jupyter_cell(self, height: int = 400, *, fps: float = DEFAULT_FPS, speed: float = 1.0):
        """An IPython HTML object showing the scene inline in a notebook cell.

        A live viewer (after :meth:`play`) embeds its server's page; otherwise
        the static page is embedded (``iframe srcdoc``), which needs no server
        and also survives in a saved notebook.
        """
        from IPython.display import HTML
        from meshcat.visualizer import srcdoc_escape

        if self._vis is not None:
            return self._vis.jupyter_cell(height=height)
        return HTML(
            f'<div style="height: {int(height)}px; width: 100%; overflow: hidden; resize: both">'
            f'<iframe srcdoc="{srcdoc_escape(self.static_html(fps=fps, speed=speed))}" '
            'style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def play(
        self,
        *,
        fps: float = DEFAULT_FPS,
        speed: float = 1.0,
        host: str = DEFAULT_HOST,
        port: int | None = None,
        zmq_url: str | None = None,
    ) -> str:
        """Show the scene on a live meshcat server and play the animation; returns the URL.

        The first call starts a server listening on ``host`` (127.0.0.1 by
        default) unless ``zmq_url`` names a running one; later calls reuse it.
        A browser that opens the URL (now or later) receives the scene and
        plays the animation; its Animations panel replays it. Stop the server
        with :meth:`close`.
        """
        import meshcat
        import zmq

        if self._vis is None:
            if zmq_url is None:
                self._proc, zmq_url, _ = start_server(host, port)
            with contextlib.redirect_stdout(io.StringIO()):
                window = meshcat.visualizer.ViewerWindow(
                    zmq_url=zmq_url, start_server=False, server_args=[]
                )
            # Never block forever on a server that died.
            window.zmq_socket.setsockopt(zmq.RCVTIMEO, 60000)
            window.zmq_socket.setsockopt(zmq.LINGER, 0)
            self._vis = meshcat.Visualizer(window=window)
            self.url = window.web_url
        try:
            self._vis.delete()
            self._build(self._vis, fps, speed)
        except zmq.Again:
            raise InputError(f"meshcat server at {zmq_url or self.url}: no answer") from None
        return self.url

    def close(self) -> None:
        """Stop the live server this viewer started (if any)."""
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
        _stop(self._proc)
        self._proc = None
        self._vis = None
        self.url = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()

    def __repr__(self) -> str:
        return f"Viewer(runs={self.labels}, live={self.url!r})"


def _escape(text: str) -> str:
    return (
        str(text)
        .replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
    )


def write_html(
    results: Sequence,
    path,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    labels: Sequence[str] | None = None,
    robots: Sequence | None = None,
    title: str | None = None,
) -> Path:
    """Write one self-contained HTML animation of several results side by side.

    Parameters
    ----------
    results : sequence of Result
        Runs to show (e.g. FSMC and SMC on the same scenario).
    path : path
        Output file, written atomically.
    fps : float
        Key frames per second of animation time (30 by default).
    speed : float
        Playback speed (1 = real time).
    labels : sequence of str, optional
        Legend names; by default each result's controller label.
    robots : sequence of Robot, optional
        The robots; by default loaded from each result's metadata.

    Returns
    -------
    pathlib.Path
    """
    results = list(results)
    if not results:
        raise InputError("write_html: no results given")
    if labels is not None and len(labels) != len(results):
        raise InputError(f"write_html: {len(labels)} labels for {len(results)} results")
    if robots is not None and len(robots) != len(results):
        raise InputError(f"write_html: {len(robots)} robots for {len(results)} results")
    viewer = Viewer()
    cache = {}
    for i, result in enumerate(results):
        robot = robots[i] if robots is not None else None
        if robot is None:
            key = repr(sorted((result.metadata.get("robot") or {}).items(), key=str))
            if key not in cache:
                cache[key] = robot_for_result(result)
            robot = cache[key]
        viewer.add_result(result, robot=robot, label=None if labels is None else labels[i])
    return viewer.write_html(os.fspath(path), fps=fps, speed=speed, title=title)
