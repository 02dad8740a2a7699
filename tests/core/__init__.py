"""Tests of fsmc_pin's bottom modules: io (files), log, limits, threads, targets."""
