"""The scenarios shipped with fsmc_pin (``paper_two_link``, ``paper_scara``, ...)."""

from __future__ import annotations

import importlib.resources

from ...errors import ScenarioError

__all__ = ["bundled_dir", "bundled_scenarios", "bundled_scenario_text"]


def bundled_dir():
    """The folder of the bundled scenario files (package data: a wheel has it too)."""
    return importlib.resources.files(__package__)


def bundled_scenarios() -> list[str]:
    """Names of the scenarios shipped with fsmc_pin."""
    return sorted(
        p.name[: -len(".toml")] for p in bundled_dir().iterdir() if p.name.endswith(".toml")
    )


def bundled_scenario_text(name: str) -> str:
    """The TOML text of the bundled scenario ``name``, exactly as shipped (comments too).

    Read from the package's data (``importlib.resources``), so it works from
    a wheel as from the repository. Saved to a file, it is a scenario that
    ``fsmc-pin run FILE`` runs like the bundled one.

    Raises
    ------
    ScenarioError
        If ``name`` is not a bundled scenario, listing the bundled ones.
    """
    known = bundled_scenarios()
    if name not in known:
        raise ScenarioError(f"no bundled scenario {name!r} (bundled: {', '.join(known)})")
    return (bundled_dir() / f"{name}.toml").read_text(encoding="utf-8")
