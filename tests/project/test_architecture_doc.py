"""docs/architecture.md: its "Your first change" code runs as written, its registries exist."""

import re

import numpy as np
import pytest

from tests.support.paths import ROOT

DOC = ROOT / "docs" / "architecture.md"


@pytest.fixture
def clean_registries():
    from fsmc_pin.sim.engines import ENGINES
    from fsmc_pin.sim.metric_registry import METRICS

    metrics, engines = dict(METRICS), dict(ENGINES)
    yield
    METRICS.clear()
    METRICS.update(metrics)
    ENGINES.clear()
    ENGINES.update(engines)


@pytest.mark.slow
def test_the_first_change_walk_through_runs(clean_registries, capsys):
    text = DOC.read_text()
    section = text[text.index("## Your first change") : text.index("## Names that changed")]
    code = "\n".join(re.findall(r"```python\n(.*?)```", section, re.S))
    assert "register_metric" in code and "register_engine" in code
    ns = {}
    exec(compile(code, str(DOC), "exec"), ns)
    result = ns["result"]
    assert result.metadata["simulate"]["engine"] == "logged"
    peak = np.asarray(result.metrics()["peak_torque"])
    assert peak.shape == (2,) and np.all(peak > 0)
    assert np.abs(peak - np.abs(result.tau).max(axis=0)).max() < 1e-12
    assert "samples 0 .. " in capsys.readouterr().out


def test_every_registry_the_table_names_exists():
    import importlib

    text = DOC.read_text()
    table = text[text.index("## Where new things go") : text.index("## Your first change")]
    for dotted in re.findall(r"`(fsmc_pin(?:\.\w+)+)\.(register_\w+)\(", table):
        module, name = dotted
        assert callable(getattr(importlib.import_module(module), name)), (module, name)
    groups = re.findall(r"`(fsmc_pin\.\w+)` \|", table)
    assert len(groups) == 5, groups
