"""The static backend: the scene as one self-contained HTML page (no server, no network).

meshcat's JavaScript, the geometry and the animation are inlined, so the
file opens from disk. The scene is built with no server at all: each meshcat
command is handed to meshcat's own server logic acting on an in-process scene
tree (:class:`_OfflineWindow`), and the page holds the commands of that tree,
as the page of a running server would, with two differences that keep it
small and ordered:

* an array that several commands carry (a mesh drawn by several parts, by
  the arm and its ghost, by every run of the same robot; the key-frame
  times of a run's tracks) is inlined once: ``{"fsmcDef": id, "v": array}``
  the first time, ``{"fsmcRef": id}`` after; a few lines of script
  (:data:`_SHARED_JS`) put the arrays back before meshcat reads a command;
* the commands are decoded and run in order, synchronously
  (``fsmcCommand("<base64>")``), instead of meshcat's one ``fetch`` of a
  ``data:`` URL per command, whose promises may resolve in any order.
"""

from __future__ import annotations

import base64
import hashlib
import os
import types
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError
from ..files import write_atomic
from .base import BaseViewer, robot_for_result
from .scene import DEFAULT_FPS, DEFAULT_MAX_FRAMES, hex_color

__all__ = ["HtmlViewer", "write_html"]


class _Reply:
    """Stands in for the server's ZMQ socket: keeps the last reply."""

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
        # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
        from meshcat.servers.tree import SceneTree

        self._state = types.SimpleNamespace(
            tree=SceneTree(), zmq_socket=_Reply(), forward_to_websockets=lambda frames: None
        )
        self.web_url = None

    def _handle(self, frames):
        # Deferred: importing the server module imports tornado.
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        ZMQWebSocketBridge.handle_zmq(self._state, frames)
        return self._state.zmq_socket.data

    def send(self, command):
        # Deferred: umsgpack is meshcat's dependency, needed only with a scene.
        import umsgpack

        data = command.lower()
        # Single-precision floats halve the animation's size; three.js keeps
        # key frames in float32 anyway.
        packed = umsgpack.packb(data, force_float_precision="single")
        self._handle([data["type"].encode("utf-8"), data["path"].encode("utf-8"), packed])

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (see the module's docstring)."""
        # Deferred: meshcat pulls in tornado; only a scene needs it.
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import VIEWER_ROOT

        blobs = []
        for node in walk(self._state.tree):  # meshcat's own order (get_scene)
            blobs += [node.object] if node.object is not None else []
            blobs += node.properties
            blobs += [node.transform] if node.transform is not None else []
            blobs += [node.animation] if node.animation is not None else []
        shared = _SharedArrays()
        commands = "\n".join(f'fsmcCommand("{shared.encode(b)}");' for b in blobs)
        js = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        return _PAGE.format(mainminjs=js, shared=_SHARED_JS, commands=commands)


class _SharedArrays:
    """Re-encodes meshcat commands so that each large typed array is inlined once."""

    #: Arrays smaller than this [bytes] are left in place (a reference costs ~12).
    MIN_BYTES = 64

    def __init__(self):
        self._ids: dict[bytes, int] = {}

    def _share(self, value):
        # Deferred: umsgpack is meshcat's dependency, needed only with a scene.
        import umsgpack

        if isinstance(value, umsgpack.Ext) and len(value.data) >= self.MIN_BYTES:
            key = bytes([value.type]) + hashlib.sha256(value.data).digest()
            if key in self._ids:
                return {"fsmcRef": self._ids[key]}
            self._ids[key] = len(self._ids)
            return {"fsmcDef": self._ids[key], "v": value}
        if isinstance(value, dict):
            return {k: self._share(v) for k, v in value.items()}
        if isinstance(value, list):
            return [self._share(v) for v in value]
        return value

    def encode(self, blob: bytes) -> str:
        """The msgpack command ``blob``, its repeated arrays shared, in base64."""
        # Deferred: umsgpack is meshcat's dependency, needed only with a scene.
        import umsgpack

        command = self._share(umsgpack.unpackb(blob))
        return base64.b64encode(umsgpack.packb(command, force_float_precision="single")).decode()


#: Puts the shared arrays back (see the module's docstring) and runs the commands in order.
_SHARED_JS = """
(function () {
  var shared = [];
  function resolve(x) {
    if (x === null || typeof x !== "object" || ArrayBuffer.isView(x)) return x;
    if (x.fsmcDef !== undefined) { shared[x.fsmcDef] = x.v; return x.v.slice(); }
    if (x.fsmcRef !== undefined) return shared[x.fsmcRef].slice();
    for (var k in x) { x[k] = resolve(x[k]); }
    return x;
  }
  var handle = viewer.handle_command.bind(viewer);
  viewer.handle_command = function (cmd) { handle(resolve(cmd)); };
  window.fsmcCommand = function (b64) {
    var s = atob(b64), bytes = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) { bytes[i] = s.charCodeAt(i); }
    viewer.handle_command_bytearray(bytes);
  };
})();
"""

# meshcat's page (ZMQWebSocketBridge.handle_zmq, "get_scene"), with the commands run in order.
_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
{mainminjs}
        </script>
        <script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{shared}
{commands}
        </script>
        <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


def _escape(text: str) -> str:
    """``text`` escaped for HTML text and attribute values."""
    return (
        str(text)
        .replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
    )


class HtmlViewer(BaseViewer):
    """The scene as a static, self-contained HTML page that plays the animation when opened.

    Parameters
    ----------
    spacing : float, optional
        Distance [m] between neighbouring runs; by default the runs' extent
        along the horizontal axis where they are widest, plus a margin.
    max_frames : int or None
        Most key frames per run (default 1800, a minute at 30 fps): a longer
        animation gets a lower key-frame rate, which bounds the page's size;
        None for no cap.
    """

    def _scene(self):
        # Deferred: meshcat pulls in zmq, tornado and IPython; only a scene needs it.
        import meshcat

        return meshcat.Visualizer(window=_OfflineWindow())

    def static_html(self, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> str:
        """The scene and its animation as one self-contained HTML page (no network needed)."""
        vis = self._show(fps, speed)
        html = vis.static_html()
        title = title or "fsmc-pin: " + ", ".join(self.labels)
        html = html.replace("<title>MeshCat</title>", f"<title>{_escape(title)}</title>", 1)
        return html.replace("</body>", self._legend_html(speed) + "\n</body>", 1)

    def play(self, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> str:
        """The page of :meth:`static_html`: it plays the animation once opened in a browser."""
        return self.static_html(fps=fps, speed=speed, title=title)

    def _legend_html(self, speed: float) -> str:
        """The legend (run colours and labels, playback speed) as a fixed HTML box."""
        rows = []
        for run in self._runs:
            rows.append(
                f'<div><span style="color:#{hex_color(run.color):06x}">&#9632;</span> '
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
        return write_atomic(Path(path), self.static_html(fps=fps, speed=speed, title=title))

    def jupyter_cell(self, height: int = 400, *, fps: float = DEFAULT_FPS, speed: float = 1.0):
        """An IPython HTML object embedding the static page (``iframe srcdoc``).

        It needs no server and also survives in a saved notebook.
        """
        # Deferred: IPython and meshcat are needed only in a notebook.
        from IPython.display import HTML
        from meshcat.visualizer import srcdoc_escape

        return HTML(
            f'<div style="height: {int(height)}px; width: 100%; overflow: hidden; resize: both">'
            f'<iframe srcdoc="{srcdoc_escape(self.static_html(fps=fps, speed=speed))}" '
            'style="width: 100%; height: 100%; border: none"></iframe></div>'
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
    max_frames=DEFAULT_MAX_FRAMES,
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
    max_frames : int or None
        Most key frames per run (default 1800): a longer animation gets a
        lower key-frame rate; None for no cap.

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
    viewer = HtmlViewer(max_frames=max_frames)
    cache = {}
    for i, result in enumerate(results):
        robot = robots[i] if robots is not None else None
        if robot is None:
            # Results of one scenario share their robot: load it once.
            key = repr(sorted((result.metadata.get("robot") or {}).items(), key=str))
            if key not in cache:
                cache[key] = robot_for_result(result)
            robot = cache[key]
        viewer.add_result(result, robot=robot, label=None if labels is None else labels[i])
    return viewer.write_html(os.fspath(path), fps=fps, speed=speed, title=title)
