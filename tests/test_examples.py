"""The examples a newcomer starts from keep running."""

import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_quickstart_runs_and_prints_both_controllers(capsys):
    runpy.run_path(str(ROOT / "examples" / "quickstart.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "all checks pass" in out
    assert out.count("IAE [rad s]") == 2
