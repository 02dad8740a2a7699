"""``fsmc-pin view RESULT_OR_SCENARIO``: watch runs in the browser (meshcat).

With ``--html FILE`` a self-contained HTML file is written (it opens from
disk, offline); without it a meshcat server is started on 127.0.0.1 (or
``--host``), its URL is printed and the animation plays until Ctrl-C.
"""

from __future__ import annotations

import signal
import sys
import time
import webbrowser
from pathlib import Path

from ..errors import InputError
from ..sim.result import Result
from ..studies.scenarios import load_scenario
from ..viz import Viewer, robot_for_result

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


def _results(args):
    """The results to show: loaded from .npz files, or simulated from a scenario."""

    sources = args.source
    if all(s.endswith(".npz") for s in sources):
        if args.controller:
            raise InputError("--controller applies to a scenario, not to result files")
        for s in sources:
            if not Path(s).is_file():
                raise InputError(f"{s}: no such result file")
        return [Result.load(s) for s in sources]
    if len(sources) > 1:
        raise InputError("give either result .npz files or one scenario, got: " + " ".join(sources))
    scenario = load_scenario(sources[0])
    labels = [
        c if c in scenario.controllers else scenario.add_controller(c) for c in args.controller
    ]
    if not labels:
        labels = [c for c in ("fsmc", "smc") if c in scenario.controllers]
        labels = labels or list(scenario.controllers)[:1]
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration {args.duration}: must be > 0 [s]")
    results = []
    for label in labels:
        t0 = time.perf_counter()
        results.append(scenario.run(label, duration=args.duration))
        print(f"simulated {scenario.name} / {label} in {time.perf_counter() - t0:.1f} s")
    return results


def run(args) -> int:

    if not args.fps > 0:
        raise InputError(f"--fps {args.fps}: must be > 0")
    if not args.speed > 0:
        raise InputError(f"--speed {args.speed}: must be > 0")
    results = _results(args)
    viewer = Viewer()
    robots = {}
    for result in results:
        key = repr(result.metadata.get("robot"))
        if key not in robots:
            robots[key] = robot_for_result(result)
        viewer.add_result(result, robot=robots[key], ghost=not args.no_ghost)
    if args.html:
        path = viewer.write_html(args.html, fps=args.fps, speed=args.speed)
        size = path.stat().st_size
        print(f"wrote {path} ({size / 1e6:.1f} MB, {viewer.duration:g} s at {args.fps:g} fps)")
        if args.open:
            webbrowser.open(path.resolve().as_uri())
        return 0
    # A plain `kill` (SIGTERM) must stop the server too, as Ctrl-C does.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    with viewer:
        url = viewer.play(fps=args.fps, speed=args.speed, host=args.host, port=args.port)
        print(f"meshcat viewer: {url}", flush=True)
        print("runs: " + ", ".join(viewer.labels) + " (ghost and dark line: desired)")
        if args.host != "127.0.0.1":
            print(f"note: the server listens on {args.host}, not only on this machine")
        if args.open:
            webbrowser.open(url)
        print("press Ctrl-C to stop the server", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0
