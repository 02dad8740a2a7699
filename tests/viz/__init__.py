"""Tests of fsmc_pin.viz: the meshcat viewer, its meshes, the page in a real browser."""
