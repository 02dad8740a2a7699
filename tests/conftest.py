"""Shared fixtures and the markers of the test suite.

Markers (declared in pyproject.toml, ``--strict-markers``: an undeclared one
is an error):

* ``slow``: a test function that took 1 s or more (all its parameters
  together) on a 2-core machine. ``python -m pytest -q -m "not slow"`` is
  the fast loop for a change; CI runs everything.
* ``subprocess``: the test starts another Python process (the command line
  as a user runs it, an import check in a clean interpreter, a process it
  kills).
* ``browser``: needs headless Chromium (tests/test_viz_browser.py).

Which tests are slow was measured with ``python -m pytest -q --durations=0``;
re-mark a test that crosses 1 s either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest


@dataclass(frozen=True)
class CliRun:
    """What one in-process ``fsmc-pin`` call gave: exit status, stdout, stderr."""

    code: int
    out: str
    err: str

    def __iter__(self):
        """``code, out, err = cli(...)``."""
        return iter((self.code, self.out, self.err))

    @property
    def err_lines(self) -> list[str]:
        """The non-blank lines of stderr."""
        return [ln for ln in self.err.splitlines() if ln.strip()]


@pytest.fixture
def cli(capfd):
    """Run ``fsmc-pin ARGS...`` in this process: ``cli("init", "ur5", "--out", p)``.

    Arguments are turned into strings (paths welcome). Output printed before
    the call is discarded, so each call's out and err are its own.
    """
    from fsmc_pin.cli import main

    def run(*args) -> CliRun:
        capfd.readouterr()
        code = main([str(a) for a in args])
        out, err = capfd.readouterr()
        return CliRun(code, out, err)

    return run
