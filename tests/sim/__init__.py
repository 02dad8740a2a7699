"""Tests of fsmc_pin.sim: simulate, the compiled engine, recording, metrics, references, plots."""
