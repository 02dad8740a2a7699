"""Tests of fsmc_pin.control: controllers, laws and kernels, fuzzy engine, plugins."""
