"""Dependency-free C99 for a scenario's estimator and controller, generated from the compiled Python source."""
