"""The paper's analysis: KL estimates, entry levels, dwell times, Assumption 2, Theorems 1-2, design, observers."""
