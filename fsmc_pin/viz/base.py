"""What every viewer backend offers: load robots and their motions, show them, play them.

In the manner of Pinocchio's ``pinocchio.visualize.BaseVisualizer``,
:class:`BaseViewer` holds what does not depend on where the scene goes:

* loading a robot with its motion (:meth:`BaseViewer.add`; a single sample
  shows the robot standing still at one configuration) or a
  :class:`~fsmc_pin.sim.result.Result` (:meth:`BaseViewer.add_result`);
* sending the scene and its animation to the backend's meshcat scene
  (:meth:`BaseViewer._show`, through :func:`~fsmc_pin.viz.scene.build_scene`).

A backend says where the scene goes (:meth:`BaseViewer._scene`) and how it is
played (:meth:`BaseViewer.play`): a live meshcat server
(:class:`~fsmc_pin.viz.live.LiveViewer`) or a static, self-contained HTML page
(:class:`~fsmc_pin.viz.static.HtmlViewer`). A backend that draws the runs
without meshcat (another program, a window, a file format) reads
:attr:`BaseViewer.runs` in its :meth:`~BaseViewer.play` instead; backends are
named in :mod:`fsmc_pin.viz.registry`.
"""

from __future__ import annotations

import abc
import re
from pathlib import Path

import numpy as np

from ..errors import FsmcError, InputError
from ..model.robot import load_robot
from .scene import (
    DEFAULT_FPS,
    DEFAULT_MAX_FRAMES,
    RUN_COLORS,
    SceneRun,
    build_scene,
    check_positive,
    key_frame_rate,
)

__all__ = ["BaseViewer", "robot_for_result"]


