"""Congruence errors and weighted multi-objective optimisation over surrogates (pure numerics, no I/O)."""
from optim.congruence import congruent, l2_error, normalised_error, pareto_mask, tolerance, weighted_error

__all__ = ["congruent", "l2_error", "normalised_error", "pareto_mask", "tolerance", "weighted_error"]
