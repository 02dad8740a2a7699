"""The reference manual: docs/api.md and docs/scenarios.md are current, complete and render."""

import inspect
import pydoc
import re

import pytest

from fsmc_pin.control import make_controller
from fsmc_pin.control.registry import available_controllers
from fsmc_pin.sim.simulate import simulate
from fsmc_pin.studies.scenarios import load_scenario, schema
from tests.support.paths import ROOT, load_script

DOCS = ROOT / "docs"
REGENERATE = "stale: run `python docs/make_reference.py` and commit the result"


make_reference = load_script(DOCS / "make_reference.py")
API = (DOCS / "api.md").read_text()
SCENARIOS = (DOCS / "scenarios.md").read_text()
BUILTINS = [i.describe() for i in available_controllers() if i.origin == "built-in"]


def _section(text: str, heading: str) -> str:
    """The text under ``heading`` (a whole heading line) up to the next heading of its level."""
    level = heading.split(" ", 1)[0]
    start = text.index("\n" + heading + "\n")
    nxt = re.search(rf"\n#{{1,{len(level)}}} ", text[start + 1 :])
    return text[start : start + 1 + nxt.start()] if nxt else text[start:]


def _cells(line: str) -> list[str]:
    return re.split(r"(?<!\\)\|", line.strip().strip("|"))


def test_the_committed_documents_are_what_the_script_generates():
    assert API == make_reference.api_markdown(), f"docs/api.md {REGENERATE}"
    assert SCENARIOS == make_reference.scenarios_markdown(), f"docs/scenarios.md {REGENERATE}"


@pytest.mark.parametrize("name", ["api.md", "scenarios.md"])
def test_every_table_row_has_the_header_s_column_count(name):
    lines = (DOCS / name).read_text().splitlines()
    in_code = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("|"):
            continue
        if i > 0 and lines[i - 1].startswith("|"):
            continue  # not a header
        width = len(_cells(line))
        assert set(lines[i + 1].replace("|", "").split()) == {"---"}, f"{name}:{i + 2}"
        k = i + 1
        while k < len(lines) and lines[k].startswith("|"):
            assert len(_cells(lines[k])) == width, f"{name}:{k + 1}: {lines[k]}"
            k += 1
        assert k == len(lines) or lines[k] == "", f"{name}:{k + 1}: a table ends in a blank line"


def _check_row(text: str, shown: str, entry: tuple, where: str) -> None:
    """The row of key ``shown`` in ``text`` gives the schema entry's type, requirement, rule."""
    type_, required, *rule = entry
    row = f"| {shown} | `{type_}` | {'required' if required else 'optional'} |"
    line = next((li for li in text.splitlines() if li.startswith(row)), None)
    assert line is not None, f"{where}: no row {row}"
    if rule:
        assert f"`{rule[0][:-1]} {rule[0][-1]}`" in line, f"{where}: rule {rule[0]}"


def test_every_schema_key_is_documented_in_its_section():
    sections = [("## Top level", schema.TOP)]
    sections += [(f"## `[{s}]`", schema.TABLES[s]) for s in schema.TABLES]
    for heading, table in sections:
        text = _section(SCENARIOS, heading)
        for key, entry in table.items():
            _check_row(text, f"`{key}`", entry, f"{heading} {key}")
    for name, kinds in (
        ("disturbance", schema.DISTURBANCE),
        ("reference", schema.REFERENCE),
    ):
        text = _section(SCENARIOS, f"## `[{name}]`")
        _check_row(text, "`kind`", ("str", True), f"{name}.kind")
        for kind, table in kinds.items():
            assert f"`{kind}`" in text
            for key, entry in table.items():
                _check_row(text, f"`{key}` (`{kind}`)", entry, f"{name}.{key} ({kind})")
    controllers = _section(SCENARIOS, "## `[controllers.<label>]`")
    assert "| `controller` | `str` | optional | the label |" in controllers
    for info in BUILTINS:
        assert f"| `{info['name']}` |" in controllers


def test_every_builtin_controller_and_parameter_is_in_the_api_manual():
    for info in BUILTINS:
        text = _section(API, f"### `{info['name']}`")
        assert info["class"] in text
        for p in info["parameters"]:
            line = next((li for li in text.splitlines() if li.startswith(f"| `{p['name']}` |")), "")
            assert line, f"{info['name']}.{p['name']} missing"
            default = "required" if p["required"] else f"`{p['default']!r}`"
            if p["default"] is None and not p["required"]:
                default = "`None`"
            assert default in line, f"{info['name']}.{p['name']}: default {default}"
            assert (p["unit"] or "") in line, f"{info['name']}.{p['name']}: unit {p['unit']}"


def test_simulate_and_the_public_objects_are_in_the_api_manual():
    text = _section(API, "### `simulate`")
    for name in inspect.signature(simulate).parameters:
        assert f"| `{name}` |" in text, f"simulate({name}=...)"
    assert "| `dt` | float | `0.001` | s |" in text
    for name in (
        "load_robot",
        "make_controller",
        "MultiSine",
        "Quintic",
        "FunctionReference",
        "paper_two_link_reference",
        "paper_scara_reference",
        "SineDisturbance",
        "Result",
        "load_scenario",
        "Scenario",
        "Scenario.run",
    ):
        assert f"\n### `{name}`\n" in API, name
    assert "architecture.md" in _section(API, "### The law protocol")


def test_the_example_scenario_loads_and_runs(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text(make_reference.example_from_markdown(SCENARIOS))
    scenario = load_scenario(path)
    result = scenario.run("pd", duration=0.05, engine="python")
    assert result.t.size == 51 and result.q.shape == (51, 2)


def test_help_of_make_controller_lists_the_builtin_controllers():
    text = pydoc.render_doc(make_controller, renderer=pydoc.plaintext)
    listed = re.search(r"Built-in controllers: (.*)\.", text).group(1).split(", ")
    assert sorted(listed) == sorted(i["name"] for i in BUILTINS)
