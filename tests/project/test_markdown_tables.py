"""Every Markdown table the project ships or generates renders on GitHub.

A small parser of GitHub-flavoured Markdown tables: a table is a header row,
a delimiter row of ``---`` / ``:---:`` cells with the header's cell count,
then body rows until a blank line or a line without ``|``. Cells are split
on every ``|`` that no backslash escapes, as GitHub does, even inside
backticks: a ``|e|`` or ``str | None`` left unescaped in a cell adds cells,
and GitHub drops those past the header's count. Checked: every body row has
the header's column count, no ``|`` row stands outside a table (a blank
line inside a table ends it: the rest never renders as one), and text
written right under a table is not swallowed into it as a row.

Files: ``README.md``, ``docs/*.md``, ``examples/**/*.md``, and what
``fsmc-pin reproduce --quick`` (with ``--doc``), a tiny sweep and the quick
tuning studies write.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from fsmc_pin.studies import tuning
from fsmc_pin.studies.markdown import md_cell, md_table
from fsmc_pin.studies.reproduce import render_claims
from fsmc_pin.studies.sweep import resolve_params, run_sweep, summary_markdown
from tests.support.paths import ROOT
from tests.support.two_link_scenario import two_link_scenario

SHIPPED = sorted(
    [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "examples").rglob("*.md")]
)

_DELIMITER_CELL = re.compile(r"^\s*:?-+:?\s*$")
_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
# Lines that start a block of their own, so they end a table above them.
_BLOCK_START = re.compile(r"^ {0,3}([#>]|<|[-*+] |\d+[.)] |`{3}|~{3})")

# Two controllers on the two-link arm: a sane PD and one whose damping blows
# up at 1 kHz, so that the summary lists diverged samples too.
SWEEP_SCENARIO = two_link_scenario(
    name="markdown_tables",
    description="two-link arm, 0.2 s runs",
    duration=0.2,
    disturbance="none",
    controllers="""
[controllers.pd]
kp = 55.0
kd = 22.0

