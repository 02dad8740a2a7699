"""Tests of fsmc_pin.testing: the public controller contract check."""
