"""Building one meshcat scene: runs side by side, their key frames, the camera.

Each run's arm is drawn in its own colour, with a translucent "ghost" of the
desired pose and the end-effector paths (actual: the run's colour; desired:
dark grey) as lines. Several runs stand side by side, offset in space.

The animation (:class:`~fsmc_pin.viz.animation.CompactAnimation`: float32
arrays, not meshcat's per-key maps) has key frames taken at ``fps`` frames
per second of *animation* time; with ``speed`` s the animation time runs
``speed`` times faster than the simulated time, so its duration is
``duration / speed`` [s]. The joint coordinates are interpolated linearly
between the result's samples (a 1 kHz result is subsampled). A run has at
most ``max_frames`` key frames (:data:`DEFAULT_MAX_FRAMES`, a minute at 30 fps):
a longer animation gets a lower key-frame rate (:func:`key_frame_rate`).
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError
from .animation import CompactAnimation, Recorder
from .geometry import end_effector_frame, load_geometry, pin_visualizer_class, visual_models

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_MAX_FRAMES",
    "FRAME_BYTES",
    "animation_times",
    "build_scene",
    "check_animation_size",
    "key_frame_rate",
]

#: Default key-frame rate of the animation [frames per second].
DEFAULT_FPS = 30.0

#: Default cap on the key frames of one run (a minute at 30 fps): a longer
#: animation gets a lower key-frame rate (:func:`key_frame_rate`), which
#: bounds the size of an HTML export.
DEFAULT_MAX_FRAMES = 1800

#: Memory one key frame of one run holds while a scene is built [bytes]: the
#: transforms of the arm and its ghost in meshcat's animation (measured on
#: the two-link arm and the ur5 with ghosts: 4 to 12 kB; rounded up).
FRAME_BYTES = 20_000

# Colours of the runs (matplotlib's tab10, so the figures and the scene agree).
RUN_COLORS = [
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


def hex_color(rgb) -> int:
    """``0xRRGGBB`` of an (r, g, b) colour with components in [0, 1]."""
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def check_positive(x, name: str) -> float:
    """``x`` as a finite float > 0, or an InputError naming the option."""
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise InputError(f"{name}={x!r}: not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}={x!r}: must be a finite number > 0")
    return value


def _available_memory() -> float | None:
    """Memory this process may still allocate [bytes]: MemAvailable, capped by a cgroup limit."""
    found = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(float(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = Path("/sys/fs/cgroup/memory.current").read_text().strip()
        if limit != "max":
            found.append(float(limit) - float(used))
    except (OSError, ValueError):
        pass
    if not found:
        try:
            found.append(float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")))
        except (OSError, ValueError):
            return None
    return max(min(found), 0.0)


def check_animation_size(
    duration: float, fps: float = DEFAULT_FPS, speed: float = 1.0, runs: int = 1
) -> float:
    """The number of key frames of an animation, refused if they would not fit in memory.

    Parameters
    ----------
    duration : float
        Simulated duration [s] (the longest run's).
    fps : float
        Key frames per second of animation time.
    speed : float
        Playback speed (1 = real time).
    runs : int
        Runs shown side by side (each records its own key frames).

    Returns
    -------
    float
        Key frames per run, ``duration / speed * fps + 1``.

    Raises
    ------
    InputError
        If the options are not finite and > 0, or the frames would need more
        memory (``frames * runs * FRAME_BYTES``) than is available; the
        message gives the estimate and the fix.
    """
    fps = check_positive(fps, "fps")
    speed = check_positive(speed, "speed")
    duration = float(duration)
    if not (math.isfinite(duration) and duration >= 0):
        raise InputError(f"duration={duration}: must be a finite number >= 0 [s]")
    frames = duration / speed * fps + 1.0
    need = frames * max(int(runs), 1) * FRAME_BYTES
    avail = _available_memory()
    if avail is not None and need > avail:
        raise InputError(
            f"animation of {frames:.3g} key frames x {max(int(runs), 1)} run(s) "
            f"({duration:g} s at {fps:g} fps, speed {speed:g}) needs about {need / 1e9:.3g} GB, "
            f"{avail / 1e9:.3g} GB available: raise --speed, lower --fps or --duration"
        )
    return frames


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
    check_animation_size(duration, fps, speed)
    fps, speed, duration = float(fps), float(speed), float(duration)
    end = duration / speed * fps
    frames = np.arange(0.0, math.floor(end + 1e-9) + 1.0)
    if end - frames[-1] > 1e-6:
        frames = np.append(frames, end)
    return frames, np.minimum(frames / fps * speed, duration)


class SceneRun:
    """One run of the scene: a robot, sample times [s], actual and desired coordinates."""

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
        """Joint coordinates [rad or m] interpolated linearly at ``times`` [s], shape (n, nv)."""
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
# Layout and camera
# ---------------------------------------------------------------------------


def _layout(runs, times_by_run, spacing: float | None):
    """Offsets of the runs [m] and the camera (target, position) in the world frame."""
    boxes = []
    for run, times in zip(runs, times_by_run):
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
    if spacing is None:
        spacing = ext[a] + max(0.3 * ext.max(), 0.2)
    n = len(runs)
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


def _aim_camera(vis, target: np.ndarray, eye: np.ndarray) -> None:
    """Point meshcat's default camera from ``eye`` at ``target`` (world frame) [m]."""
    # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
    import meshcat.transformations as tf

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


# ---------------------------------------------------------------------------
# One run: its arms, its paths, its key frames
# ---------------------------------------------------------------------------


def _add_arms(vis, run: SceneRun, cls, models: dict) -> list:
    """Load the run's arm (and ghost) below its node; returns [(visualizer, is_ghost)].

    ``models`` caches each robot's geometry for the scene: runs of one robot
    load (and warn about) its meshes once.
    """
    if id(run.robot) not in models:
        models[id(run.robot)] = (run.robot, visual_models(run.robot))
    visual, ghost_model = models[id(run.robot)][1]
    arms = []
    arm = cls(run.robot.model, None, visual)
    arm.initViewer(viewer=vis)
    load_geometry(
        arm,
        rootNodeName=f"{run.label}/arm",
        visual_color=None if visual is ghost_model else [*run.color, 1.0],
    )
    if visual is ghost_model:  # link geometry: colour the links, keep joints dark
        for obj in visual.geometryObjects:
            if obj.name.startswith(("link_", "quill_")):
                arm.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL, [*run.color, 1.0])
    arms.append((arm, False))
    if run.ghost:
        ghost = cls(run.robot.model, None, ghost_model)
        ghost.initViewer(viewer=vis)
        load_geometry(ghost, rootNodeName=f"{run.label}/ghost", visual_color=_GHOST_RGBA)
        arms.append((ghost, True))
    return arms


