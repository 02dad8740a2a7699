"""The catalogue of hostile inputs and faults of tests/test_bad_inputs.py, one module per area."""
