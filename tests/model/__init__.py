"""Tests of fsmc_pin.model: loading URDFs, Robot, repairs, validation, the paper's arms."""