def _add_paths(root, run: SceneRun) -> None:
    """End-effector paths of the run as lines (at most 100 points per simulated second)."""
    # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
    import meshcat.geometry as mg

    t_path = np.linspace(
        run.t[0],
        run.t[-1],
        max(2, int(min(run.t.size, 100 * (run.t[-1] - run.t[0]) + 1))),
    )
    ee, _ = run.points(t_path)
    root["path_actual"].set_object(
        mg.Line(
            mg.PointsGeometry(ee.T.astype(np.float32)),
            mg.LineBasicMaterial(color=hex_color(run.color), linewidth=2),
        )
    )
    if run.qd is not None:
        eed, _ = run.points(t_path, desired=True)
        root["path_desired"].set_object(
            mg.Line(
                mg.PointsGeometry(eed.T.astype(np.float32)),
                mg.LineBasicMaterial(color=hex_color(_DESIRED_PATH_RGB), linewidth=2),
            )
        )


def _record(vis, anim: CompactAnimation, run: SceneRun, arms, frames, ts) -> None:
    """Pose the arms at the first sample and record their key frames into ``anim``."""
    q_act = run.joint_coordinates_at(run.t[0] + ts)
    q_des = run.joint_coordinates_at(run.t[0] + ts, desired=True) if run.ghost else None
    for viz, desired in arms:
        qs = q_des if desired else q_act
        viz.display(run.robot.configuration(qs[0]))
        # Pinocchio's display() writes each geometry's placement to self.viewer;
        # pointed at a Recorder, it records the key frames instead of moving the scene.
        recorder = Recorder(vis)
        viz.viewer = recorder
        try:
            for theta in qs:
                viz.display(run.robot.configuration(theta))
        finally:
            viz.viewer = vis
        for path, matrices in recorder.matrices.items():
            anim.add(path, frames, matrices)


