"""The live backend: the scene on a running meshcat server, played in any browser at its URL."""

from __future__ import annotations

import contextlib

from ..errors import InputError
from .base import BaseViewer
from .scene import DEFAULT_FPS, DEFAULT_MAX_FRAMES
from .server import DEFAULT_HOST, connect_server, start_server, stop_server

__all__ = ["LiveViewer"]


class LiveViewer(BaseViewer):
    """The scene on a live meshcat server (started on 127.0.0.1 unless told otherwise).

    Parameters
    ----------
    spacing : float, optional
        Distance [m] between neighbouring runs; by default the runs' extent
        along the horizontal axis where they are widest, plus a margin.
    max_frames : int or None
        Most key frames per run (default 1800, a minute at 30 fps): a longer
        animation gets a lower key-frame rate; None for no cap.

    Attributes
    ----------
    url : str or None
        The web URL of the server while the viewer is live, else None.
    key_frame_rate : float or None
        The key frames per second of the scene last shown; None before.
    """

    live = True

    def __init__(self, *, spacing: float | None = None, max_frames=DEFAULT_MAX_FRAMES):
        super().__init__(spacing=spacing, max_frames=max_frames)
        self._proc = None
        self._vis = None
        self.url: str | None = None

    def _scene(self):
        self._vis.delete()
        return self._vis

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
        # Deferred: zmq comes with meshcat, needed only for a live scene.
        import zmq

        if self._vis is None:
            if zmq_url is None:
                self._proc, zmq_url, _ = start_server(host, port)
            self._vis = connect_server(zmq_url)
            self.url = self._vis.window.web_url
        try:
            self._show(fps, speed)
        except zmq.Again:
            raise InputError(f"meshcat server at {zmq_url or self.url}: no answer") from None
        return self.url

    def close(self) -> None:
        """Stop the live server this viewer started (if any)."""
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
        stop_server(self._proc)
        self._proc = None
        self._vis = None
        self.url = None

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()
