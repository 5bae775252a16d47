"""Independent numpy implementations of the strategies' algorithms: the oracles of the compiled kernels."""
