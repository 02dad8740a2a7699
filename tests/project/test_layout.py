"""The package's shape: layers (lint-imports checks the imports), sizes, the front door."""

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import fsmc_pin
from tests.support.paths import BENCHMARKS, load_script

PACKAGE = Path(fsmc_pin.__file__).parent
MODULES = sorted(PACKAGE.rglob("*.py"))
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
# The rules the measurement script counts by: one copy of them.
HOUSE = load_script(BENCHMARKS / "house_metrics.py")


def test_modules_and_functions_stay_small():
    too_long = []
    for path in MODULES:
        lines = len(path.read_text().splitlines())
        if lines > MAX_MODULE_LINES:
            too_long.append(f"{path.relative_to(PACKAGE.parent)}: {lines} lines")
    for lines, name, lineno in HOUSE.function_sizes(HOUSE.package_modules()):
        if lines > MAX_FUNCTION_LINES:
            too_long.append(f"{name} (line {lineno}): {lines} lines")
    assert not too_long, "\n".join(too_long)


def test_no_underscore_name_is_imported_from_another_module():
    names, private_modules = HOUSE.private_imports(HOUSE.package_modules())
    assert not names and not private_modules, "\n".join(names + private_modules)


# The layout before the layers was never released (no tag, version 0.1.0): its
# module paths are gone rather than kept as aliases for ever.
@pytest.mark.parametrize(
    "old", ["fsmc_pin.robot", "fsmc_pin.controllers", "fsmc_pin.sweep", "fsmc_pin.io"]
)
def test_the_unreleased_module_paths_are_gone(old):
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old)


def test_the_front_door():
    from fsmc_pin.control import make_controller
    from fsmc_pin.sim.disturbances import SineDisturbance
    from fsmc_pin.sim.trajectories import paper_two_link_reference

    assert callable(fsmc_pin.simulate) and not isinstance(fsmc_pin.simulate, type(sys))
    robot = fsmc_pin.load_robot("two_link_payload")
    ctrl = make_controller("pd", robot, kp=55.0, kd=22.0)
    res = fsmc_pin.simulate(
        robot, ctrl, paper_two_link_reference(), 0.1, disturbance=SineDisturbance(5.0, 3.0)
    )
    assert fsmc_pin.metrics.iae(res.t, res.qd - res.q).shape == (2,)


@pytest.mark.subprocess
def test_importing_the_package_and_its_controllers_does_not_import_numba():
    code = "import sys, fsmc_pin, fsmc_pin.control, fsmc_pin.cli; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_every_subpackage_is_in_the_wheel():
    # pyproject lists the packages by name (the URDF folder is mapped in from the
    # repository root); a subpackage missing there would be missing from a wheel.
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    pyproject = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    on_disk = {
        ".".join(p.parent.relative_to(PACKAGE.parent).parts) for p in PACKAGE.rglob("__init__.py")
    }
    assert on_disk <= listed, sorted(on_disk - listed)


def test_every_data_file_of_the_package_is_package_data():
    # A data file under fsmc_pin/ (a scenario, a conditions preset) is in a wheel only
    # if pyproject's package-data names it, by the package whose folder holds it.
    import fnmatch

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    setup = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = setup["package-data"]
    missing = []
    for path in PACKAGE.rglob("*"):
        if path.is_dir() or path.suffix in (".py", ".pyc") or "__pycache__" in path.parts:
            continue
        folder = path.parent.relative_to(PACKAGE.parent)
        package = ".".join(folder.parts)
        listed = package in setup["packages"] and any(
            fnmatch.fnmatch(path.name, pat) for pat in patterns.get(package, [])
        )
        if not listed:
            missing.append(str(path.relative_to(PACKAGE.parent)))
    assert not missing, missing
