"""Input files that are no regular files, plugin files, generated TOML (issue 22, items 2 and 5).

A FIFO, a socket, a device or a folder given where a file is read (a plugin
file, a scenario, a URDF, a result file) is refused by its type bits
(``fsmc_pin.files.check_regular_file``) before anything opens it: opening a
FIFO for reading would block the command until a writer comes. As a guard
against that hang coming back, every FIFO made here gets a thread that
opens it for writing as soon as a reader appears and closes it at once: the
reader then reads an empty file, and the case fails instead of hanging.
``fsmc-pin gains --toml`` refuses what would not be valid TOML (two specs of
one table name, a file name that is not UTF-8).
"""

from __future__ import annotations

import contextlib
import errno
import os
import socket
import threading
import time
from pathlib import Path

from .case import Case

__all__ = ["CASES"]

#: How long a FIFO's guard waits for a reader that should never come [s].
GUARD_S = 20.0


def _guard(path: Path) -> None:
    """Open ``path`` for writing once a reader has opened it (then close it), for GUARD_S."""
    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline:
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            if exc.errno != errno.ENXIO:  # gone (the case's folder removed): stop
                return
            time.sleep(0.05)  # no reader yet, as it should be
            continue
        os.close(fd)  # a reader blocked in open(): it now reads end-of-file
        return


def _fifo(path: Path) -> None:
    os.mkfifo(path)
    threading.Thread(target=_guard, args=(path,), daemon=True).start()


def _socket(path: Path) -> None:
    """A Unix socket file at ``path`` (bound from its folder: socket paths are short)."""
    old = os.getcwd()
    os.chdir(path.parent)
    try:
        with contextlib.closing(socket.socket(socket.AF_UNIX)) as sock:
            sock.bind(path.name)
    finally:
        os.chdir(old)


def _make(kind: str, name: str):
    def setup(work: Path) -> None:
        path = work / name
        path.parent.mkdir(parents=True, exist_ok=True)
        {"fifo": _fifo, "socket": _socket, "folder": Path.mkdir}[kind](path)

    return setup


def _scenario_with(robot: str | None = None, controller: str | None = None):
    """Setup: a copy of paper_two_link as ``s.toml`` with its robot or a controller replaced."""

    def setup(work: Path) -> None:
        from fsmc_pin.studies.scenarios import bundled_dir

        text = (bundled_dir() / "paper_two_link.toml").read_text()
        if robot is not None:
            text = text.replace('spec = "two_link_payload"', f'spec = "{robot}"', 1)
            _fifo(work / robot)
        if controller is not None:
            text += f'\n[controllers.odd]\ncontroller = "{controller}"\n'
            _fifo(work / controller.rpartition(":")[0])
        (work / "s.toml").write_text(text)

    return setup


TUNED = """
import numpy as np
from fsmc_pin.control import Controller


class Tuned(Controller):
    name = "tuned"

    def __init__(self, robot, kp=1.0, dt=1e-3):
        super().__init__(robot, dt)

    @classmethod
    def suggest_params(cls, scales):
        return {"kp": 2.0}

    def _compute(self, t, q, v, qd, vd, ad):
        return np.zeros(self.n)
"""


def _tuned(*names: str):
    def setup(work: Path) -> None:
        for name in names:
            path = os.path.join(os.fsencode(work), os.fsencode(name))
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w") as fh:
                fh.write(TUNED)

    return setup


def _run(*extra):
    return ["run", "paper_two_link", "--duration", "0.05", "--out", "o", *extra]


_NOT_UTF8 = os.fsdecode(b"tun\xffed.py")

