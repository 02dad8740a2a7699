"""One hostile input or fault, and what a clean refusal of it looks like.

A CLI case runs ``fsmc-pin ARGV...`` in-process (``fsmc_pin.cli.main``) in a
fresh working folder ``work`` nested two levels inside the case's temporary
folder, so that anything written outside ``work`` is seen. ``{work}`` in an
argument is replaced by that folder. ``setup(work)`` may write files first.
An API case calls ``call(work)``, which must raise ``error`` matching
``match``.

Every CLI case must give the exit status ``code``, print exactly one line
on stderr (``fsmc-pin COMMAND: error: ...`` for status 2), matching
``match``, with no traceback; write nothing outside ``work``; leave no
hidden temporary file; and, with ``untouched`` set, leave that folder of
``work`` as it found it (not created, or unchanged).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fsmc_pin.errors import FsmcError

__all__ = ["Case"]


@dataclass
class Case:
    id: str
    argv: list[str] | None = None
    call: Callable[[Path], object] | None = None
    setup: Callable[[Path], None] | None = None
    code: int = 2
    match: str = ""
    error: type = FsmcError
    untouched: str | None = None
    env: dict = field(default_factory=dict)
