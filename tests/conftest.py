"""Shared fixtures and the markers of the test suite.

Markers (declared in pyproject.toml, ``--strict-markers``: an undeclared one
is an error):

* ``slow``: a test function that took 1 s or more (all its parameters
  together) on a 2-core machine. ``python -m pytest -q -m "not slow"`` is
  the fast loop for a change; CI runs everything.
* ``subprocess``: the test starts another Python process (the command line
  as a user runs it, an import check in a clean interpreter, a process it
  kills).
* ``browser``: needs headless Chromium (tests/viz/test_browser.py).

Which tests are slow was measured with ``python -m pytest -q --durations=0``;
re-mark a test that crosses 1 s either way.

Shared robots: ``two_link_robot``, ``scara_robot``, ``ur5_robot`` and
``kinova_robot`` are ``load_robot("two_link_payload")``, ``("scara3")``,
``("ur5")`` and ``("kinova")``, loaded once per session and handed to every
test that asks for them. A test must not change one (its model's numbers,
its friction, its class): the fixture fails such a test at teardown; a test
that changes its robot loads its own with ``load_robot``. Derived robots
(``.perturbed()``, ``.with_friction()``) are new objects and fine. The plant
and a model-based controller's nominal model must be two objects
(``simulate`` refuses one Robot as both): give one of them its own
``load_robot``. A module-scoped fixture that only reads a robot takes it from
``shared_robot(name)``.

The layout of tests/ and the shared helpers (``tests.support``) are
described in tests/__init__.py and tests/support/__init__.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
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


# -- shared robots -------------------------------------------------------------------------


@pytest.fixture(scope="session")
def shared_robot():
    """``shared_robot(name)``: ``load_robot(name)``, loaded on first use and kept for the
    session; for a module-scoped fixture that only reads the robot."""
    from fsmc_pin import load_robot

    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_robot(name)
        return cache[name]

    get.forget = lambda name: cache.pop(name, None)
    return get


def _state(robot) -> tuple:
    """Everything of a Robot that a test could change and a simulation would read."""
    model = robot.model
    arrays = [
        model.armature,
        model.effortLimit,
        model.velocityLimit,
        model.lowerPositionLimit,
        model.upperPositionLimit,
        model.damping,
        model.friction,
        model.rotorInertia,
        model.rotorGearRatio,
        model.gravity.linear,
        robot.viscous,
        robot.coulomb,
    ]
    arrays += [np.r_[b.mass, b.lever, b.inertia.ravel()] for b in model.inertias]
    arrays += [np.r_[p.translation, p.rotation.ravel()] for p in model.jointPlacements]
    numbers = tuple(np.array(a, dtype=float).tobytes() for a in arrays)
    attributes = (
        type(robot),
        robot.name,
        str(robot.urdf_path),
        robot.coulomb_velocity_scale,
        repr(robot.locked_joints),
        repr(robot.perturbation),
        repr(robot.repairs),
    )
    return attributes, numbers


def _shared(get, name: str):
    robot = get(name)
    before = _state(robot)
    yield robot
    if _state(robot) != before:
        get.forget(name)  # the next test gets a fresh one
        pytest.fail(
            f"this test changed the shared robot {name!r}: load its own with load_robot({name!r})",
            pytrace=False,
        )


@pytest.fixture
def two_link_robot(shared_robot):
    """``load_robot("two_link_payload")``, shared by every test: do not change it."""
    yield from _shared(shared_robot, "two_link_payload")


@pytest.fixture
def scara_robot(shared_robot):
    """``load_robot("scara3")``, shared by every test: do not change it."""
    yield from _shared(shared_robot, "scara3")


@pytest.fixture
def ur5_robot(shared_robot):
    """``load_robot("ur5")``, shared by every test: do not change it."""
    yield from _shared(shared_robot, "ur5")


@pytest.fixture
def kinova_robot(shared_robot):
    """``load_robot("kinova")`` (continuous joints), shared by every test: do not change it."""
    yield from _shared(shared_robot, "kinova")
