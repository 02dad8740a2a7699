"""Tests of fsmc_pin.studies: scenarios and their template, sweeps, compare, reproduce, tuning."""
