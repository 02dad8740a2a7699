"""Tests of fsmc_pin.analysis: the gain rule, its sampled-loop checks, the properties."""
