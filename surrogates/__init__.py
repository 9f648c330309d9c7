"""Response surfaces over coded factors (pure numerics, no I/O): scikit-learn estimators."""
from surrogates.polynomial import PolynomialSurface, design_matrix, parse_terms, pure_error, standard_terms
from surrogates.sensitivity import sobol_indices

__all__ = ["PolynomialSurface", "design_matrix", "parse_terms", "pure_error", "sobol_indices", "standard_terms"]
