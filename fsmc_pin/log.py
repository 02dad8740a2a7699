"""How fsmc_pin talks while it works: the standard :mod:`logging` module, no prints.

Every module logs to ``logging.getLogger(__name__)`` (so under ``fsmc_pin``);
progress of long jobs (reproduction, sweeps, studies) goes to the logger
:data:`PROGRESS` (``fsmc_pin.progress``) at INFO level. The library installs
no handler beyond a :class:`logging.NullHandler`: a script that wants to see
progress configures logging as usual, e.g.
``logging.basicConfig(level=logging.INFO, format="%(message)s")``. The
``fsmc-pin`` command configures it from its ``-v`` / ``-q`` / ``--progress``
options (:func:`fsmc_pin.cli._common.configure_logging`).
"""

from __future__ import annotations

import logging
import time

__all__ = ["PROGRESS", "progress_wanted", "ElapsedLog"]

logging.getLogger("fsmc_pin").addHandler(logging.NullHandler())

#: The logger progress messages go to (INFO level).
PROGRESS = logging.getLogger("fsmc_pin.progress")


def progress_wanted(progress: bool | None, stream) -> bool:
    """Whether to draw progress on ``stream``: ``progress`` if given, else only on a terminal."""
    if progress is not None:
        return bool(progress)
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


class ElapsedLog:
    """Progress lines prefixed with the seconds since this object was made.

    ``say(text)`` logs ``[  12.3 s] text`` to :data:`PROGRESS` at INFO.
    """

    def __init__(self, logger: logging.Logger = PROGRESS):
        self.logger = logger
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds since this log was made."""
        return time.perf_counter() - self.t0

    def say(self, text: str) -> None:
        self.logger.info("[%6.1f s] %s", self.elapsed(), text)
