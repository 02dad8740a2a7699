"""Every hostile input and fault gets a clean refusal (the catalogue in tests/support/bad_inputs/).

See tests/support/bad_inputs/case.py for what a clean refusal is. The cases are
grouped by area in ``tests/support/bad_inputs/cases_*.py``; each module exports
``CASES``.
"""

from __future__ import annotations

import hashlib
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

from fsmc_pin.cli import build_parser, main
from tests.support import bad_inputs as catalogue

CASES = []
for info in sorted(pkgutil.iter_modules(catalogue.__path__), key=lambda i: i.name):
    if info.name.startswith("cases_"):
        CASES += importlib.import_module(f"{catalogue.__name__}.{info.name}").CASES

MIN_CASES = 80


def test_the_catalogue_is_large_and_ids_are_unique():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)), sorted({i for i in ids if ids.count(i) > 1})
    assert len(CASES) >= MIN_CASES, len(CASES)


def _snapshot(root: Path) -> dict:
    out = {}
    for p in root.rglob("*"):
        if p.is_file():
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir():
            out[str(p.relative_to(root)) + "/"] = ""
    return out


def _subst(arg: str, work: Path) -> str:
    return arg.replace("{work}", str(work))


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_clean_refusal(case, tmp_path, capfd, monkeypatch):
    work = tmp_path / "outer" / "inner" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    for key, value in case.env.items():
        monkeypatch.setenv(key, value)
    if case.setup is not None:
        case.setup(work)
    before_outside = _snapshot(tmp_path)
    untouched = work / case.untouched if case.untouched else None
    before_untouched = _snapshot(untouched) if untouched and untouched.exists() else None
    capfd.readouterr()
    if case.call is not None:
        with pytest.raises(case.error, match=case.match):
            case.call(work)
        return
    code = main([_subst(a, work) for a in case.argv])
    out, err = capfd.readouterr()
    assert code == case.code, (code, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    if case.code == 2:
        known = case.argv[0] in build_parser().commands
        prefix = f"fsmc-pin {case.argv[0]}: error: " if known else "fsmc-pin: error: "
        assert lines[0].startswith(prefix), lines[0]
    assert re.search(case.match, lines[0]), (case.match, lines[0])
    after = _snapshot(tmp_path)
    outside = {k for k in set(after) - set(before_outside) if not k.startswith("outer/inner/work/")}
    assert not outside, f"written outside the working folder: {sorted(outside)}"
    hidden = [k for k in after if "/." in "/" + k and k not in before_outside]
    assert not hidden, f"hidden (temporary) files left: {hidden}"
    if untouched is not None:
        now = _snapshot(untouched) if untouched.exists() else None
        assert now == before_untouched, f"{case.untouched} changed: {before_untouched} -> {now}"
