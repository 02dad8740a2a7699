"""Tests of fsmc_pin.cli: the commands, exit statuses, signals, JSON, TOML and warnings."""
