"""The analysis layer: the paper's assumptions (Properties 1-6, linear parameterization)."""
