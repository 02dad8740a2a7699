"""The catalogue of hostile inputs of tests/project/test_bad_inputs.py, one module per area."""
