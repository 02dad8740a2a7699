"""SIGTERM ends every command with status 143, the live viewer's server too.

The viewer runs as a real process (``python -m fsmc_pin.cli view ...``): it
listens on 127.0.0.1 only, opens no browser (no ``--open``) and reads
nothing from stdin (given /dev/null). Every wait is bounded, so that a
viewer that ignores the signal fails the test instead of hanging it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

# Seconds: simulating 0.2 s of two controllers and starting the server takes
# a few seconds on a cold numba cache; the bound only has to end a hang.
START_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 30.0


@pytest.mark.subprocess
@pytest.mark.slow
def test_sigterm_stops_the_live_viewer_with_status_143(tmp_path):
    out, err = tmp_path / "stdout", tmp_path / "stderr"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(out, "wb") as fo, open(err, "wb") as fe:
        proc = subprocess.Popen(
            [sys.executable, "-m", "fsmc_pin.cli", "view", "paper_two_link", "--duration", "0.2"],
            stdin=subprocess.DEVNULL,
            stdout=fo,
            stderr=fe,
            cwd=tmp_path,
            env=env,
        )
        try:
            deadline = time.monotonic() + START_TIMEOUT_S
            while b"press Ctrl-C" not in out.read_bytes():
                assert proc.poll() is None, (proc.returncode, err.read_text())
                assert time.monotonic() < deadline, "the viewer did not start serving"
                time.sleep(0.2)
            assert b"meshcat viewer: http://127.0.0.1:" in out.read_bytes()
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=STOP_TIMEOUT_S)
        finally:
            if proc.poll() is None:  # only if the test failed: never leave it running
                proc.kill()
                proc.wait(timeout=STOP_TIMEOUT_S)
    assert code == 143, (code, err.read_text())
    lines = [ln for ln in err.read_text().splitlines() if ln.strip()]
    assert lines == ["fsmc-pin view: terminated"], lines


@pytest.mark.subprocess
@pytest.mark.slow
def test_the_file_size_limit_is_one_refusal_not_sigxfsz(tmp_path):
    """Past ``ulimit -f`` a write fails with EFBIG (one line, status 2), no SIGXFSZ death."""
    import resource

    limit = 10 * 1024  # bytes: `ulimit -f 10`; a 2 s run's .npz is larger

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run(
        [sys.executable, "-m", "fsmc_pin.cli", "run", "paper_two_link", "--controller", "pd",
         "--duration", "2", "--out", "o"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        cwd=tmp_path,
        preexec_fn=small_files,
        timeout=START_TIMEOUT_S,
    )  # fmt: skip
    lines = [ln for ln in proc.stderr.decode().splitlines() if ln.strip()]
    assert proc.returncode == 2, (proc.returncode, lines)
    assert lines == ["fsmc-pin run: error: o/paper_two_link_pd.npz: file too large"], lines
    # Nothing partial is left: no result, no hidden temporary file.
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == []
