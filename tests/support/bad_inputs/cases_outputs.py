"""Output targets, names from user text, result files, view options (issue 11, part "outputs").

File names built from a scenario's ``name`` and its controller labels stay
flat inside ``--out`` (a changed name gives exit 0 and one ``warning`` line);
``--out`` and ``--html`` are checked before any work; every controller is
built before the first one runs; a result file is checked on load; a full
disk leaves no partial and no temporary file.
"""

from __future__ import annotations

import errno
import io
import json
import re
import zipfile
from functools import cache
from pathlib import Path
from unittest import mock

import numpy as np

from fsmc_pin.errors import InputError
from fsmc_pin.sim.result import Result, load_result
from fsmc_pin.studies.scenarios import bundled_dir, load_scenario
from fsmc_pin.viz import check_animation_size

from .case import Case

__all__ = ["CASES"]

QUICK = ["--controller", "pd", "--duration", "0.02"]


def _scenario(work: Path, name: str = "s.toml", **subs) -> Path:
    """The bundled paper_two_link scenario with some lines replaced, written to ``work/name``."""
    text = (bundled_dir() / "paper_two_link.toml").read_text()
    for pattern, line in subs.items():
        text = re.sub(pattern.replace("__", " "), line, text, count=1, flags=re.M)
    (work / name).write_text(text)
    return work / name


def _named(name: str):
    return lambda work: _scenario(work, **{r"^name__=.*$": f"name = {json.dumps(name)}"})


def _labels(*labels: str):
    def setup(work):
        table = '\n[controllers."{}"]\ncontroller = "pd"\nkp = 10.0\nkd = 5.0\n'
        tables = "".join(table.format(lab) for lab in labels)
        path = _scenario(work)
        path.write_text(path.read_text() + tables)

    return setup


def _bad_second(work: Path) -> None:
    # [controllers.smc] is the second table: its kp turns negative.
    _scenario(work, **{r"^kp = 55.0(\s+# C)": r"kp = -55.0\1"})


@cache
def _valid_npz() -> bytes:
    result = load_scenario("paper_two_link").run("pd", duration=0.02)
    buf = io.BytesIO()
    np.savez(buf, metadata_json=np.array(json.dumps(result.metadata)), **result._arrays())
    return buf.getvalue()


def _entries() -> dict:
    with np.load(io.BytesIO(_valid_npz())) as z:
        return {k: z[k] for k in z.files}


def _npz(work: Path, **changes) -> Path:
    """A result file with entries replaced (a value) or removed (None)."""
    entries = _entries()
    for key, value in changes.items():
        if value is None:
            entries.pop(key)
        else:
            entries[key] = value
    np.savez(work / "r.npz", **entries)
    return work / "r.npz"


def _raw(data):
    def setup(work):
        (work / "r.npz").write_bytes(data() if callable(data) else data)

    return setup


def _corrupt() -> bytes:
    data = bytearray(_valid_npz())
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as zf:
        info = zf.getinfo("q.npy")
    at = info.header_offset + 30 + len(info.filename) + info.extra.__len__() + 200
    data[at] ^= 0xFF
    return bytes(data)


def _zip_not_result() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("hello.txt", "not a result")
    return buf.getvalue()


def _load(setup, work: Path):
    setup(work)
    return load_result(work / "r.npz")


def _view(setup_npz, match, id_, **kw):
    return [
        Case(f"view-npz-{id_}", ["view", "r.npz", "--html", "o/x.html"], setup=setup_npz,
             match=match, untouched="o", **kw),
        Case(f"result-load-{id_}", call=lambda work, s=setup_npz: _load(s, work), error=InputError,
             match=match),
    ]  # fmt: skip


def _enospc(*_args):
    raise OSError(errno.ENOSPC, "No space left on device")


def _save_full_disk(work: Path):
    result = Result.load(_npz(work))
    with mock.patch("fsmc_pin.files._write_all", _enospc):
        result.save(work / "o" / "x.npz")


