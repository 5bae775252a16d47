"""Reports: convergence tables of case runs and sweeps (Wilson intervals, paired comparisons)."""
