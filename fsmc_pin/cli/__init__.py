"""The ``fsmc-pin`` command line: thin over the library.

Each subcommand lives in its own module of this package and
defines ``NAME``, ``HELP``, ``ORDER``, ``add_arguments(parser)`` and
``run(args) -> int``.

Exit statuses (:data:`EXIT_CODES`): 0 done; 1 a check failed (``check``: a
property; ``check-controller``: a rule of the controller contract); 2 a
user error (:class:`FsmcError`: bad input, bad file, bad option; argparse's
own usage errors too; an exception or a ``sys.exit`` in a controller
plugin's own code, a :class:`~fsmc_pin.errors.PluginError` naming its file
and line: ``controller 'mine' (mine.py:7) called sys.exit(0)``); 3 an
internal error (a bug of fsmc_pin: the one line says so, ``--debug`` shows
the traceback); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM, handled
like Ctrl-C, by every command, the live viewer too). Every refusal is
exactly one line on stderr, ``fsmc-pin COMMAND: error: ...``.

Numeric options are parsed by bounded types (:func:`._common.bound_numeric_options`,
bounds in :mod:`fsmc_pin.limits`). A write that hits the file-size limit
(``ulimit -f``) fails with EFBIG, a refusal naming the file, instead of the
signal SIGXFSZ killing the process. Python warnings (numpy's RuntimeWarning,
matplotlib's UserWarning, ...) are collected while the command runs and, if
it succeeds, each distinct one is printed once as ``fsmc-pin COMMAND:
warning: ...``; a failed command prints its one error line only.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import threading
import traceback
import warnings

from .._version import __version__
from ..errors import FsmcError, plugin_fault
from ..files import os_reason
from ..threads import limit_thread_pools
from ._common import OptionRefused, Terminated, bound_numeric_options, configure_logging

__all__ = ["main", "build_parser", "EXIT_CODES"]

#: Exit status -> meaning (also in the README).
EXIT_CODES = {
    0: "done",
    1: "a check failed (fsmc-pin check, check-controller)",
    2: "user error: bad input, file or option (one line on stderr)",
    3: "internal error: a bug (one line; --debug shows the traceback)",
    130: "interrupted (Ctrl-C)",
    143: "terminated (SIGTERM)",
}


def _on_sigterm(signum, frame):
    raise Terminated()


def _command_modules():
    mods = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{__name__}.{info.name}"))
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.NAME))


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line refusal (``PROG: error: ...``) instead of usage plus error."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="fsmc-pin",
        description="Adaptive fuzzy sliding-mode control of robot arms on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"fsmc-pin {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of any error (for bug reports)"
    )
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="say more on stderr: progress and notes (-vv: debug messages)",
    )
    talk.add_argument(
        "-q", "--quiet", action="store_true", help="errors only on stderr (no progress, no notes)"
    )
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress on stderr (default: only when stderr is a terminal)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    parser.commands = {}
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        bound_numeric_options(p, mod.NAME)
        p.set_defaults(_run=mod.run)
        parser.commands[mod.NAME] = p
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warning_lines(command: str, caught) -> list[str]:
    """One ``fsmc-pin COMMAND: warning: Category: message`` line per distinct warning."""
    lines = []
    for w in caught:
        line = f"fsmc-pin {command}: warning: {w.category.__name__}: {_one_line(w.message)}"
        if line not in lines:
            lines.append(line)
    return lines


def _install_signal_handlers() -> dict:
    """SIGTERM raises Terminated, SIGXFSZ is ignored (main thread only); the previous handlers."""
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
        if hasattr(signal, "SIGXFSZ"):
            # Past `ulimit -f` a write then fails with EFBIG, which fsmc_pin.files turns
            # into a refusal naming the file; by default the signal kills the process.
            previous[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return previous


def _last_resort(args, exc: BaseException) -> int:
    """The status of an exception no refusal caught: 2 if a plugin's own code raised it, else 3.

    A plugin's (:func:`~fsmc_pin.errors.plugin_fault`: the innermost frame
    outside the libraries is in a plugin's file) is one line naming its file
    and line; anything else is a bug of fsmc_pin.
    """
    fault = plugin_fault(exc)
    if fault is not None:
        if args.debug:  # a SystemExit: re-raised, it would end the command as done
            traceback.print_exception(exc)
        print(f"fsmc-pin {args.command}: error: {_one_line(fault)}", file=sys.stderr)
        return 2
    print(
        f"fsmc-pin {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
        "(a bug in fsmc-pin; rerun with --debug for the traceback)",
        file=sys.stderr,
    )
    return 3


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the command's own parser: "fsmc-pin run: error: ..."
            parser.commands[args.command].error("unrecognized arguments: " + " ".join(extra))
    except SystemExit as exc:  # --help, --version (0) or a usage error (2, one line)
        return int(exc.code or 0)
    except OptionRefused as exc:  # a numeric option out of bounds (one line)
        print(f"fsmc-pin {exc.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    previous = _install_signal_handlers()
    undo_logging = configure_logging(
        args.command, verbose=args.verbose, quiet=args.quiet, progress=args.progress
    )
    # The command line's process is fsmc_pin's own: one thread per BLAS/OpenMP pool
    # (fsmc_pin/threads.py), as in every worker it starts.
    limit_thread_pools()
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            # Each distinct warning is recorded (and printed below) once, never as
            # Python's two lines (file:line, source) in the middle of the output.
            # Deprecations speak to developers (a dependency's own imports), not
            # to the user: shown with --debug only.
            warnings.simplefilter("default")
            if not args.debug:
                warnings.simplefilter("ignore", DeprecationWarning)
                warnings.simplefilter("ignore", PendingDeprecationWarning)
            code = int(args._run(args) or 0)
        if not args.quiet:
            for line in _warning_lines(args.command, caught):
                print(line, file=sys.stderr)
        return code
    except FsmcError as exc:
        if args.debug:
            raise
        print(f"fsmc-pin {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Terminated:
        print(f"fsmc-pin {args.command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"fsmc-pin {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        # A plugin's sys.exit() (at import, in __init__, during a run) must not end a
        # command as done: a refusal naming its file and line. fsmc_pin's own stay.
        if plugin_fault(exc) is None:
            raise
        return _last_resort(args, exc)
    except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - stop the flush at exit failing too
        return 0
    except OSError as exc:
        # The environment refused (disk full, EFBIG past `ulimit -f`, permissions, a
        # read-only file system) in a writer that does not name its file itself.
        if args.debug or not exc.errno:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"fsmc-pin {args.command}: error: {where}{os_reason(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        if args.debug:
            raise
        return _last_resort(args, exc)
    finally:
        undo_logging()
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
