"""The live meshcat server: a child process bound to one address, and a client connected to it.

meshcat's own ``meshcat-server`` listens on every interface; the server
started here binds its web and ZMQ sockets to ``host`` only (127.0.0.1 by
default) and exits by itself when the Python process that started it ends.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import os
import queue
import re
import subprocess
import sys
import threading

from ..errors import InputError

__all__ = ["DEFAULT_HOST", "check_host", "is_loopback", "start_server"]

#: Address the live server listens on unless the user names another.
DEFAULT_HOST = "127.0.0.1"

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
# An IPv6 address goes in brackets in the URLs, bare to the socket.
url_host = "[" + host + "]" if ":" in host else host


class Bridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port, **kwargs):
            return listen(port, address=host, **kwargs)

        app.listen = listen_on_host
        return app

    def setup_zmq(self, url):
        # Only this machine's client talks ZMQ: bind it to the IPv4 loopback,
        # whatever address the web server listens on.
        return super().setup_zmq("tcp://127.0.0.1:" + url.rsplit(":", 1)[1])


def check_parent():
    # Exit with the process that started us, however it ended.
    if os.getppid() != parent:
        os._exit(0)


bridge = Bridge(host=url_host, port=port)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
tornado.ioloop.PeriodicCallback(check_parent, 1000).start()
bridge.run()
"""


def check_host(host) -> str:
    """``host`` as an address to listen on: a host name, an IPv4 or an IPv6 address.

    Raises
    ------
    InputError
        If it is none of these (e.g. has spaces or shell characters).
    """
    if isinstance(host, str):
        text = host.strip("[]") if host.startswith("[") and host.endswith("]") else host
        try:
            return str(ipaddress.ip_address(text))
        except ValueError:
            pass
        if re.fullmatch(r"[A-Za-z0-9](?:[A-Za-z0-9.\-]{0,251}[A-Za-z0-9])?", text):
            return text
    raise InputError(f"--host {host!r}: not a host name, IPv4 or IPv6 address")


def is_loopback(host: str) -> bool:
    """True if ``host`` is this machine only (``localhost``, 127.0.0.0/8 or ``::1``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def start_server(host: str = DEFAULT_HOST, port: int | None = None, *, timeout: float = 20.0):
    """Start a meshcat server whose web and ZMQ sockets listen on ``host`` only.

    Parameters
    ----------
    host : str
        Address the web server binds, 127.0.0.1 by default (only this
        machine can connect; ``::1`` too). ``"0.0.0.0"`` exposes the viewer
        to the network. The ZMQ socket (this process's client only) always
        listens on 127.0.0.1.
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
    host = check_host(host)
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
    try:
        urls = _read_urls(proc, host, timeout)
    except BaseException:
        stop_server(proc)
        raise
    return proc, urls["zmq_url"], urls["web_url"]


def _read_urls(proc: subprocess.Popen, host: str, timeout: float) -> dict[str, str]:
    """{"zmq_url": ..., "web_url": ...} as the server prints them, within ``timeout`` [s]."""
    lines: queue.Queue = queue.Queue()

    def drain():  # keep reading so that the server never blocks on a full pipe
        for raw in proc.stdout:
            lines.put(raw.decode("utf-8", "replace").strip())
        lines.put(None)

    threading.Thread(target=drain, daemon=True).start()
    urls = {}
    while len(urls) < 2:
        try:
            line = lines.get(timeout=timeout)
        except queue.Empty:
            raise InputError(f"meshcat server on {host}: no answer within {timeout:g} s") from None
        if line is None:
            raise InputError(
                f"meshcat server on {host}: exited with status {proc.wait()} "
                "(address not available, or port in use?)"
            )
        key, sep, value = line.partition("=")
        if sep and key in ("zmq_url", "web_url"):
            urls[key] = value
    return urls


def stop_server(proc) -> None:
    """Kill the server process ``proc`` (None or already ended: nothing to do)."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)


def connect_server(zmq_url: str):
    """A meshcat Visualizer talking to the running server at ``zmq_url``."""
    # Deferred: meshcat and zmq are only needed for a live scene.
    import meshcat
    import zmq

    # meshcat prints the URLs of the server it connects to; the caller reports them.
    with contextlib.redirect_stdout(io.StringIO()):
        window = meshcat.visualizer.ViewerWindow(
            zmq_url=zmq_url, start_server=False, server_args=[]
        )
    # Never block forever on a server that died.
    window.zmq_socket.setsockopt(zmq.RCVTIMEO, 60000)
    window.zmq_socket.setsockopt(zmq.LINGER, 0)
    return meshcat.Visualizer(window=window)
