"""Algorithms written outside the package, as a user would, to prove the one-file design."""
