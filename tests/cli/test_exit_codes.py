"""The exit statuses of the command line (README), each provoked for real."""

import os
import signal
import subprocess
import sys
import time

import pytest

from fsmc_pin import cli
from fsmc_pin.cli import EXIT_CODES, main


def test_documented_codes():
    assert set(EXIT_CODES) == {0, 1, 2, 3, 130, 143}


def test_internal_error_is_one_line_and_debug_shows_the_traceback(monkeypatch, capsys):
    from fsmc_pin.cli import info

    def boom(args):
        raise RuntimeError("something\nbroke")

    monkeypatch.setattr(info, "run", boom)
    assert main(["info", "two_link_payload"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fsmc-pin info: internal error: RuntimeError")
    assert "--debug" in err[0]
    with pytest.raises(RuntimeError, match="broke"):
        main(["--debug", "info", "two_link_payload"])


def test_usage_errors_are_one_line(capsys):
    for argv in (["nope"], ["run"], ["run", "paper_two_link", "--duration", "x"], ["info"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ": error: " in err[0], err
    assert main(["--version"]) == 0


def test_controller_exception_names_the_controller(tmp_path, capsys, monkeypatch):
    (tmp_path / "bad.py").write_text(
        "import numpy as np\n"
        "from fsmc_pin.control import Controller\n"
        "class Bad(Controller):\n"
        "    name = 'bad'\n"
        "    def _compute(self, t, q, v, qd, vd, ad):\n"
        "        return np.zeros(self.n) / 0 if t > 0.05 else np.zeros(self.n)\n"
        "class Worse(Controller):\n"
        "    name = 'worse'\n"
        "    def _compute(self, t, q, v, qd, vd, ad):\n"
        "        raise KeyError('gain table')\n"
    )
    monkeypatch.chdir(tmp_path)
    argv = ["run", "paper_two_link", "--controller", "bad.py:Worse", "--duration", "0.1"]
    assert main(argv + ["--out", "o"]) == 2
    err = capsys.readouterr().err.strip()
    assert "controller 'worse' failed at t=0 s: KeyError" in err and len(err.splitlines()) == 1


@pytest.mark.subprocess
def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    code = (
        "import time, sys\n"
        "from fsmc_pin.cli import main\n"
        "from fsmc_pin.cli import info\n"
        "def slow(args):\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(30)\n"
        "info.run = slow\n"
        "sys.exit(main(['info', 'two_link_payload']))\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "ready"
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 143 and time.monotonic() - t0 < 5
    assert err.strip() == "fsmc-pin info: terminated"


def test_exit_codes_in_the_readme():
    readme = (cli.__file__.rsplit("/fsmc_pin/", 1)[0]) + "/README.md"
    text = open(readme).read()
    for code in EXIT_CODES:
        assert f"| {code} |" in text, code