CASES = [
    # plugin files (--controller FILE.py:Class), refused before they are opened
    Case(
        "plugin_fifo_file",
        _run("--controller", "fifo.py:X"),
        setup=_make("fifo", "fifo.py"),
        match=r"controller 'fifo\.py:X': file .*fifo\.py is a FIFO, not a regular file",
        untouched="o",
    ),
    Case(
        "plugin_folder_as_file",
        _run("--controller", "pkg.py:X"),
        setup=_make("folder", "pkg.py"),
        match=r"controller 'pkg\.py:X': file .*pkg\.py is a folder, not a regular file",
        untouched="o",
    ),
    Case(
        "plugin_socket_file",
        _run("--controller", "sock.py:X"),
        setup=_make("socket", "sock.py"),
        match=r"file .*sock\.py is a socket, not a regular file",
        untouched="o",
    ),
    Case(
        "plugin_device_file",
        _run("--controller", "dev.py:X"),
        setup=lambda work: os.symlink(os.devnull, work / "dev.py"),  # the link is followed
        match=r"controller 'dev\.py:X': file /dev/null is a character device, not a regular file",
        untouched="o",
    ),
    Case(
        "plugin_fifo_in_a_scenario",
        ["run", "s.toml", "--duration", "0.05", "--out", "o"],
        setup=_scenario_with(controller="fifo.py:X"),
        match=r"fifo\.py is a FIFO, not a regular file",
        untouched="o",
    ),
    Case(
        "plugin_fifo_in_controllers",
        ["controllers", "fifo.py:X"],
        setup=_make("fifo", "fifo.py"),
        match=r"fifo\.py is a FIFO, not a regular file",
    ),
    # scenario files
    Case(
        "files_fifo_scenario",
        ["run", "s.toml", "--out", "o"],
        setup=_make("fifo", "s.toml"),
        match=r"scenario s\.toml is a FIFO, not a regular file",
        untouched="o",
    ),
    Case(
        "files_folder_scenario",
        ["run", "dir.toml", "--out", "o"],
        setup=_make("folder", "dir.toml"),
        match=r"scenario dir\.toml is a folder, not a regular file",
        untouched="o",
    ),
    Case(
        "files_device_scenario",
        ["run", "/dev/null", "--out", "o"],
        match=r"scenario /dev/null is a character device, not a regular file",
        untouched="o",
    ),
    Case(
        "files_socket_scenario",
        ["check", "two_link_payload", "--scenario", "sock.toml"],
        setup=_make("socket", "sock.toml"),
        match=r"scenario sock\.toml is a socket, not a regular file",
    ),
    Case(
        "files_fifo_scenario_sweep",
        ["sweep", "s.toml", "--samples", "1", "--workers", "1", "--out", "o"],
        setup=_make("fifo", "s.toml"),
        match=r"scenario s\.toml is a FIFO, not a regular file",
        untouched="o",
    ),
    Case(
        "files_fifo_scenario_compare",
        ["compare", "s.toml", "--samples", "1", "--workers", "1", "--out", "o"],
        setup=_make("fifo", "s.toml"),
        match=r"scenario s\.toml is a FIFO, not a regular file",
        untouched="o",
    ),
    # URDF files given by path
    Case(
        "files_fifo_urdf",
        ["info", "arm.urdf"],
        setup=_make("fifo", "arm.urdf"),
        match=r"URDF file arm\.urdf is a FIFO, not a regular file",
    ),
    Case(
        "files_folder_urdf",
        ["gains", "robots/arm.urdf"],
        setup=_make("folder", "robots/arm.urdf"),
        match=r"URDF file robots/arm\.urdf is a folder, not a regular file",
    ),
    Case(
        "files_fifo_urdf_in_a_scenario",
        ["run", "s.toml", "--duration", "0.05", "--out", "o"],
        setup=_scenario_with(robot="arm.urdf"),
        match=r"arm\.urdf is a FIFO, not a regular file",
        untouched="o",
    ),
    # result files given to plot and view
    Case(
        "files_fifo_result_plot",
        ["plot", "r.npz", "--out", "f.png"],
        setup=_make("fifo", "r.npz"),
        match=r"result file r\.npz is a FIFO, not a regular file",
    ),
    Case(
        "files_folder_result_plot",
        ["plot", "r.npz", "--out", "f.png"],
        setup=_make("folder", "r.npz"),
        match=r"result file r\.npz is a folder, not a regular file",
    ),
    Case(
        "files_fifo_result_view",
        ["view", "r.npz", "--html", "v.html"],
        setup=_make("fifo", "r.npz"),
        match=r"result file r\.npz is a FIFO, not a regular file",
    ),
    # generated TOML (fsmc-pin gains --toml)
    Case(
        "toml_gains_label_clash",
        ["gains", "two_link_payload", "--toml", "-c", "a/tuned.py:Tuned", "-c", "b/tuned.py:Tuned"],
        setup=_tuned("a/tuned.py", "b/tuned.py"),
        match=r"--controller a/tuned\.py:Tuned and --controller b/tuned\.py:Tuned both make the "
        r"table \[controllers\.tuned\]",
    ),
    Case(
        "toml_gains_two_specs_of_one_class",
        ["gains", "two_link_payload", "--toml"]
        + ["-c", "fsmc_pin.control:AdaptiveFSMC", "-c", "fsmc_pin.control.fsmc:AdaptiveFSMC"],
        match=r"both make the table \[controllers\.fsmc\]",
    ),
    Case(
        "toml_gains_file_name_not_utf8",
        ["gains", "two_link_payload", "--toml", "-c", f"{_NOT_UTF8}:Tuned"],
        setup=_tuned(_NOT_UTF8),
        match=r"--controller 'tun\\xffed\.py:Tuned' is not valid UTF-8",
    ),
]
