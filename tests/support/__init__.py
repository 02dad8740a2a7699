"""Helpers shared by the tests (not collected): ``from tests.support.urdfs import slider``.

* ``paths``: the repository root and ``tests/data``, independent of a test's depth;
* ``urdfs``: the small URDF files tests write (one builder for all of them);
* ``two_link_scenario``, ``one_joint_scenario``: scenario TOML texts to edit;
* ``reference_laws``: each built-in law written again with numpy;
* ``viz_page``: the meshcat commands of an exported page, decoded as a browser does;
* ``bad_inputs``: the catalogue of hostile inputs (tests/project/test_bad_inputs.py).
"""
