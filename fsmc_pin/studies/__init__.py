"""The studies layer: scenarios, sweeps, the reproduction of the paper, tuning studies, plots."""
