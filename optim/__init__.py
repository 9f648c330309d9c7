"""Congruence errors and weighted multi-objective optimisation over surrogates (pure numerics, no I/O)."""
