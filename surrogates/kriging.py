"""Kriging (a Gaussian process) over coded factors: the surrogate beside the polynomial.

One kernel for every response: a constant times an anisotropic RBF (one length scale per factor, 0.01-100
in coded units) plus a white-noise nugget that absorbs the seed scatter of the runs; y is normalised, and
the hyper-parameters are fitted from four starts (scikit-learn's marginal-likelihood optimiser).
"""
from __future__ import annotations

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel


def kriging(n_factors: int) -> GaussianProcessRegressor:
    """An unfitted Kriging model of ``n_factors`` coded factors."""
    kernel = (ConstantKernel(1.0) * RBF(length_scale=np.ones(n_factors), length_scale_bounds=(1e-2, 1e2))
              + WhiteKernel(1e-3))
    return GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=3, random_state=0)
