"""The viewer layer: meshcat scenes of a robot and of a Result, live or as static HTML.

Modules, in the manner of Pinocchio's ``pinocchio.visualize``:

* :mod:`~fsmc_pin.viz.base`: :class:`~fsmc_pin.viz.base.BaseViewer`, what
  every backend offers (load robots and results, show the scene, play it);
* :mod:`~fsmc_pin.viz.live`: the live meshcat server backend;
* :mod:`~fsmc_pin.viz.static`: the static, self-contained HTML backend;
* :mod:`~fsmc_pin.viz.viewer`: :class:`Viewer`, live and exporting HTML;
* :mod:`~fsmc_pin.viz.registry`: the backends by name (``meshcat``, ``html``,
  registered ones, the ``fsmc_pin.viewers`` entry points): :func:`make_viewer`;
* :mod:`~fsmc_pin.viz.geometry`: what the arms look like (link geometry, meshes);
* :mod:`~fsmc_pin.viz.scene`: layout, key frames and animation times;
* :mod:`~fsmc_pin.viz.animation`: key frames recorded from Pinocchio, as compact tracks;
* :mod:`~fsmc_pin.viz.server`: the meshcat server process.
"""

from .base import BaseViewer, robot_for_result
from .geometry import end_effector_frame, link_geometry
from .live import LiveViewer
from .registry import (
    DEFAULT_VIEWER,
    VIEWERS,
    ViewerBackend,
    available_viewers,
    make_viewer,
    register_viewer,
    resolve_viewer,
)
from .scene import (
    DEFAULT_FPS,
    DEFAULT_MAX_FRAMES,
    animation_times,
    check_animation_size,
    key_frame_rate,
)
from .server import DEFAULT_HOST, start_server
from .static import HtmlViewer, write_html
from .viewer import Viewer

__all__ = [
    "Viewer",
    "BaseViewer",
    "LiveViewer",
    "HtmlViewer",
    "ViewerBackend",
    "VIEWERS",
    "DEFAULT_VIEWER",
    "available_viewers",
    "make_viewer",
    "register_viewer",
    "resolve_viewer",
    "write_html",
    "link_geometry",
    "end_effector_frame",
    "robot_for_result",
    "animation_times",
    "check_animation_size",
    "key_frame_rate",
    "start_server",
    "DEFAULT_FPS",
    "DEFAULT_MAX_FRAMES",
    "DEFAULT_HOST",
]