[controllers.pd_wild]
controller = "pd"
kp = 55.0
kd = 20000.0
""",
)


def split_cells(line: str) -> list[str]:
    """The cells of a table row, split on ``|`` not escaped by a backslash.

    A backslash escapes the character after it (so ``\\|`` is a literal bar
    and ``\\\\|`` a literal backslash, then a cell boundary); the leading
    and trailing bars of the row are optional.
    """
    s = line.strip()
    cells, cur, i = [], [], 0
    while i < len(s):
        ch = s[i]
        if ch == "\\" and i + 1 < len(s):
            cur.append(s[i : i + 2])
            i += 2
            continue
        if ch == "|":
            cells.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
        i += 1
    cells.append("".join(cur))
    if s.startswith("|"):
        cells = cells[1:]
    if len(cells) > 1 and cells[-1].strip() == "" and s.endswith("|"):
        cells = cells[:-1]
    return [c.strip() for c in cells]


def _is_delimiter(line: str) -> bool:
    """Whether ``line`` is a delimiter row (``|---|:---:|``)."""
    return "-" in line and all(_DELIMITER_CELL.match(c) for c in split_cells(line))


def _is_row(line: str) -> bool:
    """Whether ``line`` looks like a table row: it starts and ends with a bar."""
    s = line.strip()
    return len(s) > 1 and s.startswith("|") and s.endswith("|")


def parse_tables(text: str) -> tuple[list[dict], list[str]]:
    """The tables of a Markdown text and the problems found.

    Returns
    -------
    tables : list of dict
        ``line`` (1-based, of the header), ``header`` and ``rows`` (cells).
    problems : list of str
        Rows whose column count is not the header's, ``|`` rows outside any
        table, delimiter rows whose count differs from the header's, text
        right under a table.
    """
    lines = text.splitlines()
    tables, problems, fence, i = [], [], None, 0
    while i < len(lines):
        line = lines[i]
        m = _FENCE.match(line)
        if fence is not None or m:
            if m and fence is None:
                fence = m.group(1)[0]
            elif m and m.group(1)[0] == fence:
                fence = None
            i += 1
            continue
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if "|" in line and not line.startswith("    ") and _is_delimiter(nxt):
            header = split_cells(line)
            if len(split_cells(nxt)) != len(header):
                problems.append(f"line {i + 2}: delimiter row's cell count is not the header's")
            table = {"line": i + 1, "header": header, "rows": []}
            i += 2
            while i < len(lines) and lines[i].strip() and "|" in lines[i]:
                row = split_cells(lines[i])
                if len(row) != len(header):
                    problems.append(
                        f"line {i + 1}: {len(row)} cells, header {len(header)}: {lines[i][:120]}"
                    )
                table["rows"].append(row)
                i += 1
            if i < len(lines) and lines[i].strip() and not _BLOCK_START.match(lines[i]):
                problems.append(f"line {i + 1}: text right under a table is read as a row")
            tables.append(table)
            continue
        if _is_row(line):
            problems.append(f"line {i + 1}: a table row outside any table: {line[:120]}")
        i += 1
    return tables, problems


def _check_files(paths) -> int:
    """Assert that every table of every file renders; return the number of tables."""
    count, problems = 0, []
    for path in paths:
        tables, found = parse_tables(Path(path).read_text(encoding="utf-8"))
        count += len(tables)
        problems += [f"{path}: {p}" for p in found]
    assert not problems, "\n".join(problems)
    return count


def test_parser_counts_cells_as_github_does():
    assert split_cells("| a | b |") == ["a", "b"]
    assert split_cells("| `x | y` | b |") == ["`x", "y`", "b"]  # bars split even in code
    assert split_cells(r"| `x \| y` | b |") == [r"`x \| y`", "b"]
    assert split_cells(r"| a \\| b |") == [r"a \\", "b"]
    broken = "| claim | verdict |\n|---|---|\n| settling (|e| < 0.05) | **no** |\n"
    assert parse_tables(broken)[1]
    blank = "| a | b |\n|---|---|\n\n| 1 | 2 |\n"
    assert parse_tables(blank)[1]


def test_a_label_with_a_bar_and_a_newline_stays_in_its_cell():
    label = "pd | wild\nsecond line \\| done"
    text = md_table(["label", "value"], [[label, "1.5"], ["short"]])
    tables, problems = parse_tables(text)
    assert not problems and len(tables) == 1
    rows = tables[0]["rows"]
    assert [len(r) for r in rows] == [2, 2]
    assert rows[0][1] == "1.5" and rows[1] == ["short", ""]
    assert "\n" not in md_cell(label) and rows[0][0] == md_cell(label)
    # GitHub un-escapes the bars of a cell, then renders the backslash escapes.
    assert rows[0][0].replace(r"\\", "\0").replace(r"\|", "|") == (
        "pd | wild<br>second line \0| done"
    )


def test_claims_table_keeps_the_scara_number_and_the_verdict():
    value = "settling (|e| < 0.05) FSMC 0.13 s; SMC 0.15 s"
    claim = {
        "claim": "faster |e| decay",
        "per_robot": {
            "two_link": {"value": value, "holds": False},
            "scara": {"value": value, "holds": True},
        },
        "verdict": "refuted | partly",
        "changes_under": [],
        "per_robot_changes": [],
    }
    tables, problems = parse_tables(render_claims({"claims": {"response": claim}}))
    assert not problems
    row = tables[0]["rows"][0]
    assert len(row) == 6 and row[3] == md_cell(value) and row[5] == r"**refuted \| partly**"


def test_sweep_summary_escapes_metric_names():
    stats = dict(n=1, mean=1.0, std=0.0, p5=1.0, p50=1.0, p95=1.0, worst=1.0, worst_index=0)
    summary = {
        "params": {"scenario": "a|b", "samples": 1, "seed": 0, "perturb": {}, "duration": None},
        "hash": "0" * 64,
        "controllers": {
            "pd": {"samples": 1, "failures": 0, "diverged": [], "metrics": {"iae|x\ny": stats}}
        },
    }
    tables, problems = parse_tables(summary_markdown(summary))
    assert not problems and [len(r) for r in tables[0]["rows"]] == [8]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_markdown_tables_render(path):
    _check_files([path])


def test_the_shipped_docs_have_tables():
    # The parser finds the tables (README, docs), not none of them.
    assert _check_files(SHIPPED) >= 20


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """The Markdown files that a quick reproduction, a tiny sweep and quick tuning write."""
    tmp = tmp_path_factory.mktemp("generated")
    cmd = [sys.executable, "-m", "fsmc_pin.cli", "reproduce", "--quick", "--no-html"]
    cmd += ["--out", str(tmp / "repro"), "--doc", str(tmp / "doc" / "reproduction.md")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    scen = tmp / "scenario.toml"
    scen.write_text(SWEEP_SCENARIO)
    params = resolve_params(str(scen), samples=2, seed=0)
    run_sweep(params, tmp / "sweep", workers=1, progress=False)
    arms = ("paper_two_link",)
    tuning.run_study(tmp / "tuning", quick=True, jobs=2, arms=arms, log=lambda m: None)
    tuning.run_smc_bl_study(tmp / "tuning", quick=True, jobs=2, arms=arms, log=lambda m: None)
    return sorted(tmp.rglob("*.md"))


@pytest.mark.slow
def test_generated_markdown_tables_render(generated):
    names = {p.name for p in generated}
    want = {"report.md", "claims.md", "table3.md", "reproduction.md", "summary.md"}
    assert want | {"tuning.md", "smc_bl.md", "sensitivity.md"} <= names
    assert _check_files(generated) >= 20
    report = next(p for p in generated if p.name == "report.md").read_text()
    assert r"\|e\|" in report and "| assumption | value | where |\n|---|---|---|\n| " in report
