"""The module paths of the first release, kept working as aliases of the layered modules.

``import fsmc_pin.robot`` gives the module object ``fsmc_pin.model.robot``
itself (not a copy), so attributes, monkeypatching and pickles agree. New
code should import from the layered paths (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys

__all__ = ["ALIASES", "install"]

#: Old module path -> the module it now is.
ALIASES = {
    "fsmc_pin.robot": "fsmc_pin.model.robot",
    "fsmc_pin.controllers": "fsmc_pin.control",
    "fsmc_pin.controllers.base": "fsmc_pin.control.base",
    "fsmc_pin.controllers.classic": "fsmc_pin.control.classic",
    "fsmc_pin.controllers.fsmc": "fsmc_pin.control.fsmc",
    "fsmc_pin.controllers.smc": "fsmc_pin.control.smc",
    "fsmc_pin.fuzzy": "fsmc_pin.control.fuzzy",
    "fsmc_pin.simulate": "fsmc_pin.sim.simulate",
    "fsmc_pin._compiled": "fsmc_pin.sim.compiled",
    "fsmc_pin.sim._compiled": "fsmc_pin.sim.compiled",
    "fsmc_pin.trajectories": "fsmc_pin.sim.trajectories",
    "fsmc_pin.result": "fsmc_pin.sim.result",
    "fsmc_pin.metrics": "fsmc_pin.sim.metrics",
    "fsmc_pin.properties": "fsmc_pin.analysis.properties",
    "fsmc_pin.scenarios": "fsmc_pin.studies.scenarios",
    "fsmc_pin.sweep": "fsmc_pin.studies.sweep",
    "fsmc_pin.reproduce": "fsmc_pin.studies.reproduce",
    "fsmc_pin.tuning": "fsmc_pin.studies.tuning",
    "fsmc_pin.commands": "fsmc_pin.cli",
    "fsmc_pin.commands._common": "fsmc_pin.cli._common",
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        module = importlib.import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module):
        # The import system stamped the alias's spec on the module; give it back its own.
        module.__spec__ = self._spec


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in ALIASES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(ALIASES[fullname]))


def install() -> None:
    """Put the alias finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _AliasFinder())