class BaseViewer(abc.ABC):
    """One meshcat scene with one or more runs side by side (abstract: see the backends).

    Parameters
    ----------
    spacing : float, optional
        Distance [m] between neighbouring runs; by default the runs' extent
        along the horizontal axis where they are widest, plus a margin.
    max_frames : int or None
        Most key frames per run (default :data:`~fsmc_pin.viz.scene.DEFAULT_MAX_FRAMES`,
        a minute at 30 fps): a longer animation gets a lower key-frame rate
        (:func:`~fsmc_pin.viz.scene.key_frame_rate`); None for no cap.

    Attributes
    ----------
    key_frame_rate : float or None
        The key frames per second of the scene last shown (``fps``, or less
        if ``max_frames`` capped it); None before.
    live : bool
        Class attribute: True if :meth:`play` shows the runs itself (a server,
        a window) and takes ``host`` and ``port``, so that ``fsmc-pin view``
        without ``--html`` can use the backend; False (the default) for one
        that only makes a page or a file.
    """

    live = False

    def __init__(self, *, spacing: float | None = None, max_frames=DEFAULT_MAX_FRAMES):
        self._runs: list[SceneRun] = []
        self._spacing = None if spacing is None else check_positive(spacing, "spacing")
        key_frame_rate(1.0, DEFAULT_FPS, 1.0, max_frames)  # refuses a bad max_frames now
        self._max_frames = max_frames
        self.key_frame_rate: float | None = None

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
            color = RUN_COLORS[len(self._runs) % len(RUN_COLORS)]
        color = tuple(float(c) for c in color)
        if len(color) != 3 or not all(0 <= c <= 1 for c in color):
            raise InputError(f"color={color}: expected (r, g, b) in [0, 1]")
        self._runs.append(SceneRun(robot, t, q, qd, name, color, ghost, path))
        return name

    @staticmethod
    def _coords(q, robot, n: int, what: str) -> np.ndarray:
        """``q`` as finite joint coordinates of shape (n, nv), or an InputError naming it."""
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
        """Add a :class:`~fsmc_pin.sim.result.Result` (actual q, reference qd); returns its label.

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
    def runs(self) -> list:
        """The runs added, in order: each has ``robot``, ``t`` [s], ``q``, ``qd``, ``label``, ...

        ``qd`` (desired coordinates) is None for a run added without them;
        ``color`` is (r, g, b) in [0, 1]; ``ghost`` and ``path`` say what to draw.
        A copy of the list: adding goes through :meth:`add`.
        """
        return list(self._runs)

    @property
    def duration(self) -> float:
        """The longest run's duration [s]."""
        if not self._runs:
            return 0.0
        return max(float(r.t[-1] - r.t[0]) for r in self._runs)

    def _sharing_runs(self, backend: type[BaseViewer]) -> BaseViewer:
        """A viewer of another ``backend`` showing this viewer's runs (the same list)."""
        other = backend(spacing=self._spacing, max_frames=self._max_frames)
        other._runs = self._runs
        return other

    # -- the backend -----------------------------------------------------------
    def _scene(self):
        """The backend's meshcat Visualizer, emptied, ready for :meth:`_show`.

        Only backends that draw with meshcat (and so call :meth:`_show`) need it.
        """
        raise NotImplementedError(f"{type(self).__name__} draws no meshcat scene")

    def _show(self, fps: float, speed: float):
        """Send the scene and its animation to the backend; returns its meshcat Visualizer."""
        vis = self._scene()
        self.key_frame_rate = build_scene(
            vis, self._runs, self._spacing, fps, speed, self._max_frames
        )
        return vis

    @abc.abstractmethod
    def play(self, *, fps: float = DEFAULT_FPS, speed: float = 1.0, **kwargs) -> str | None:
        """Show the scene and play its animation; returns where to watch it (backend-specific).

        A :attr:`live` backend is called as ``play(fps=, speed=, host=, port=)``
        and returns the URL to watch (the command line then keeps the process
        running until Ctrl-C), or None when it has shown the runs already.
        """

    def close(self) -> None:
        """Release what :meth:`play` started (a server, a window); here, nothing."""
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def robot_for_result(result, *, package_dirs=None, repairs=()):
    """Load the (nominal) robot a :class:`~fsmc_pin.sim.result.Result` was simulated on.

    The result's metadata names the robot spec, its URDF, its locked joints,
    the package folders searched and the URDF repairs it was loaded with;
    the kinematics (all the viewer needs) do not depend on the perturbation
    of masses and friction.

    Parameters
    ----------
    package_dirs : sequence of str, optional
        Folders searched first for ``package://`` mesh URIs (``--package-dir``),
        before the recorded ones.
    repairs : sequence of str
        Repairs (``--repair``) added to the recorded ones; one of the same
        name replaces the recorded one.
    """
    meta = result.metadata.get("robot") or {}
    if isinstance(meta, str):
        meta = {"spec": meta}
    locked = meta.get("locked_joints") or {}
    asked = [str(r) for r in repairs]
    names = {r.partition("=")[0].strip() for r in asked}
    # Folders given first, then those the run searched (recorded since results have them).
    dirs = [str(d) for d in package_dirs or []] + [str(d) for d in meta.get("package_dirs") or []]
    recorded = [str(r) for r in meta.get("repairs") or [] if str(r).partition("=")[0] not in names]
    # The recorded file first: a user's URDF whose stem is also a known robot's name
    # ("ur5", "panda") is that file, not the known robot. The spec is for a result
    # moved to another machine, where the file is elsewhere.
    candidates = []
    if meta.get("urdf") and Path(meta["urdf"]).is_file():
        candidates.append(meta["urdf"])
    if meta.get("spec") and meta["spec"] not in candidates:
        candidates.append(meta["spec"])
    if not candidates:
        raise InputError("result: its metadata names no robot (metadata['robot']['spec'])")
    last = None
    for spec in candidates:
        try:
            robot = load_robot(
                spec, locked_joints=locked, package_dirs=dirs or None, repairs=recorded + asked
            )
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
    """Legend label of a result: its controller label, else ``run<index + 1>``."""
    meta = result.metadata
    ctrl = meta.get("controller") or {}
    return str(meta.get("controller_label") or ctrl.get("name") or f"run{index + 1}")
