"""Paths the tests read, the same from every folder of tests/."""

from pathlib import Path

#: The repository's root (README.md, docs/, examples/, benchmarks/, urdf/).
ROOT = Path(__file__).resolve().parents[2]
#: Files the tests read by path (scenarios, scripts, broken controllers).
DATA = ROOT / "tests" / "data"
