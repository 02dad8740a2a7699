"""`sweep` and `reproduce`: bad options, scenarios and output targets; inputs changed on resume.

Every refusal comes before the output folder is touched: no manifest-only
sweep folder, no reproduction folder. An unwritable ``--out`` (a chmod 0500
folder) is not here: the tests run as root, for whom ``os.access`` (what
``fsmc_pin.files.check_output_dir`` asks) says every folder is writable.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from fsmc_pin import load_robot
from fsmc_pin.studies.sweep import resolve_params, run_sweep
from tests.support.two_link_scenario import two_link_scenario

from .case import Case

__all__ = ["CASES"]

SCENARIO = two_link_scenario(
    name="bad_inputs_sweep",
    description="two-link arm, short runs",
    duration=0.05,
    robot="{robot}",
    disturbance="none",
    controllers="[controllers.pd]\nkp = 55.0\nkd = 22.0\n\n[controllers.smc]\n{smc}",
)
SMC = "kp = 55.0\nkd = 22.0\nk = 50.0"

# Lock fds held for the "another sweep is writing" case (closed at exit).
_HELD: list[int] = []


def _scenario(robot="two_link_payload", smc=SMC, pd=None):
    def setup(work: Path) -> None:
        text = SCENARIO.format(robot=robot, smc=smc)
        if pd is not None:
            text = text.replace(
                "kp = 55.0\nkd = 22.0\n\n[controllers.smc]", pd + "\n\n[controllers.smc]"
            )
        (work / "s.toml").write_text(text)

    return setup


def _file(name):
    def setup(work: Path) -> None:
        (work / name).write_text("not a folder\n")

    return setup


def _swept(edit=None, robot="two_link_payload", then=None):
    """A finished 2-sample sweep of s.toml in ``o``, then ``edit(work)``."""

    def setup(work: Path) -> None:
        if robot.endswith(".urdf"):
            src = Path(load_robot("two_link_payload").urdf_path)
            (work / robot).write_text(src.read_text())
        _scenario(robot=robot)(work)
        # Relative, as the command gives it (the working folder is ``work``).
        params = resolve_params("s.toml", samples=2, controllers=["pd"])
        run_sweep(params, "o", workers=1, progress=False)
        if edit is not None:
            edit(work)

    return setup


def _edit_scenario(work: Path) -> None:
    s = work / "s.toml"
    s.write_text(s.read_text().replace("kd = 22.0", "kd = 23.0", 1))


def _edit_urdf(work: Path) -> None:
    u = work / "arm.urdf"
    u.write_text(u.read_text().replace('<mass value="0.5"/>', '<mass value="0.7"/>'))


def _lock(work: Path) -> None:
    fd = os.open(work / "o" / ".lock", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    _HELD.append(fd)


def _append_garbage(work: Path) -> None:
    with open(work / "o" / "samples.jsonl", "ab") as fh:
        fh.write(b"this is not json\n")


def _corrupt_manifest(work: Path) -> None:
    (work / "o" / "manifest.json").write_text("{")


def _samples_only(work: Path) -> None:
    (work / "o").mkdir()
    (work / "o" / "samples.jsonl").write_text('{"index": 0}\n')


def _sweep(*extra, scen="s.toml", n="2"):
    return ["sweep", scen, "--samples", n, "--workers", "1", "--no-progress", *extra]


_S = _scenario()


def _sw(id_, argv, match, setup=_S, untouched="o"):
    return Case(id_, argv, setup=setup, match=match, untouched=untouched)


SWEEP = [
    _sw("sweep-samples-zero", _sweep("-o", "o", n="0"), r"--samples 0: must be a positive"),
    _sw("sweep-samples-negative", _sweep("-o", "o", n="-3"), r"--samples -3"),
    _sw("sweep-samples-huge", _sweep("-o", "o", n="1000000000"), r"--samples 1000000000: at most"),
    _sw("sweep-samples-not-an-integer", _sweep("-o", "o", n="2.5"), r"--samples.*2\.5"),
    _sw("sweep-seed-negative", _sweep("-o", "o", "--seed", "-1"), r"--seed -1"),
    _sw("sweep-seed-huge", _sweep("-o", "o", "--seed", str(2**64)), r"--seed \d+: .*2\*\*63"),
    _sw("sweep-perturb-unknown", _sweep("-o", "o", "--perturb", "massx=0.1"), r"'massx'"),
    _sw("sweep-perturb-nan", _sweep("-o", "o", "--perturb", "mass=nan"), r"mass=nan.*\[0, 1\)"),
    _sw("sweep-perturb-one", _sweep("-o", "o", "--perturb", "mass=1"), r"mass=1.*\[0, 1\)"),
    _sw("sweep-perturb-no-value", _sweep("-o", "o", "--perturb", "mass"), r"KEY=FRACTION"),
    _sw("sweep-perturb-not-a-number", _sweep("-o", "o", "--perturb", "mass=abc"), r"'abc'"),
    _sw(
        "sweep-perturb-twice",
        _sweep("-o", "o", "--perturb", "mass=0.1", "mass=0.2"),
        r"'mass' is given twice",
    ),
    _sw("sweep-duration-nan", _sweep("-o", "o", "--duration", "nan"), r"--duration nan"),
    _sw("sweep-duration-negative", _sweep("-o", "o", "--duration", "-1"), r"--duration -1"),
    _sw("sweep-duration-inf", _sweep("-o", "o", "--duration", "inf"), r"--duration inf"),
    _sw(
        "sweep-duration-not-whole-steps",
        _sweep("-o", "o", "--duration", "0.0005"),
        r"whole number of samples",
    ),
    _sw("sweep-workers-zero", _sweep("-o", "o", "--workers", "0"), r"--workers 0"),
    _sw("sweep-workers-huge", _sweep("-o", "o", "--workers", "100000"), r"--workers 100000"),
    _sw(
        "sweep-scheduler-not-a-url",
        ["sweep", "s.toml", "-n", "2", "-o", "o", "--scheduler", "not a url"],
        r"--scheduler 'not a url': not a scheduler address",
    ),
    _sw(
        "sweep-scheduler-wrong-scheme",
        ["sweep", "s.toml", "-n", "2", "-o", "o", "--scheduler", "http://host:80/x"],
        r"--scheduler 'http://host:80/x'",
    ),
    _sw(
        "sweep-scheduler-and-workers",
        ["sweep", "s.toml", "-n", "2", "-o", "o", "--scheduler", "tcp://h:1", "--workers", "2"],
        r"not allowed with",
    ),
    Case(
        "sweep-out-is-a-file",
        _sweep("--out", "o"),
        setup=lambda w: (_S(w), _file("o")(w)),
        match=r"--out o: is a file",
    ),
    Case(
        "sweep-out-under-a-file",
        _sweep("--out", "f/o"),
        setup=lambda w: (_S(w), _file("f")(w)),
        match=r"--out f/o: f is a file",
    ),
    _sw(
        "sweep-bad-gain",
        _sweep("-o", "o"),
        r"controllers\.pd: .*gain 'kp'",
        setup=_scenario(pd="kp = -55.0\nkd = 22.0"),
    ),
    _sw(
        "sweep-bad-gain-of-the-second-controller",
        _sweep("-o", "o"),
        r"controllers\.smc: .*gain 'k'",
        setup=_scenario(smc="kp = 55.0\nkd = 22.0\nk = -1.0"),
    ),
    _sw(
        "sweep-scenario-unknown-controller-spec",
        _sweep("-o", "o"),
        r"no_such_controller",
        setup=_scenario(smc='controller = "no_such_controller"'),
    ),
    _sw("sweep-unknown-controller-label", _sweep("-o", "o", "-c", "lqr"), r"'lqr'"),
    _sw("sweep-controller-twice", _sweep("-o", "o", "-c", "pd", "-c", "pd"), r"twice"),
    _sw("sweep-unknown-scenario", _sweep("-o", "o", scen="nowhere.toml"), r"unknown scenario"),
    _sw(
        "sweep-unknown-robot-in-scenario",
        _sweep("-o", "o"),
        r"no_such_robot",
        setup=_scenario(robot="no_such_robot"),
    ),
    _sw(
        "sweep-changed-scenario-on-resume",
        _sweep("-o", "o", "-c", "pd"),
        r"different sweep \(the scenario file's content changed\)",
        setup=_swept(_edit_scenario),
    ),
    _sw(
        "sweep-changed-urdf-on-resume",
        _sweep("-o", "o", "-c", "pd"),
        r"URDF file arm\.urdf changed; the resolved robot model",
        setup=_swept(_edit_urdf, robot="arm.urdf"),
    ),
    _sw(
        "sweep-changed-seed-on-resume",
        _sweep("-o", "o", "-c", "pd", "--seed", "5"),
        r"seed: 0 in DIR, 5 now",
        setup=_swept(),
    ),
    _sw(
        "sweep-folder-locked-by-another-sweep",
        _sweep("-o", "o", "-c", "pd"),
        r"another sweep is writing to this folder",
        setup=_swept(_lock),
    ),
    _sw(
        "sweep-damaged-store",
        _sweep("-o", "o", "-c", "pd"),
        r"samples\.jsonl: line 3 is not a sample record",
        setup=_swept(_append_garbage),
    ),
    _sw(
        "sweep-corrupt-manifest",
        _sweep("-o", "o", "-c", "pd"),
        r"manifest\.json: not a sweep manifest",
        setup=_swept(_corrupt_manifest),
    ),
    _sw(
        "sweep-samples-without-manifest",
        _sweep("-o", "o", "-c", "pd"),
        r"has samples\.jsonl but no manifest\.json",
        setup=lambda w: (_S(w), _samples_only(w)),
    ),
]


def _repro(*extra):
    return ["reproduce", "--quick", "--no-html", "--out", "r", *extra]


def _rp(id_, argv, match, setup=None, untouched="r"):
    return Case(id_, argv, setup=setup, match=match, untouched=untouched)


def _runs_is_a_file(work: Path) -> None:
    (work / "r").mkdir()
    (work / "r" / "runs").write_text("not a folder\n")


def _img_is_a_file(work: Path) -> None:
    (work / "d").mkdir()
    (work / "d" / "img").write_text("not a folder\n")


REPRODUCE = [
    _rp("reproduce-workers-zero", _repro("--workers", "0"), r"--workers 0: must be"),
    _rp("reproduce-workers-negative", _repro("--workers", "-2"), r"--workers -2"),
    _rp("reproduce-workers-huge", _repro("--workers", "100000"), r"--workers 100000"),
    _rp("reproduce-workers-not-an-integer", _repro("--workers", "two"), r"--workers.*'two'"),
    _rp("reproduce-duration-zero", _repro("--duration", "0"), r"--duration 0\.0"),
    _rp("reproduce-duration-nan", _repro("--duration", "nan"), r"--duration nan"),
    _rp("reproduce-duration-inf", _repro("--duration", "inf"), r"--duration inf"),
    _rp("reproduce-duration-negative", _repro("--duration", "-5"), r"--duration -5"),
    _rp("reproduce-duration-too-short", _repro("--duration", "0.001"), r">= 0\.01 s"),
    _rp("reproduce-out-is-a-file", _repro(), r"--out r: is a file", setup=_file("r")),
    Case(
        "reproduce-out-under-a-file",
        ["reproduce", "--quick", "--out", "f/r"],
        setup=_file("f"),
        match=r"--out f/r: f is a file",
        untouched="f",
    ),
    _rp(
        "reproduce-out-runs-is-a-file",
        _repro(),
        r"--out r/runs: is a file",
        setup=_runs_is_a_file,
    ),
    _rp(
        "reproduce-doc-is-a-folder",
        _repro("--doc", "d"),
        r"--doc d: is a folder",
        setup=lambda w: (w / "d").mkdir(),
    ),
    _rp(
        "reproduce-doc-under-a-file",
        _repro("--doc", "f/report.md"),
        r"--doc f/report\.md: f is a file",
        setup=_file("f"),
    ),
    _rp(
        "reproduce-doc-img-is-a-file",
        _repro("--doc", "d/report.md"),
        r"--doc d/img: is a file",
        setup=_img_is_a_file,
    ),
    _rp(
        "reproduce-doc-is-the-study-report",
        _repro("--doc", "r/report.md"),
        r"--doc r/report\.md: is where the study writes one of its own files",
    ),
]

CASES = SWEEP + REPRODUCE
