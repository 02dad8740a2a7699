"""The test suite of fsmc_pin; a package, so that every test module has a unique dotted name.

The folders mirror the package: a test file lives where the module it
mainly tests lives.

* ``core/``: the bottom modules at the top of ``fsmc_pin`` (io: files and
  TOML strings, log, limits, threads, targets);
* ``model/``, ``control/``, ``sim/`` (the compiled engine too), ``analysis/``,
  ``studies/``, ``viz/``, ``cli/``, ``testing/``: ``fsmc_pin.<folder>``;
* ``project/``: the repository as a whole (layout, the reference docs,
  Markdown tables, examples, benchmarks, the catalogue of bad inputs).

Two files may share a name in two folders (``cli/test_scenarios.py``,
``studies/test_scenarios.py``): each folder is a package. Helpers shared by
several folders are imported as ``tests.support...`` (tests/support/); files
read by path (scenarios, scripts) live in tests/data/. tests/conftest.py
declares the markers and the shared fixtures.
"""