def key_frame_rate(
    duration: float, fps: float = DEFAULT_FPS, speed: float = 1.0, max_frames=DEFAULT_MAX_FRAMES
) -> float:
    """The key-frame rate of an animation: ``fps``, lowered so that it has at most ``max_frames``.

    Parameters
    ----------
    duration : float
        Simulated duration [s] (the longest run's).
    fps : float
        Key frames per second of animation time asked for.
    speed : float
        Playback speed (1 = real time).
    max_frames : int or None
        Most key frames per run (at least 2); None for no cap.

    Returns
    -------
    float
        ``fps`` if ``duration / speed * fps + 1 <= max_frames``, else
        ``(max_frames - 1) * speed / duration``. The browser interpolates
        linearly between key frames, so a lower rate plays as smoothly and
        only follows the fastest motions less closely.
    """
    fps = check_positive(fps, "fps")
    speed = check_positive(speed, "speed")
    if max_frames is None:
        return fps
    whole = isinstance(max_frames, numbers.Integral) and not isinstance(max_frames, bool)
    if not whole or max_frames < 2:
        raise InputError(f"max_frames={max_frames!r}: must be a whole number >= 2, or None")
    span = float(duration) / speed
    if span * fps + 1.0 > max_frames:
        return (int(max_frames) - 1) / span
    return fps


def build_scene(
    vis, runs, spacing: float | None, fps: float, speed: float, max_frames=DEFAULT_MAX_FRAMES
) -> float:
    """Send the runs and their animation to the meshcat Visualizer ``vis``.

    Returns the key-frame rate of the animation [1/s] (``fps`` unless
    ``max_frames`` capped it).

    Parameters
    ----------
    vis : meshcat.Visualizer
        The scene to fill (a live server's or an offline one).
    runs : list of SceneRun
        The runs, placed side by side in this order.
    spacing : float or None
        Distance [m] between neighbouring runs; None for automatic.
    fps : float
        Key frames per second of animation time.
    speed : float
        Playback speed (1 = real time).
    max_frames : int or None
        Most key frames per run: a longer animation gets a lower key-frame
        rate (:func:`key_frame_rate`); None for no cap.
    """
    # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
    import meshcat.transformations as tf

    if not runs:
        raise InputError("viewer: nothing to show (add a run first)")
    duration = max(r.t[-1] - r.t[0] for r in runs)
    # The frames asked for must fit (as the command line checks before simulating),
    # even if max_frames then records fewer.
    check_animation_size(duration, fps, speed, len(runs))
    fps = key_frame_rate(duration, fps, speed, max_frames)
    cls = pin_visualizer_class()
    frame_sets = [animation_times(r.t[-1] - r.t[0], fps, speed) for r in runs]
    offsets, target, eye = _layout(
        runs, [r.t[0] + ts for r, (_, ts) in zip(runs, frame_sets)], spacing
    )
    anim = CompactAnimation(fps)
    models: dict = {}
    for run, off, (frames, ts) in zip(runs, offsets, frame_sets):
        root = vis[run.label]
        root.set_transform(tf.translation_matrix(off - target))
        arms = _add_arms(vis, run, cls, models)
        if run.path:
            _add_paths(root, run)
        _record(vis, anim, run, arms, frames, ts)
    _aim_camera(vis, target, eye)
    vis.set_animation(anim, play=True, repetitions=1)
    return fps
