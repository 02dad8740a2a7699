"""Killing only the main process of `sweep` / `reproduce` ends its workers and frees the folder.

Each test starts the real command with 2 workers, waits until it has made
progress, records every process below it (from /proc), kills ONLY the main
PID (SIGKILL, or SIGTERM), asserts that none of those processes still runs
a few seconds later, then runs the same command again: a sweep resumes at
once (the folder's lock was released) and ends with each sample exactly
once; a reproduction completes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.support.two_link_scenario import two_link_scenario

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="finds the workers through /proc (Linux)"
)

#: Workers must be gone this long after the main process [s].
GRACE = 5.0

# A two-link scenario whose runs are long enough (2 s simulated, about 10 ms
# of wall time each) for the kill to come part-way through the sweep.
SCENARIO = two_link_scenario(
    name="kill_test",
    description="two-link arm, one controller",
    duration=2.0,
    controllers="[controllers.smc]\nkp = 55.0\nkd = 22.0\nk = 50.0",
)
SAMPLES = 300


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent PID) of ``pid``, or None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_bytes()
    except OSError:
        return None
    fields = text[text.rfind(b")") + 2 :].split()
    return fields[0].decode(), int(fields[1])


def _descendants(root: int) -> set[int]:
    """Every live process below ``root`` (workers, a forkserver, the resource tracker)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None and st[0] not in "ZX":
                parents[int(entry)] = st[1]
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def _running(pids) -> set[int]:
    """Those of ``pids`` that still run (a zombie has ended: it holds no file or lock)."""
    return {pid for pid in pids if (st := _stat(pid)) is not None and st[0] not in "ZX"}


def _wait_until(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _open_files(pid: int) -> set[str]:
    """The files ``pid`` holds open."""
    out = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir() if fd_dir.exists() else ():
        try:
            out.add(os.readlink(fd))
        except OSError:
            pass
    return out


def _kill_main_only(proc, sig, workers: set[int]) -> float:
    """Send ``sig`` to the main PID only; returns how long its workers took to end [s]."""
    assert workers, "the command has no worker processes"
    t0 = time.monotonic()
    os.kill(proc.pid, sig)
    _wait_until(lambda: not _running(workers), GRACE, f"workers {sorted(_running(workers))}")
    return time.monotonic() - t0


def _sweep_cmd(tmp_path):
    scen = tmp_path / "scenario.toml"
    if not scen.exists():
        scen.write_text(SCENARIO)
    return [
        sys.executable,
        "-m",
        "fsmc_pin.cli",
        "sweep",
        str(scen),
        "--samples",
        str(SAMPLES),
        "--seed",
        "3",
        "--workers",
        "2",
        "--no-progress",
        "--out",
        str(tmp_path / "out"),
    ]


def _kill_sweep(tmp_path, sig):
    samples = tmp_path / "out" / "samples.jsonl"
    proc = subprocess.Popen(
        _sweep_cmd(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_until(lambda: samples.exists() and b"\n" in samples.read_bytes(), 120, "a sample")
        workers = _descendants(proc.pid)
        lock = str((tmp_path / "out" / ".lock").resolve())
        assert lock in _open_files(proc.pid)
        assert not [w for w in workers if lock in _open_files(w)], "a worker holds the lock"
        took = _kill_main_only(proc, sig, workers)
        code = proc.wait(timeout=30)
        err = proc.stderr.read()
    finally:
        proc.kill()
        proc.wait()
    done = samples.read_bytes().count(b"\n")
    assert done < SAMPLES, "the sweep must be killed part-way"
    # The same command again: no "another sweep is writing", the missing samples only.
    again = subprocess.run(_sweep_cmd(tmp_path), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    indices = [json.loads(x)["index"] for x in samples.read_bytes().splitlines()]
    assert sorted(indices) == list(range(SAMPLES)), "each sample exactly once"
    return code, err, took


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigkill_of_the_main_sweep_process_ends_its_workers_and_frees_the_folder(tmp_path):
    code, _, took = _kill_sweep(tmp_path, signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert took < GRACE


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigterm_of_the_main_sweep_process_stops_it_like_an_interrupt(tmp_path):
    code, err, took = _kill_sweep(tmp_path, signal.SIGTERM)
    assert code == 143, err
    assert err.strip().splitlines()[-1] == "fsmc-pin sweep: terminated", err
    assert "Traceback" not in err
    assert took < GRACE


def _reproduce_cmd(out):
    return [
        sys.executable,
        "-m",
        "fsmc_pin.cli",
        "reproduce",
        "--quick",
        "--duration",
        "0.05",
        "--no-html",
        "--workers",
        "2",
        "--out",
        str(out),
    ]


def _spawned_workers(pid: int) -> set[int]:
    """The pool workers below ``pid`` (spawned: their command line names spawn_main)."""
    out = set()
    for child in _descendants(pid):
        try:
            cmd = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            out.add(child)
    return out


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killing_the_main_reproduce_process_ends_its_workers(tmp_path, sig):
    out = tmp_path / "repro"
    proc = subprocess.Popen(
        _reproduce_cmd(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        # Progress: both workers exist and the first run is saved.
        _wait_until(
            lambda: len(_spawned_workers(proc.pid)) >= 2 and any(out.glob("runs/*.npz")),
            120,
            "two workers and a saved run",
        )
        took = _kill_main_only(proc, sig, _descendants(proc.pid))
        code = proc.wait(timeout=30)
        err = proc.stderr.read()
    finally:
        proc.kill()
        proc.wait()
    assert took < GRACE
    if sig == signal.SIGKILL:
        assert code == -signal.SIGKILL
    else:
        assert code == 143, err
        assert err.strip().splitlines()[-1] == "fsmc-pin reproduce: terminated", err
    assert not (out / "summary.json").exists(), "the reproduction must be killed part-way"
    again = subprocess.run(_reproduce_cmd(out), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert (out / "summary.json").exists()
