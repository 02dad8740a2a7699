"""``fsmc-pin view RESULT_OR_SCENARIO``: watch runs in the browser (meshcat).

With ``--html FILE`` a self-contained HTML file is written (it opens from
disk, offline); without it a meshcat server is started on 127.0.0.1 (or
``--host``: a host name, an IPv4 or IPv6 address such as ``::1``), its URL
is printed and the animation plays until Ctrl-C. Every option, every
controller and the animation's memory are checked before anything is
simulated or written.

``--package-dir`` and ``--repair`` load the robot as the other robot
commands do (for a scenario they are added to its ``[robot]`` table; for
result files the package folders and repairs each result records are kept,
``--package-dir`` searched first, ``--repair`` replacing a recorded repair
of the same name). A mesh that cannot be found is drawn as a
simple shape, with one warning naming it. ``--max-frames`` caps the key
frames of each run (default 1800): a longer animation gets a lower
key-frame rate, which bounds the size of an HTML file.

``--viewer NAME`` picks the backend from :mod:`fsmc_pin.viz.registry`
(default ``meshcat``: the live server, or ``--html`` files; ``html``:
``--html`` files only; or one a package registers in the entry-point group
``fsmc_pin.viewers``). The name, and whether the backend can do what the
other options ask (``--html``, a live view), are checked before anything is
simulated.
"""

from __future__ import annotations

import math
import time
import webbrowser
from pathlib import Path

from ..errors import InputError
from ..files import check_output_file
from ..sim.result import Result
from ..studies.scenarios import load_scenario
from ..viz import DEFAULT_VIEWER, check_animation_size, resolve_viewer, robot_for_result
from ..viz.scene import DEFAULT_MAX_FRAMES
from ..viz.server import check_host, is_loopback
from ._common import Terminated, add_lock_option, add_robot_options, lock_items

__all__ = ["NAME", "HELP", "ORDER", "add_arguments", "run"]

NAME = "view"
HELP = "animate results in the browser (meshcat): live, or as a self-contained HTML file"
ORDER = 40


def add_arguments(parser) -> None:
    parser.add_argument(
        "source",
        nargs="+",
        metavar="RESULT_OR_SCENARIO",
        help="one or more result .npz files (shown side by side), or one scenario "
        "(bundled name such as paper_two_link, or a .toml file) to simulate first",
    )
    parser.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help="scenario controller label, or any controller spec ('name', 'module:Class', "
        "'file.py:Class', default parameters), to simulate and show (repeatable; default: "
        "fsmc and smc where the scenario has them, else its first controller)",
    )
    parser.add_argument(
        "--duration", type=float, default=None, metavar="T", help="simulated time [s] (override)"
    )
    add_lock_option(
        parser,
        help="also lock this joint (at 0, or at VALUE rad/m; repeatable): added to the "
        "scenario's robot.locked_joints, replacing its entry for the same joint",
    )
    add_robot_options(parser, lock=False)
    parser.add_argument(
        "--html", metavar="FILE", default=None, help="write a self-contained HTML file instead"
    )
    parser.add_argument(
        "--open", action="store_true", help="open the HTML file or the live URL in a browser"
    )
    parser.add_argument(
        "--fps", type=float, default=30.0, help="animation key frames per second (default 30)"
    )
    parser.add_argument(
        "--speed", type=float, default=1.0, help="playback speed, 1 = real time (default 1)"
    )
    parser.add_argument(
        "--max-frames",
        type=int,
        default=DEFAULT_MAX_FRAMES,
        metavar="N",
        help=f"most key frames per run (default {DEFAULT_MAX_FRAMES}: a minute at 30 fps); a "
        "longer animation gets a lower key-frame rate, which bounds the size of --html files",
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="ADDR",
        help="address the live server listens on (default 127.0.0.1: this machine only)",
    )
    parser.add_argument(
        "--port", type=int, default=None, metavar="N", help="web port of the live server"
    )
    parser.add_argument(
        "--no-ghost", action="store_true", help="do not draw the desired pose as a ghost"
    )
    parser.add_argument(
        "--viewer",
        default=DEFAULT_VIEWER,
        metavar="NAME",
        help=f"viewer backend (default {DEFAULT_VIEWER}: live server or --html; html: --html "
        "files only; or one installed in the entry-point group fsmc_pin.viewers)",
    )


def _positive_option(value, option: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"{option} {value}: must be a finite number > 0")


def _check_options(args) -> None:
    """Every option checked before any work (nothing is simulated or written yet)."""
    _positive_option(args.fps, "--fps")
    _positive_option(args.speed, "--speed")
    if args.max_frames < 2:
        raise InputError(f"--max-frames {args.max_frames}: must be a whole number >= 2")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration {args.duration}: must be a finite number > 0 [s]")
    if args.html:
        check_output_file(args.html, "--html")
    else:
        args.host = check_host(args.host)
        if args.port is not None and not 0 < args.port < 65536:
            raise InputError(f"--port {args.port}: must be an integer in 1..65535")


def _scenario_labels(scenario, args) -> list[str]:
    labels = [
        c if c in scenario.controllers else scenario.add_controller(c) for c in args.controller
    ]
    if not labels:
        labels = [c for c in ("fsmc", "smc") if c in scenario.controllers]
        labels = labels or list(scenario.controllers)[:1]
    return list(dict.fromkeys(labels))


def _results(args):
    """(results, robot): loaded from .npz files (robot None), or simulated from a scenario.

    A scenario's controllers are all built, and the animation's size
    checked against the memory available, before the first one is simulated.
    Its robot is the scenario's nominal one (its package folders, repairs
    and locks), shown for every run.
    """
    sources = args.source
    if all(s.endswith(".npz") for s in sources):
        if args.controller:
            raise InputError("--controller applies to a scenario, not to result files")
        if args.duration is not None:
            raise InputError("--duration applies to a scenario, not to result files")
        if args.lock:
            raise InputError("--lock applies to a scenario, not to result files")
        results = [Result.load(s) for s in sources]
        check_animation_size(max(r.duration for r in results), args.fps, args.speed, len(results))
        return results, None
    if len(sources) > 1:
        raise InputError("give either result .npz files or one scenario, got: " + " ".join(sources))
    scenario = load_scenario(sources[0])
    scenario.lock(lock_items(args.lock))
    scenario.add_package_dirs(args.package_dir)
    scenario.repair(args.repair)
    labels = _scenario_labels(scenario, args)
    duration = scenario.duration if args.duration is None else args.duration
    check_animation_size(duration, args.fps, args.speed, len(labels))
    for label in labels:
        scenario.make_controller(label)
    results = []
    for label in labels:
        t0 = time.perf_counter()
        results.append(scenario.run(label, duration=args.duration))
        print(f"simulated {scenario.name} / {label} in {time.perf_counter() - t0:.1f} s")
    return results, scenario.nominal_robot()


def _make_viewer(args):
    """(backend, a new viewer) of ``--viewer``, checked to do what the options ask."""
    backend = resolve_viewer(args.viewer)
    viewer = backend.create(max_frames=args.max_frames)
    if args.html and not callable(getattr(viewer, "write_html", None)):
        raise InputError(f"--html: viewer '{backend.name}' does not write HTML files")
    if not args.html and not getattr(viewer, "live", False):
        raise InputError(f"viewer '{backend.name}' has no live view: give --html FILE")
    return backend, viewer


def run(args) -> int:
    _check_options(args)
    backend, viewer = _make_viewer(args)
    results, robot = _results(args)
    robots = {}
    for result in results:
        key = repr(result.metadata.get("robot"))
        if robot is None and key not in robots:
            robots[key] = robot_for_result(
                result, package_dirs=args.package_dir, repairs=args.repair
            )
        with backend.guarded("add_result"):
            viewer.add_result(result, robot=robot or robots[key], ghost=not args.no_ghost)
    if args.html:
        with backend.guarded("write_html"):
            path = Path(viewer.write_html(args.html, fps=args.fps, speed=args.speed))
        size = path.stat().st_size
        print(f"wrote {path} ({size / 1e6:.1f} MB, {viewer.duration:g} s at {_rate(viewer, args)})")
        if args.open:
            webbrowser.open(path.resolve().as_uri())
        return 0
    return _serve(backend, viewer, args)


def _rate(viewer, args) -> str:
    """The key-frame rate shown: ``30 fps``, or ``15 fps, lowered from 30 by --max-frames 1800``."""
    rate = viewer.key_frame_rate or args.fps
    if rate < args.fps:
        return f"{rate:.4g} fps, lowered from {args.fps:g} by --max-frames {args.max_frames}"
    return f"{rate:g} fps"


def _serve(backend, viewer, args) -> int:
    """Play the scene on a live server until Ctrl-C (status 0) or SIGTERM (status 143).

    SIGTERM raises :class:`~fsmc_pin.cli._common.Terminated` (the handler of
    :func:`fsmc_pin.cli.main`): the ``with`` block stops the server, and
    ``main`` exits 143 as every command does. A backend whose ``play``
    returns None has shown the runs itself: the command ends there.
    """
    with viewer:
        with backend.guarded("play"):
            url = viewer.play(fps=args.fps, speed=args.speed, host=args.host, port=args.port)
        if url is None:  # the backend has shown the runs itself
            shown = ", ".join(viewer.labels)
            print(f"{backend.name} viewer: showed {shown} ({viewer.duration:g} s)")
            return 0
        print(f"{backend.name} viewer: {url}", flush=True)
        print(
            "runs: " + ", ".join(viewer.labels) + " (ghost and dark line: desired); "
            f"{viewer.duration:g} s at {_rate(viewer, args)}"
        )
        if not is_loopback(args.host):
            print(f"note: the server listens on {args.host}, not only on this machine")
        if args.open:
            webbrowser.open(url)
        print("press Ctrl-C to stop the server", flush=True)
        try:
            while True:
                time.sleep(3600)
        except Terminated:
            raise
        except KeyboardInterrupt:  # Ctrl-C is how a live view is meant to end
            pass
    return 0
