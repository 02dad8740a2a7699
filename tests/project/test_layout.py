"""The package's shape: layers (lint-imports checks the imports), sizes, the front door."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import fsmc_pin

PACKAGE = Path(fsmc_pin.__file__).parent
MODULES = sorted(PACKAGE.rglob("*.py"))
# Compiled (numba) loops are long on purpose: one function, no calls per sample.
COMPILED = {"_jit", "numba.njit", "kernel_step", "cached_njit"}
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80


def _code_lines(fn: ast.FunctionDef) -> int:
    """Lines of a function without its docstring."""
    lines = fn.end_lineno - fn.lineno + 1
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant):
        if isinstance(first.value.value, str):
            lines -= first.end_lineno - first.lineno + 1
    return lines


def test_modules_and_functions_stay_small():
    too_long = []
    for path in MODULES:
        src = path.read_text()
        rel = path.relative_to(PACKAGE.parent)
        if len(src.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f"{rel}: {len(src.splitlines())} lines")
        for node in ast.walk(ast.parse(src)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            decorators = {ast.unparse(d).split("(")[0] for d in node.decorator_list}
            if decorators & COMPILED or node.name == "closed_loop":
                continue
            if _code_lines(node) > MAX_FUNCTION_LINES:
                too_long.append(f"{rel}:{node.lineno} {node.name}: {_code_lines(node)} lines")
    assert not too_long, "\n".join(too_long)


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
