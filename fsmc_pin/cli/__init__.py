"""The ``fsmc-pin`` command line: thin over the library.

Each subcommand lives in its own module of this package and
defines ``NAME``, ``HELP``, ``ORDER``, ``add_arguments(parser)`` and
``run(args) -> int``.

Exit statuses (:data:`EXIT_CODES`): 0 done; 1 a check failed (``check``
only); 2 a user error (:class:`FsmcError`: bad input, bad file, bad
option; argparse's own usage errors too); 3 an internal error (a bug: the
one line says so, ``--debug`` shows the traceback); 130 interrupted
(Ctrl-C); 143 terminated (SIGTERM, handled like Ctrl-C). Every refusal is
exactly one line on stderr, ``fsmc-pin COMMAND: error: ...``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import threading

from .._version import __version__
from ..errors import FsmcError
from ._common import configure_logging

__all__ = ["main", "build_parser", "EXIT_CODES"]

#: Exit status -> meaning (also in the README).
EXIT_CODES = {
    0: "done",
    1: "a check failed (fsmc-pin check only)",
    2: "user error: bad input, file or option (one line on stderr)",
    3: "internal error: a bug (one line; --debug shows the traceback)",
    130: "interrupted (Ctrl-C)",
    143: "terminated (SIGTERM)",
}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds like Ctrl-C (pools shut down)."""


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
        p.set_defaults(_run=mod.run)
        parser.commands[mod.NAME] = p
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the command's own parser: "fsmc-pin run: error: ..."
            parser.commands[args.command].error("unrecognized arguments: " + " ".join(extra))
    except SystemExit as exc:  # --help, --version (0) or a usage error (2, one line)
        return int(exc.code or 0)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    undo_logging = configure_logging(
        args.command, verbose=args.verbose, quiet=args.quiet, progress=args.progress
    )
    try:
        return int(args._run(args) or 0)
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
    except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - stop the flush at exit failing too
        return 0
    except Exception as exc:
        if args.debug:
            raise
        print(
            f"fsmc-pin {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(a bug in fsmc-pin; rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 3
    finally:
        undo_logging()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
