"""Response surfaces over coded factors and how well they predict (pure numerics, no I/O): scikit-learn
estimators."""
from surrogates.kriging import kriging
from surrogates.polynomial import (SCALE_NAMES, TRANSFORMS, PolynomialSurface, design_matrix, parse_terms, pure_error,
                                   standard_terms)
from surrogates.quality import lack_of_fit, q2, quality
from surrogates.sensitivity import sobol_indices

__all__ = ["SCALE_NAMES", "TRANSFORMS", "PolynomialSurface", "design_matrix", "kriging", "lack_of_fit", "parse_terms", "pure_error", "q2",
           "quality", "sobol_indices", "standard_terms"]