def _save_under_file(work: Path):
    result = Result.load(_npz(work))
    (work / "f").write_text("")
    result.save(work / "f" / "x.npz")


def _file(work: Path) -> None:
    (work / "f").write_text("a file")


_NAME_NOTE = r"warning: names changed to stay flat in --out"

CASES = [
    # -- names from user text: made flat, with one note; nothing outside --out
    Case("run-name-dotdot", ["run", "s.toml", *QUICK, "--out", "o"], setup=_named("../../../x"),
         code=0, match=_NAME_NOTE + r".*'x'"),
    Case("run-name-absolute", ["run", "s.toml", *QUICK, "--out", "o"],
         setup=_named("/tmp/fsmc-pin-evil"), code=0, match=_NAME_NOTE + r".*tmp_fsmc-pin-evil"),
    Case("run-label-slash", ["run", "s.toml", "--controller", "../up/pd", "--duration", "0.02",
         "--out", "o"], setup=_labels("../up/pd"), code=0, match=r"'up_pd'"),
    Case("run-name-only-dots", ["run", "s.toml", *QUICK, "--out", "o"], setup=_named("../.."),
         match=r"scenario name '\.\./\.\.': not usable in a file name", untouched="o"),
    Case("run-labels-collide", ["run", "s.toml", "--controller", "a/b", "--controller", "a_b",
         "--duration", "0.02", "--out", "o"], setup=_labels("a/b", "a_b"),
         match=r"labels 'a/b' and 'a_b' both give the result file paper_two_link_a_b\.npz",
         untouched="o"),
    Case("run-labels-collide-case", ["run", "s.toml", "--controller", "PD2", "--controller", "pd2",
         "--duration", "0.02", "--out", "o"], setup=_labels("PD2", "pd2"),
         match=r"labels 'PD2' and 'pd2' both give", untouched="o"),
    # -- output targets, checked before any work
    Case("run-out-is-file", ["run", "paper_two_link", *QUICK, "--out", "f"], setup=_file,
         match=r"--out f: is a file, not a folder"),
    Case("run-out-under-file", ["run", "paper_two_link", *QUICK, "--out", "f/sub"], setup=_file,
         match=r"--out f/sub: f is a file, not a folder"),
    Case("run-bad-second-controller", ["run", "s.toml", "--duration", "0.02", "--out", "o"],
         setup=_bad_second, match=r"controllers\.smc: .*gain 'kp'.*must be > 0", untouched="o"),
    Case("run-bad-added-controller", ["run", "paper_two_link", "--controller", "pd",
         "--controller", "nofile.py:X", "--out", "o"],
         match=r"controller 'nofile\.py:X': file .*nofile\.py does not exist", untouched="o"),
    Case("run-duration-negative", ["run", "paper_two_link", "--duration", "-1", "--out", "o"],
         match=r"--duration -1\.0: must be a finite number > 0", untouched="o"),
    Case("run-duration-nan", ["run", "paper_two_link", "--duration", "nan", "--out", "o"],
         match=r"--duration nan", untouched="o"),
    Case("run-duration-inf", ["run", "paper_two_link", "--duration", "inf", "--out", "o"],
         match=r"--duration inf", untouched="o"),
    Case("run-duration-zero", ["run", "paper_two_link", "--duration", "0", "--out", "o"],
         match=r"--duration 0\.0", untouched="o"),
    # -- view: output and options before any work
    Case("view-html-at-folder", ["view", "paper_two_link", "--html", "o"],
         setup=lambda w: (w / "o").mkdir(), match=r"--html o: is a folder, not a file",
         untouched="o"),
    Case("view-html-under-file", ["view", "paper_two_link", "--html", "f/x.html"], setup=_file,
         match=r"--html f/x\.html: f is a file, not a folder"),
    Case("view-bad-second-controller", ["view", "s.toml", "--duration", "0.02",
         "--html", "o/x.html"], setup=_bad_second, match=r"controllers\.smc: .*gain 'kp'",
         untouched="o"),
    Case("view-fps-zero", ["view", "paper_two_link", "--fps", "0", "--html", "o/x.html"],
         match=r"--fps 0\.0: must be a finite number > 0", untouched="o"),
    Case("view-fps-inf", ["view", "paper_two_link", "--fps", "inf", "--html", "o/x.html"],
         match=r"--fps inf", untouched="o"),
    Case("view-speed-negative", ["view", "paper_two_link", "--speed", "-2", "--html", "o/x.html"],
         match=r"--speed -2\.0", untouched="o"),
    Case("view-speed-tiny", ["view", "paper_two_link", "--speed", "1e-9", "--html", "o/x.html"],
         match=r"animation of 6e\+11 key frames.*GB available: raise --speed", untouched="o"),
    Case("view-duration-nan", ["view", "paper_two_link", "--duration", "nan",
         "--html", "o/x.html"], match=r"--duration nan", untouched="o"),
    Case("view-duration-for-files", ["view", "r.npz", "--duration", "1", "--html", "o/x.html"],
         setup=_npz, match=r"--duration applies to a scenario", untouched="o"),
    Case("view-host-shell", ["view", "paper_two_link", "--host", "x; rm -rf /"],
         match=r"--host 'x; rm -rf /': not a host name, IPv4 or IPv6 address"),
    Case("view-port-zero", ["view", "paper_two_link", "--port", "0"],
         match=r"--port 0: must be an integer in 1\.\.65535"),
    # -- result files, in view and from the API
    *_view(_raw(b""), r"r\.npz: not a valid fsmc_pin result: the file is empty", "empty"),
    *_view(_raw(lambda: _valid_npz()[: len(_valid_npz()) // 2]),
           r"r\.npz: .*not a complete \.npz \(zip\) file", "truncated"),
    *_view(_raw(_corrupt), r"r\.npz: .*entry q cannot be read", "corrupt"),
    *_view(_raw(b"t,q\n0,1\n"), r"r\.npz: .*not a complete \.npz", "text"),
    *_view(_raw(_zip_not_result), r"r\.npz: .*missing t, q, v", "zip-not-result"),
    *_view(lambda w: _npz(w, tau=None), r"r\.npz: .*missing tau$", "missing-array"),
    *_view(lambda w: _npz(w, t=np.linspace(0, 1, 7)), r"q has shape \(\d+, 2\), expected \(7, nv\)",
           "shapes-t-q"),
    *_view(lambda w: _npz(w, v=np.zeros((3, 2))), r"v has shape \(3, 2\), expected", "shapes-v"),
    *_view(lambda w: _npz(w, t=np.zeros(21)), r"t are not finite and strictly increasing",
           "t-not-increasing"),
    *_view(lambda w: _npz(w, q=np.array([["a", "b"]] * 21)), r"q holds <U1 values", "q-strings"),
    *_view(lambda w: _npz(w, metadata_json=np.array("{nope")),
           r"metadata_json is not valid JSON", "metadata-bad-json"),
    *_view(lambda w: _npz(w, metadata_json=np.array("[1, 2]")),
           r"metadata_json is a JSON list, not an object", "metadata-not-object"),
    *_view(lambda w: _npz(w, metadata_json=None), r"missing metadata_json", "metadata-missing"),
    *_view(lambda w: _npz(w, metadata_json=np.array([1.0])), r"metadata_json is not one JSON",
           "metadata-not-string"),
    Case("view-npz-missing", ["view", "gone.npz", "--html", "o/x.html"],
         match=r"gone\.npz: no such result file", untouched="o"),
    # -- writing
    Case("result-save-disk-full", call=_save_full_disk, error=InputError,
         match=r"o/x\.npz: no space left on device$"),
    Case("result-save-under-file", call=_save_under_file, error=InputError,
         match=r"f/x\.npz: (not a directory|file exists)"),
    Case("view-api-animation-too-long", call=lambda w: check_animation_size(20.0, 30.0, 1e-9, 2),
         error=InputError, match=r"key frames x 2 run\(s\).*raise --speed"),
]  # fmt: skip
