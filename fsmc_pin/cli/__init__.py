"""The ``fsmc-pin`` command line: thin over the library.

Each subcommand lives in its own module of this package and
defines ``NAME``, ``HELP``, ``ORDER``, ``add_arguments(parser)`` and
``run(args) -> int``. Errors that a user can cause (:class:`FsmcError`) are
printed as one line and give exit status 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from .._version import __version__
from ..errors import FsmcError

__all__ = ["main", "build_parser"]


def _command_modules():
    mods = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{__name__}.{info.name}"))
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.NAME))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fsmc-pin",
        description="Adaptive fuzzy sliding-mode control of robot arms on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"fsmc-pin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except FsmcError as exc:
        print(f"fsmc-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fsmc-pin {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - stop the flush at exit failing too
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
