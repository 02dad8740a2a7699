"""See a run in the browser: the :class:`Viewer`, live or as a self-contained HTML file.

A :class:`Viewer` collects one or more runs (a robot, the sample times, the
actual joint coordinates and, optionally, the desired ones) and turns them
into one meshcat scene (:mod:`fsmc_pin.viz.scene`). The scene is then

* written as a static HTML file (:meth:`Viewer.write_html`,
  :func:`~fsmc_pin.viz.static.write_html`): meshcat's JavaScript, the
  geometry and the animation are inlined, so the file opens from disk with
  no server and no network (:mod:`fsmc_pin.viz.static`);
* served live (:meth:`Viewer.play`): a meshcat server is started on
  127.0.0.1 (unless another address is named) and the animation plays in
  whatever browser opens its URL (:mod:`fsmc_pin.viz.live`);
* shown inline in Jupyter (:meth:`Viewer.jupyter_cell`).
"""

from __future__ import annotations

from pathlib import Path

from .live import LiveViewer
from .scene import DEFAULT_FPS
from .static import HtmlViewer

__all__ = ["Viewer"]


class Viewer(LiveViewer):
    """One meshcat scene with one or more runs side by side.

    The live backend (:meth:`play`, :meth:`close`) that also exports its
    scene as a static page (:meth:`static_html`, :meth:`write_html`).

    Parameters
    ----------
    spacing : float, optional
        Distance [m] between neighbouring runs; by default the runs' extent
        along the horizontal axis where they are widest, plus a margin.
    max_frames : int or None
        Most key frames per run (default 1800, a minute at 30 fps): a longer
        animation gets a lower key-frame rate (:func:`~fsmc_pin.viz.scene.key_frame_rate`),
        which bounds the size of an HTML export; None for no cap.

    Examples
    --------
    >>> viewer = Viewer()
    >>> viewer.add_result(result_fsmc)
    >>> viewer.add_result(result_smc)
    >>> viewer.write_html("two_link.html", fps=30)
    """

    def _page(self) -> HtmlViewer:
        # The static page is built offline, apart from the live server's scene.
        return self._sharing_runs(HtmlViewer)

    def static_html(self, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> str:
        """The scene and its animation as one self-contained HTML page (no network needed)."""
        page = self._page()
        html = page.static_html(fps=fps, speed=speed, title=title)
        self.key_frame_rate = page.key_frame_rate
        return html

    def write_html(self, path, *, fps: float = DEFAULT_FPS, speed: float = 1.0, title=None) -> Path:
        """Write :meth:`static_html` to ``path`` atomically; returns the path."""
        page = self._page()
        out = page.write_html(path, fps=fps, speed=speed, title=title)
        self.key_frame_rate = page.key_frame_rate
        return out

    def jupyter_cell(self, height: int = 400, *, fps: float = DEFAULT_FPS, speed: float = 1.0):
        """An IPython HTML object showing the scene inline in a notebook cell.

        A live viewer (after :meth:`play`) embeds its server's page; otherwise
        the static page is embedded (``iframe srcdoc``), which needs no server
        and also survives in a saved notebook.
        """
        if self._vis is not None:
            return self._vis.jupyter_cell(height=height)
        return self._page().jupyter_cell(height, fps=fps, speed=speed)

    def __repr__(self) -> str:
        return f"Viewer(runs={self.labels}, live={self.url!r})"
