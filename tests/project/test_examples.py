"""The examples a newcomer starts from keep running."""

import runpy

from tests.support.paths import ROOT


def test_quickstart_runs_and_prints_both_controllers(capsys):
    runpy.run_path(str(ROOT / "examples" / "quickstart.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "all checks pass" in out
    assert out.count("IAE [rad s]") == 2
