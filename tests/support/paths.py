"""Paths the tests read, the same from every folder of tests/."""

import importlib.util
from pathlib import Path

#: The repository's root (README.md, docs/, examples/, benchmarks/, urdf/).
ROOT = Path(__file__).resolve().parents[2]
#: Files the tests read by path (scenarios, scripts, broken controllers).
DATA = ROOT / "tests" / "data"
#: The repository's measurement scripts.
BENCHMARKS = ROOT / "benchmarks"


def load_script(path):
    """The module of the script at ``path`` (a benchmark, a docs generator), named as its file."""
    path = Path(path)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
